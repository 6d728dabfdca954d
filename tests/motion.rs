//! `rigidseg motion`: exact transforms on rigid parts, residuals that grow with smooth skin,
//! every input format and the frame selection flags, bad input.

mod cache_writers;
mod common;
mod usd_support;

use cache_writers as w;
use common::{frames, rigidseg, write_poses};
use glam::{DMat4, DQuat, DVec3};
use rigidseg::motion::{self, Labelled, MotionOptions};
use rigidseg::progress::ProgressMode;
use rigidseg::source::{FrameSelection, MemoryFrames};
use rigidseg::synth::{Articulated, TubeChain};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn anim(blend: f64) -> Articulated {
    Articulated::new(
        vec![TubeChain {
            links: 3,
            blend,
            ..Default::default()
        }],
        20,
    )
}

/// The animation's own parts as labels (no segmentation in the way).
fn truth_labels(a: &Articulated) -> Labelled {
    Labelled {
        mesh: a.mesh.clone(),
        face_labels: a.face_part.clone(),
        vertex_labels: a.vertex_part.iter().map(|&p| p as i32).collect(),
        segments: a.part_count(),
        report: serde_json::json!({}),
        groups: Vec::new(),
    }
}

fn fit(lab: &Labelled, frames: Vec<Vec<f32>>, threads: usize) -> motion::MotionRun {
    let source = MemoryFrames::new(frames, lab.mesh.vertex_count()).unwrap();
    let opts = MotionOptions {
        threads,
        selection: FrameSelection::default(),
        progress: ProgressMode::Quiet,
    };
    motion::fit(lab, Box::new(source), &opts).unwrap()
}

#[test]
fn rigid_parts_give_their_transforms_to_float_precision() {
    let a = anim(0.12);
    let lab = truth_labels(&a);
    // Every part moved by its own known rigid motion, far from the origin.
    let motion_of = |part: usize, t: usize| {
        let angle = 0.2 * t as f64 + part as f64;
        let r = DQuat::from_axis_angle(DVec3::new(1.0, part as f64, 2.0).normalize(), angle);
        let tr = DVec3::new(10.0 + t as f64, -5.0 * part as f64, 0.3 * t as f64);
        (r, tr)
    };
    let frames: Vec<Vec<f32>> = (0..8)
        .map(|t| {
            a.mesh
                .positions
                .chunks(3)
                .zip(&a.vertex_part)
                .flat_map(|(p, &part)| {
                    let (r, tr) = motion_of(part as usize, t);
                    let q = r * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) + tr;
                    [q.x as f32, q.y as f32, q.z as f32]
                })
                .collect()
        })
        .collect();
    let run = fit(&lab, frames.clone(), 2);
    for (t, frame) in run.transforms.chunks(16 * 3).enumerate() {
        for (part, m) in frame.chunks(16).enumerate() {
            let (r, tr) = motion_of(part, t);
            let want = DMat4::from_rotation_translation(r, tr)
                .transpose()
                .to_cols_array();
            for (got, want) in m.iter().zip(want) {
                assert!(
                    (*got as f64 - want).abs() < 2e-5,
                    "frame {t} part {part}: {got} vs {want}"
                );
            }
        }
    }
    for seg in &run.segments {
        // f32 rounding of coordinates up to ~20: ≈ 1e-6.
        assert!(seg.max < 5e-6 && seg.kind() == "rigid", "{seg:?}");
    }
    assert!(run.max < 5e-6);
    // The results do not depend on the thread count.
    assert_eq!(fit(&lab, frames, 1).transforms, run.transforms);
}

