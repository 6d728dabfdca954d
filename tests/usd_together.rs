//! `rigidseg segment STAGE --together`: every moving mesh of a stage as one character, with
//! real usd-core; the labels written back to each prim, relabelled and fitted again.

mod usd_support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use usd_support::*;

const HAT: &str = "/World/Rig/Hat";
const RIG_BODY: &str = "/World/Rig/Body";

fn members(out: &std::path::Path) -> Vec<Value> {
    report(out)["usd"]["members"].as_array().unwrap().clone()
}

/// Runs `rigidseg SUBCOMMAND ARGS` with the test Python.
fn rigidseg_cmd(sub: &str, args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .arg(sub)
        .args(args)
        .env("RIGIDSEG_PYTHON", python())
        .output()
        .unwrap()
}

/// The skinned tube with a hat (`skel_stage_with --hat`) segmented `--together` into DIR/out
/// with a labels layer DIR/labels.usda and `extra` flags: (run, stage, out, layer, the tube's
/// face joints).
fn hat_together(
    dir: &Path,
    extra: &[&str],
) -> (std::process::Output, PathBuf, PathBuf, PathBuf, Vec<u32>) {
    let (stage, face_joint) = skel_stage_with(dir, "hat.usda", &["--hat"]);
    let (out, layer) = (dir.join("out"), dir.join("labels.usda"));
    let mut args: Vec<&std::ffi::OsStr> =
        args![&stage, "--together", "-o", &out, "--usd-out", &layer].to_vec();
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    let run = rigidseg(&args);
    (run, stage, out, layer, face_joint)
}

