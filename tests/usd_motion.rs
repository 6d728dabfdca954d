//! `rigidseg motion --usd-out` with real usd-core: the UsdSkel layer composed over the source
//! and baked by UsdSkel.BakeSkinning gives back the source's points within the reported error.

mod usd_support;

use serde_json::Value;
use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use usd_support::*;

fn run(args: &[&OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .env("RIGIDSEG_PYTHON", python())
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Per time code, the largest distance between baked and source points.
fn bake(layer: &Path, prim: &str, source: &Path) -> (Vec<f64>, Vec<f64>) {
    let out = Command::new(python())
        .arg(crate_dir().join("tests/usd/bake_compare.py"))
        .arg(layer)
        .args(["--prim", prim, "--source"])
        .arg(source)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "bake_compare.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let nums = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    (nums("times"), nums("max_error"))
}

fn motion_report(dir: &Path) -> Value {
    report(dir)["motion"].clone()
}

#[test]
fn the_skeleton_layer_bakes_back_to_the_animated_points() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(dir.path(), "anim.usdc", &anim, &polygons(&anim), &[], &[]);
    let out = dir.path().join("out");
    ok(&run(args![
        "segment", &stage, "--prim", BODY, "-o", &out, "-q"
    ]));
    let layer = dir.path().join("skel.usda");
    ok(&run(args![
        "motion",
        &out,
        &stage,
        "--prim",
        BODY,
        "--usd-out",
        &layer,
        "-q"
    ]));
    let m = motion_report(&out);
    let reported = m["overall"]["max"].as_f64().unwrap();
    let size = m["overall"]["size"].as_f64().unwrap();
    let (times, errors) = bake(&layer, BODY, &stage);
    let want: Vec<f64> = (0..FRAMES).map(|i| FIRST_TIME + i as f64).collect();
    assert_eq!(times, want);
    // The skinned chain is not rigid at its joints: the proxy has a real error, and the baked
    // points stay within it (plus the float32 rounding of the layer's transforms).
    assert!(reported > 1e-3, "{reported}");
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    assert!(worst <= reported + 1e-5 * size, "{worst} > {reported}");
    assert!(
        worst >= 0.99 * reported,
        "the bake should reach the reported max: {worst} vs {reported}"
    );
    let c = &m["compression"];
    assert_eq!(
        c["layer_bytes"].as_u64().unwrap(),
        std::fs::metadata(&layer).unwrap().len()
    );
    assert!(c["ratio"].as_f64().unwrap() > 1.0);
    // Each joint is bound at its pivot, the middle of its border with its parent (the chain's
    // joints lie between its links, not all at the origin), and the bake above still matches.
    let binds = Command::new(python())
        .arg("-c")
        .arg(
            "import sys, json\nfrom pxr import Usd, UsdSkel\n\
             s = Usd.Stage.Open(sys.argv[1])\n\
             k = [UsdSkel.Skeleton(p) for p in s.Traverse() if p.IsA(UsdSkel.Skeleton)][0]\n\
             print(json.dumps({str(j).split('/')[-1]: list(m.ExtractTranslation()) \
             for j, m in zip(k.GetJointsAttr().Get(), k.GetBindTransformsAttr().Get())}))",
        )
        .arg(&layer)
        .output()
        .unwrap();
    assert!(
        binds.status.success(),
        "{}",
        String::from_utf8_lossy(&binds.stderr)
    );
    let binds: Value = serde_json::from_slice(&binds.stdout).unwrap();
    let segments = m["segments"].as_array().unwrap();
    assert!(segments.len() >= 2);
    for (label, seg) in segments.iter().enumerate() {
        let bind = &binds[format!("seg{label}")];
        for k in 0..3 {
            let (got, want) = (bind[k].as_f64().unwrap(), seg["pivot"][k].as_f64().unwrap());
            assert!(
                (got - want).abs() < 1e-6 * size,
                "seg{label}: {bind} vs {}",
                seg["pivot"]
            );
        }
    }
    let child = segments
        .iter()
        .find(|s| s["parent"].as_i64() != Some(-1))
        .unwrap();
    assert!(child["pivot"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x.as_f64().unwrap().abs() > 1e-3 * size));
    // The frame selection reaches usd_dump.py: only those time codes are fitted.
    ok(&run(args![
        "motion", &out, &stage, "--prim", BODY, "--frames", "103-108", "--step", "2", "-q"
    ]));
    let frames = std::fs::read(out.join("frames.npy")).unwrap();
    let times: Vec<f64> = frames[frames.len() - 24..]
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(times, vec![103.0, 105.0, 107.0]);
    assert_eq!(motion_report(&out)["frames_read"], 3);
    // Nothing of the layer's hand-over folder is left in OUTDIR.
    let hidden = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .count();
    assert_eq!(hidden, 0);
}

#[test]
fn a_skinned_source_is_rebound_to_the_rigid_skeleton() {
    let dir = tempfile::tempdir().unwrap();
    let (stage, _) = skel_stage(dir.path());
    let prim = "/World/Rig/Body";
    let out = dir.path().join("out");
    // The paper's majority vertex labels: the default method already labels border vertices
    // by fit, which leaves `motion` nothing to rebind.
    ok(&run(args![
        "segment", &stage, "--prim", prim, "-o", &out, "-q", "--method", "paper"
    ]));
    let layer = dir.path().join("rigid.usdc");
    ok(&run(args![
        "motion",
        &out,
        &stage,
        "--prim",
        prim,
        "--usd-out",
        &layer,
        "-q"
    ]));
    let m = motion_report(&out);
    // Bound ring by ring to one joint each: every part is rigid.
    for seg in m["segments"].as_array().unwrap() {
        assert_eq!(seg["kind"], "rigid", "{seg}");
    }
    // The rings where two joints meet: their vertices' faces lie in both segments and the
    // majority label (ties to the lower) names the wrong one; they follow the one that fits.
    assert!(
        m["binding"]["rebound"].as_u64().unwrap() > 0,
        "{}",
        m["binding"]
    );
    let (times, errors) = bake(&layer, prim, &stage);
    assert_eq!(times.len(), 12);
    for e in errors {
        assert!(e < 1e-5, "{e}");
    }
}

#[test]
fn usd_mistakes_fail_with_one_line_and_no_layer() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let stage = mesh_stage(
        dir.path(),
        "two.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second"],
    );
    let out = dir.path().join("out");
    ok(&run(args![
        "segment", &stage, "--prim", BODY, "-o", &out, "-q"
    ]));
    let before = std::fs::read(out.join("report.json")).unwrap();
    let layer = dir.path().join("skel.usda");
    // Another prim than the one segmented.
    let e = error_line(&run(args![
        "motion",
        &out,
        &stage,
        "--prim",
        TWIN,
        "--usd-out",
        &layer,
        "-q"
    ]));
    assert!(e.contains(TWIN) && e.contains(BODY), "{e}");
    // No prim at all.
    let e = error_line(&run(args!["motion", &out, &stage, "-q"]));
    assert!(e.contains("--prim"), "{e}");
    // A dump cannot be composed over.
    let e = error_line(&run(args![
        "motion",
        &out,
        "--dump",
        &stage,
        "--usd-out",
        &layer,
        "-q"
    ]));
    assert!(e.contains("--usd-out"), "{e}");
    // The layer helper refuses to overwrite the source itself: still nothing written.
    let source_bytes = std::fs::read(&stage).unwrap();
    let e = error_line(&run(args![
        "motion",
        &out,
        &stage,
        "--prim",
        BODY,
        "--usd-out",
        &stage,
        "-q"
    ]));
    assert!(e.contains("refusing to overwrite"), "{e}");
    assert_eq!(std::fs::read(&stage).unwrap(), source_bytes);
    assert!(!layer.exists());
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), before);
    assert_eq!(
        std::fs::read_dir(&out).unwrap().count(),
        4,
        "only segment's files"
    );
    assert!(!out.join("motion.npy").exists());
}