/// Every face given its own copies of its corners, as a glTF imported into Blender exports it;
/// `groups` names each copy's lowest copy, as the weld records it.
fn unwelded(lab: &Labelled, frames: &[Vec<f32>]) -> (Labelled, Vec<Vec<f32>>, Vec<u32>) {
    let mesh = &lab.mesh;
    let mut original = Vec::new();
    let mut polygons = Vec::new();
    for f in 0..mesh.face_count() {
        let face = mesh.face(f);
        polygons.push(
            (0..face.len())
                .map(|k| (original.len() + k) as u32)
                .collect(),
        );
        original.extend(face.iter().map(|&v| v as usize));
    }
    let copy = |points: &[f32]| -> Vec<f32> {
        original
            .iter()
            .flat_map(|&v| points[3 * v..3 * v + 3].to_vec())
            .collect()
    };
    let mut lowest = vec![u32::MAX; mesh.vertex_count()];
    for (c, &v) in original.iter().enumerate() {
        lowest[v] = lowest[v].min(c as u32);
    }
    let split = Labelled {
        mesh: rigidseg::mesh::Mesh::from_polygons(copy(&mesh.positions), &polygons).unwrap(),
        face_labels: lab.face_labels.clone(),
        vertex_labels: original.iter().map(|&v| lab.vertex_labels[v]).collect(),
        segments: lab.segments,
        report: lab.report.clone(),
        groups: original.iter().map(|&v| lowest[v]).collect(),
    };
    let original = original.iter().map(|&v| v as u32).collect();
    (split, frames.iter().map(|f| copy(f)).collect(), original)
}

#[test]
fn an_unwelded_export_gets_the_joint_tree_and_binding_of_the_welded_mesh() {
    let a = anim(0.2);
    let lab = truth_labels(&a);
    let frames = frames(&a, 20);
    let welded = fit(&lab, frames.clone(), 2);
    let (split, split_frames, original) = unwelded(&lab, &frames);
    let run = fit(&split, split_frames, 2);
    let parents = |r: &motion::MotionRun| r.segments.iter().map(|s| s.parent).collect::<Vec<_>>();
    // A chain of three links, each hanging off the one before it.
    assert_eq!(parents(&welded), [-1, 0, 1]);
    assert_eq!(
        parents(&run),
        parents(&welded),
        "not every part off the root"
    );
    assert!(welded.border_vertices > 0);
    assert_eq!(run.border_vertices, welded.border_vertices);
    // Every copy follows the joint its welded vertex follows: the seams stay closed.
    for (c, &v) in original.iter().enumerate() {
        assert_eq!(run.binding[c], welded.binding[v as usize], "copy {c}");
    }
}

#[test]
fn smooth_skin_shows_as_residual_where_it_bends() {
    let runs: Vec<_> = [0.0, 0.1, 0.3]
        .iter()
        .map(|&blend| {
            let a = anim(blend);
            let lab = truth_labels(&a);
            fit(&lab, frames(&a, 20), 2)
        })
        .collect();
    // No skin blending: rigid parts (the tube links themselves move rigidly).
    for seg in &runs[0].segments {
        assert!(seg.max < 1e-5 && seg.kind() == "rigid", "{seg:?}");
    }
    // Blended skin: every link touches a joint; the wider the blend, the larger the residual,
    // and the report calls the parts deforming.
    for (narrow, wide) in runs[1].segments.iter().zip(&runs[2].segments) {
        assert!(narrow.rms > 1e-4 && narrow.max > 1e-3, "{narrow:?}");
        assert!(wide.rms > narrow.rms, "{narrow:?} vs {wide:?}");
        assert_ne!(wide.kind(), "rigid");
    }
    // The middle link bends at both ends: it is the least rigid.
    let wide = &runs[2].segments;
    assert!(wide[1].rms > wide[0].rms && wide[1].rms > wide[2].rms);
    // The worst frame is a frame of the cache and the overall error is the largest part's.
    assert!(runs[2].max == wide.iter().map(|s| s.max).fold(0.0, f64::max));
    assert!((0.0..20.0).contains(&runs[2].worst_frame));
    // The chain's joint tree: equal links, so link 0 (the lowest label) is the root and each
    // other link hangs off its neighbour.
    let parents: Vec<i32> = wide.iter().map(|s| s.parent).collect();
    assert_eq!(parents, vec![-1, 0, 1]);
}

