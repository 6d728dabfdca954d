//! `rigidseg segment` and `rigidseg demo` as a user runs them: files in, files out, errors.

mod common;

use common::*;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn segment_writes_labels_report_and_state() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(3);
    let poses = write_poses(dir.path(), &anim, &frames(&anim, 12));
    let out = dir.path().join("out");
    let mut args = vec!["segment", "-o", s(&out), "--quiet"];
    args.extend(poses.iter().map(|p| s(p)));
    let r = rigidseg(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    for key in [
        "faces",
        "vertices",
        "arcs",
        "poses",
        "boundary_edges",
        "nonmanifold_edges",
        "degenerate_faces",
        "components",
        "t1",
        "t2",
        "d1",
        "d2",
        "segments",
        "segment_sizes",
        "seconds",
        "rigidseg_version",
    ] {
        assert!(report.get(key).is_some(), "report lacks {key}");
    }
    assert_eq!(report["faces"], anim.mesh.face_count());
    assert_eq!(report["poses"], 12);
    assert_eq!(report["d2"], 3);
    assert_eq!(report["boundary_edges"], 24);
    assert!(report["seconds"]["total"].as_f64().unwrap() > 0.0);
    let faces = read_labels(&out.join("face_labels.npy"));
    let verts = read_labels(&out.join("vertex_labels.npy"));
    assert_eq!(faces.len(), anim.mesh.face_count());
    assert_eq!(verts.len(), anim.mesh.vertex_count());
    assert_eq!(*faces.iter().max().unwrap(), 2);
    assert!(out.join("state.rsg").exists());
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");

    // --mesh gives the connectivity; the same poses give the same labels.
    let out2 = dir.path().join("out2");
    let mut args = vec![
        "segment",
        "-o",
        s(&out2),
        "--quiet",
        "--mesh",
        s(&poses[0]),
        "--threads",
        "1",
    ];
    args.extend(poses.iter().map(|p| s(p)));
    assert!(rigidseg(&args).status.success());
    assert_eq!(read_labels(&out2.join("face_labels.npy")), faces);
}

#[test]
fn demo_finds_one_segment_per_rigid_part() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let r = rigidseg(&["demo", "-o", s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(text.contains("one segment per rigid part"), "{text}");
    let truth = read_labels(&out.join("truth_face_parts.npy"));
    let labels = read_labels(&out.join("face_labels.npy"));
    assert_eq!(truth.len(), labels.len());
    assert_eq!(labels.iter().max(), truth.iter().max());
}

#[test]
fn bad_input_gets_one_clear_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(2);
    let poses = write_poses(dir.path(), &anim, &frames(&anim, 3));
    let out = dir.path().join("out");
    let (good, good2) = (s(&poses[0]), s(&poses[1]));
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };

    let missing = dir.path().join("missing.obj");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, s(&missing)],
        &out,
        &["missing.obj", "no such file"],
    );

    let bad_index = write("bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), s(&bad_index)],
        &out,
        &["bad_index.obj", "line 4", "bad face index"],
    );

    let out_of_range = write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), s(&out_of_range)],
        &out,
        &["range.obj", "out of range"],
    );

    let few = write("few.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, s(&few)],
        &out,
        &["few.obj", "3 vertices", "same vertices"],
    );

    let mut text = anim.obj_text(&anim.frame(1));
    text = text
        .replacen("v ", "v nan ", 1)
        .replacen("v nan ", "v nan 0 0 #", 1);
    let nan = write("nan.obj", &text);
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, s(&nan)],
        &out,
        &["nan.obj", "non-finite"],
    );

    let inf = write(
        "inf.obj",
        &anim
            .obj_text(&anim.frame(1))
            .replacen("v ", "v inf 0 0 #", 1),
    );
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, s(&inf)],
        &out,
        &["inf.obj", "non-finite"],
    );

    let empty = write("empty.obj", "# nothing here\n");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), s(&empty)],
        &out,
        &["empty.obj", "no vertices"],
    );
    let no_faces = write("nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert_fails_cleanly(
        &["segment", "-o", s(&out), s(&no_faces)],
        &out,
        &["nofaces.obj", "no faces"],
    );

    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, good2, "--step", "0"],
        &out,
        &["--step"],
    );
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, good2, "--frames", "2-9"],
        &out,
        &["outside"],
    );
    assert_fails_cleanly(
        &["segment", "-o", s(&out), good, good2, "--t1", "-1"],
        &out,
        &["--t1"],
    );

    // A wrong flag is clap's usage error, also non-zero, and writes nothing.
    let r = rigidseg(&["segment", "-o", s(&out), good, "--no-such-flag"]);
    assert!(!r.status.success());
    assert!(!out.exists());
}

