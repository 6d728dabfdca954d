//! Bad USD input: one line naming the file and the problem, a non-zero exit, nothing written.

mod usd_support;

use std::path::Path;
use usd_support::*;

fn fails_cleanly(dir: &Path, out_name: &str, run: std::process::Output, want: &[&str]) {
    let line = error_line(&run);
    for w in want {
        assert!(line.contains(w), "{line:?} should mention {w:?}");
    }
    assert_nothing_written(&dir.join(out_name));
}

#[test]
fn bad_prims_unanimated_meshes_and_changing_topology() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "s.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--static-prop"],
    );
    let s = stage.to_str().unwrap();
    let out = dir.path().join("out");
    let layer = dir.path().join("l.usda");
    let cases: [(&str, &[&str]); 4] = [
        ("/World/Nope", &["no prim at /World/Nope", BODY]),
        ("/World/Char", &["/World/Char is a Xform, not a Mesh"]),
        (
            "/World/Prop",
            &["/World/Prop is not animated", "no time samples"],
        ),
        ("World", &["not an absolute prim path"]),
    ];
    for (prim, want) in cases {
        let run = rigidseg(args![
            &stage,
            "--prim",
            prim,
            "-o",
            &out,
            "--usd-out",
            &layer
        ]);
        let mut want = want.to_vec();
        want.push(s);
        fails_cleanly(dir.path(), "out", run, &want);
        assert!(!layer.exists());
    }
    let run = rigidseg(args![
        &stage, "--prim", BODY, "--frames", "90-105", "-o", &out
    ]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &["frames 90-105 lie outside", "101-112"],
    );

    let changing = mesh_stage(
        dir.path(),
        "topo.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--changing-topology"],
    );
    let run = rigidseg(args![&changing, "--prim", BODY, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &["topology changes over time", "faceVertexCounts"],
    );
    // --all-meshes with no mesh left: one line naming the mesh and why, nothing written.
    let run = rigidseg(args![&changing, "--all-meshes", "-o", &out]);
    let text = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(text.trim_end().lines().count(), 1, "{text}");
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            "no mesh left to segment",
            BODY,
            "topology changes over time (faceVertexCounts",
        ],
    );
    // Same counts, other indices (a triangulated export's flipped diagonals): the message
    // says how to export it so that it reads.
    let turned = mesh_stage(
        dir.path(),
        "turned.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--turned-face"],
    );
    let run = rigidseg(args![&turned, "--prim", BODY, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            "faceVertexIndices at time 112 differs from time 101",
            "export without triangulation",
            "bpy.ops.wm.usd_export(..., triangulate_meshes=True, quad_method='FIXED')",
        ],
    );
}

/// A skin binding UsdSkel cannot evaluate (fewer joint indices than points) is named, not baked
/// into frames that never move.
#[test]
fn a_skin_usdskel_cannot_evaluate_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage_with(dir.path(), "bad.usda", &["--bad-influences"]);
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--prim", "/World/Rig/Body", "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            stage.to_str().unwrap(),
            "/World/Rig/Body: UsdSkel cannot skin this mesh",
        ],
    );
}