/// A segmented chain on disk: rest OBJ, poses, OUTDIR.
struct Fixture {
    dir: tempfile::TempDir,
    anim: Articulated,
    frames: Vec<Vec<f32>>,
    rest: PathBuf,
    poses: Vec<PathBuf>,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let anim = anim(0.12);
        let frames = frames(&anim, 10);
        let rest = dir.path().join("rest.obj");
        std::fs::write(&rest, anim.obj_text(&anim.mesh.positions)).unwrap();
        let poses_dir = dir.path().join("poses");
        std::fs::create_dir_all(&poses_dir).unwrap();
        let poses = write_poses(&poses_dir, &anim, &frames);
        Fixture {
            dir,
            anim,
            frames,
            rest,
            poses,
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `segment` over the OBJ poses with the rest mesh into a new OUTDIR.
    fn segmented(&self, name: &str) -> PathBuf {
        let out = self.path(name);
        let mut args = vec!["segment", "--mesh", s(&self.rest), "-o", s(&out), "-q"];
        args.extend(self.poses.iter().map(|p| s(p)));
        ok(&rigidseg(&args));
        out
    }
}

fn ok(r: &std::process::Output) {
    assert!(
        r.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&r.stderr)
    );
}

fn motion_report(out: &Path) -> Value {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    v["motion"].clone()
}

/// (shape, values) of a little-endian f32 or f64 NPY file, as f64.
fn read_npy(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..6], b"\x93NUMPY");
    let len = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + len]).unwrap();
    let shape_text = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape: Vec<usize> = shape_text
        .split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| x.trim().parse().unwrap())
        .collect();
    let data = &b[10 + len..];
    let values = if header.contains("'<f4'") {
        data.chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect()
    } else {
        assert!(header.contains("'<f8'"));
        data.chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    (shape, values)
}

#[test]
fn every_input_format_gives_the_same_motion() {
    let fx = Fixture::new();
    let out = fx.segmented("out");
    let mut args = vec!["motion", s(&out), "-q"];
    args.extend(fx.poses.iter().map(|p| s(p)));
    ok(&rigidseg(&args));
    let (shape, obj) = read_npy(&out.join("motion.npy"));
    let segments = motion_report(&out)["segments"].as_array().unwrap().len();
    assert_eq!(shape, vec![10, segments, 4, 4]);
    assert_eq!(
        read_npy(&out.join("frames.npy")).1,
        (1..=10).map(f64::from).collect::<Vec<_>>()
    );

    let pc2 = fx.path("anim.pc2");
    w::pc2(&pc2, &fx.frames, 1.0, 1.0);
    let mdd = fx.path("anim.mdd");
    w::mdd(&mdd, &fx.frames, None);
    let exr = fx.path("anim.exr");
    w::vat(
        &exr,
        &fx.frames,
        &w::Vat {
            width: 64,
            ..Default::default()
        },
    );
    let dump = fx.path("anim.dump");
    let mut bytes = dump_header(&fx.anim, 10).to_bytes();
    for (i, f) in fx.frames.iter().enumerate() {
        bytes.extend(rigidseg::source::dump::frame_bytes(1.0 + i as f64, f));
    }
    std::fs::write(&dump, bytes).unwrap();

    for (name, extra) in [
        ("pc2", vec![s(&pc2)]),
        ("mdd", vec![s(&mdd)]),
        ("exr", vec![s(&exr)]),
        ("usd-dump", vec!["--dump", s(&dump)]),
    ] {
        let copy = fx.segmented(&format!("out-{name}"));
        let mut args = vec!["motion", s(&copy), "-q", "--threads", "1"];
        args.extend(extra);
        ok(&rigidseg(&args));
        assert_eq!(read_npy(&copy.join("motion.npy")).1, obj, "{name}");
        assert_eq!(motion_report(&copy)["source"]["format"], name);
    }
}

