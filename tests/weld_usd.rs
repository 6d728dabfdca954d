//! Welding on the USD route: an unwelded stage (every face its own corners, as Blender writes a
//! glTF import) segments like the welded stage. The dump stream has no rest pose, so the first
//! frame read stands in for it.

mod usd_support;

use std::process::Command;
use usd_support::*;

/// Builds /World/Char/Body with the given topology over `frames` (each xyz per vertex).
fn stage(
    dir: &std::path::Path,
    name: &str,
    counts: &[i32],
    indices: &[i32],
    frames: &[Vec<f32>],
) -> std::path::PathBuf {
    let npy = |n: &str, v: &[i32]| {
        let p = dir.join(n);
        std::fs::write(&p, rigidseg::io::output::npy_i32(v.iter().copied())).unwrap();
        p
    };
    let flat: Vec<f32> = frames.iter().flatten().copied().collect();
    let frames_path = dir.join(format!("{name}-frames.npy"));
    write_npy_f32(&frames_path, &[frames.len(), frames[0].len() / 3, 3], &flat);
    let out = dir.join(name);
    let r = Command::new(python())
        .arg(crate_dir().join("tests/usd/build_stage.py"))
        .arg("mesh")
        .arg(&out)
        .arg("--counts")
        .arg(npy(&format!("{name}-counts.npy"), counts))
        .arg("--indices")
        .arg(npy(&format!("{name}-indices.npy"), indices))
        .arg("--frames")
        .arg(&frames_path)
        .args(["--start", &FIRST_TIME.to_string()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    out
}

#[test]
fn an_unwelded_stage_segments_like_the_welded_one() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let frames: Vec<Vec<f32>> = (0..FRAMES).map(|t| anim.frame(t)).collect();
    let (counts, indices) = topology(&polygons(&anim));
    let welded = stage(dir.path(), "welded.usda", &counts, &indices, &frames);
    // Every face corner its own vertex, numbered corner by corner.
    let corner_of: Vec<usize> = indices.iter().map(|&v| v as usize).collect();
    let split: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| {
            corner_of
                .iter()
                .flat_map(|&v| f[3 * v..3 * v + 3].to_vec())
                .collect()
        })
        .collect();
    let own: Vec<i32> = (0..indices.len() as i32).collect();
    let unwelded = stage(dir.path(), "unwelded.usda", &counts, &own, &split);
    let run = |stage: &std::path::Path, out: &str, extra: &[&str]| {
        let out = dir.path().join(out);
        let mut args = vec![
            stage.as_os_str(),
            std::ffi::OsStr::new("--prim"),
            std::ffi::OsStr::new(BODY),
            std::ffi::OsStr::new("-o"),
            out.as_os_str(),
            std::ffi::OsStr::new("-q"),
        ];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        ok(&rigidseg(&args));
        out
    };
    let (w, u) = (run(&welded, "w", &[]), run(&unwelded, "u", &[]));
    let (rw, ru) = (report(&w), report(&u));
    assert_eq!(ru["arcs"], rw["arcs"]);
    assert_eq!(ru["components"], 1);
    assert_eq!(
        ru["weld"]["welded_vertices"].as_u64().unwrap() as usize,
        indices.len() - anim.mesh.vertex_count()
    );
    assert_eq!(ru["segments"], rw["segments"]);
    let (fw, fu) = (labels(&w, "face_labels.npy"), labels(&u, "face_labels.npy"));
    let mut to_u = std::collections::HashMap::new();
    for (a, b) in fw.iter().zip(&fu) {
        assert_eq!(
            *to_u.entry(*a).or_insert(*b),
            *b,
            "the same partition of faces"
        );
    }
    // Each corner copy carries its welded vertex's label.
    let (vw, vu) = (
        labels(&w, "vertex_labels.npy"),
        labels(&u, "vertex_labels.npy"),
    );
    for (c, &v) in corner_of.iter().enumerate() {
        assert_eq!(vu[c], to_u[&vw[v]], "corner {c}");
    }
    // Without welding the stage falls apart into its faces, and says so.
    let raw = report(&run(&unwelded, "raw", &["--no-weld"]));
    assert_eq!(raw["arcs"], 0);
    assert!(raw["warnings"][0].as_str().unwrap().contains("no arcs"));
}
