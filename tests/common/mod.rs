//! Shared helpers for the integration tests: synthetic animations, OBJ pose files, running the CLI.
#![allow(dead_code)]

use rigidseg::pipeline::{self, SegmentOptions, SegmentRun};
use rigidseg::source::MemoryFrames;
use rigidseg::synth::{Articulated, TubeChain};
use rigidseg::Mesh;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn chain(links: usize) -> Articulated {
    Articulated::new(
        vec![TubeChain {
            links,
            ..Default::default()
        }],
        20,
    )
}

pub fn frames(anim: &Articulated, count: usize) -> Vec<Vec<f32>> {
    (0..count).map(|t| anim.frame(t)).collect()
}

pub fn segment_frames(mesh: &Mesh, frames: Vec<Vec<f32>>, opts: &SegmentOptions) -> SegmentRun {
    let source = MemoryFrames::new(frames, mesh.vertex_count()).expect("frames match the mesh");
    pipeline::segment(mesh, Box::new(source), opts).expect("segmentation runs")
}

/// Writes one OBJ per frame into `dir` and returns their paths in order.
pub fn write_poses(dir: &Path, anim: &Articulated, frames: &[Vec<f32>]) -> Vec<PathBuf> {
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let p = dir.join(format!("pose-{i:03}.obj"));
            std::fs::write(&p, anim.obj_text(f)).expect("write pose");
            p
        })
        .collect()
}

pub fn rigidseg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .output()
        .expect("run rigidseg")
}

/// True when two labelings describe the same partition (a bijection between labels).
pub fn same_partition(a: &[u32], b: &[u32]) -> bool {
    use std::collections::HashMap;
    if a.len() != b.len() {
        return false;
    }
    let (mut ab, mut ba) = (HashMap::new(), HashMap::new());
    a.iter()
        .zip(b)
        .all(|(x, y)| *ab.entry(x).or_insert(y) == y && *ba.entry(y).or_insert(x) == x)
}

/// Reads an int32 NPY file as written by rigidseg.
pub fn read_labels(path: &Path) -> Vec<i64> {
    rigidseg::io::output::read_npy_ints(path).expect("labels readable")
}

/// `rigidseg relabel STATE --segments N -o OUT -q`, checked to succeed: OUT's (face, vertex) labels.
pub fn relabel_segments(state: &Path, segments: usize, out: &Path) -> (Vec<i64>, Vec<i64>) {
    let r = rigidseg(&[
        "relabel",
        state.to_str().unwrap(),
        "--segments",
        &segments.to_string(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    (
        read_labels(&out.join("face_labels.npy")),
        read_labels(&out.join("vertex_labels.npy")),
    )
}

/// Runs a failing command and checks the one-line error and that OUTDIR holds nothing.
pub fn assert_fails_cleanly(args: &[&str], out: &Path, expect: &[&str]) {
    let r = rigidseg(args);
    assert!(!r.status.success(), "should fail: {args:?}");
    let err = String::from_utf8_lossy(&r.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected, got: {err}");
    for e in expect {
        assert!(
            lines[0].contains(e),
            "error {:?} should mention {e:?}",
            lines[0]
        );
    }
    let leftovers = std::fs::read_dir(out).map(|d| d.count()).unwrap_or(0);
    assert_eq!(leftovers, 0, "nothing may be written on failure");
}
