//! `scripts/joint_turns.py` reports how far each joint of a truth set turns and whether a run's
//! labels merged it: on a three-bone tube whose first joint bends and second is stiff.

mod common;
mod usd_support;

use common::{bone, write_bent_tube_set as write_set, COLUMNS};

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

/// `scripts/joint_turns.py SET RUN` (with `--json` if asked), as it exited.
fn run_script(set: &Path, run: &Path, json: bool) -> Output {
    Command::new(usd_support::python())
        .arg(usd_support::crate_dir().join("scripts/joint_turns.py"))
        .args([set, run])
        .args(json.then_some("--json"))
        .output()
        .expect("run joint_turns.py")
}

fn joint_turns(set: &Path, run: &Path) -> Value {
    let out = run_script(set, run, true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

/// A run directory `run` holding only these vertex labels.
fn write_labels(run: &Path, labels: impl ExactSizeIterator<Item = i32>) {
    std::fs::create_dir_all(run).unwrap();
    std::fs::write(
        run.join("vertex_labels.npy"),
        rigidseg::io::output::npy_i32(labels),
    )
    .unwrap();
}

#[test]
fn a_bent_joint_reads_its_turn_and_a_stiff_one_none() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    write_set(&set, &[30.0, -20.0, 10.0]);
    // A run that keeps the root apart and the middle with the tip.
    let run = dir.path().join("run");
    write_labels(&run, (0..4 * COLUMNS).map(|v| (bone(v / 4) > 0) as i32));
    let report = joint_turns(&set, &run);
    let joints = report["joints"].as_array().expect("joints");
    assert_eq!(joints.len(), 2, "{report}");
    let turn = |j: &Value| j["turn_degrees"].as_f64().expect("turn");
    // Ascending: the stiff joint first, merged; then the bent one, split, at the RMS angle.
    assert_eq!(joints[0]["bones"], serde_json::json!(["middle", "tip"]));
    assert!(turn(&joints[0]) < 1e-3, "{report}");
    assert_eq!(joints[0]["merged"], true);
    assert_eq!(joints[1]["bones"], serde_json::json!(["root", "middle"]));
    let rms = ((30.0f64.powi(2) + 20.0f64.powi(2) + 10.0f64.powi(2)) / 3.0).sqrt();
    assert!((turn(&joints[1]) - rms).abs() < 1e-6, "{report}");
    assert_eq!(joints[1]["merged"], false);
    let summary = &report["summary"];
    assert_eq!(summary["merged"], 1);
    assert_eq!(summary["merged_under_5_degrees"], 1);
    assert!((summary["least_turn_split"].as_f64().unwrap() - rms).abs() < 1e-6);
}

#[test]
fn labels_of_another_mesh_are_one_line_naming_the_set() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    write_set(&set, &[30.0]);
    let run = dir.path().join("run");
    write_labels(&run, [0, 1, 2].into_iter());
    let out = run_script(&set, &run, false);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("120 vertices") && err.contains("labels 3"),
        "{err}"
    );
}

#[test]
fn a_missing_file_is_one_line_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    write_set(&set, &[30.0]);
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let one_line_naming = |name: &str| {
        let out = run_script(&set, &run, false);
        assert!(!out.status.success() && out.stdout.is_empty());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(name) && err.contains("No such file"), "{err}");
    };
    // No labels in the run, then no rest mesh in the set.
    one_line_naming("vertex_labels.npy");
    write_labels(&run, (0..4 * COLUMNS as i32).map(|v| v / 40));
    std::fs::remove_file(set.join("rest.obj")).unwrap();
    one_line_naming("rest.obj");
}
