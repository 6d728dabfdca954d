//! Inputs as studios hand them over: formats rigidseg does not read are named with what to do,
//! MDD frames keep the DCC's numbers, one pose is refused, and `eval --segments-from-truth`
//! says when small segments vanish from vertex labels.

mod cache_writers;
mod common;

use cache_writers as w;
use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/blender_tube")
        .join(name)
}

fn report(out: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn gltf_and_fbx_are_named_with_what_to_do() {
    // Written by Blender 4.5 (tests/data/blender_tube/make_tube.py).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let rest = fixture("tube0001.obj");
    for (file, what, import) in [
        ("tube.glb", "glTF", "import_scene.gltf"),
        ("tube.fbx", "FBX", "import_scene.fbx"),
    ] {
        let path = fixture(file);
        // As the only input, as a cache beside --mesh, and as --mesh.
        for args in [
            vec!["segment", s(&path), "-o", s(&out)],
            vec!["segment", s(&path), "--mesh", s(&rest), "-o", s(&out)],
            vec![
                "segment",
                s(&rest),
                s(&rest),
                "--mesh",
                s(&path),
                "-o",
                s(&out),
            ],
        ] {
            assert_fails_cleanly(
                &args,
                &out,
                &[
                    file,
                    what,
                    import,
                    "usd_export",
                    "rigidseg segment OUT.usdc",
                ],
            );
        }
    }
}

#[test]
fn the_same_tube_as_alembic_is_read_natively() {
    // Once recognised and refused; now read by the Ogawa reader, with the OBJ poses' faces.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(["segment", s(&fixture("tube.abc")), "-o", s(&out), "-q"])
        .status()
        .unwrap();
    assert!(status.success());
    let r = report(&out);
    assert_eq!(r["source"]["format"], "abc");
    assert_eq!(r["faces"], report_faces_of_obj(&fixture("tube0001.obj")));
}

fn report_faces_of_obj(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("f "))
        .count()
}

