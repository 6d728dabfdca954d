//! Shared helpers for the integration tests: synthetic animations, OBJ pose files, running the CLI.
#![allow(dead_code)]

use rigidseg::pipeline::{self, SegmentOptions, SegmentRun};
use rigidseg::source::MemoryFrames;
use rigidseg::synth::{Articulated, TubeChain};
use rigidseg::Mesh;
use std::f64::consts::PI;
use std::fmt::Write as _;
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

// A three-bone tube as a truth set (scripts/joint_turns.py, levels' turns): the first joint bends,
// the second never does.

/// Columns along x; a square cross-section of 4 vertices per column.
pub const COLUMNS: usize = 30;

/// The bone of column `c`: 0 for the first ten columns, 1 for the next ten, 2 for the rest.
pub fn bone(c: usize) -> usize {
    c / 10
}

/// The tube with bones 1 and 2 turned together by `angle` about the z axis through x = 9.5
/// (between bones 0 and 1): the first joint bends, the second never does.
pub fn bent_tube_obj(angle: f64) -> String {
    let mut obj = String::new();
    for c in 0..COLUMNS {
        for k in 0..4 {
            let t = PI / 2.0 * k as f64 + 0.3;
            let (x, y, z) = (c as f64, t.cos(), t.sin());
            let (x, y) = if bone(c) > 0 {
                let (dx, s, co) = (x - 9.5, angle.sin(), angle.cos());
                (9.5 + co * dx - s * y, s * dx + co * y)
            } else {
                (x, y)
            };
            writeln!(obj, "v {x} {y} {z}").unwrap();
        }
    }
    for c in 0..COLUMNS - 1 {
        for k in 0..4 {
            let (a, b) = (4 * c + k + 1, 4 * c + (k + 1) % 4 + 1);
            writeln!(obj, "f {a} {b} {}", b + 4).unwrap();
            writeln!(obj, "f {a} {} {}", b + 4, a + 4).unwrap();
        }
    }
    obj
}

/// Writes the tube's truth set into `dir`: rest.obj, poses/NNN.obj (bent by each angle),
/// gt_vertex_labels.txt, weights_sparse.txt (hard weights) and joints.txt.
pub fn write_bent_tube_set(dir: &Path, angles_degrees: &[f64]) {
    std::fs::create_dir_all(dir.join("poses")).unwrap();
    std::fs::write(dir.join("rest.obj"), bent_tube_obj(0.0)).unwrap();
    for (i, a) in angles_degrees.iter().enumerate() {
        std::fs::write(
            dir.join("poses").join(format!("{i:03}.obj")),
            bent_tube_obj(a.to_radians()),
        )
        .unwrap();
    }
    let vertices = 4 * COLUMNS;
    let truth: String = (0..vertices)
        .map(|v| format!("{}\n", bone(v / 4)))
        .collect();
    std::fs::write(dir.join("gt_vertex_labels.txt"), truth).unwrap();
    let weights: String = (0..vertices)
        .map(|v| format!("{v} {} 1.0\n", bone(v / 4)))
        .collect();
    std::fs::write(
        dir.join("weights_sparse.txt"),
        format!("# vertex joint weight\n{weights}"),
    )
    .unwrap();
    std::fs::write(dir.join("joints.txt"), "0 root\n1 middle\n2 tip\n").unwrap();
}
