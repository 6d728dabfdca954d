//! `rigidseg relabel` and `levels` as a user runs them: on a directory `segment` wrote for a
//! synthetic articulated animation.

mod common;

use rigidseg::hierarchy;
use rigidseg::io::output::read_npy_ints;
use rigidseg::io::state::{State, STATE_FILE};
use rigidseg::method::segmentation::Segmentation;
use rigidseg::pipeline::{segment, SegmentOptions};
use rigidseg::synth::{Articulated, SynthSource, TubeChain};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};
use std::sync::Arc;

/// Segments a two-chain animation into `dir` and returns the base segmentation.
fn segmented(dir: &Path) -> Segmentation {
    let chain = TubeChain {
        links: 3,
        rings_per_link: 8,
        sides: 10,
        ..Default::default()
    };
    let placement = glam::DAffine3::from_translation(glam::DVec3::new(0.0, 2.0, 0.0));
    let other = TubeChain {
        links: 2,
        rings_per_link: 8,
        sides: 10,
        placement,
        ..Default::default()
    };
    let anim = Arc::new(Articulated::new(vec![chain, other], 12));
    let run = segment(
        &anim.mesh,
        Box::new(SynthSource::new(anim.clone(), 12)),
        &SegmentOptions::paper(),
    )
    .unwrap();
    run.write(dir, &anim.mesh).unwrap();
    run.segmentation
}

fn rigidseg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = rigidseg(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The single stderr line of a failed run.
fn fails(args: &[&str]) -> String {
    let out = rigidseg(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    err
}

fn labels(dir: &Path, name: &str) -> Vec<i64> {
    read_npy_ints(&dir.join(name)).unwrap()
}

fn report(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn d2_reproduces_the_base_and_a_new_dir_gets_the_state() {
    let tmp = tempfile::tempdir().unwrap();
    let (base, new) = (tmp.path().join("base"), tmp.path().join("new"));
    let seg = segmented(&base);
    ok(&[
        "relabel",
        s(&base),
        "--segments",
        &seg.d2.to_string(),
        "-o",
        s(&new),
        "-q",
    ]);
    for name in ["face_labels.npy", "vertex_labels.npy", STATE_FILE] {
        assert_eq!(
            std::fs::read(base.join(name)).unwrap(),
            std::fs::read(new.join(name)).unwrap(),
            "{name}"
        );
    }
    let r = report(&new);
    assert_eq!(r["labels_from"], "relabel --segments");
    assert_eq!(r["segments"], seg.d2);
    assert_eq!(r["relabel"]["how"], "the base segmentation (d2)");
    assert_eq!(r["faces"], report(&base)["faces"]);
    assert_eq!(r["segment_seconds"], report(&base)["seconds"]);
}

#[test]
fn d1_gives_the_t1_cut_and_every_count_is_nested() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    let seg = segmented(&base);
    let at = |d: usize| {
        let dir = tmp.path().join(format!("d{d}"));
        ok(&[
            "relabel",
            s(&base),
            "--segments",
            &d.to_string(),
            "-o",
            s(&dir),
            "-q",
        ]);
        assert_eq!(report(&dir)["segments"], d);
        labels(&dir, "face_labels.npy")
    };
    let cut = at(seg.d1);
    let mut uf = rigidseg::method::tree::t1_components(seg.face_count, &seg.tree, seg.uncut);
    assert_eq!(
        cut,
        uf.labels().into_iter().map(i64::from).collect::<Vec<_>>()
    );
    // A few counts in each phase through the whole CLI, finest first: each coarser one nests.
    let counts = [
        seg.d1 + 7,
        seg.d1 + 1,
        seg.d1,
        (seg.d1 + seg.d2) / 2,
        seg.d2,
        seg.d2 - 1,
        2,
    ];
    let mut finer = at(counts[0]);
    for &d in &counts[1..] {
        let coarser = at(d);
        let mut map = std::collections::HashMap::new();
        assert!(
            finer
                .iter()
                .zip(&coarser)
                .all(|(f, c)| map.entry(*f).or_insert(*c) == c),
            "{d} nests"
        );
        finer = coarser;
    }
}

#[test]
fn t2_at_its_automatic_value_reproduces_the_base_and_t1_recuts() {
    let tmp = tempfile::tempdir().unwrap();
    let (base, new) = (tmp.path().join("base"), tmp.path().join("new"));
    let seg = segmented(&base);
    // The value a user reads off report.json.
    let t2 = report(&base)["t2"].as_f64().unwrap();
    ok(&[
        "relabel",
        s(&base),
        "--t2",
        &t2.to_string(),
        "-o",
        s(&new),
        "-q",
    ]);
    assert_eq!(
        labels(&base, "face_labels.npy"),
        labels(&new, "face_labels.npy")
    );
    assert_eq!(
        labels(&base, "vertex_labels.npy"),
        labels(&new, "vertex_labels.npy")
    );
    assert_eq!(report(&new)["labels_from"], "relabel --t2");

    let t1 = 2.0 * seg.t1;
    ok(&[
        "relabel",
        s(&base),
        "--t1",
        &t1.to_string(),
        "-o",
        s(&new),
        "-q",
    ]);
    let expect = hierarchy::rethreshold(&seg, &hierarchy::t1_labels(&seg), Some(t1), None).unwrap();
    let r = report(&new);
    assert_eq!(
        (r["t1"].as_f64(), r["d1"].as_u64(), r["d2"].as_u64()),
        (Some(t1), Some(expect.d1 as u64), Some(expect.d2 as u64))
    );
    assert!(expect.d1 < seg.d1);
    let got: Vec<u32> = labels(&new, "face_labels.npy")
        .into_iter()
        .map(|l| l as u32)
        .collect();
    assert_eq!(got, expect.face_labels);
    // Relabelling never changes the state: the new dir still explores the segment run.
    assert_eq!(
        State::load(&new.join(STATE_FILE)).unwrap().segmentation,
        seg
    );
}

#[test]
fn relabel_in_place_replaces_labels_atomically() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    let seg = segmented(&base);
    let state_before = std::fs::read(base.join(STATE_FILE)).unwrap();
    let out = ok(&["relabel", s(&base), "--segments", &(seg.d2 + 2).to_string()]);
    assert!(out.contains(&format!("{} segments", seg.d2 + 2)), "{out}");
    assert_eq!(
        labels(&base, "face_labels.npy").iter().max(),
        Some(&(seg.d2 as i64 + 1))
    );
    assert_eq!(std::fs::read(base.join(STATE_FILE)).unwrap(), state_before);
    let mut names: Vec<String> = std::fs::read_dir(&base)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "face_labels.npy",
            "report.json",
            "state.rsg",
            "vertex_labels.npy"
        ]
    );
}

