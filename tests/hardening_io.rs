//! Issue 13, readers: caches changed under the reader, untrusted counts, bad states and poses.
//! Each test failed (or crashed the test process) before its fix.

mod cache_writers;
mod common;

use cache_writers as w;
use common::*;
use rigidseg::source::{open_inputs, FrameBuf};
use std::path::Path;

fn cache_frames(count: usize) -> (rigidseg::synth::Articulated, Vec<Vec<f32>>) {
    let anim = chain(3);
    let f = frames(&anim, count);
    (anim, f)
}

fn truncate(path: &Path, len: u64) {
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .unwrap()
        .set_len(len)
        .unwrap();
}

#[test]
fn a_pc2_truncated_while_read_is_an_error_not_sigbus() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(40);
    let path = dir.path().join("anim.pc2");
    for cut in [0u64, 100, 5000] {
        w::pc2(&path, &f, 1.0, 1.0);
        let mut src = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count()).unwrap();
        let mut buf = FrameBuf::default();
        src.read_frame(0, &mut buf).unwrap();
        assert_eq!(buf.as_slice().len(), 3 * anim.mesh.vertex_count());
        truncate(&path, cut);
        // Before the fix the frames were mapped: touching them after the cut raised SIGBUS.
        let err = src
            .read_frame(30, &mut buf)
            .map(|_| buf.as_slice().iter().sum::<f32>())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("anim.pc2: changed while being read: frame 31 of 40")
                && err.contains(&format!("truncated to {cut} bytes")),
            "{err}"
        );
    }
}

#[test]
fn a_truncated_mdd_names_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(20);
    let path = dir.path().join("anim.mdd");
    w::mdd(&path, &f, None);
    let mut src = open_inputs(std::slice::from_ref(&path), anim.mesh.vertex_count()).unwrap();
    let mut buf = FrameBuf::default();
    src.read_frame(0, &mut buf).unwrap();
    truncate(&path, 1000);
    let err = src.read_frame(10, &mut buf).unwrap_err().to_string();
    assert!(
        err.contains("changed while being read: frame 11 of 20") && err.contains("truncated"),
        "{err}"
    );
}

#[test]
fn endless_and_special_inputs_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let (anim, f) = cache_frames(4);
    let poses = write_poses(dir.path(), &anim, &f);
    let out = dir.path().join("out");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (mesh, pose) = (s(&poses[0]), s(&poses[1]));
    let outs = s(&out);
    for args in [
        vec!["segment", "-o", &outs, "-q", &mesh, "/dev/zero"],
        vec![
            "segment",
            "-o",
            &outs,
            "-q",
            "--mesh",
            "/dev/zero",
            &mesh,
            &pose,
        ],
    ] {
        let r = rigidseg(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success());
        assert!(err.contains("/dev/zero: is not a regular file"), "{err}");
    }
    // Two caches: say so, rather than "has 0 vertices".
    let (a, b) = (dir.path().join("a.pc2"), dir.path().join("b.pc2"));
    w::pc2(&a, &f, 1.0, 1.0);
    w::pc2(&b, &f, 1.0, 1.0);
    let r = rigidseg(&[
        "segment",
        "-o",
        &outs,
        "-q",
        "--mesh",
        &mesh,
        &s(&a),
        &s(&b),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("is a pc2 cache; caches are read one file at a time"),
        "{err}"
    );
    assert!(!out.exists());
}
