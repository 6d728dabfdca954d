//! USD round trips that cannot go wrong (issue 14, items 2–6): every layer problem found before
//! the frames are read, labels tied to the connectivity they were computed for, `relabel
//! --usd-out`, `--all-meshes` saying what it skipped, a run owning its OUTDIR, and customData
//! paths relative to the layer.

mod usd_support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use usd_support::*;

fn relabel(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .arg("relabel")
        .args(args)
        .env("RIGIDSEG_PYTHON", python())
        .output()
        .unwrap()
}

fn write_labels_script(
    outdir: &Path,
    source: &Path,
    prim: &str,
    layer: &Path,
    extra: &[&str],
) -> Output {
    Command::new(python())
        .arg(crate_dir().join("scripts/usd_write_labels.py"))
        .arg(outdir)
        .arg("--source")
        .arg(source)
        .args(["--prim", prim, "-o"])
        .arg(layer)
        .args(extra)
        .output()
        .unwrap()
}

/// The script's failure: exactly one line, its own error, no traceback.
fn script_error(out: &Output) -> String {
    assert!(!out.status.success(), "expected the script to fail");
    let text = String::from_utf8_lossy(&out.stderr).to_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "one line, got: {text}");
    assert!(
        lines[0].starts_with("usd_write_labels.py: error: "),
        "{text}"
    );
    text
}

fn no_temporaries(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(
            !name.contains(".tmp-") && !name.contains("probe"),
            "left behind: {name}"
        );
    }
}

/// A layer over `stage` (by sublayer) with `body` authored over /World/Char/Body.
fn wrapper(dir: &Path, name: &str, stage: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!(
            "#usda 1.0\n(\n    subLayers = [@./{stage}@]\n)\n\nover \"World\"\n{{\n    over \"Char\"\n    {{\n        over \"Body\"\n        {{\n{body}\n        }}\n    }}\n}}\n"
        ),
    )
    .unwrap();
    path
}

/// Item 2: a bad layer name, a layer of the source stage (the root or a sublayer), an unwritable
/// path and a subset name already taken are all refused before a frame is read — the stage's
/// last frame holds a NaN, and these errors win over it — with one line and nothing written.
#[test]
fn layer_problems_are_refused_before_the_frames_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let anim = quad_anim();
    let mut frames: Vec<Vec<f32>> = (0..FRAMES).map(|t| anim.frame(t)).collect();
    frames[FRAMES - 1][7] = f32::NAN;
    mesh_stage_frames(d, "nan.usda", &frames, &polygons(&anim), &[], &[]);
    let root = wrapper(d, "root.usda", "nan.usda", "");
    let taken = wrapper(
        d,
        "taken.usda",
        "nan.usda",
        "            def GeomSubset \"rigidSegment_7\"\n            {\n            }",
    );
    std::fs::write(d.join("afile"), b"not a folder").unwrap();
    let out = d.join("out");
    let cases: [(&Path, &str, &[&str], &[&str]); 6] = [
        (
            &root,
            "labels.txt",
            &[],
            &["labels.txt", "must end in .usda, .usdc or .usd"],
        ),
        (
            &root,
            "root.usda",
            &[],
            &["root.usda", "is a layer of the source stage"],
        ),
        // Only usd-core knows the stage's sublayers: usd_dump.py --check-layer finds it.
        (
            &root,
            "nan.usda",
            &[],
            &[
                "nan.usda",
                "is a layer of the source stage; refusing to overwrite it",
            ],
        ),
        (
            &root,
            "afile/labels.usda",
            &[],
            &["afile/labels.usda", "is a file, not a folder"],
        ),
        (&root, "out", &[], &["must end in"]),
        (
            &taken,
            "labels.usda",
            &["--subsets"],
            &[
                "/World/Char/Body/rigidSegment_7 already exists in the source",
                "--family",
            ],
        ),
    ];
    for (source, layer, extra, want) in cases {
        let layer = d.join(layer);
        let mut args: Vec<&std::ffi::OsStr> =
            args![source, "--prim", BODY, "-o", &out, "--usd-out", &layer].to_vec();
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let run = rigidseg(&args);
        let line = error_line(&run);
        for w in want {
            assert!(line.contains(w), "{line:?} should mention {w:?}");
        }
        assert!(
            !line.contains("non-finite"),
            "checked after the frames: {line}"
        );
        assert!(!out.exists(), "{line}: OUTDIR written");
        assert!(!String::from_utf8_lossy(&run.stderr).contains("Traceback"));
    }
    assert!(!d.join("labels.usda").exists() && !d.join("labels.txt").exists());
    assert_eq!(std::fs::read(d.join("afile")).unwrap(), b"not a folder");
    no_temporaries(d);

    // A good layer path: now the bad frame is what stops the run, still with nothing written.
    let run = rigidseg(args![
        &root,
        "--prim",
        BODY,
        "-o",
        &out,
        "--usd-out",
        &d.join("labels.usda")
    ]);
    assert!(error_line(&run).contains("non-finite"));
    assert!(!out.exists() && !d.join("labels.usda").exists());

    // The helper run by hand says why in one line (it used to print a Python traceback).
    let good = mesh_stage(d, "good.usda", &anim, &polygons(&anim), &[], &[]);
    ok(&rigidseg(args![&good, "--prim", BODY, "-o", &out, "-q"]));
    let err = script_error(&write_labels_script(
        &out,
        &good,
        BODY,
        &d.join("afile/l.usda"),
        &[],
    ));
    assert!(err.contains("is a file, not a folder"), "{err}");
    no_temporaries(d);
}