#[test]
fn outputs_made_from_the_old_labels_do_not_outlive_them() {
    // A preview and the rigid motion describe one labelling: relabel in place drops them, and
    // a new segment run into the folder drops a motion it did not compute.
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    let seg = segmented(&base);
    for name in [
        "preview.png",
        "motion.npy",
        "frames.npy",
        "motion_labels.npy",
    ] {
        std::fs::write(base.join(name), b"old").unwrap();
    }
    std::fs::write(base.join("notes.txt"), b"mine").unwrap();
    ok(&["relabel", s(&base), "--segments", &(seg.d2 + 1).to_string()]);
    for name in [
        "preview.png",
        "motion.npy",
        "frames.npy",
        "motion_labels.npy",
    ] {
        assert!(!base.join(name).exists(), "{name} outlived the labels");
    }
    assert_eq!(std::fs::read(base.join("notes.txt")).unwrap(), b"mine");
}

#[test]
fn counts_outside_the_hierarchy_fail_naming_the_range_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (base, new) = (tmp.path().join("base"), tmp.path().join("new"));
    let seg = segmented(&base);
    let before = std::fs::read(base.join("face_labels.npy")).unwrap();
    for d in ["1", &(seg.face_count + 1).to_string()] {
        let err = fails(&["relabel", s(&base), "--segments", d, "-o", s(&new)]);
        assert!(
            err.contains(&format!(
                "--segments {d}: the hierarchy offers 2 to {}",
                seg.face_count
            )),
            "{err}"
        );
    }
    assert!(fails(&["relabel", s(&base), "--t2=-3"]).contains("--t2 -3"));
    assert!(!new.exists());
    assert_eq!(std::fs::read(base.join("face_labels.npy")).unwrap(), before);
}

#[test]
fn damaged_other_version_and_missing_states_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    segmented(&base);
    let path = base.join(STATE_FILE);
    let good = std::fs::read(&path).unwrap();
    let mut damaged = good.clone();
    damaged[good.len() / 2] ^= 1;
    std::fs::write(&path, &damaged).unwrap();
    let err = fails(&["relabel", s(&base), "--segments", "3"]);
    assert!(err.contains(s(&path)) && err.contains("damaged"), "{err}");
    assert!(fails(&["levels", s(&base)]).contains("damaged"));
    let mut other = good.clone();
    other[8..12].copy_from_slice(&1u32.to_le_bytes());
    std::fs::write(&path, &other).unwrap();
    let err = fails(&["relabel", s(&base), "--t2", "5"]);
    assert!(
        err.contains("state format version 1") && err.contains("re-run `rigidseg segment`"),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
    assert!(fails(&["relabel", s(&base), "--t2", "5"]).contains("no state file"));
    assert!(fails(&["levels", s(&tmp.path().join("nowhere"))]).contains("no such directory"));
}

