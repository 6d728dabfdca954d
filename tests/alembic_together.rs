//! `rigidseg segment anim.abc --together`: every moving mesh of an Alembic archive as one, in
//! world space through its Xforms, on a Blender 4.5 export of a robot (tests/fixtures/alembic/
//! pieces.abc, made by make_fixtures.py there with Blender's own world-space points beside it).

mod common;

use common::rigidseg;
use rigidseg::io::output::read_npy_ints;
use rigidseg::source::alembic::AlembicFile;
use rigidseg::source::{FrameBuf, FrameSource};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/alembic")
        .join(name)
}

/// Blender's world-space points per (object name, frame), turned Y-up as its export does.
fn blender_world() -> HashMap<(String, u32), Vec<[f64; 3]>> {
    let text = std::fs::read_to_string(fixture("pieces-world.txt")).unwrap();
    let mut out: HashMap<(String, u32), Vec<[f64; 3]>> = HashMap::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let p = [w[2], w[3], w[4]].map(|x| x.parse::<f64>().unwrap());
        out.entry((w[0].to_string(), w[1].parse().unwrap()))
            .or_default()
            .push(p);
    }
    out
}

/// The robot's rigid links (points sampled once, moved by their bones' transforms) and its
/// skinned hand come out in Blender's world space, frame by frame; the static box is left out.
#[test]
fn meshes_together_are_read_in_world_space_through_their_transforms() {
    let file = Arc::new(AlembicFile::open(&fixture("pieces.abc")).unwrap());
    let mut together = file.open_together().unwrap();
    let names: Vec<&str> = together
        .members
        .iter()
        .map(|m| m.path.rsplit('/').next().unwrap())
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(sorted, ["Hand", "Link0", "Link1", "Link2"]);
    assert_eq!(
        together.skipped,
        [(
            "/Box/Box".to_string(),
            "not animated (its points have one sample and no transform above it moves)".to_string()
        )]
    );
    assert_eq!(
        together.source.frame_numbers(),
        (1..=8).map(f64::from).collect::<Vec<_>>()
    );
    let want = blender_world();
    let mut buf = FrameBuf::default();
    let mut worst = 0.0f64;
    for (i, frame) in (1..=8u32).enumerate() {
        together.source.read_frame(i, &mut buf).unwrap();
        let got = buf.as_slice();
        for (m, name) in together.members.iter().zip(&names) {
            let expect = &want[&(name.to_string(), frame)];
            assert_eq!(expect.len(), m.points, "{name}");
            for (v, e) in expect.iter().enumerate() {
                let g = &got[3 * (m.first_point + v)..3 * (m.first_point + v) + 3];
                for k in 0..3 {
                    worst = worst.max((g[k] as f64 - e[k]).abs());
                }
            }
        }
    }
    assert!(worst < 1e-4, "furthest from Blender's world space: {worst}");
    // The rest pose is the first frame.
    let first = &want[&("Link2".to_string(), 1)][0];
    let m = together
        .members
        .iter()
        .position(|m| m.path.ends_with("/Link2"))
        .unwrap();
    let at = 3 * together.members[m].first_point;
    assert!((together.mesh.positions[at + 1] as f64 - first[1]).abs() < 1e-4);
}

/// Segmented together, each link is a part of its own (they share no edge and move apart),
/// labels in the members' order; alone, `--all-meshes` reads only the hand.
#[test]
fn segment_together_gives_a_part_per_link_and_lists_the_members() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let abc = fixture("pieces.abc");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--together",
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let members = report["alembic"]["members"].as_array().unwrap();
    assert_eq!(members.len(), 4);
    assert_eq!(report["segments"], 4, "{report}");
    let faces = read_npy_ints(&out.join("face_labels.npy")).unwrap();
    let mut seen = Vec::new();
    for m in members {
        let (f0, n) = (
            m["first_face"].as_u64().unwrap() as usize,
            m["faces"].as_u64().unwrap() as usize,
        );
        let own = &faces[f0..f0 + n];
        assert!(own.iter().all(|&l| l == own[0]), "{}: {own:?}", m["object"]);
        seen.push(own[0]);
    }
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 4, "one part per piece");
    assert_eq!(
        faces.len(),
        members
            .iter()
            .map(|m| m["faces"].as_u64().unwrap() as usize)
            .sum::<usize>()
    );
    assert!(report["source"]["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n == "4 meshes together, in world space through their transforms"));

    let alone = dir.path().join("alone");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--all-meshes",
        "-o",
        alone.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success());
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(alone.join("meshes.json")).unwrap()).unwrap();
    assert_eq!(index["meshes"].as_array().unwrap().len(), 1, "{index}");

    let bad = dir.path().join("bad");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--together",
        "--object",
        "/Rig/Hand/Hand",
        "-o",
        bad.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--together reads every moving mesh"));
    assert!(!bad.exists());
}

