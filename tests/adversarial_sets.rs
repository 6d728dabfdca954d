//! `scripts/adversarial.py` writes the pose sets README's Reliability figures come from: each
//! kind gives what the figures say (small sizes here; the benchmarks run the large ones).

mod common;
mod usd_support;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Runs `scripts/NAME` with `args`, which must succeed.
fn script(name: &str, args: &[&str]) {
    let out = Command::new(usd_support::python())
        .arg(usd_support::crate_dir().join("scripts").join(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run {name}: {e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn adversarial(args: &[&str]) {
    script("adversarial.py", args);
}

/// The pose files of `set`, sorted.
fn poses_in(set: &Path) -> Vec<String> {
    let mut poses: Vec<String> = std::fs::read_dir(set)
        .expect("set")
        .map(|e| e.expect("entry").path().to_string_lossy().into_owned())
        .collect();
    poses.sort();
    poses
}

fn segment(set: &Path, run: &Path, extra: &[&str]) -> Value {
    let poses = poses_in(set);
    let mut args: Vec<&str> = vec!["segment"];
    args.extend(poses.iter().map(String::as_str));
    let run_s = run.to_string_lossy().into_owned();
    args.extend(["-q", "-o", &run_s]);
    args.extend(extra);
    let out = common::rigidseg(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&std::fs::read(run.join("report.json")).expect("report")).expect("JSON")
}

#[test]
fn the_adversarial_sets_give_what_the_readme_says() {
    let dir = tempfile::tempdir().expect("temp dir");
    let at = |name: &str| dir.path().join(name);
    let s = |p: std::path::PathBuf| p.to_string_lossy().into_owned();
    adversarial(&["stacked", "200", &s(at("stacked"))]);
    let stacked = segment(&at("stacked"), &at("r-stacked"), &[]);
    assert_eq!(stacked["crowded_edges"], 3);
    assert!(stacked["arcs"].as_u64().unwrap() <= 3 * stacked["faces"].as_u64().unwrap());
    // The copies move with their face: the strip's own parts, as without them.
    adversarial(&["stacked", "0", &s(at("plain"))]);
    let plain = segment(&at("plain"), &at("r-plain"), &[]);
    assert_eq!(plain["crowded_edges"], 0);
    assert_eq!(
        stacked["segments"], plain["segments"],
        "{}",
        stacked["warnings"]
    );
    adversarial(&["fan", "500", &s(at("fan"))]);
    assert_eq!(segment(&at("fan"), &at("r-fan"), &[])["faces"], 500);
    // A loose vertex far away and a scale of 1e12 leave the strip's parts and weld alone.
    let poses: Vec<String> = (0..3)
        .map(|k| s(at("stacked").join(format!("pose-{k:02}.obj"))))
        .collect();
    for (kind, arg) in [("loose", "1e6"), ("scale", "1e12")] {
        let mut args = vec![kind, arg];
        let out = s(at(kind));
        args.push(&out);
        args.extend(poses.iter().map(String::as_str));
        adversarial(&args);
        for method in ["rigid", "paper"] {
            let base = segment(
                &at("stacked"),
                &at(&format!("b-{method}")),
                &["--method", method],
            );
            let run = segment(
                &at(kind),
                &at(&format!("r-{kind}-{method}")),
                &["--method", method],
            );
            assert_eq!(run["segments"], base["segments"], "{kind} {method}");
            assert_eq!(
                run["weld"]["welded_vertices"], base["weld"]["welded_vertices"],
                "{kind}"
            );
            let faces = |r: &Path| std::fs::read(r.join("face_labels.npy")).expect("labels");
            assert_eq!(
                faces(&at(&format!("r-{kind}-{method}"))),
                faces(&at(&format!("b-{method}")))
            );
        }
    }
    // A small triangle parked 10⁵ units (5 × 10⁴ strip lengths) away: the strip's parts are
    // those it has alone (before, the far box shrank the strip's merge costs to float noise and
    // it came out as one part), the triangle is a part of its own, and the warning says so.
    let plain_poses: Vec<String> = (0..3)
        .map(|k| s(at("plain").join(format!("pose-{k:02}.obj"))))
        .collect();
    let mut args = vec!["far", "1e5"];
    let far_set = s(at("far"));
    args.push(&far_set);
    args.extend(plain_poses.iter().map(String::as_str));
    adversarial(&args);
    let far = segment(&at("far"), &at("r-far"), &[]);
    assert_eq!(far["rigid"]["far_vertices"], 3);
    assert!(
        far["warnings"].to_string().contains("empty gap"),
        "{}",
        far["warnings"]
    );
    assert_eq!(
        far["segments"].as_u64().unwrap(),
        plain["segments"].as_u64().unwrap() + 1
    );
    let strip = common::read_labels(&at("r-plain").join("face_labels.npy"));
    let with_far = common::read_labels(&at("r-far").join("face_labels.npy"));
    assert_eq!(with_far.len(), strip.len() + 1);
    assert_eq!(with_far[..strip.len()], strip[..]);
    // 10⁹ units away, scaled by the whole box, the strip's edges would be 10⁻¹⁰ and their
    // dihedral terms vanish in f32: the paper's method gives what it gives with the triangle
    // 100 units away (its t2 counts the triangle's segment either way; before, 2 segments
    // instead of 3), the default method the strip's own parts (before, 1).
    for distance in ["1e2", "1e9"] {
        let mut args = vec!["far", distance];
        let set = s(at(&format!("far{distance}")));
        args.push(&set);
        args.extend(plain_poses.iter().map(String::as_str));
        adversarial(&args);
        for method in ["paper", "rigid"] {
            let run = at(&format!("f-{distance}-{method}"));
            segment(&at(&format!("far{distance}")), &run, &["--method", method]);
        }
    }
    let labels = |run: &str| common::read_labels(&at(run).join("face_labels.npy"));
    assert_eq!(labels("f-1e9-paper"), labels("f-1e2-paper"));
    assert_eq!(labels("f-1e9-rigid")[..strip.len()], strip[..]);
    // Cracked (every face its own piece, linked by nearness), a far triangle no longer
    // stretches how near is near: the links and labels are the cracked strip's own (the cat
    // so: 90,157 links and 11 segments; before, 131,223, 8 segments and 70 s instead of 0.7).
    let crack = |from: &str, to: &str| {
        let out = s(at(to));
        let poses = poses_in(&at(from));
        let mut args = vec!["-o", &out];
        args.extend(poses.iter().map(String::as_str));
        script("crack_mesh.py", &args);
    };
    crack("plain", "cracked");
    crack("far", "cracked-far");
    let alone = segment(&at("cracked"), &at("c-alone"), &[]);
    let far = segment(&at("cracked-far"), &at("c-far"), &[]);
    assert_eq!(far["rigid"]["bridges"], alone["rigid"]["bridges"]);
    let strip = labels("c-alone");
    assert_eq!(labels("c-far")[..strip.len()], strip[..]);
}

/// `scripts/weld_set.py` joins the copies that coincide in the rest pose and every pose (a
/// glTF's flat-shaded corners), keeps the first copy's label, and leaves apart a copy that
/// separates in some pose.
#[test]
fn weld_set_joins_only_copies_that_move_together() {
    let dir = tempfile::tempdir().expect("temp dir");
    let set = dir.path().join("set");
    std::fs::create_dir_all(set.join("poses")).expect("poses dir");
    // Two triangles sharing the edge 1–2, unwelded: corners 3 and 4 copy 1 and 2. In the pose,
    // corner 4 comes off (a real cut), corner 3 follows its twin.
    let faces = "f 1 2 3\nf 4 6 5\n";
    let obj = |points: &[[f64; 3]]| -> String {
        let v: String = points
            .iter()
            .map(|p| format!("v {} {} {}\n", p[0], p[1], p[2]))
            .collect();
        v + faces
    };
    let rest = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ];
    let mut pose = rest;
    pose[4][2] = 0.5;
    std::fs::write(set.join("rest.obj"), obj(&rest)).expect("rest");
    std::fs::write(set.join("poses").join("000.obj"), obj(&pose)).expect("pose");
    std::fs::write(set.join("gt_vertex_labels.txt"), "0\n0\n0\n7\n1\n1\n").expect("labels");
    let out = dir.path().join("welded");
    script(
        "weld_set.py",
        &[&set.to_string_lossy(), &out.to_string_lossy()],
    );
    let welded = std::fs::read_to_string(out.join("rest.obj")).expect("welded rest");
    let vertices = welded.lines().filter(|l| l.starts_with("v ")).count();
    let face_lines: Vec<&str> = welded.lines().filter(|l| l.starts_with("f ")).collect();
    assert_eq!(vertices, 5, "{welded}");
    assert_eq!(face_lines, ["f 1 2 3", "f 2 5 4"], "{welded}");
    let labels = std::fs::read_to_string(out.join("gt_vertex_labels.txt")).expect("labels");
    assert_eq!(labels, "0\n0\n0\n1\n1\n");
    let pose = std::fs::read_to_string(out.join("poses").join("000.obj")).expect("pose");
    assert!(pose.contains("v 0.000000 1.000000 0.500000"), "{pose}");
}