#[test]
fn cut_streams_and_wrong_magic_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "s.usdc", &anim, &polygons(&anim), &[], &[]);
    let dump = dir.path().join("s.dump");
    let status = std::process::Command::new(python())
        .arg(crate_dir().join("scripts/usd_dump.py"))
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&dump)
        .status()
        .unwrap();
    assert!(status.success());
    let bytes = std::fs::read(&dump).unwrap();
    let frame = 8 + 12 * anim.mesh.vertex_count();
    let out = dir.path().join("out");
    ok(&rigidseg(args!["--dump", &dump, "-o", &out, "-q"]));
    std::fs::remove_dir_all(&out).unwrap();

    let cut = dir.path().join("cut.dump");
    std::fs::write(&cut, &bytes[..bytes.len() - frame / 2]).unwrap();
    let run = rigidseg(args!["--dump", &cut, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &["cut.dump", "ends in the middle of frame 12 (time code 112)"],
    );

    let mut wrong = bytes.clone();
    wrong[..8].copy_from_slice(b"NOTADUMP");
    std::fs::write(&cut, &wrong).unwrap();
    let run = rigidseg(args!["--dump", &cut, "-o", &out]);
    fails_cleanly(dir.path(), "out", run, &["cut.dump", "wrong magic"]);

    // A frame whose time code is not the header's is named in a few digits (before: 1e-300
    // printed as 300 digits).
    let mut odd = bytes.clone();
    let at = bytes.len() - 11 * frame;
    odd[at..at + 8].copy_from_slice(&1e-300f64.to_le_bytes());
    std::fs::write(&cut, &odd).unwrap();
    let run = rigidseg(args!["--dump", &cut, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            "cut.dump",
            "frame 2 has time code 1e-300 but the header lists 102;",
        ],
    );

    // A dump of two meshes cut where the second would begin: before, the first was segmented
    // and the run said nothing of the other; now the missing mesh is an error.
    let two = mesh_stage(
        dir.path(),
        "two.usdc",
        &anim,
        &polygons(&anim),
        &[],
        &["--second"],
    );
    let status = std::process::Command::new(python())
        .arg(crate_dir().join("scripts/usd_dump.py"))
        .arg(&two)
        .args(["--all-meshes", "-o"])
        .arg(&dump)
        .status()
        .unwrap();
    assert!(status.success());
    let both = std::fs::read(&dump).unwrap();
    // A NaN in the second mesh's last frame: the error names that mesh (before: only the file
    // and the frame, so with many meshes the user could not tell which).
    let mut nan = both.clone();
    let at = both.len() - 12 * anim.mesh.vertex_count() + 4;
    nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&cut, &nan).unwrap();
    let run = rigidseg(args!["--dump", &cut, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[&format!(
            "cut.dump: {TWIN}: frame 112: vertex 0 has a non-finite coordinate (NaN)"
        )],
    );
    std::fs::write(&cut, &both[..both.len() / 2]).unwrap();
    let run = rigidseg(args!["--dump", &cut, "-o", &out]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            "cut.dump",
            &format!("ends after mesh 1 of 2 ({BODY}): the other meshes are missing"),
        ],
    );

    let obj = dir.path().join("pose.obj");
    std::fs::write(&obj, anim.obj_text(&anim.frame(0))).unwrap();
    let run = rigidseg(args!["--dump", "-", &obj, "-o", &out]);
    fails_cleanly(dir.path(), "out", run, &["--dump reads the whole input"]);
}

/// A Python without usd-core (the test venv with site-packages switched off by -S) is reported
/// with the pip command that fixes it; a missing interpreter is named.
#[cfg(unix)]
#[test]
fn missing_usd_core_names_the_pip_command() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "s.usda", &anim, &polygons(&anim), &[], &[]);
    let bare = dir.path().join("bare-python");
    std::fs::write(
        &bare,
        format!("#!/bin/sh\nexec '{}' -S \"$@\"\n", python().display()),
    )
    .unwrap();
    std::fs::set_permissions(&bare, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--prim", BODY, "-o", &out, "--python", &bare]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &["usd-core is not installed", "pip install usd-core numpy"],
    );

    let run = rigidseg(args![
        &stage,
        "--prim",
        BODY,
        "-o",
        &out,
        "--python",
        "/nonexistent/python3"
    ]);
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            "/nonexistent/python3",
            "cannot run this Python",
            "RIGIDSEG_PYTHON",
        ],
    );
}

/// usd_write_labels.py checks every length against the composed mesh and writes no layer.
#[test]
fn labels_of_another_mesh_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (skel, _) = skel_stage(dir.path());
    let skel_out = dir.path().join("skel-out");
    ok(&rigidseg(args![
        &skel,
        "--prim",
        "/World/Rig/Body",
        "-o",
        &skel_out,
        "-q"
    ]));
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "s.usda", &anim, &polygons(&anim), &[], &[]);
    let layer = dir.path().join("labels.usda");
    let run = std::process::Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(&skel_out)
        .arg("--source")
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&layer)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("these labels are for /World/Rig/Body, not /World/Char/Body"),
        "{err}"
    );
    assert!(!layer.exists());
    assert_eq!(
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains(".tmp-"))
            .count(),
        0
    );

    // Same prim name, other mesh: the length check catches it.
    let report = skel_out.join("report.json");
    let text = std::fs::read_to_string(&report)
        .unwrap()
        .replace("/World/Rig/Body", "/World/Char/Body");
    std::fs::write(&report, text).unwrap();
    let run = std::process::Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(&skel_out)
        .arg("--source")
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&layer)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && err.contains("has 240 faces but") && err.contains("labels 360"),
        "{err}"
    );
    assert!(!layer.exists());
}