/// An MDD as Blender's exporter writes it: time = frame / fps from 0.
fn mdd_with_times(path: &Path, frames: &[Vec<f32>], times: &[f32]) {
    let points = frames[0].len() / 3;
    let mut out = Vec::new();
    out.extend((frames.len() as i32).to_be_bytes());
    out.extend((points as i32).to_be_bytes());
    for t in times {
        out.extend(t.to_be_bytes());
    }
    for f in frames {
        out.extend(f.iter().flat_map(|x| x.to_be_bytes()));
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn mdd_frames_are_numbered_from_their_stored_times() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(3);
    let rest = dir.path().join("rest.obj");
    std::fs::write(&rest, anim.obj_text(&anim.mesh.positions)).unwrap();
    let fr = frames(&anim, 29);
    let run = |cache: &Path, extra: &[&str], out: &str| {
        let out = dir.path().join(out);
        let mut args = vec!["segment", s(cache), "--mesh", s(&rest), "-o", s(&out), "-q"];
        args.extend_from_slice(extra);
        let r = rigidseg(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        (report(&out), read_labels(&out.join("face_labels.npy")))
    };
    // Blender numbers this export 0-28, as the PC2 and USD of the same animation do.
    let mdd = dir.path().join("blender.mdd");
    let times: Vec<f32> = (0..29).map(|f| f as f32 / 24.0).collect();
    mdd_with_times(&mdd, &fr, &times);
    let (r, mdd_labels) = run(&mdd, &["--frames", "0-10"], "mdd");
    assert_eq!(
        r["source"]["frames"],
        serde_json::json!([{"first": 0.0, "last": 10.0, "step": 1.0, "count": 11}])
    );
    let pc2 = dir.path().join("same.pc2");
    w::pc2(&pc2, &fr, 0.0, 1.0);
    let (_, pc2_labels) = run(&pc2, &["--frames", "0-10"], "pc2");
    assert_eq!(mdd_labels, pc2_labels, "the same frames on both routes");
    // Times starting later keep their offset: frames 101-129 at 30 fps.
    let late: Vec<f32> = (101..130).map(|f| f as f32 / 30.0).collect();
    mdd_with_times(&mdd, &fr, &late);
    let (r, _) = run(&mdd, &[], "late");
    assert_eq!(r["source"]["frames"][0]["first"], 101.0);
    assert_eq!(r["source"]["frames"][0]["last"], 129.0);
    // Uneven (or all-zero) times: 1..N, and the report says why.
    let mut uneven = times.clone();
    uneven[5] += 0.01;
    mdd_with_times(&mdd, &fr, &uneven);
    let (r, _) = run(&mdd, &[], "uneven");
    assert_eq!(r["source"]["frames"][0]["first"], 1.0);
    assert!(r["source"]["notes"]
        .to_string()
        .contains("not uniformly spaced"));
}

#[test]
fn one_pose_is_refused_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(3);
    let pose = dir.path().join("only.obj");
    std::fs::write(&pose, anim.obj_text(&anim.mesh.positions)).unwrap();
    let out = dir.path().join("out");
    assert_fails_cleanly(
        &["segment", s(&pose), "-o", s(&out)],
        &out,
        &["only.obj", "one pose", "--allow-one-pose"],
    );
    // One frame selected from a longer cache is the same thing.
    let pc2 = dir.path().join("anim.pc2");
    w::pc2(&pc2, &frames(&anim, 6), 1.0, 1.0);
    assert_fails_cleanly(
        &[
            "segment",
            s(&pc2),
            "--mesh",
            s(&pose),
            "--frames",
            "3-3",
            "-o",
            s(&out),
        ],
        &out,
        &["anim.pc2", "one pose"],
    );
    let r = rigidseg(&["segment", s(&pose), "-o", s(&out), "-q", "--allow-one-pose"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(report(&out)["poses"], 1);
}

#[test]
fn a_level_written_with_fewer_segments_names_the_level_that_writes_as_many() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    assert!(rigidseg(&["demo", "-o", s(&out), "-q"]).status.success());
    // Levels finer than the creature's 12 parts split off blend slivers without vertices of
    // their own.
    let asked = [20, 30, 40, 60]
        .into_iter()
        .find_map(|d| {
            let level = dir.path().join(format!("at-{d}"));
            let d_text = d.to_string();
            let r = rigidseg(&[
                "relabel",
                s(&out),
                "--segments",
                &d_text,
                "-o",
                s(&level),
                "-q",
            ]);
            assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
            let relabel = report(&level)["relabel"].clone();
            relabel["writes_that_many_at"]
                .as_u64()
                .map(|e| (d, e, relabel))
        })
        .expect("some level is written short and a finer one is not");
    let (d, finer, relabel) = asked;
    assert!(finer as usize > d, "{relabel}");
    let note = relabel["note"].as_str().unwrap();
    let said = format!("`--segments {finer}` writes ");
    assert!(note.contains(&said), "{note}");
    let promised: usize = note.split(&said).nth(1).unwrap().parse().unwrap();
    assert!(promised >= d, "{note}");
    // And it does.
    let level = dir.path().join("finer");
    let finer_text = finer.to_string();
    let r = rigidseg(&[
        "relabel",
        s(&out),
        "--segments",
        &finer_text,
        "-o",
        s(&level),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(report(&level)["segments"], promised);
}

#[test]
fn segments_from_truth_says_when_small_segments_win_no_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(4);
    let poses = write_poses(dir.path(), &anim, &frames(&anim, 10));
    let out = dir.path().join("out");
    let mut args = vec!["segment", "-o", s(&out), "-q"];
    args.extend(poses.iter().map(|p| s(p)));
    assert!(rigidseg(&args).status.success());
    // A vertex truth with many labels asks for a level whose smallest segments are a face or
    // two: a vertex goes with most of its faces, so those segments hold no vertex.
    let n = anim.mesh.vertex_count();
    let truth = dir.path().join("truth.txt");
    let labels: Vec<String> = (0..n).map(|v| (v % 60).to_string()).collect();
    std::fs::write(&truth, labels.join("\n")).unwrap();
    let r = rigidseg(&[
        "eval",
        s(&out),
        "--truth",
        s(&truth),
        "--on",
        "vertex",
        "--segments-from-truth",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let json: Value = serde_json::from_slice(&r.stdout).unwrap();
    let lost = json["segments"]["level_segments_without_vertices"]
        .as_u64()
        .unwrap();
    assert_eq!(json["segments"]["level"], 60);
    assert!(lost > 0, "{json}");
    assert_eq!(json["segments"]["predicted"].as_u64().unwrap() + lost, 60);
    assert!(json["predicted_from"]
        .as_str()
        .unwrap()
        .contains("win no vertex"));
    let text = rigidseg(&[
        "eval",
        s(&out),
        "--truth",
        s(&truth),
        "--on",
        "vertex",
        "--segments-from-truth",
    ]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains(&format!("{lost} of them win no vertex")),
        "{text}"
    );
}