/// Item 3: labels for another connectivity with the same counts (the faces of the same tube in
/// another order, as another export would write them) are refused by their fingerprint.
#[test]
fn labels_for_another_connectivity_with_the_same_counts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let anim = quad_anim();
    let polys = polygons(&anim);
    let stage = mesh_stage(d, "a.usda", &anim, &polys, &[], &[]);
    let mut other = polys.clone();
    other.reverse();
    let other_stage = mesh_stage(d, "b.usda", &anim, &other, &[], &[]);
    let out = d.join("out");
    ok(&rigidseg(args![&stage, "--prim", BODY, "-o", &out, "-q"]));
    let rep = report(&out);
    let topology = rep["usd"]["topology"].as_str().unwrap().to_string();
    assert!(
        topology.starts_with("sha256:") && topology.len() == 71,
        "{topology}"
    );
    assert_eq!(rep["usd"]["prim"], BODY);

    let layer = d.join("labels.usda");
    let err = script_error(&write_labels_script(&out, &other_stage, BODY, &layer, &[]));
    assert!(
        err.contains("b.usda: /World/Char/Body: the labels in")
            && err.contains("were computed for other connectivity")
            && err.contains("they are for another export of this mesh"),
        "{err}"
    );
    assert!(!layer.exists());
    no_temporaries(d);

    // The stage they were computed for takes them, and the layer records the fingerprint.
    ok(&write_labels_script(&out, &stage, BODY, &layer, &["-q"]));
    let info = &inspect(&layer, &[BODY])[BODY];
    assert_eq!(info["custom"]["topology"], topology.as_str());
    assert_layer_matches(info, &out, false);

    // No fingerprint (labels from an OBJ or cache run): refused unless asked to trust counts.
    let mut bare: Value = rep.clone();
    bare.as_object_mut().unwrap().remove("usd");
    std::fs::write(out.join("report.json"), bare.to_string()).unwrap();
    let err = script_error(&write_labels_script(&out, &other_stage, BODY, &layer, &[]));
    assert!(
        err.contains("no topology fingerprint") && err.contains("--no-topology-check"),
        "{err}"
    );
    ok(&write_labels_script(
        &out,
        &other_stage,
        BODY,
        &layer,
        &["-q", "--no-topology-check"],
    ));
}