/// `motion` over labels of meshes together reads the same meshes together again; another
/// archive's meshes are refused with one line.
#[test]
fn motion_reads_the_meshes_together_again() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let abc = fixture("pieces.abc");
    let o = out.to_str().unwrap();
    assert!(rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--together",
        "-o",
        o,
        "-q"
    ])
    .status
    .success());
    let run = rigidseg(&["motion", o, abc.to_str().unwrap(), "-q"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        report["motion"]["kinds"]["rigid"], 4,
        "{}",
        report["motion"]["kinds"]
    );
    let other = fixture("several.abc");
    let run = rigidseg(&["motion", o, other.to_str().unwrap(), "-q"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("are not the ones segmented together in OUTDIR"),
        "{err}"
    );
}

/// `map --together` over two chunks then `reduce --together` give `segment --together`'s labels;
/// `farm --together` hands the flag to every map and the reduce; other inputs refuse it.
#[test]
fn map_reduce_and_farm_read_the_meshes_together_too() {
    let dir = tempfile::tempdir().unwrap();
    let abc = fixture("pieces.abc");
    let a = abc.to_str().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let ok = |args: &[&str]| {
        let run = rigidseg(args);
        assert!(
            run.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
    };
    ok(&["segment", a, "--together", "-o", &p("whole"), "-q"]);
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    ok(&[
        "map",
        a,
        "--together",
        "--frames",
        "1-5",
        "-o",
        &p("parts/a.rsp"),
        "-q",
    ]);
    ok(&[
        "map",
        a,
        "--together",
        "--frames",
        "6-8",
        "-o",
        &p("parts/b.rsp"),
        "-q",
    ]);
    ok(&[
        "reduce",
        &p("parts"),
        "--mesh",
        a,
        "--together",
        "--frames",
        "1-8",
        "-o",
        &p("reduced"),
        "-q",
    ]);
    for f in ["face_labels.npy", "vertex_labels.npy"] {
        assert_eq!(
            read_npy_ints(&dir.path().join("reduced").join(f)).unwrap(),
            read_npy_ints(&dir.path().join("whole").join(f)).unwrap(),
            "{f}"
        );
    }
    // The reduce must read the mesh as the maps did.
    let run = rigidseg(&[
        "reduce",
        &p("parts"),
        "--mesh",
        a,
        "--frames",
        "1-8",
        "-o",
        &p("lone"),
        "-q",
    ]);
    assert!(!run.status.success());
    assert!(!dir.path().join("lone").exists());

    ok(&[
        "farm",
        "slurm",
        "--cache",
        a,
        "--mesh",
        a,
        "--together",
        "--frames",
        "1-8",
        "--chunk",
        "4",
        "--out",
        &p("job"),
    ]);
    let mut script = String::new();
    for e in std::fs::read_dir(dir.path().join("job")).unwrap() {
        let path = e.unwrap().path();
        if path.is_file() {
            script.push_str(&std::fs::read_to_string(&path).unwrap_or_default());
        }
    }
    assert!(script.matches("--together").count() >= 2, "{script}");

    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/biped/rest.obj");
    let run = rigidseg(&[
        "segment",
        obj.to_str().unwrap(),
        obj.to_str().unwrap(),
        "--together",
        "-o",
        &p("obj"),
        "-q",
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(err.contains("--together reads the meshes of a USD stage or an Alembic archive as one, and this is an OBJ input"), "{err}");
}

/// As `--all-meshes` does, a mesh whose topology changes and a static one are left out and
/// named, and the others are read together.
#[test]
fn together_skips_a_changing_mesh_and_a_static_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let abc = fixture("mixed.abc");
    let run = rigidseg(&[
        "segment",
        abc.to_str().unwrap(),
        "--together",
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(
        err.contains("rigidseg: skipped /Grow/Grow: topology changes over time"),
        "{err}"
    );
    assert!(
        err.contains("rigidseg: skipped /Box/Box: not animated"),
        "{err}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let members: Vec<&str> = report["alembic"]["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["object"].as_str().unwrap())
        .collect();
    assert_eq!(members, ["/BarRig/Bar/Bar"]);
}

/// A rest mesh that is not the meshes together is refused with one line naming it, in
/// `segment` and in `map` alike, and nothing is written.
#[test]
fn a_rest_mesh_of_other_faces_is_refused_together() {
    let dir = tempfile::tempdir().unwrap();
    let abc = fixture("pieces.abc");
    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/biped/rest.obj");
    let (a, m) = (abc.to_str().unwrap(), obj.to_str().unwrap());
    for (cmd, out) in [("segment", "seg"), ("map", "part")] {
        let out = dir.path().join(out);
        let o = out.to_str().unwrap();
        let run = rigidseg(&[cmd, a, "--together", "--mesh", m, "-o", o, "-q"]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{cmd}: {err}");
        assert!(
            err.contains("rest.obj") && err.contains("--mesh disagrees with the moving meshes of"),
            "{cmd}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{cmd}: {err}");
        assert!(!out.exists(), "{cmd} wrote {}", out.display());
    }
}