/// A stage of its own (an Alembic source): the mesh faces outward under its orientation (the
/// archive's faces are wound clockwise), and the stage says its up axis, units and frame rate.
#[test]
fn a_stage_of_its_own_from_an_alembic_faces_outward_at_the_archives_rate() {
    let dir = tempfile::tempdir().unwrap();
    // Blender's twisted cube (closed, outward), 30 fps with 2 samples per frame.
    let abc = crate_dir().join("tests/fixtures/alembic/subframes.abc");
    let out = dir.path().join("out");
    ok(&run(args!["segment", &abc, "-o", &out, "-q"]));
    let layer = dir.path().join("rigid.usda");
    ok(&run(args!["motion", &out, &abc, "--usd-out", &layer, "-q"]));
    let check = r#"
import json, sys
import numpy as np
from pxr import Usd, UsdGeom
s = Usd.Stage.Open(sys.argv[1])
m = UsdGeom.Mesh(s.GetPrimAtPath("/Rigidseg/Mesh"))
p = np.array(m.GetPointsAttr().Get(), dtype=np.float64)
counts, idx = m.GetFaceVertexCountsAttr().Get(), m.GetFaceVertexIndicesAttr().Get()
v, o = 0.0, 0
for n in counts:
    f = idx[o:o + n]; o += n
    for k in range(1, n - 1):
        v += np.dot(p[f[0]], np.cross(p[f[k]], p[f[k + 1]])) / 6
orientation = m.GetOrientationAttr().Get()
root = s.GetRootLayer().pseudoRoot
print(json.dumps({
    "volume": v if orientation == UsdGeom.Tokens.rightHanded else -v,
    "orientation": orientation,
    "authored": [k for k in ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond") if root.HasInfo(k)],
    "up": UsdGeom.GetStageUpAxis(s), "mpu": UsdGeom.GetStageMetersPerUnit(s),
    "tcps": s.GetTimeCodesPerSecond(), "fps": s.GetFramesPerSecond(),
    "times": list(s.GetPrimAtPath("/Rigidseg/Skeleton/RigidMotion").GetAttribute("rotations").GetTimeSamples()),
}))
"#;
    let got = Command::new(python())
        .args(["-c", check])
        .arg(&layer)
        .output()
        .unwrap();
    assert!(
        got.status.success(),
        "{}",
        String::from_utf8_lossy(&got.stderr)
    );
    let v: Value = serde_json::from_slice(&got.stdout).unwrap();
    assert_eq!(v["orientation"], "leftHanded", "{v}");
    // The cube is 2 units wide: inside out would be -8.
    let volume = v["volume"].as_f64().unwrap();
    assert!((volume - 8.0).abs() < 1e-3, "{v}");
    assert_eq!(
        v["authored"],
        serde_json::json!([
            "upAxis",
            "metersPerUnit",
            "timeCodesPerSecond",
            "framesPerSecond"
        ])
    );
    assert_eq!(
        (v["up"].as_str(), v["mpu"].as_f64()),
        (Some("Y"), Some(1.0))
    );
    assert_eq!(
        (v["tcps"].as_f64(), v["fps"].as_f64()),
        (Some(30.0), Some(30.0))
    );
    assert_eq!(v["times"][1].as_f64(), Some(101.5), "{v}");
}

/// The time metadata of a stage of its own from a cache: `(authored keys, tcps, fps)`.
fn stage_rate(layer: &Path) -> (Value, Option<f64>, Option<f64>) {
    let check = r#"
import json, sys
from pxr import Usd
s = Usd.Stage.Open(sys.argv[1])
root = s.GetRootLayer().pseudoRoot
print(json.dumps({
    "authored": [k for k in ("timeCodesPerSecond", "framesPerSecond") if root.HasInfo(k)],
    "tcps": s.GetTimeCodesPerSecond(), "fps": s.GetFramesPerSecond(),
}))
"#;
    let got = Command::new(python())
        .args(["-c", check])
        .arg(layer)
        .output()
        .unwrap();
    assert!(
        got.status.success(),
        "{}",
        String::from_utf8_lossy(&got.stderr)
    );
    let v: Value = serde_json::from_slice(&got.stdout).unwrap();
    (v["authored"].clone(), v["tcps"].as_f64(), v["fps"].as_f64())
}

/// An MDD's stored times are seconds (Blender writes frame / fps): a stage of its own runs at
/// the rate they imply, as for an Alembic. A PC2 states frames only, so its stage states no
/// rate (USD's default, 24, applies).
#[test]
fn a_stage_of_its_own_from_an_mdd_runs_at_the_rate_of_its_stored_times() {
    let dir = tempfile::tempdir().unwrap();
    let anim = quad_anim();
    let rest = dir.path().join("rest.obj");
    std::fs::write(&rest, anim.obj_text(&anim.mesh.positions)).unwrap();
    let frames: Vec<Vec<f32>> = (0..FRAMES).map(|t| anim.frame(t)).collect();
    // 30 frames per second from frame 1: times 1/30, 2/30, ... (not USD's default 24).
    let mdd = dir.path().join("anim.mdd");
    let mut bytes = Vec::new();
    bytes.extend((FRAMES as i32).to_be_bytes());
    bytes.extend((anim.mesh.vertex_count() as i32).to_be_bytes());
    for i in 0..FRAMES {
        bytes.extend(((i + 1) as f32 / 30.0).to_be_bytes());
    }
    for f in &frames {
        bytes.extend(f.iter().flat_map(|x| x.to_be_bytes()));
    }
    std::fs::write(&mdd, bytes).unwrap();
    let out = dir.path().join("out");
    ok(&run(args![
        "segment", &mdd, "--mesh", &rest, "-o", &out, "-q"
    ]));
    let layer = dir.path().join("rigid.usda");
    ok(&run(args!["motion", &out, &mdd, "--usd-out", &layer, "-q"]));
    assert_eq!(
        stage_rate(&layer),
        (
            serde_json::json!(["timeCodesPerSecond", "framesPerSecond"]),
            Some(30.0),
            Some(30.0)
        )
    );

    let pc2 = dir.path().join("anim.pc2");
    let mut bytes = b"POINTCACHE2\0".to_vec();
    bytes.extend(1i32.to_le_bytes());
    bytes.extend((anim.mesh.vertex_count() as i32).to_le_bytes());
    bytes.extend(1f32.to_le_bytes());
    bytes.extend(1f32.to_le_bytes());
    bytes.extend((FRAMES as i32).to_le_bytes());
    for f in &frames {
        bytes.extend(f.iter().flat_map(|x| x.to_le_bytes()));
    }
    std::fs::write(&pc2, bytes).unwrap();
    let layer = dir.path().join("rigid-pc2.usda");
    ok(&run(args!["motion", &out, &pc2, "--usd-out", &layer, "-q"]));
    assert_eq!(
        stage_rate(&layer),
        (serde_json::json!([]), Some(24.0), Some(24.0))
    );

    // A Python without usd-core (site-packages off: -S) is found before the cache's frames are
    // read (before, after every frame was fitted), and nothing is written.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let bare = dir.path().join("bare-python");
        std::fs::write(
            &bare,
            format!("#!/bin/sh\nexec '{}' -S \"$@\"\n", python().display()),
        )
        .unwrap();
        std::fs::set_permissions(&bare, std::fs::Permissions::from_mode(0o755)).unwrap();
        let motion_before = std::fs::read(out.join("motion.npy")).ok();
        let layer = dir.path().join("never.usda");
        let failed = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
            .args(args!["motion", &out, &pc2, "--usd-out", &layer])
            .env("RIGIDSEG_PYTHON", &bare)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&failed.stderr);
        assert!(!failed.status.success(), "{text}");
        assert!(
            text.contains("usd-core is not installed") && text.contains("pip install usd-core"),
            "{text}"
        );
        assert!(
            !text.contains("reading frames"),
            "frames read first: {text}"
        );
        assert_eq!(text.trim_end().lines().count(), 1, "{text}");
        assert!(!layer.exists());
        assert_eq!(std::fs::read(out.join("motion.npy")).ok(), motion_before);
    }
}
