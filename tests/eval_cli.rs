//! `rigidseg eval` against known truth: skinned synthetic creatures whose bones we know, and a
//! tiny mesh whose metrics are worked out by hand.

use rigidseg::eval::{evaluate, Domain, EvalRequest};
use rigidseg::io::output::npy_i32;
use rigidseg::io::state::State;
use rigidseg::mesh::Mesh;
use rigidseg::method::segmentation::Segmentation;
use rigidseg::method::topology::dual_graph;
use rigidseg::method::tree::minimum_spanning_forest;
use rigidseg::pipeline::{segment, write_labels, SegmentOptions};
use rigidseg::synth::{Articulated, SynthSource};
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;

fn rigidseg(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rigidseg"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn eval_json(args: &[&str]) -> Value {
    let (ok, out, err) = rigidseg(args);
    assert!(ok, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

fn write_text(path: &Path, labels: impl Iterator<Item = i64>) {
    let text: String = labels.map(|l| format!("{l}\n")).collect();
    std::fs::write(path, text).unwrap();
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The creature segmented into `dir`: four-link spine and four two-link legs, skinned at joints.
fn creature(dir: &Path) -> Arc<Articulated> {
    let anim = Arc::new(Articulated::creature());
    let run = segment(
        &anim.mesh,
        Box::new(SynthSource::new(anim.clone(), 24)),
        &SegmentOptions::paper(),
    )
    .unwrap();
    run.write(dir, &anim.mesh).unwrap();
    anim
}

#[test]
fn the_creature_s_bones_are_recovered() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let anim = creature(&out);
    // Per vertex, the bone of largest weight, as a rig would give it.
    let truth = tmp.path().join("bones.txt");
    write_text(&truth, anim.vertex_part.iter().map(|&p| p as i64));
    let r = eval_json(&["eval", s(&out), "--truth", s(&truth), "--json"]);
    assert_eq!(r["on"], "vertex", "inferred from the length");
    assert_eq!(r["segments"]["truth"], anim.part_count());
    assert!(r["rand_index"].as_f64().unwrap() > 0.9, "{r}");
    // At the truth's own count (the method authors' protocol) every bone is found almost whole:
    // only the blended joint rings can go either way.
    let r = eval_json(&[
        "eval",
        s(&out),
        "--truth",
        s(&truth),
        "--segments-from-truth",
        "--json",
    ]);
    assert_eq!(r["segments"]["predicted"], anim.part_count());
    assert!(r["coverage"]["min"].as_f64().unwrap() > 0.85, "{r}");
    assert!(r["purity"]["min"].as_f64().unwrap() > 0.85, "{r}");
    assert!(r["hamming"]["distance"].as_f64().unwrap() < 0.1, "{r}");
    assert!(
        r["gce"].as_f64().unwrap() < 0.1 && r["lce"].as_f64().unwrap() < 0.1,
        "{r}"
    );
    assert_eq!(r["segments"]["predicted_not_connected"], 0);
    // Per face (area-weighted), the parts come back exactly at that count.
    let faces = tmp.path().join("face_parts.npy");
    std::fs::write(&faces, npy_i32(anim.face_part.iter().map(|&p| p as i32))).unwrap();
    let r = eval_json(&[
        "eval",
        s(&out),
        "--truth",
        s(&faces),
        "--on",
        "face",
        "--segments-from-truth",
        "--json",
    ]);
    assert_eq!(r["weights"], "rest-pose face area");
    assert!(r["rand_index"].as_f64().unwrap() > 0.97, "{r}");
    assert!(r["coverage"]["mean"].as_f64().unwrap() > 0.95, "{r}");
}

#[test]
fn identical_partitions_score_perfectly_and_names_do_not_matter() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    creature(&out);
    let own = out.join("face_labels.npy");
    let r = eval_json(&[
        "eval",
        s(&out),
        "--truth",
        s(&own),
        "--on",
        "face",
        "--json",
    ]);
    for k in ["mean", "min", "max"] {
        assert_eq!(
            (r["coverage"][k].as_f64(), r["purity"][k].as_f64()),
            (Some(1.0), Some(1.0))
        );
    }
    assert_eq!(r["rand_index"].as_f64(), Some(1.0));
    for m in [
        &r["hamming"]["distance"],
        &r["hamming"]["missing_rate"],
        &r["hamming"]["false_alarm_rate"],
        &r["gce"],
        &r["lce"],
    ] {
        assert_eq!(m.as_f64(), Some(0.0));
    }
    // The same partition under other names, as text, with a few faces left unlabelled.
    let labels = rigidseg::io::output::read_npy_ints(&own).unwrap();
    let renamed = tmp.path().join("renamed.txt");
    write_text(
        &renamed,
        labels
            .iter()
            .enumerate()
            .map(|(i, &l)| if i % 97 == 0 { -1 } else { 1000 - 7 * l }),
    );
    let r2 = eval_json(&[
        "eval",
        s(&out),
        "--truth",
        s(&renamed),
        "--on",
        "face",
        "--json",
    ]);
    assert_eq!(r2["unlabelled"], labels.len().div_ceil(97));
    assert_eq!(r2["rand_index"].as_f64(), Some(1.0));
    assert_eq!(r2["gce"].as_f64(), Some(0.0));
    // Renaming a real (imperfect) truth changes nothing but the detail's labels.
    let anim_truth = tmp.path().join("parts.txt");
    let anim = Articulated::creature();
    write_text(&anim_truth, anim.face_part.iter().map(|&p| p as i64));
    let shuffled = tmp.path().join("shuffled.txt");
    write_text(
        &shuffled,
        anim.face_part
            .iter()
            .map(|&p| ((p * 5 + 3) % 12) as i64 + 40),
    );
    let (mut a, mut b) = (
        eval_json(&[
            "eval",
            s(&out),
            "--truth",
            s(&anim_truth),
            "--on",
            "face",
            "--json",
        ]),
        eval_json(&[
            "eval",
            s(&out),
            "--truth",
            s(&shuffled),
            "--on",
            "face",
            "--json",
        ]),
    );
    a.as_object_mut().unwrap().remove("truth_detail");
    b.as_object_mut().unwrap().remove("truth_detail");
    assert_eq!(a, b);
}

/// Four faces in the plane: two half-unit triangles, a unit quad, a half-unit triangle.
fn tiny(dir: &Path, predicted: &[u32]) {
    let positions = vec![
        0., 0., 0., 1., 0., 0., 0., 1., 0., 1., 1., 0., 2., 0., 0., 2., 1., 0., 3., 0., 0.,
    ];
    let polys = vec![
        vec![0, 1, 2],
        vec![1, 3, 2],
        vec![1, 4, 5, 3],
        vec![4, 6, 5],
    ];
    let mesh = Mesh::from_polygons(positions, &polys).unwrap();
    let graph = dual_graph(&mesh);
    let arcs: Vec<[u32; 2]> = graph.arcs.iter().map(|a| a.faces).collect();
    let tree = minimum_spanning_forest(4, &arcs, &[0.1, 0.5, 0.2]);
    let seg = Segmentation::from_tree(4, 1, tree, 0.3, Some(0.0));
    let state = State {
        method: rigidseg::method::Method::Paper,
        vertex_count: 7,
        face_starts: mesh.face_starts.clone(),
        face_vertices: mesh.face_vertices.clone(),
        positions: mesh.positions.clone(),
        arc_count: arcs.len(),
        dual_mean: 0.8 / 3.0,
        t1_labels: rigidseg::hierarchy::t1_labels(&seg),
        segmentation: seg,
        report: "{}".into(),
        sample: Default::default(),
        label_groups: Vec::new(),
        pieces: None,
    };
    let vertex = rigidseg::method::labels::vertex_labels(
        &mesh.face_starts,
        &mesh.face_vertices,
        7,
        predicted,
    );
    write_labels(
        dir,
        &serde_json::json!({}),
        predicted,
        &vertex,
        Some(&state),
    )
    .unwrap();
}

#[test]
fn tiny_mesh_by_hand_with_area_weights() {
    let tmp = tempfile::tempdir().unwrap();
    tiny(tmp.path(), &[0, 1, 1, 0]);
    let truth = tmp.path().join("truth.txt");
    std::fs::write(&truth, "0\n0\n1\n1\n").unwrap();
    let e = evaluate(&EvalRequest {
        outdir: tmp.path(),
        truth_path: &truth,
        on: Some(Domain::Face),
        segments_from_truth: false,
        predicted: None,
    })
    .unwrap();
    // The same labels given as a file score the same.
    let file = tmp.path().join("peer.txt");
    std::fs::write(&file, "0\n1\n1\n0\n").unwrap();
    let peer = evaluate(&EvalRequest {
        outdir: tmp.path(),
        truth_path: &truth,
        on: Some(Domain::Face),
        segments_from_truth: false,
        predicted: Some(&file),
    })
    .unwrap();
    assert_eq!(peer.comparison.rand_index, e.comparison.rand_index);
    assert_eq!(peer.predicted_from, file.display().to_string());
    let c = &e.comparison;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    // Areas 0.5, 0.5, 1, 0.5: cells (t0,p0) 0.5, (t0,p1) 0.5, (t1,p1) 1, (t1,p0) 0.5; W = 2.5.
    assert!(close(c.total_weight, 2.5));
    assert!(
        close(c.coverage.mean, 7.0 / 12.0)
            && close(c.coverage.min, 0.5)
            && close(c.coverage.max, 2.0 / 3.0)
    );
    assert!(close(c.purity.mean, 7.0 / 12.0));
    // Each side keeps 0.5 + 1 of 2.5 in its best match.
    assert!(
        close(c.missing_rate, 0.4)
            && close(c.false_alarm_rate, 0.4)
            && close(c.hamming_distance, 0.4)
    );
    // Pairs of distinct faces: 2.5² − 1.75 = 4.5; disagreeing 3.25 + 3.25 − 2·1.75 = 3.
    assert!(close(c.rand_index, 1.0 / 3.0));
    // Both refinement sums are 7/6; the local minima sum to 13/12.
    assert!(close(c.gce, 7.0 / 15.0) && close(c.lce, 13.0 / 30.0));
    // Predicted segment 0 is faces 0 and 3, which share no edge.
    assert_eq!((e.predicted_not_connected, e.truth_not_connected), (1, 0));
}

#[test]
fn bad_truth_files_fail_with_one_line_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    tiny(tmp.path(), &[0, 0, 1, 1]);
    let truth = tmp.path().join("t.txt");
    let check = |text: &str, on: &[&str], want: &str| {
        std::fs::write(&truth, text).unwrap();
        let mut args = vec!["eval", s(tmp.path()), "--truth", s(&truth)];
        args.extend_from_slice(on);
        let (ok, _, err) = rigidseg(&args);
        assert!(!ok, "{text:?} should fail");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains(s(&truth)) && err.contains(want),
            "{text:?}: {err}"
        );
    };
    check(
        "0\n1\n",
        &[],
        "2 labels, but the mesh has 4 faces and 7 vertices",
    );
    check("0\n1\n2\n3\n", &["--on", "vertex"], "--on vertex needs 7");
    check("0\nx\n1\n1\n", &[], "line 2");
    check("0\n-5\n1\n1\n", &[], "label -5");
    check("", &[], "no labels");
    check(
        "-1\n-1\n-1\n-1\n",
        &[],
        "no labelled face to score: all 4 labels are −1 (unlabelled); give labels ≥ 0 for the faces to score",
    );
    // The plural is a word ("vertexs" before).
    check(
        "-1\n-1\n-1\n-1\n-1\n-1\n-1\n",
        &[],
        "give labels ≥ 0 for the vertices to score",
    );
    check(
        "-1\n-1\n-1\n-1\n",
        &["--segments-from-truth"],
        "no labelled face to score",
    );
    // Plain text in messages, not Rust's Debug escaping ("\\", "\u{...}").
    check(
        "0\na\\b\n1\n1\n",
        &[],
        "line 2: \"a\\b\" is not an integer label",
    );
    check(
        "0\n1\n2\n3\n4\n",
        &["--segments-from-truth", "--on", "face"],
        "--on face needs 4",
    );
    // Seven truth segments on seven vertices: more than the four faces offer.
    std::fs::write(&truth, "0\n1\n2\n3\n4\n5\n6\n").unwrap();
    let (ok, _, err) = rigidseg(&[
        "eval",
        s(tmp.path()),
        "--truth",
        s(&truth),
        "--segments-from-truth",
    ]);
    assert!(
        !ok && err.contains("the truth has 7 segments; the hierarchy offers 1 to 4"),
        "{err}"
    );
    let (ok, _, err) = rigidseg(&["eval", s(&tmp.path().join("none")), "--truth", s(&truth)]);
    assert!(!ok && err.contains("no such directory"), "{err}");
}