#[test]
fn frames_and_step_select_poses() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(2);
    let poses = write_poses(dir.path(), &anim, &frames(&anim, 10));
    let out = dir.path().join("out");
    let mut args = vec![
        "segment",
        "-o",
        s(&out),
        "--quiet",
        "--frames",
        "2-9",
        "--step",
        "3",
        "--json",
    ];
    args.extend(poses.iter().map(|p| s(p)));
    let r = rigidseg(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(report["poses"], 3);
    assert_eq!(report["source"]["frames"][0]["first"], 2.0);
    assert_eq!(report["source"]["frames"][0]["step"], 3.0);
}

#[test]
fn method_paper_is_the_paper_method_and_rigid_records_its_fit() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(3);
    let fr = frames(&anim, 12);
    let poses = write_poses(dir.path(), &anim, &fr);
    let run = |method: &str, out: &Path| {
        let mut args = vec!["segment", "-o", s(out), "--quiet", "--method", method];
        args.extend(poses.iter().map(|p| s(p)));
        let r = rigidseg(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        (report, read_labels(&out.join("face_labels.npy")))
    };
    let (paper, labels) = run("paper", &dir.path().join("paper"));
    let lib = segment_frames(
        &anim.mesh,
        fr.clone(),
        &rigidseg::pipeline::SegmentOptions::paper(),
    );
    assert_eq!(paper["method"], "paper");
    assert!(paper.get("rigid").is_none());
    assert_eq!(paper["t1"].as_f64().unwrap(), lib.segmentation.t1);
    let lib_labels: Vec<i64> = lib
        .segmentation
        .face_labels
        .iter()
        .map(|&l| l as i64)
        .collect();
    assert_eq!(labels, lib_labels);

    let rigid_dir = dir.path().join("rigid");
    let (rigid, labels) = run("rigid", &rigid_dir);
    assert_eq!(rigid["method"], "rigid");
    assert_eq!(rigid["segments"], 3, "three links");
    assert!(rigid["rigid"]["threshold"].as_f64().unwrap() > 0.0);
    assert_eq!(rigid["rigid"]["frames_sampled"], 12);
    assert_eq!(*labels.iter().max().unwrap(), 2);
    // The summary line says what each method fitted.
    for (method, says) in [("rigid", "rigid method, 3 segments"), ("paper", "t1 = ")] {
        let out = dir.path().join(format!("summary-{method}"));
        let mut args = vec!["segment", "-o", s(&out), "--method", method];
        args.extend(poses.iter().map(|p| s(p)));
        let r = rigidseg(&args);
        let text = String::from_utf8_lossy(&r.stdout);
        assert!(
            r.status.success() && text.contains(says),
            "{method}: {text}"
        );
    }
    // relabel and levels work on a rigid state; the paper's --t2 does not apply to it.
    let again = dir.path().join("again");
    let r = rigidseg(&[
        "relabel",
        s(&rigid_dir),
        "--segments",
        "5",
        "-o",
        s(&again),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let five = read_labels(&again.join("face_labels.npy"));
    assert_eq!(*five.iter().max().unwrap(), 4);
    let r = rigidseg(&["relabel", s(&rigid_dir), "--t2", "3", "-o", s(&again)]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--t2"));
    let r = rigidseg(&["levels", s(&rigid_dir)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // The paper's thresholds are refused without --method paper.
    let mut args = vec!["segment", "-o", s(&again), "--t1", "0.1"];
    args.extend(poses.iter().map(|p| s(p)));
    let r = rigidseg(&args);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--method paper"));
}

#[test]
fn segments_writes_the_level_relabel_would() {
    let dir = tempfile::tempdir().unwrap();
    let anim = chain(4);
    let poses = write_poses(dir.path(), &anim, &frames(&anim, 12));
    let segment = |out: &Path, extra: &[&str]| {
        let mut args = vec!["segment", "-o", s(out)];
        args.extend(extra);
        args.extend(poses.iter().map(|p| s(p)));
        let r = rigidseg(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stdout).into_owned()
    };
    let report = |out: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
    };
    for method in ["rigid", "paper"] {
        let base = dir.path().join(format!("base-{method}"));
        segment(&base, &["--method", method, "-q"]);
        let automatic = report(&base)["segments"].as_u64().unwrap() as usize;
        for d in [2, automatic + 3] {
            let level = dir.path().join(format!("level-{method}-{d}"));
            let said = segment(&level, &["--method", method, "--segments", &d.to_string()]);
            let (faces, vertices) = relabel_segments(&base, d, &dir.path().join("relabelled"));
            assert_eq!(
                read_labels(&level.join("face_labels.npy")),
                faces,
                "{method} {d}"
            );
            assert_eq!(read_labels(&level.join("vertex_labels.npy")), vertices);
            let r = report(&level);
            assert_eq!(r["labels_from"], "segment --segments");
            assert_eq!(r["level"]["segments"], d);
            assert_eq!(r["segments"], *faces.iter().max().unwrap() + 1);
            assert_eq!(
                r["d2"],
                report(&base)["d2"],
                "the base is the automatic one"
            );
            assert!(
                said.contains(&format!("the level of {d} asked for")),
                "{said}"
            );
            assert!(
                said.contains(&format!("the automatic count is {automatic}")),
                "{said}"
            );
            // The state keeps the whole hierarchy: the automatic level comes back from it,
            // and its report no longer names the level.
            let back = dir.path().join("back");
            let (faces, _) = relabel_segments(&level, automatic, &back);
            assert_eq!(faces, read_labels(&base.join("face_labels.npy")));
            assert!(report(&back).get("level").is_none());
        }
    }
    // Counts no level has are refused before anything is written.
    let faces = anim.mesh.face_count();
    let out = dir.path().join("refused");
    for (d, says) in [
        ("0", "at least 1".to_string()),
        (
            &*(faces + 1).to_string(),
            format!("the mesh has {faces} faces"),
        ),
    ] {
        let mut args = vec!["segment", "-o", s(&out), "--segments", d];
        args.extend(poses.iter().map(|p| s(p)));
        assert_fails_cleanly(&args, &out, &["--segments", &says]);
    }
    // Two chains apart: the paper's hierarchy has no level of one segment.
    let apart = rigidseg::synth::Articulated::new(
        vec![
            rigidseg::synth::TubeChain::default(),
            rigidseg::synth::TubeChain {
                placement: glam::DAffine3::from_translation(glam::DVec3::new(0.0, 2.0, 0.0)),
                ..Default::default()
            },
        ],
        5,
    );
    let two = dir.path().join("two");
    std::fs::create_dir(&two).unwrap();
    let poses = write_poses(&two, &apart, &frames(&apart, 6));
    let mut args = vec![
        "segment",
        "-q",
        "-o",
        s(&out),
        "--segments",
        "1",
        "--method",
        "paper",
    ];
    args.extend(poses.iter().map(|p| s(p)));
    assert_fails_cleanly(&args, &out, &["--segments 1", "offers 2 to"]);
    let mut args = vec!["segment", "-o", s(&out), "--segments", "3", "--all-meshes"];
    args.extend(poses.iter().map(|p| s(p)));
    assert_fails_cleanly(&args, &out, &["--segments with --all-meshes", "--prim"]);
}