#[test]
fn without_prim_the_only_animated_mesh_is_read_and_several_are_listed() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    // One animated mesh beside a static prop: it is the one read, as with --prim.
    let one = mesh_stage(
        dir.path(),
        "one.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--static-prop"],
    );
    let out = dir.path().join("one");
    let run = rigidseg(args![&one, "-o", &out]);
    ok(&run);
    assert_eq!(report(&out)["usd"]["prim"], BODY);
    // It says which mesh it read.
    assert!(String::from_utf8_lossy(&run.stderr)
        .contains(&format!("reading {BODY}, the stage's only animated mesh")));
    // Quiet is quiet: before, the listing that finds the mesh added "usd_dump.py: skipped
    // /World/Prop: not animated (...)" even with -q (and before the error line of a failure).
    let quiet = dir.path().join("quiet");
    let run = rigidseg(args![&one, "-o", &quiet, "-q"]);
    ok(&run);
    assert_eq!(String::from_utf8_lossy(&run.stderr), "");
    // Two animated meshes: the error lists both and says how to choose; nothing is written.
    let two = mesh_stage(
        dir.path(),
        "two.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second", "--static-prop"],
    );
    let run = rigidseg(args![&two, "-o", &dir.path().join("two"), "-q"]);
    let text = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(text.lines().count(), 1, "{text}");
    fails_cleanly(
        dir.path(),
        "two",
        run,
        &[
            "2 animated meshes",
            BODY,
            "/World/Char/Twin",
            "--prim PATH, --all-meshes (each on its own) or --together (as one character)",
            two.to_str().unwrap(),
        ],
    );
}

/// A damaged .usda whose bytes are not UTF-8 where usd-core quotes them: usd-core's own error
/// message cannot be turned into text. Before, usd_dump.py died on it with a 20-line Python
/// traceback and rigidseg said "usd_dump.py failed (exit status: 1) without saying why".
#[test]
fn a_stage_usd_core_cannot_even_describe_is_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let stage = dir.path().join("bad.usda");
    std::fs::write(
        &stage,
        b"#usda 1.0\n\ndef Mesh \"Body\"\n{\n    point3f[] points = [(0, 0, 1.5\xb1)]\n}\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--prim", "/Body", "-o", &out, "-q"]);
    let text = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(text.lines().count(), 1, "{text}");
    fails_cleanly(
        dir.path(),
        "out",
        run,
        &[
            stage.to_str().unwrap(),
            "cannot open the stage: usd-core's message about it is not readable text",
        ],
    );
}