/// Item 4 (and 6): `relabel --usd-out` writes the layer over the stage the segment run read,
/// with the paths in customData relative to the layer; a layer that cannot be written leaves
/// OUTDIR's labels as they were.
#[test]
fn relabel_writes_the_layer_over_the_recorded_stage() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let anim = quad_anim();
    let stage = mesh_stage(d, "anim.usdc", &anim, &polygons(&anim), &[], &[]);
    let out = d.join("shot/out");
    ok(&rigidseg(args![&stage, "--prim", BODY, "-o", &out, "-q"]));
    assert_eq!(report(&out)["segments"], 3);
    assert_eq!(
        report(&out)["usd"]["stage"].as_str().map(PathBuf::from),
        Some(stage.canonicalize().unwrap())
    );

    let layer = d.join("layers/two.usda");
    ok(&relabel(args![
        &out,
        "--segments",
        "2",
        "--usd-out",
        &layer,
        "--subsets",
        "-q"
    ]));
    assert_eq!(report(&out)["segments"], 2);
    let info = &inspect(&layer, &[BODY])[BODY];
    assert_layer_matches(info, &out, true);
    assert_eq!(
        info["custom"]["labels"], "../shot/out",
        "relative to the layer"
    );
    assert_eq!(info["custom"]["sourceLayer"], "../anim.usdc");
    let text = std::fs::read_to_string(&layer).unwrap();
    assert!(
        !text.contains(d.to_str().unwrap()),
        "no absolute local paths in the layer"
    );

    // Into another folder, referencing the stage.
    let four = d.join("four");
    let layer4 = d.join("four.usda");
    ok(&relabel(args![
        &out,
        "--segments",
        "4",
        "-o",
        &four,
        "--usd-out",
        &layer4,
        "--reference",
        "-q"
    ]));
    assert_layer_matches(&inspect(&layer4, &[BODY])[BODY], &four, false);
    assert_eq!(report(&four)["segments"], 4);

    // A bad layer: nothing computed is written, OUTDIR keeps its labels byte for byte.
    let before: Vec<Vec<u8>> = ["face_labels.npy", "report.json"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    for (bad, want) in [
        (d.join("x.txt"), "must end in .usda"),
        (stage.clone(), "is a layer of the source stage"),
    ] {
        let run = relabel(args![&out, "--segments", "3", "--usd-out", &bad]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success() && err.lines().count() == 1 && err.contains(want),
            "{err}"
        );
    }
    let after: Vec<Vec<u8>> = ["face_labels.npy", "report.json"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    assert_eq!(before, after);

    // Labels from a dump stream: the stage is not known, and the message says what to run.
    let dumped = d.join("dumped");
    let dump = d.join("anim.dump");
    let status = Command::new(python())
        .arg(crate_dir().join("scripts/usd_dump.py"))
        .arg(&stage)
        .args(["--prim", BODY, "-o"])
        .arg(&dump)
        .status()
        .unwrap();
    assert!(status.success());
    ok(&rigidseg(args!["--dump", &dump, "-o", &dumped, "-q"]));
    assert!(
        report(&dumped)["usd"]["topology"].is_string(),
        "a dump carries the topology too"
    );
    let run = relabel(args![
        &dumped,
        "--segments",
        "2",
        "--usd-out",
        &d.join("l.usda")
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success()
            && err.contains("stage is not known")
            && err.contains("usd_write_labels.py"),
        "{err}"
    );
}

/// Item 5: `--all-meshes` names the meshes it skipped (stderr and meshes.json), and a run owns
/// its OUTDIR: the rigidseg outputs of an earlier run that it did not write are removed, files
/// rigidseg does not write stay.
#[test]
fn all_meshes_names_what_it_skipped_and_a_run_owns_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let anim = quad_anim();
    let stage = mesh_stage(
        d,
        "two.usda",
        &anim,
        &polygons(&anim),
        &[],
        &["--second", "--static-prop"],
    );
    let out = d.join("out");
    ok(&rigidseg(args![&stage, "--prim", BODY, "-o", &out, "-q"]));
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();

    let run = rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("skipped /World/Prop: not animated (its points have no time samples)"),
        "{err}"
    );
    let index: Value =
        serde_json::from_slice(&std::fs::read(out.join("meshes.json")).unwrap()).unwrap();
    assert_eq!(index["skipped"][0]["prim"], "/World/Prop");
    assert!(index["skipped"][0]["why"]
        .as_str()
        .unwrap()
        .contains("not animated"));
    assert_eq!(index["meshes"].as_array().unwrap().len(), 2);
    for stale in [
        "face_labels.npy",
        "vertex_labels.npy",
        "report.json",
        "state.rsg",
    ] {
        assert!(
            !out.join(stale).exists(),
            "stale top-level {stale} left beside meshes.json"
        );
    }
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    assert!(out.join("World/Char/Twin/face_labels.npy").exists());

    // Back to one mesh: the per-mesh folders and the index go, a user's file keeps its folder.
    std::fs::write(out.join("World/Char/mine.txt"), b"mine").unwrap();
    ok(&rigidseg(args![&stage, "--prim", TWIN, "-o", &out, "-q"]));
    assert!(!out.join("meshes.json").exists());
    assert!(!out.join("World/Char/Body").exists() && !out.join("World/Char/Twin").exists());
    assert!(out.join("World/Char/mine.txt").exists() && out.join("notes.txt").exists());
    assert_eq!(report(&out)["usd"]["prim"], TWIN);

    // relabel on the --all-meshes folder itself points at the per-mesh folders.
    ok(&rigidseg(args![&stage, "--all-meshes", "-o", &out, "-q"]));
    let run = relabel(args![&out, "--segments", "2"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success()
            && err.contains("relabel one of them")
            && err.contains("World/Char/Body"),
        "{err}"
    );
    // So do levels, motion, preview and view, which read a run's state the same way.
    let exe = env!("CARGO_BIN_EXE_rigidseg");
    let png = d.join("p.png");
    let html = d.join("v.html");
    let runs: Vec<Vec<&std::ffi::OsStr>> = vec![
        args!["levels", &out].to_vec(),
        args!["motion", &out, &stage].to_vec(),
        args!["preview", &out, "-o", &png].to_vec(),
        args!["view", &out, "-o", &html].to_vec(),
    ];
    for a in runs {
        let run = std::process::Command::new(exe).args(&a).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success()
                && err.contains("holds one folder per mesh")
                && err.contains("World/Char/Body"),
            "{a:?}: {err}"
        );
    }
    assert!(!png.exists() && !html.exists());
}

/// Item 6: customData names the labels folder relative to the layer, as it does the source.
#[test]
fn custom_data_paths_are_relative_to_the_layer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let anim = quad_anim();
    let stage = mesh_stage(d, "anim.usda", &anim, &polygons(&anim), &[], &[]);
    let (out, layer) = (d.join("out"), d.join("layers/labels.usdc"));
    ok(&rigidseg(args![
        &stage,
        "--prim",
        BODY,
        "-o",
        &out,
        "--usd-out",
        &layer,
        "-q"
    ]));
    let custom = &inspect(&layer, &[BODY])[BODY]["custom"];
    assert_eq!(custom["labels"], "../out");
    assert_eq!(custom["sourceLayer"], "../anim.usda");
}