fn dump_header(a: &Articulated, frames: usize) -> rigidseg::source::dump::DumpHeader {
    let m = &a.mesh;
    rigidseg::source::dump::DumpHeader {
        flags: 0,
        mesh_index: 0,
        mesh_count: 1,
        prim: "/World/Char/Body".into(),
        vertex_count: m.vertex_count(),
        face_vertex_counts: m.face_starts.windows(2).map(|w| w[1] - w[0]).collect(),
        face_vertex_indices: m.face_vertices.clone(),
        hole_indices: vec![],
        time_codes: (1..=frames).map(|i| i as f64).collect(),
        rest: None,
        members: Vec::new(),
    }
}

#[test]
fn frame_selection_picks_the_same_frames_exactly() {
    let fx = Fixture::new();
    let out = fx.segmented("out");
    let pc2 = fx.path("anim.pc2");
    w::pc2(&pc2, &fx.frames, 101.0, 1.0);
    ok(&rigidseg(&["motion", s(&out), s(&pc2), "-q"]));
    let (shape, all) = read_npy(&out.join("motion.npy"));
    let per_frame = shape[1] * 16;
    ok(&rigidseg(&[
        "motion",
        s(&out),
        s(&pc2),
        "-q",
        "--frames",
        "103-108",
        "--step",
        "2",
    ]));
    assert_eq!(
        read_npy(&out.join("frames.npy")).1,
        vec![103.0, 105.0, 107.0]
    );
    let (shape, some) = read_npy(&out.join("motion.npy"));
    assert_eq!(shape[0], 3);
    for (k, frame) in [2usize, 4, 6].iter().enumerate() {
        assert_eq!(
            some[k * per_frame..(k + 1) * per_frame],
            all[frame * per_frame..(frame + 1) * per_frame]
        );
    }
    let m = motion_report(&out);
    assert_eq!(m["frames_read"], 3);
    let worst = m["overall"]["worst_frame"].as_f64().unwrap();
    assert!([103.0, 105.0, 107.0].contains(&worst));
    // The report: every segment with its residuals and a parent in the joint tree.
    for (label, seg) in m["segments"].as_array().unwrap().iter().enumerate() {
        assert_eq!(seg["label"], label);
        for key in [
            "faces",
            "vertices",
            "rms",
            "max",
            "rms_fraction",
            "max_fraction",
            "worst_frame",
        ] {
            assert!(seg[key].is_number(), "{key}");
        }
        assert!(seg["rms"].as_f64() <= seg["max"].as_f64());
    }
}