#[test]
fn levels_lists_every_count_with_marks() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    let seg = segmented(&base);
    let all = seg.face_count.to_string();
    let doc: Value =
        serde_json::from_str(&ok(&["levels", s(&base), "--json", "--up-to", &all])).unwrap();
    let rows = doc["levels"].as_array().unwrap();
    assert_eq!(rows.len(), seg.face_count - 1);
    let row = |d: usize| &rows[d - 2];
    assert_eq!(row(seg.d2)["mark"], "d2 (base)");
    assert_eq!(row(seg.d1)["mark"], "d1 (t1 cut)");
    assert_eq!(row(seg.d1)["join_phase"], "uncut");
    assert_eq!(row(seg.face_count)["join_weight"], Value::Null);
    let text = ok(&["levels", s(&base)]);
    assert!(
        text.lines().any(
            |l| l.trim_start().starts_with(&format!("{} ", seg.d2)) && l.ends_with("d2 (base)")
        ),
        "{text}"
    );
    assert!(fails(&["levels", s(&base), "--up-to", "1"]).contains("offers 2 to"));
}

#[test]
fn levels_of_a_rigid_run_say_how_far_apart_each_join_turns() {
    // Three links: the first bends against the other two (30°, −20°, 10°); those never bend.
    let tmp = tempfile::tempdir().unwrap();
    let set = tmp.path().join("set");
    common::write_bent_tube_set(&set, &[30.0, -20.0, 10.0]);
    let run = tmp.path().join("run");
    let rest = set.join("rest.obj");
    let poses: Vec<String> = (0..3)
        .map(|i| s(&set.join("poses").join(format!("{i:03}.obj"))).to_string())
        .collect();
    let mut args = vec!["segment", s(&rest)];
    args.extend(poses.iter().map(String::as_str));
    args.extend(["-o", s(&run), "-q"]);
    ok(&args);
    let doc: Value =
        serde_json::from_str(&ok(&["levels", s(&run), "--json", "--up-to", "6"])).unwrap();
    let rows = doc["levels"].as_array().unwrap();
    let row = |d: u64| rows.iter().find(|r| r["segments"] == d).unwrap();
    // Two segments merging into one: the bent joint, at about its RMS angle (each segment's
    // rotation is fitted to its faces, the stretched band at the joint among them), the first
    // link apart.
    let rms = ((30.0f64.powi(2) + 20.0f64.powi(2) + 10.0f64.powi(2)) / 3.0).sqrt();
    let one = row(1);
    let turn = one["turn_degrees"].as_f64().expect("a turn");
    assert!(
        turn > 0.8 * rms && turn < rms + 0.5,
        "{turn} against {rms}: {one}"
    );
    let faces = one["split_faces"].as_array().unwrap();
    let sides: Vec<u64> = faces.iter().map(|f| f.as_u64().unwrap()).collect();
    assert_eq!(sides.iter().sum::<u64>(), doc["faces"].as_u64().unwrap());
    assert!(sides[0] <= sides[1] && sides[0] >= 8 * 8, "{one}");
    // Finer splits cut a rigid link or the band at the joint: they turn a degree or less.
    for d in 2..=6 {
        if let Some(t) = row(d)["turn_degrees"].as_f64() {
            assert!(t < 2.0, "level {d}: {}", row(d));
        }
    }
    // The table shows the same, a column for the turn and one for the smaller side.
    let text = ok(&["levels", s(&run), "--up-to", "3"]);
    assert!(text.contains("turn  smaller side"), "{text}");
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap();
    assert!(line.contains(&format!("{turn:.1}°")), "{text}");
    // The paper's method keeps no pieces: its levels have no turns.
    let paper = tmp.path().join("paper");
    let mut args = vec!["segment", s(&rest)];
    args.extend(poses.iter().map(String::as_str));
    args.extend(["-o", s(&paper), "-q", "--method", "paper"]);
    ok(&args);
    let doc: Value = serde_json::from_str(&ok(&["levels", s(&paper), "--json"])).unwrap();
    assert!(doc["levels"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["turn_degrees"].is_null()));
    assert!(!ok(&["levels", s(&paper)]).contains("turn"));
}