#[test]
fn unlabelled_vertices_are_left_out() {
    let tmp = tempfile::tempdir().unwrap();
    tiny(tmp.path(), &[0, 0, 1, 1]);
    let truth = tmp.path().join("t.txt");
    // Vertex labels of faces [0,0,1,1] by majority: 0 0 0 0 1 1 1; truth leaves two out.
    std::fs::write(&truth, "0\n0\n-1\n0\n1\n-1\n1\n").unwrap();
    let r = eval_json(&["eval", s(tmp.path()), "--truth", s(&truth), "--json"]);
    assert_eq!(
        (
            r["on"].as_str(),
            r["elements"].as_u64(),
            r["unlabelled"].as_u64()
        ),
        (Some("vertex"), Some(5), Some(2))
    );
    assert_eq!(r["rand_index"].as_f64(), Some(1.0));
    let (ok, text, _) = rigidseg(&["eval", s(tmp.path()), "--truth", s(&truth)]);
    assert!(
        ok && text.contains("segments: truth 2, predicted 2"),
        "{text}"
    );
}

/// NPY header for a 1-D array of `descr` holding `data`.
fn npy(descr: &str, count: usize, data: &[u8]) -> Vec<u8> {
    let header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({count},), }}");
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend(((header.len() + 1) as u16).to_le_bytes());
    out.extend(header.as_bytes());
    out.push(b'\n');
    out.extend(data);
    out
}