/// Everything in `dir` with its bytes.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap_or_default(),
                )
            })
            .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn fails_cleanly(args: &[&str], out: &Path, expect: &[&str]) {
    let before = snapshot(out);
    let r = rigidseg(args);
    assert!(!r.status.success(), "should fail: {args:?}");
    let err = String::from_utf8_lossy(&r.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected, got: {err}");
    for e in expect {
        assert!(lines[0].contains(e), "{:?} should mention {e:?}", lines[0]);
    }
    assert!(snapshot(out) == before, "OUTDIR changed on failure");
}

#[test]
fn bad_input_fails_with_one_line_and_writes_nothing() {
    let fx = Fixture::new();
    let out = fx.segmented("out");
    // A cache with another vertex count.
    let short: Vec<Vec<f32>> = fx
        .frames
        .iter()
        .map(|f| f[..f.len() - 3].to_vec())
        .collect();
    let pc2 = fx.path("short.pc2");
    w::pc2(&pc2, &short, 1.0, 1.0);
    fails_cleanly(
        &["motion", s(&out), s(&pc2), "-q"],
        &out,
        &["short.pc2", "points per frame"],
    );
    // OBJ poses of another mesh.
    let other = anim(0.12);
    let other = Articulated::new(
        vec![TubeChain {
            links: 2,
            ..other.chains[0].clone()
        }],
        20,
    );
    let other_obj = fx.path("other.obj");
    std::fs::write(&other_obj, other.obj_text(&other.mesh.positions)).unwrap();
    fails_cleanly(
        &["motion", s(&out), s(&other_obj), "-q"],
        &out,
        &["other.obj", "vertices"],
    );
    // An OUTDIR without labels (a state but no label files), and one without anything.
    let bare = fx.path("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(out.join("state.rsg"), bare.join("state.rsg")).unwrap();
    let pose = s(&fx.poses[0]);
    fails_cleanly(
        &["motion", s(&bare), pose, "-q"],
        &bare,
        &["face_labels.npy", "rigidseg segment"],
    );
    let empty = fx.path("empty");
    std::fs::create_dir_all(&empty).unwrap();
    fails_cleanly(&["motion", s(&empty), pose, "-q"], &empty, &["state.rsg"]);
    // Labels of another mesh.
    let foreign = fx.path("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    for f in ["state.rsg", "report.json", "face_labels.npy"] {
        std::fs::copy(out.join(f), foreign.join(f)).unwrap();
    }
    std::fs::write(
        foreign.join("vertex_labels.npy"),
        rigidseg::io::output::npy_i32([0, 0, 0].into_iter()),
    )
    .unwrap();
    fails_cleanly(
        &["motion", s(&foreign), pose, "-q"],
        &foreign,
        &["vertex_labels.npy", "another mesh"],
    );
    // An unwritable layer path is refused before any frame is read.
    let missing = fx.path("no/such/dir/skel.usda");
    fails_cleanly(
        &["motion", s(&out), pose, "-q", "--usd-out", s(&missing)],
        &out,
        &["skel.usda", "folder does not exist"],
    );
    let wrong = fx.path("skel.txt");
    fails_cleanly(
        &["motion", s(&out), pose, "-q", "--usd-out", s(&wrong)],
        &out,
        &["skel.txt", ".usda"],
    );
    // A frame range outside the cache, and a NaN in a frame.
    let pc2 = fx.path("anim.pc2");
    w::pc2(&pc2, &fx.frames, 1.0, 1.0);
    fails_cleanly(
        &["motion", s(&out), s(&pc2), "-q", "--frames", "5-50"],
        &out,
        &["outside"],
    );
    let mut bad = fx.frames.clone();
    bad[3][7] = f32::NAN;
    let nan = fx.path("nan.pc2");
    w::pc2(&nan, &bad, 1.0, 1.0);
    fails_cleanly(
        &["motion", s(&out), s(&nan), "-q"],
        &out,
        &["nan.pc2", "frame 4", "non-finite"],
    );
}

/// The labels' mesh with every part a separate piece: a vertex used by faces of several parts
/// gets a copy for each (as rigid meshes parented to bones are exported), and `frames` to match.
fn pieces_apart(lab: &Labelled, frames: &[Vec<f32>]) -> (Labelled, Vec<Vec<f32>>) {
    let mut copy_of = std::collections::HashMap::new();
    let (mut original, mut part_of) = (Vec::new(), Vec::new());
    let polygons: Vec<Vec<u32>> = (0..lab.mesh.face_count())
        .map(|f| {
            let part = lab.face_labels[f];
            lab.mesh
                .face(f)
                .iter()
                .map(|&v| {
                    *copy_of.entry((v, part)).or_insert_with(|| {
                        original.push(v as usize);
                        part_of.push(part as i32);
                        original.len() as u32 - 1
                    })
                })
                .collect()
        })
        .collect();
    let copy = |points: &[f32]| -> Vec<f32> {
        original
            .iter()
            .flat_map(|&v| points[3 * v..3 * v + 3].to_vec())
            .collect()
    };
    let apart = Labelled {
        mesh: rigidseg::mesh::Mesh::from_polygons(copy(&lab.mesh.positions), &polygons).unwrap(),
        face_labels: lab.face_labels.clone(),
        vertex_labels: part_of,
        segments: lab.segments,
        report: lab.report.clone(),
        groups: Vec::new(),
    };
    (apart, frames.iter().map(|f| copy(f)).collect())
}

#[test]
fn rigid_pieces_hang_off_the_piece_they_turn_about() {
    // A chain of three rigid links as separate meshes (a robot's limbs): no shared edge says
    // which hangs off which, but each turns about a joint with its neighbour, not with the
    // link beyond. Before, every piece hung off the root.
    let a = anim(0.0);
    let lab = truth_labels(&a);
    let (apart, frames) = pieces_apart(&lab, &frames(&a, 20));
    assert!(apart.mesh.vertex_count() > lab.mesh.vertex_count());
    let run = fit(&apart, frames, 2);
    let parents: Vec<i32> = run.segments.iter().map(|s| s.parent).collect();
    assert_eq!(parents, vec![-1, 0, 1]);
    // The joints sit where the links meet (x = 1 and 2 along the chain's axis).
    for (s, x) in [(1, 1.0), (2, 2.0)] {
        let p = run.segments[s].pivot;
        assert!(
            (p[0] - x).abs() < 0.05 && p[1].hypot(p[2]) < 0.05,
            "{s}: {p:?}"
        );
    }
}

/// `scripts/joint_tree_quality.py` scores the tree `motion` wrote against a bone hierarchy:
/// the chain of separate rigid links gets both its links right, and a hierarchy that says
/// otherwise finds the one it disagrees with.
#[test]
fn joint_tree_quality_scores_the_tree_against_the_bones() {
    let a = anim(0.0);
    let (apart, poses) = pieces_apart(&truth_labels(&a), &frames(&a, 16));
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    std::fs::create_dir_all(set.join("poses")).unwrap();
    let obj = |points: &[f32]| {
        let mut text: String = points
            .chunks(3)
            .map(|p| format!("v {} {} {}\n", p[0], p[1], p[2]))
            .collect();
        for f in 0..apart.mesh.face_count() {
            let corners: Vec<String> = apart
                .mesh
                .face(f)
                .iter()
                .map(|v| (v + 1).to_string())
                .collect();
            text += &format!("f {}\n", corners.join(" "));
        }
        text
    };
    std::fs::write(set.join("rest.obj"), obj(&apart.mesh.positions)).unwrap();
    let mut args = vec![s(&set.join("rest.obj")).to_string()];
    for (i, p) in poses.iter().enumerate() {
        let path = set.join("poses").join(format!("{i:03}.obj"));
        std::fs::write(&path, obj(p)).unwrap();
        args.push(s(&path).to_string());
    }
    let truth: String = apart
        .vertex_labels
        .iter()
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(set.join("gt_vertex_labels.txt"), truth).unwrap();
    let out = dir.path().join("out");
    let mut seg: Vec<&str> = vec!["segment"];
    seg.extend(args.iter().map(|a| a.as_str()));
    seg.extend(["--segments", "3", "-o", s(&out), "-q"]);
    assert!(rigidseg(&seg).status.success());
    let mut mot: Vec<&str> = vec!["motion", s(&out)];
    mot.extend(args[1..].iter().map(|a| a.as_str()));
    mot.push("-q");
    assert!(rigidseg(&mot).status.success());
    let score = |parents: &str| -> Value {
        std::fs::write(set.join("bone_parents.txt"), parents).unwrap();
        let run = std::process::Command::new(usd_support::python())
            .arg(usd_support::crate_dir().join("scripts/joint_tree_quality.py"))
            .args([s(&out), s(&set), "--json"])
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        serde_json::from_slice(&run.stdout).unwrap()
    };
    let chain = score("0 -1\n1 0\n2 1\n");
    assert_eq!(
        (chain["right"].as_u64(), chain["links"].as_u64()),
        (Some(2), Some(2)),
        "{chain}"
    );
    // Link 2 off link 0 in this hierarchy: the tree's link between 1 and 2 is not the rig's.
    let star = score("0 -1\n1 0\n2 0\n");
    assert_eq!(
        (star["right"].as_u64(), star["links"].as_u64()),
        (Some(1), Some(2)),
        "{star}"
    );
}
