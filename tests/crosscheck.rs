//! `--method paper` against the independent numpy recomputation (`scripts/crosscheck.py`): t1,
//! t2, d1, d2 and the face partition, on generated poses, with and without edges shared by more
//! than 8 faces (both sides chain those faces instead of pairing them).

mod common;
mod usd_support;

use common::{chain, frames};
use rigidseg::synth::Articulated;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One OBJ per frame of `anim` with its faces plus `extra` faces (1-based corners in the file).
fn write_poses(dir: &Path, anim: &Articulated, count: usize, extra: &[Vec<u32>]) -> Vec<PathBuf> {
    frames(anim, count)
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut text = anim.obj_text(f);
            for face in extra {
                text.push('f');
                for v in face {
                    let _ = write!(text, " {}", v + 1);
                }
                text.push('\n');
            }
            let path = dir.join(format!("pose-{i:03}.obj"));
            std::fs::write(&path, text).expect("write pose");
            path
        })
        .collect()
}

/// Segments the poses with `--method paper`, then has crosscheck.py recompute them.
fn paper_agrees_with_numpy(poses: &[PathBuf], out: &Path) -> String {
    let mut args = vec!["segment".to_string()];
    args.extend(poses.iter().map(|p| p.to_string_lossy().into_owned()));
    args.extend(["--method", "paper", "-q", "-o"].map(String::from));
    args.push(out.to_string_lossy().into_owned());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = common::rigidseg(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let check = Command::new(usd_support::python())
        .arg(usd_support::crate_dir().join("scripts/crosscheck.py"))
        .arg(out)
        .args(poses)
        .output()
        .expect("run crosscheck.py");
    let said = String::from_utf8_lossy(&check.stdout).into_owned();
    assert!(
        check.status.success(),
        "crosscheck.py disagrees:\n{said}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    said
}

#[test]
fn the_paper_method_agrees_with_the_numpy_recomputation() {
    let dir = tempfile::tempdir().expect("temp dir");
    let anim = chain(4);
    let poses = write_poses(dir.path(), &anim, 12, &[]);
    let said = paper_agrees_with_numpy(&poses, &dir.path().join("out"));
    assert!(said.contains("same face partition: True"), "{said}");
}

#[test]
fn crowded_edges_are_chained_alike_by_both() {
    // A book of 12 triangular pages on one spine edge, turning at speeds out of page order:
    // pairing every two pages would give the tree the pages sorted by speed, chaining them in
    // page order another tree and another t1, so this only agrees if both sides chain.
    let dir = tempfile::tempdir().expect("temp dir");
    let speeds = [
        5.0f32, 0.0, 9.0, 2.0, 11.0, 4.0, 7.0, 1.0, 10.0, 3.0, 8.0, 6.0,
    ];
    let poses: Vec<PathBuf> = (0..10)
        .map(|t| {
            let mut text = String::from("v 0 0 0\nv 0 0 1\n");
            for (i, s) in speeds.iter().enumerate() {
                // Each page nearly opposite the one before: neighbours meet almost flat.
                let angle = i as f32 * (std::f32::consts::PI - 0.15) + 0.005 * s * t as f32;
                let _ = writeln!(text, "v {} {} 0.5", angle.cos(), angle.sin());
            }
            // Windings alternate, as two faces meeting flat wind their edge: the angles stay
            // far from ±π, where f32 and f64 may fall on either side.
            for i in 0..speeds.len() {
                let (a, b) = if i % 2 == 0 { (1, 2) } else { (2, 1) };
                let _ = writeln!(text, "f {a} {b} {}", i + 3);
            }
            let path = dir.path().join(format!("page-{t:02}.obj"));
            std::fs::write(&path, text).expect("write pose");
            path
        })
        .collect();
    let out = dir.path().join("out");
    let said = paper_agrees_with_numpy(&poses, &out);
    assert!(said.contains("same face partition: True"), "{said}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report"))
            .expect("report is JSON");
    assert_eq!(report["crowded_edges"], 1);
}