#[test]
fn truth_of_any_integer_type_a_bom_and_odd_predictions() {
    let tmp = tempfile::tempdir().unwrap();
    tiny(tmp.path(), &[0, 0, 1, 1]);
    let truth = tmp.path().join("t.npy");
    let labels: [u64; 4] = [0, 0, 1, 1];
    let score = |path: &Path| eval_json(&["eval", s(tmp.path()), "--truth", s(path), "--json"]);
    let want = score(&{
        let p = tmp.path().join("t.txt");
        write_text(&p, labels.iter().map(|&l| l as i64));
        p
    });
    assert_eq!(want["ari"], 1.0, "{want}");
    for (descr, size) in [
        ("|u1", 1),
        ("|i1", 1),
        ("<u2", 2),
        (">i2", 2),
        ("<u4", 4),
        (">u4", 4),
        ("<i8", 8),
        ("<u8", 8),
        (">u8", 8),
    ] {
        let data: Vec<u8> = labels
            .iter()
            .flat_map(|&l| {
                let le = l.to_le_bytes();
                let mut b = le[..size].to_vec();
                if descr.starts_with('>') {
                    b.reverse();
                }
                b
            })
            .collect();
        std::fs::write(&truth, npy(descr, 4, &data)).unwrap();
        assert_eq!(score(&truth)["ari"], want["ari"], "{descr}");
    }
    let fails = |path: &Path, extra: &[&str], want: &str| {
        let mut args = vec!["eval", s(tmp.path()), "--truth", s(path)];
        args.extend_from_slice(extra);
        let (ok, _, err) = rigidseg(&args);
        assert!(
            !ok && err.lines().count() == 1 && err.contains(want),
            "{want}: {err}"
        );
    };
    // Values checked: a uint64 beyond int64, a negative other than −1, a wrong shape.
    let mut data: Vec<u8> = [0u64, 0, 1].iter().flat_map(|l| l.to_le_bytes()).collect();
    data.extend(u64::MAX.to_le_bytes());
    std::fs::write(&truth, npy("<u8", 4, &data)).unwrap();
    fails(
        &truth,
        &[],
        "label 18446744073709551615 at position 3 is too large",
    );
    std::fs::write(&truth, npy("|i1", 4, &[0, 0xf9, 1, 1])).unwrap();
    fails(
        &truth,
        &[],
        "label -7 at position 1: labels are ≥ 0, or −1 for unlabelled",
    );
    std::fs::write(&truth, npy("|u1", 5, &[0, 0, 1, 1])).unwrap();
    fails(&truth, &[], "the header's shape (5,) of |u1 needs 5");
    std::fs::write(&truth, npy("<f4", 1, &[0; 4])).unwrap();
    fails(&truth, &[], "NPY dtype \"<f4\" is not an integer type");
    // A text file saved with a UTF-8 byte order mark (Notepad) reads as without it.
    let bom = tmp.path().join("bom.txt");
    std::fs::write(&bom, "\u{feff}0\n0\n1\n1\n").unwrap();
    assert_eq!(score(&bom)["ari"], want["ari"]);
    // Predictions: only −1 means unlabelled, in a --predicted file and in OUTDIR's labels.
    let good = tmp.path().join("t.txt");
    let predicted = tmp.path().join("p.txt");
    std::fs::write(&predicted, "0\n-7\n1\n1\n").unwrap();
    fails(
        &good,
        &["--predicted", s(&predicted)],
        "p.txt: label -7 at position 1",
    );
    let own = tmp.path().join("face_labels.npy");
    std::fs::write(&own, npy_i32([0, -7, 1, 1].into_iter())).unwrap();
    fails(&good, &[], "face_labels.npy: label -7 at position 1");
}