/// A hat skinned to the tube's last joint and sitting on it is that joint's part: one label
/// across the two meshes, written back to each prim as its own slice.
#[test]
fn a_hat_skinned_to_the_last_joint_is_that_joints_part() {
    let dir = tempfile::tempdir().unwrap();
    let (run, stage, out, layer, face_joint) = hat_together(dir.path(), &["--subsets", "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!err.contains("note:"), "{err}");
    assert!(
        !out.join("meshes.json").exists(),
        "one folder, not one per mesh"
    );

    let faces = labels(&out, "face_labels.npy");
    let body_faces = face_joint.len();
    assert_eq!(
        faces.len(),
        body_faces + 6,
        "the body's faces, then the hat's"
    );
    assert_eq!(report(&out)["segments"], 3, "three joints, three parts");
    let of_joint = |j: u32| -> Vec<i64> {
        let mut s: Vec<i64> = (0..body_faces)
            .filter(|&f| face_joint[f] == j)
            .map(|f| faces[f])
            .collect();
        s.dedup();
        s
    };
    for j in 0..3 {
        assert_eq!(of_joint(j).len(), 1, "joint {j}: {:?}", of_joint(j));
    }
    assert!(
        faces[body_faces..].iter().all(|&l| l == of_joint(2)[0]),
        "the hat goes with the last joint: {:?}",
        &faces[body_faces..]
    );

    let m = members(&out);
    let prims: Vec<&str> = m.iter().map(|e| e["prim"].as_str().unwrap()).collect();
    assert_eq!(prims, [RIG_BODY, HAT]);
    assert_eq!(report(&out)["usd"]["prim"], "/World/Rig");
    assert_eq!(
        (m[1]["first_face"].as_u64(), m[1]["faces"].as_u64()),
        (Some(body_faces as u64), Some(6))
    );

    let info = inspect(&layer, &[RIG_BODY, HAT]);
    let vertices = labels(&out, "vertex_labels.npy");
    for e in &m {
        let prim = e["prim"].as_str().unwrap();
        let (f0, fnum) = (
            e["first_face"].as_u64().unwrap() as usize,
            e["faces"].as_u64().unwrap() as usize,
        );
        let (v0, vnum) = (
            e["first_point"].as_u64().unwrap() as usize,
            e["points"].as_u64().unwrap() as usize,
        );
        let on = &info[prim];
        assert_eq!(ints(&on["face"]["values"]), faces[f0..f0 + fnum], "{prim}");
        assert_eq!(
            ints(&on["vertex"]["values"]),
            vertices[v0..v0 + vnum],
            "{prim}"
        );
        assert!(
            on["subsets_valid"].as_bool().unwrap(),
            "{prim}: {}",
            on["subsets_reason"]
        );
        assert_eq!(on["custom"]["topology"], e["topology"], "{prim}");
    }
    assert_eq!(
        info[HAT]["subsets"].as_array().unwrap().len(),
        1,
        "the hat holds one part"
    );
    assert_eq!(
        info[HAT]["colours"][0],
        info[RIG_BODY]["colour_per_face"][body_faces - 1],
        "one part, one colour across the meshes"
    );

    // Relabelled, the layer is written for both meshes again.
    let fewer = dir.path().join("fewer.usda");
    ok(&rigidseg_cmd(
        "relabel",
        args![&out, "--segments", "2", "--usd-out", &fewer, "-q"],
    ));
    let info = inspect(&fewer, &[RIG_BODY, HAT]);
    let faces = labels(&out, "face_labels.npy");
    assert_eq!(ints(&info[HAT]["face"]["values"]), faces[body_faces..]);
    assert_eq!(ints(&info[RIG_BODY]["face"]["values"]), faces[..body_faces]);

    // The motion of each part, over the same meshes read together again (at the three parts).
    ok(&rigidseg_cmd(
        "relabel",
        args![&out, "--segments", "3", "-q"],
    ));
    ok(&rigidseg_cmd("motion", args![&out, &stage, "-q"]));
    assert_eq!(
        report(&out)["motion"]["segments"]
            .as_array()
            .map(|s| s.len()),
        Some(3)
    );
    // As a UsdSkel layer over the stage: one skeleton in world space beside the meshes, each
    // mesh bound to it; skinned, it gives back both meshes' world-space points.
    let skel = dir.path().join("skel.usda");
    ok(&rigidseg_cmd(
        "motion",
        args![&out, &stage, "--usd-out", &skel, "-q"],
    ));
    let worst = worst_world_error(&skel, &stage, &[RIG_BODY, HAT]);
    assert!(worst < 1e-5, "{worst}");
    let text = std::fs::read_to_string(&skel).unwrap();
    assert!(text.contains("subLayers") && text.contains("def Skeleton \"RigidSkeleton\""));
    assert_eq!(
        text.matches("rel skel:skeleton = </World/Rig/RigidSkeleton>")
            .count(),
        2
    );

    // The same where the mesh and the original skeleton have transforms of their own (the
    // skeleton scaled by 2): each mesh's geomBindTransform carries it to world space.
    let (placed, _) = skel_stage_with(dir.path(), "placed.usda", &["--hat", "--placed"]);
    let (out2, skel2) = (
        dir.path().join("placed"),
        dir.path().join("placed-skel.usda"),
    );
    ok(&rigidseg(args![&placed, "--together", "-o", &out2, "-q"]));
    ok(&rigidseg_cmd(
        "motion",
        args![&out2, &placed, "--usd-out", &skel2, "-q"],
    ));
    assert!(worst_world_error(&skel2, &placed, &[RIG_BODY, HAT]) < 1e-5);
}

/// The largest distance, over the skeleton's time codes, between `layer` and `source` baked
/// (tests/usd/bake_compare.py --world-of), for the meshes `prims` in world space.
fn worst_world_error(layer: &std::path::Path, source: &std::path::Path, prims: &[&str]) -> f64 {
    let mut cmd = Command::new(python());
    cmd.arg(crate_dir().join("tests/usd/bake_compare.py"))
        .arg(layer)
        .arg("--source")
        .arg(source);
    for p in prims {
        cmd.args(["--world-of", p]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["max_error"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .fold(0.0, f64::max)
}

/// A rigid prop moved only by its transforms joins the record in world space (alone,
/// `--all-meshes` skips it); a mesh that never moves is left out and named. The dump written
/// by usd_dump.py --together gives the same labels through `--dump`.
#[test]
fn a_prop_moved_by_its_transforms_is_read_in_world_space() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "held.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--moving-prop", "--static-prop"],
    );
    let out = dir.path().join("out");
    let run = rigidseg(args![&stage, "--together", "-o", &out, "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("usd_dump.py: skipped /World/Prop: not animated (its points and its transforms have no time samples)"),
        "{err}"
    );
    let m = members(&out);
    let prims: Vec<&str> = m.iter().map(|e| e["prim"].as_str().unwrap()).collect();
    assert_eq!(prims, [BODY, "/World/Holder/Prop"]);
    let faces = labels(&out, "face_labels.npy");
    let body_faces = polygons(&anim).len();
    assert_eq!(faces.len(), body_faces + 1);
    assert!(
        !faces[..body_faces].contains(&faces[body_faces]),
        "the prop, apart and moving on its own, is its own part"
    );
    // The body's frames hold between the holder's two keys: the union of the time codes.
    assert_eq!(report(&out)["source"]["frames"][0]["count"], FRAMES);

    let dump = dir.path().join("held.dump");
    let script = crate_dir().join("scripts/usd_dump.py");
    let made = Command::new(python())
        .arg(&script)
        .arg(&stage)
        .args(["--together", "-o"])
        .arg(&dump)
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let again = dir.path().join("again");
    ok(&rigidseg(args!["--dump", &dump, "-o", &again, "-q"]));
    assert_eq!(labels(&again, "face_labels.npy"), faces);
    assert_eq!(members(&again), m);
    // A dump does not name its stage: relabel says how to write the layer, and that works.
    let layer = dir.path().join("again.usda");
    let refused = rigidseg_cmd(
        "relabel",
        args![&again, "--segments", "1", "--usd-out", &layer, "-q"],
    );
    assert!(
        error_line(&refused).contains("--source STAGE --together -o LAYER"),
        "{}",
        error_line(&refused)
    );
    let wrote = Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(&again)
        .arg("--source")
        .arg(&stage)
        .args(["--together", "-q", "-o"])
        .arg(&layer)
        .output()
        .unwrap();
    assert!(
        wrote.status.success(),
        "{}",
        String::from_utf8_lossy(&wrote.stderr)
    );
    let info = inspect(&layer, &["/World/Holder/Prop"]);
    assert_eq!(
        ints(&info["/World/Holder/Prop"]["face"]["values"]),
        faces[body_faces..]
    );

    // What does not go with --together says so in one line.
    let bad = rigidseg(args![
        &stage,
        "--together",
        "--prim",
        BODY,
        "-o",
        &dir.path().join("x")
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--together"));
    let bad = rigidseg(args![
        "--dump",
        &dump,
        "--together",
        "-o",
        &dir.path().join("y")
    ]);
    assert!(error_line(&bad).contains("a dump already holds its meshes"));
    // Labels of meshes together are not one prim's.
    let one = dir.path().join("one.usda");
    let refused = Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(&out)
        .args(["--source"])
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&one)
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr)
            .contains("several meshes segmented together; write them with --together"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    assert!(!one.exists());
}

/// With `--json` stdout is the report alone: the labels helper's own "wrote LAYER" line goes to
/// stderr with the progress.
#[test]
fn json_output_stays_json_with_a_labels_layer() {
    let dir = tempfile::tempdir().unwrap();
    let (run, ..) = hat_together(dir.path(), &["--json"]);
    ok(&run);
    let report: Value = serde_json::from_slice(&run.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&run.stdout)));
    assert_eq!(
        report["usd"]["members"].as_array().map(|m| m.len()),
        Some(2)
    );
    assert!(String::from_utf8_lossy(&run.stderr).contains("usd_write_labels.py: wrote"));
}