/// A stage given where OBJ poses or a cache go (map, reduce --mesh, farm --cache, and --mesh of
/// preview and view) is named as a USD stage with what to do, in one line; before, map
/// said "no vertices (`v` records); is this an OBJ file?" and farm wrote a job every task of
/// which failed that way.
#[test]
fn map_reduce_farm_and_mesh_flags_name_a_usd_stage() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let polys = polygons(&anim);
    let usda = mesh_stage(dir.path(), "s.usda", &anim, &polys, &[], &[]);
    let usdc = mesh_stage(dir.path(), "s.usdc", &anim, &polys, &[], &[]);
    let seg = dir.path().join("seg");
    ok(&rigidseg(args![&usda, "--prim", BODY, "-o", &seg, "-q"]));
    let exe = env!("CARGO_BIN_EXE_rigidseg");
    for (stage, kind) in [(&usda, "(usda)"), (&usdc, "(usdc)")] {
        let out = dir.path().join("out");
        let s = stage.to_str().unwrap();
        let part = out.join("p.rsp");
        let html = out.join("v.html");
        let png = out.join("p.png");
        let runs: Vec<Vec<&std::ffi::OsStr>> = vec![
            args!["map", s, "--frames", "101-104", "-o", &part].to_vec(),
            args!["reduce", &seg, "--mesh", s, "-o", &out].to_vec(),
            args!["preview", &seg, "--mesh", s, "-o", &png].to_vec(),
            args!["view", &seg, "--mesh", s, "-o", &html].to_vec(),
        ];
        for a in runs {
            let run = std::process::Command::new(exe)
                .args(&a)
                .env("RIGIDSEG_PYTHON", python())
                .output()
                .unwrap();
            let line = error_line(&run);
            for want in [s, "a USD stage", "rigidseg segment STAGE --prim PATH"] {
                assert!(
                    line.contains(want),
                    "{a:?}: {line:?} should mention {want:?}"
                );
            }
            assert!(line.contains(kind), "{a:?}: {line:?}");
            assert!(line.contains("alembic_export"), "{a:?}: {line:?}");
            assert_nothing_written(&out);
        }
        let job = dir.path().join("job");
        let run = std::process::Command::new(exe)
            .args(args![
                "farm", "slurm", "--cache", s, "--mesh", s, "--frames", "101-112", "--chunk", "4",
                "--out", &job
            ])
            .output()
            .unwrap();
        let line = error_line(&run);
        assert!(
            line.contains("a USD stage") && line.contains("alembic_export"),
            "{line:?}"
        );
        assert!(!job.exists(), "farm wrote a job for a USD stage");
    }
}

/// A mesh inside an instanceable prim (an instance proxy) cannot take a layer's overrides:
/// `segment --usd-out` (one mesh or --all-meshes), `motion --usd-out` and usd_write_labels.py say
/// so in one line naming the instance, before any frame is read, and write nothing. Before,
/// segment read every frame and then failed with "primvars:rigidSegment on /World/Char/Body did
/// not compose as N uniform values", and motion printed a Python traceback ("authoring to an
/// instance proxy is not allowed") and "failed without saying why".
#[test]
fn meshes_inside_an_instance_are_refused_for_layers() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "inst.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--instanced", "--second"],
    );
    let s = stage.to_str().unwrap();
    let want = [
        s,
        "is inside the instance /World/Char (instanceable = true)",
        "instanceable = false",
        "leave out --usd-out",
    ];
    let layer = dir.path().join("labels.usda");
    let out = dir.path().join("out");
    for which in [&["--prim", BODY][..], &["--all-meshes"][..]] {
        let mut a: Vec<&std::ffi::OsStr> = args![&stage, "-o", &out, "--usd-out", &layer].to_vec();
        a.extend(which.iter().map(std::ffi::OsStr::new));
        let run = rigidseg(&a);
        let text = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(
            !text.contains("reading frames"),
            "{which:?}: frames read first: {text}"
        );
        let mut w = want.to_vec();
        w.push(if which.len() == 2 {
            BODY
        } else {
            "/World/Char/"
        });
        fails_cleanly(dir.path(), "out", run, &w);
        assert!(!layer.exists());
    }
    // Without a layer the instance's meshes are segmented as any other.
    let seg = dir.path().join("seg");
    ok(&rigidseg(args![&stage, "--prim", BODY, "-o", &seg, "-q"]));
    assert_eq!(
        labels(&seg, "face_labels.npy").len(),
        anim.mesh.face_count()
    );

    let run = std::process::Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args![
            "motion",
            &seg,
            &stage,
            "--prim",
            BODY,
            "--usd-out",
            &layer
        ])
        .env("RIGIDSEG_PYTHON", python())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(
        !text.contains("Traceback") && !text.contains("reading frames"),
        "{text}"
    );
    let line = error_line(&run);
    for w in want {
        assert!(line.contains(w), "{line:?} should mention {w:?}");
    }
    assert!(!layer.exists());

    let run = std::process::Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(&seg)
        .arg("--source")
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&layer)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let text = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(text.trim_end().lines().count(), 1, "{text}");
    assert!(
        text.contains("is inside the instance /World/Char"),
        "{text}"
    );
    assert!(!layer.exists());
}
