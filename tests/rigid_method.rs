//! The rigidity method (the default): skinned characters with known parts, low and high poly,
//! limbs of very different sizes; resolution independence; determinism.

mod common;

use rigidseg::pipeline::SegmentOptions;
use rigidseg::synth::Articulated;
use std::path::Path;

/// Adjusted Rand index of two labelings (Hubert & Arabie).
fn ari(a: &[u32], b: &[u32]) -> f64 {
    let (na, nb) = (
        *a.iter().max().unwrap() as usize + 1,
        *b.iter().max().unwrap() as usize + 1,
    );
    let mut n = vec![0f64; na * nb];
    for (&x, &y) in a.iter().zip(b) {
        n[x as usize * nb + y as usize] += 1.0;
    }
    let c2 = |x: f64| x * (x - 1.0) / 2.0;
    let rows: f64 = (0..na)
        .map(|i| c2((0..nb).map(|j| n[i * nb + j]).sum()))
        .sum();
    let cols: f64 = (0..nb)
        .map(|j| c2((0..na).map(|i| n[i * nb + j]).sum()))
        .sum();
    let both: f64 = n.iter().map(|&x| c2(x)).sum();
    let expected = rows * cols / c2(a.len() as f64);
    (both - expected) / ((rows + cols) / 2.0 - expected)
}

fn character(detail: usize) -> Articulated {
    Articulated::limbs(detail)
}

fn vertex_labels(anim: &Articulated, frames: usize) -> (Vec<u32>, usize) {
    let run = common::segment_frames(
        &anim.mesh,
        (0..frames).map(|t| anim.frame(t)).collect(),
        &SegmentOptions::default(),
    );
    assert_eq!(run.method, rigidseg::method::Method::Rigid);
    let labels = run.vertex_labels.iter().map(|&l| l as u32).collect();
    (labels, run.segmentation.d2)
}

#[test]
fn finds_the_parts_of_skinned_characters_low_and_high_poly() {
    // (detail, faces): a game-resolution character and two film-resolution ones. The finger's
    // two links are a tenth of the body's length and their joint costs about 1e-4 of a body
    // joint's: only the rigid-split rule keeps them apart.
    for (detail, min_ari) in [(4, 0.95), (24, 0.95), (48, 0.95)] {
        let anim = character(detail);
        let (labels, count) = vertex_labels(&anim, 16);
        let score = ari(&labels, &anim.vertex_part);
        let parts = anim.part_count();
        assert!(
            score > min_ari && count == parts,
            "detail {detail}: ARI {score:.3} with {count} segments for {parts} parts ({} faces)",
            anim.mesh.face_count()
        );
    }
}

/// The vertex of `fine` (detail 2D) at the place of each vertex of `coarse` (detail D): ring 2r,
/// side 2s of the same chain (every chain doubles its rings and sides with the detail).
fn coarse_in_fine(coarse: &Articulated, fine: &Articulated) -> Vec<usize> {
    let (mut out, mut base_c, mut base_f) = (Vec::new(), 0, 0);
    for (c, f) in coarse.chains.iter().zip(&fine.chains) {
        assert_eq!(
            (2 * c.sides, 2 * c.rings_per_link),
            (f.sides, f.rings_per_link)
        );
        let rings = c.links * c.rings_per_link + 1;
        for r in 0..rings {
            for s in 0..c.sides {
                out.push(base_f + 2 * r * f.sides + 2 * s);
            }
        }
        base_c += rings * c.sides;
        base_f += (f.links * f.rings_per_link + 1) * f.sides;
    }
    assert_eq!(out.len(), base_c);
    out
}

#[test]
fn the_count_and_the_parts_do_not_depend_on_resolution() {
    // 3,816 and 15,264 faces of the same shape (rings and sides doubled).
    let (coarse, fine) = (character(24), character(48));
    let (a, na) = vertex_labels(&coarse, 16);
    let (b, nb) = vertex_labels(&fine, 16);
    assert_eq!(
        na,
        nb,
        "{} vs {} faces",
        coarse.mesh.face_count(),
        fine.mesh.face_count()
    );
    let at: Vec<u32> = coarse_in_fine(&coarse, &fine)
        .iter()
        .map(|&v| b[v])
        .collect();
    let agree = ari(&a, &at);
    assert!(agree >= 0.95, "ARI between the resolutions {agree:.3}");
}

#[test]
fn labels_do_not_depend_on_thread_count() {
    let anim = character(8);
    let frames: Vec<Vec<f32>> = (0..12).map(|t| anim.frame(t)).collect();
    let runs: Vec<_> = [1, 2, 3]
        .into_iter()
        .map(|threads| {
            let opts = SegmentOptions {
                threads,
                ..Default::default()
            };
            let run = common::segment_frames(&anim.mesh, frames.clone(), &opts);
            (run.segmentation.face_labels, run.segmentation.tree)
        })
        .collect();
    assert!(runs.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn border_vertices_go_to_the_part_whose_motion_fits_them() {
    // A game-resolution character (360 faces): a majority vote of the faces puts every joint's
    // whole blend ring on one side; the fit moves ring vertices to the part they follow most.
    let anim = character(4);
    let frames: Vec<Vec<f32>> = (0..16).map(|t| anim.frame(t)).collect();
    let run = common::segment_frames(&anim.mesh, frames.clone(), &SegmentOptions::default());
    let mesh = &anim.mesh;
    let faces = &run.segmentation.face_labels;
    let majority = rigidseg::method::labels::vertex_labels(
        &mesh.face_starts,
        &mesh.face_vertices,
        mesh.vertex_count(),
        faces,
    );
    let sample = rigidseg::method::frame_sample::FrameSample {
        numbers: (0..frames.len()).map(|t| t as f64).collect(),
        positions: frames,
    };
    let fitted = rigidseg::method::reassign::fitted_vertex_labels(mesh, &sample, faces, None, 1);
    let robust =
        rigidseg::method::robust_labels::robust_vertex_labels(mesh, &sample, fitted.clone(), 1);
    assert_eq!(
        robust, run.vertex_labels,
        "the run's vertex labels are the fitted ones, refined with robust motions"
    );
    // Each segment stands for the true part most of its vertices belong to.
    let segments = run.segmentation.d2;
    let parts = anim.part_count();
    let mut votes = vec![0usize; segments * parts];
    for (&s, &p) in majority.iter().zip(&anim.vertex_part) {
        votes[s as usize * parts + p as usize] += 1;
    }
    let part_of = |s: i32| {
        let row = &votes[s as usize * parts..][..parts];
        (0..parts)
            .max_by_key(|&p| (row[p], std::cmp::Reverse(p)))
            .unwrap() as u32
    };
    let moved: Vec<usize> = (0..mesh.vertex_count())
        .filter(|&v| fitted[v] != majority[v])
        .collect();
    let right = |labels: &[i32]| {
        moved
            .iter()
            .filter(|&&v| part_of(labels[v]) == anim.vertex_part[v])
            .count()
    };
    assert!(
        !moved.is_empty() && right(&fitted) > 2 * right(&majority),
        "{} border vertices moved: {} now on their true part, {} were",
        moved.len(),
        right(&fitted),
        right(&majority)
    );
    let to_u32 = |l: &[i32]| l.iter().map(|&x| x as u32).collect::<Vec<_>>();
    let (after, before) = (
        ari(&to_u32(&fitted), &anim.vertex_part),
        ari(&to_u32(&majority), &anim.vertex_part),
    );
    assert!(after > before + 0.05, "ARI {before:.3} → {after:.3}");
    // Robust motions (blend vertices down-weighted) put the joint rings where the skin
    // follows one bone more: closer to the truth again.
    let refined = ari(&to_u32(&robust), &anim.vertex_part);
    assert!(
        refined > after + 0.02,
        "ARI {after:.3} → {refined:.3} with robust motions"
    );
}

#[test]
fn relabel_and_eval_fit_border_vertices_at_every_level_as_segment_does() {
    // The state keeps the frame sample, so a level picked later gets the labels `segment`
    // would give it: at the run's own count exactly segment's, at the true count fitted ones.
    let anim = character(4);
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<Vec<f32>> = (0..16).map(|t| anim.frame(t)).collect();
    let poses = common::write_poses(dir.path(), &anim, &frames);
    let out = dir.path().join("run");
    let mut args = vec!["segment", "-o", out.to_str().unwrap(), "-q"];
    args.extend(poses.iter().map(|p| p.to_str().unwrap()));
    let r = common::rigidseg(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let level = |n: usize| common::relabel_segments(&out, n, &dir.path().join(format!("at{n}")));
    let base = report["segments"].as_u64().unwrap() as usize;
    // What a level is, in the rigid method's own terms (not the paper's t1 cut).
    let how = |n: usize| {
        let o = dir.path().join(format!("at{n}"));
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(o.join("report.json")).unwrap()).unwrap();
        r["relabel"]["how"].as_str().unwrap().to_string()
    };
    assert_eq!(
        level(base).1,
        common::read_labels(&out.join("vertex_labels.npy"))
    );
    let parts = anim.part_count();
    let (faces, vertices) = level(parts);
    assert_eq!(how(base), "the base segmentation");
    level(base + 2);
    assert_eq!(how(base + 2), "the base with its last 2 merges undone");
    level(base - 2);
    assert_eq!(
        how(base - 2),
        "the base joined further by the next 2 merges"
    );
    // A merge-cost t1, in the same terms; t2 stays the rigid method's (no small-segment merge).
    let cut = dir.path().join("cut");
    let t1 = report["t1"].as_f64().unwrap() / 2.0;
    let r = common::rigidseg(&[
        "relabel",
        out.to_str().unwrap(),
        "--t1",
        &t1.to_string(),
        "-o",
        cut.to_str().unwrap(),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cut.join("report.json")).unwrap()).unwrap();
    assert!(r["relabel"]["how"]
        .as_str()
        .unwrap()
        .starts_with("the merge order cut"));
    assert_eq!(r["t2_source"], report["t2_source"]);
    assert!(r["segments"].as_u64().unwrap() as usize >= base);
    let faces: Vec<u32> = faces.iter().map(|&l| l as u32).collect();
    // The frames as the CLI read them (OBJ text), the first pose being the mesh.
    let read: Vec<rigidseg::mesh::Mesh> = poses
        .iter()
        .map(|p| rigidseg::io::obj::read_mesh(p).unwrap())
        .collect();
    let mesh = &read[0];
    let sample = rigidseg::method::frame_sample::FrameSample {
        numbers: (0..read.len()).map(|t| t as f64).collect(),
        positions: read.iter().map(|m| m.positions.clone()).collect(),
    };
    assert_eq!(report["rigid"]["frames_sampled"], frames.len());
    let fitted = rigidseg::method::reassign::fitted_labels_at(mesh, &sample, &faces, None, None, 1);
    assert_eq!(
        vertices,
        fitted.iter().map(|&l| l as i64).collect::<Vec<_>>()
    );
    let majority = rigidseg::method::labels::vertex_labels(
        &mesh.face_starts,
        &mesh.face_vertices,
        mesh.vertex_count(),
        &faces,
    );
    let as_u32 = |l: &[i32]| l.iter().map(|&x| x as u32).collect::<Vec<_>>();
    let (by_fit, by_vote) = (
        ari(&as_u32(&fitted), &anim.vertex_part),
        ari(&as_u32(&majority), &anim.vertex_part),
    );
    assert!(
        by_fit > by_vote + 0.02,
        "ARI {by_fit} by fit, {by_vote} by vote"
    );
    // eval's --segments-from-truth scores the same fitted labels.
    let truth = dir.path().join("truth.txt");
    let text: Vec<String> = anim.vertex_part.iter().map(|p| p.to_string()).collect();
    std::fs::write(&truth, text.join("\n")).unwrap();
    let r = common::rigidseg(&[
        "eval",
        out.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--on",
        "vertex",
        "--segments-from-truth",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let e: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert!((e["ari"].as_f64().unwrap() - by_fit).abs() < 1e-9, "{e}");
}

/// `rigidseg segment` of the Blender character fixture `name` (its PC2 poses on its rest
/// mesh) into `out`; the fixture's folder.
fn segment_fixture(name: &str, out: &Path) -> std::path::PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name);
    let path = |name: &str| fixture.join(name).to_str().unwrap().to_string();
    let r = common::rigidseg(&[
        "segment",
        &path("poses.pc2"),
        "--mesh",
        &path("rest.obj"),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    fixture
}

/// `rigidseg eval` of `dir`'s vertex labels against `fixture`'s truth: (ARI, coverage,
/// purity) and the predicted segment count.
fn eval_fixture(dir: &Path, fixture: &Path) -> ((f64, f64, f64), u64) {
    let truth = fixture.join("gt_vertex_labels.txt");
    let r = common::rigidseg(&[
        "eval",
        dir.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--on",
        "vertex",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let e: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let scores = (
        e["ari"].as_f64().unwrap(),
        e["coverage"]["mean"].as_f64().unwrap(),
        e["purity"]["mean"].as_f64().unwrap(),
    );
    (scores, e["segments"]["predicted"].as_u64().unwrap())
}

#[test]
fn a_game_bipeds_hip_ring_is_not_a_part_of_its_own() {
    // The base keeps the ring of skin between hip and thigh (22 faces owning 3 of the 19
    // vertices they touch) as a segment; it follows the thigh. Merged into it, the base takes
    // the next split instead, and at the bone count the chest, the clavicles and the spine are
    // apart: 0.920 / 0.969 / 0.967 (0.882 / 0.954 / 0.947 with the ring as a level; Dem Bones
    // given 20 bones 0.911 / 0.972 / 0.954 on the same poses).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let at = dir.path().join("at20");
    let fixture = segment_fixture("biped", &out);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["segments"], 18, "the automatic count stays");
    common::relabel_segments(&out, 20, &at);
    let ((ari, coverage, purity), segments) = eval_fixture(&at, &fixture);
    assert!(
        ari > 0.91 && coverage > 0.96 && purity > 0.96,
        "ARI {ari:.3}, coverage {coverage:.3}, purity {purity:.3}"
    );
    assert_eq!(segments, 20);
}

#[test]
fn a_game_quadruped_made_in_blender_splits_at_its_joints_at_its_bone_count() {
    // 22 bones, ears, tail and feet a few triangles across, smooth heat weights. At the bone
    // count the finer levels split joints (parts that turn against each other), not slices of
    // the wide blends across the body: ARI 0.926, coverage 0.956, purity 0.969 (the levels in
    // merge order gave 0.737 / 0.943 / 0.881; Dem Bones given 22 bones 0.886 / 0.966 / 0.946 on
    // all 14 poses).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let at = dir.path().join("at22");
    let fixture = segment_fixture("quadruped", &out);
    common::relabel_segments(&out, 22, &at);
    let eval = |dir: &Path| eval_fixture(dir, &fixture);
    let ((ari, coverage, purity), segments) = eval(&at);
    assert!(
        ari > 0.9 && coverage > 0.94 && purity > 0.94,
        "ARI {ari:.3}, coverage {coverage:.3}, purity {purity:.3}"
    );
    assert_eq!(segments, 22);
    // At the automatic count the feet, rigid parts inside the shins and forearms that turn far
    // against them, stay apart (joint splits), and so do the ears, rigid on a head that blends
    // into the neck (a joint below half the misfit, both sides firmer than the whole): 21
    // segments, 0.928 / 0.981 / 0.969 (0.936 / 0.976 / 0.969 before the vertex labels were
    // refitted; 18 and 0.707 / 0.964 / 0.917 before the ears; 16 and
    // 0.678 / 0.953 / 0.852 with rigid sides only; 13 and 0.625 / 0.953 / 0.712 without joint
    // splits).
    let ((ari, coverage, purity), segments) = eval(&out);
    assert!(
        segments >= 20 && ari > 0.9 && coverage > 0.96 && purity > 0.95,
        "{segments} segments, ARI {ari:.3}, coverage {coverage:.3}, purity {purity:.3}"
    );
}

/// The character with a small separate triangle ("a decal") riding on one face of every part,
/// just off its surface and moving with it; the decals share no edge with anything.
fn with_decals(
    anim: &Articulated,
    frames: usize,
) -> (rigidseg::mesh::Mesh, Vec<Vec<f32>>, Vec<(usize, usize)>) {
    let mesh = &anim.mesh;
    let hosts: Vec<usize> = (0..anim.part_count() as u32)
        .filter_map(|p| {
            (0..mesh.face_count())
                .filter(|&f| anim.face_part[f] == p && !anim.face_in_joint[f])
                .nth(3)
        })
        .collect();
    let mut polygons: Vec<Vec<u32>> = (0..mesh.face_count())
        .map(|f| mesh.face(f).to_vec())
        .collect();
    let base = mesh.vertex_count() as u32;
    let mut decals = Vec::new();
    for (k, &host) in hosts.iter().enumerate() {
        let corners = mesh.face(host).len() as u32;
        let first = base + 3 * k as u32;
        decals.push((polygons.len(), host));
        polygons.push((first..first + corners.min(3)).collect());
    }
    // Each decal vertex: a host corner pulled 20 % toward the host's centre and lifted off its
    // plane by a thousandth of the character's size, from the frame's own positions (rigid
    // with the host face).
    let place = |p: &[f32]| {
        let mut out = p.to_vec();
        for &host in &hosts {
            let face = &mesh.face(host)[..3];
            let at = |v: u32| glam::Vec3::from_slice(&p[3 * v as usize..3 * v as usize + 3]);
            let (a, b, c) = (at(face[0]), at(face[1]), at(face[2]));
            let centre = (a + b + c) / 3.0;
            let normal = (b - a).cross(c - a).normalize_or_zero();
            for q in [a, b, c] {
                out.extend((q + 0.2 * (centre - q) + 0.001 * normal).to_array());
            }
        }
        out
    };
    let with = rigidseg::mesh::Mesh::from_polygons(place(&mesh.positions), &polygons)
        .expect("valid mesh with decals");
    let frames = (0..frames).map(|t| place(&anim.frame(t))).collect();
    (with, frames, decals)
}

#[test]
fn pieces_that_share_no_edge_join_the_part_they_sit_on() {
    let anim = character(4);
    let (mesh, frames, decals) = with_decals(&anim, 16);
    let run = common::segment_frames(&mesh, frames, &SegmentOptions::default());
    let seg = &run.segmentation;
    let parts = anim.part_count();
    assert_eq!(seg.d2, parts, "one segment per part, decals inside them");
    for &(decal, host) in &decals {
        assert_eq!(
            seg.face_labels[decal], seg.face_labels[host],
            "decal face {decal} is labelled with the part it sits on"
        );
    }
    let own = anim.mesh.vertex_count();
    let labels: Vec<u32> = run.vertex_labels[..own].iter().map(|&l| l as u32).collect();
    let score = ari(&labels, &anim.vertex_part);
    assert!(score > 0.95, "ARI {score:.3}");
    // The character's own tubes are closed and apart; the decals add no component.
    let tubes = rigidseg::method::topology::dual_graph(&anim.mesh).components;
    assert_eq!(rigidseg::hierarchy::count_range(seg).0, tubes);
}

#[test]
fn pieces_that_share_no_edge_give_the_same_labels_by_farm_and_on_any_thread_count() {
    let anim = character(4);
    let (mesh, frames, _) = with_decals(&anim, 12);
    let dir = tempfile::tempdir().expect("temp dir");
    let obj = |positions: &[f32]| {
        let mut s = String::new();
        for p in positions.chunks(3) {
            s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        for f in 0..mesh.face_count() {
            let ids: Vec<String> = mesh.face(f).iter().map(|v| (v + 1).to_string()).collect();
            s += &format!("f {}\n", ids.join(" "));
        }
        s
    };
    let rest = dir.path().join("rest.obj");
    std::fs::write(&rest, obj(&mesh.positions)).expect("write rest");
    let poses: Vec<String> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let p = dir.path().join(format!("pose-{i:03}.obj"));
            std::fs::write(&p, obj(f)).expect("write pose");
            p.to_string_lossy().into_owned()
        })
        .collect();
    let path = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    let rest = rest.to_string_lossy().into_owned();
    let run = |args: &[&str]| {
        let out = common::rigidseg(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let mut segment = vec!["segment", &rest];
    segment.extend(poses.iter().map(String::as_str));
    let (one, all) = (path("one"), path("all"));
    run(&[&segment[..], &["-o", &one, "-q", "--threads", "1"]].concat());
    run(&[&segment[..], &["-o", &all, "-q"]].concat());
    // `segment` reads the rest pose as frame 1; the chunks cover the same 13 frames.
    for (frames, part) in [("1-6", path("a.rsp")), ("7-13", path("b.rsp"))] {
        let mut map = vec![
            "map", "--mesh", &rest, "--frames", frames, "-o", &part, "-q", &rest,
        ];
        map.extend(poses.iter().map(String::as_str));
        run(&map);
    }
    let farm = path("farm");
    run(&[
        "reduce",
        "--mesh",
        &rest,
        &path("a.rsp"),
        &path("b.rsp"),
        "-o",
        &farm,
        "-q",
    ]);
    let labels = |d: &str| std::fs::read(Path::new(d).join("face_labels.npy")).expect("labels");
    assert_eq!(labels(&one), labels(&all), "threads");
    assert_eq!(labels(&farm), labels(&one), "map/reduce");
    let report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(Path::new(&one).join("report.json")).expect("report"),
    )
    .expect("report is JSON");
    assert!(
        report["rigid"]["bridges"].as_u64().unwrap_or(0) >= 9,
        "{}",
        report["rigid"]
    );
    assert_eq!(report["rigid"]["separate_pieces"], 3 + 9);
}

/// The character as a cracked export: every face its own piece (its corners copied and pulled
/// 1 % toward the face's centre), so no two faces share an edge or a vertex.
fn cracked(anim: &Articulated, frames: usize) -> (rigidseg::mesh::Mesh, Vec<Vec<f32>>) {
    let mesh = &anim.mesh;
    let crack = |p: &[f32]| {
        let mut out = Vec::new();
        for f in 0..mesh.face_count() {
            let at = |v: u32| glam::Vec3::from_slice(&p[3 * v as usize..3 * v as usize + 3]);
            let corners: Vec<glam::Vec3> = mesh.face(f).iter().map(|&v| at(v)).collect();
            let centre = corners.iter().sum::<glam::Vec3>() / corners.len() as f32;
            for q in corners {
                out.extend((q + 0.01 * (centre - q)).to_array());
            }
        }
        out
    };
    let mut next = 0u32;
    let polygons: Vec<Vec<u32>> = (0..mesh.face_count())
        .map(|f| {
            let n = mesh.face(f).len() as u32;
            next += n;
            (next - n..next).collect()
        })
        .collect();
    let with = rigidseg::mesh::Mesh::from_polygons(crack(&mesh.positions), &polygons)
        .expect("valid cracked mesh");
    let frames = (0..frames).map(|t| crack(&anim.frame(t))).collect();
    (with, frames)
}

#[test]
fn a_cracked_export_gives_the_same_parts_at_any_scale() {
    // Bridges and welding compare squared distances in f32: at 2⁻⁹⁰ they vanish and at 2⁷⁰
    // they overflow, and no piece was linked. A power-of-two copy must give the same labels.
    let anim = character(4);
    let (mesh, frames) = cracked(&anim, 12);
    let labels = |scale: f32| {
        let times = |p: &[f32]| p.iter().map(|x| x * scale).collect::<Vec<f32>>();
        let mut m = mesh.clone();
        m.positions = times(&m.positions);
        let poses = frames.iter().map(|f| times(f)).collect();
        let run = common::segment_frames(&m, poses, &SegmentOptions::default());
        let bridges = run.report()["rigid"]["bridges"].as_u64().unwrap_or(0);
        (run.segmentation.face_labels, bridges)
    };
    let at_one = labels(1.0);
    assert!(at_one.1 > 0);
    for scale in [2f32.powi(-90), 2f32.powi(70)] {
        assert!(labels(scale) == at_one, "{scale}");
    }
}

#[test]
fn a_cracked_export_still_gives_its_parts_and_says_why() {
    let anim = character(4);
    let (mesh, frames) = cracked(&anim, 16);
    let run = common::segment_frames(&mesh, frames.clone(), &SegmentOptions::default());
    let seg = &run.segmentation;
    let parts = anim.part_count();
    let score = ari(&seg.face_labels, &anim.face_part);
    println!("{} segments for {parts} parts, face ARI {score:.3}", seg.d2);
    assert!(
        seg.d2 <= parts + 2 && score > 0.95,
        "{} segments, ARI {score:.3}",
        seg.d2
    );
    assert!(
        run.warnings
            .iter()
            .any(|w| w.contains("share no edge even after welding")),
        "{:?}",
        run.warnings
    );
    // The paper's method has only shared edges: one segment per face.
    let paper = SegmentOptions {
        method: rigidseg::method::Method::Paper,
        ..Default::default()
    };
    let run = common::segment_frames(&mesh, frames, &paper);
    assert_eq!(run.segmentation.d2, mesh.face_count());
}

/// Whether every label of `labels` is one part over faces that share an edge.
fn face_connected(mesh: &rigidseg::mesh::Mesh, labels: &[u32]) -> bool {
    let dual = rigidseg::method::topology::dual_graph(mesh);
    let mut uf = rigidseg::method::unionfind::UnionFind::new(labels.len());
    for a in &dual.arcs {
        let [f, g] = a.faces;
        if labels[f as usize] == labels[g as usize] {
            uf.union(f, g);
        }
    }
    let parts = uf.labels();
    let mut part_of = std::collections::HashMap::new();
    labels
        .iter()
        .zip(&parts)
        .all(|(l, p)| *part_of.entry(l).or_insert(p) == p)
}

#[test]
fn written_faces_follow_the_vertex_labels_on_a_game_character() {
    // The hierarchy cuts faces along piece borders; the vertex labels move the borders by fit
    // (on this 1,162-face quadruped a skin blend covers whole faces). Faces that follow their
    // corners score 0.956 against the truth's faces (each the label most of its corners hold),
    // the hierarchy's cut 0.745; every part stays one face-connected piece, and the faces and
    // vertices name the same parts, at the automatic count and at the bone count.
    let dir = tempfile::tempdir().unwrap();
    let (out, at) = (dir.path().join("run"), dir.path().join("at22"));
    let fixture = segment_fixture("quadruped", &out);
    let mesh = rigidseg::io::obj::read_mesh(&fixture.join("rest.obj")).unwrap();
    let truth: Vec<u32> = std::fs::read_to_string(fixture.join("gt_vertex_labels.txt"))
        .unwrap()
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    let face_truth: Vec<u32> = (0..mesh.face_count())
        .map(|f| {
            let corners = mesh.face(f);
            let held = |l: u32| corners.iter().filter(|&&v| truth[v as usize] == l).count();
            let most = corners
                .iter()
                .map(|&v| held(truth[v as usize]))
                .max()
                .unwrap();
            let tied = corners.iter().map(|&v| truth[v as usize]);
            tied.filter(|&l| held(l) == most).min().unwrap()
        })
        .collect();
    let as_u32 = |l: Vec<i64>| l.into_iter().map(|x| x as u32).collect::<Vec<u32>>();
    let faces = as_u32(common::read_labels(&out.join("face_labels.npy")));
    let cut = rigidseg::io::state::State::load_dir(&out)
        .unwrap()
        .segmentation
        .face_labels;
    let (written, by_cut) = (ari(&faces, &face_truth), ari(&cut, &face_truth));
    assert!(
        written > 0.93 && written > by_cut + 0.1,
        "written faces {written:.3}, the hierarchy's cut {by_cut:.3}"
    );
    let (level_faces, level_vertices) = common::relabel_segments(&out, 22, &at);
    let vertices = common::read_labels(&out.join("vertex_labels.npy"));
    for (faces, vertices) in [(faces, vertices), (as_u32(level_faces), level_vertices)] {
        assert!(face_connected(&mesh, &faces));
        let named = |l: &[u32]| {
            l.iter()
                .copied()
                .collect::<std::collections::BTreeSet<u32>>()
        };
        let vertex_set: Vec<u32> = vertices.iter().map(|&l| l as u32).collect();
        assert_eq!(named(&faces), named(&vertex_set));
    }
    assert!(
        ari(
            &as_u32(common::read_labels(&at.join("face_labels.npy"))),
            &face_truth
        ) > 0.9
    );
}

#[test]
fn a_level_with_a_sliver_without_vertices_is_written_with_one_segment_fewer_and_says_so() {
    // The Blender quadruped's level of 39 holds a blend sliver whose vertices all fit its
    // neighbours better: faces follow the vertex labels, so 38 segments are written.
    let dir = tempfile::tempdir().unwrap();
    let (out, at) = (dir.path().join("run"), dir.path().join("at39"));
    segment_fixture("quadruped", &out);
    let r = common::rigidseg(&[
        "relabel",
        out.to_str().unwrap(),
        "--segments",
        "39",
        "-o",
        at.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr),
    );
    assert!(
        stdout.contains("38 segments (the level with 39: "),
        "{stdout}"
    );
    assert!(
        stderr.contains(
            "rigidseg: note: the level with 39 segments is written with 38: one of its segments"
        ),
        "{stderr}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(at.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["segments"], 38);
    assert_eq!(report["relabel"]["segments"], 39);
    assert!(report["relabel"]["note"].is_string());
    let named = |file: &str| {
        common::read_labels(&at.join(file))
            .into_iter()
            .filter(|&l| l >= 0)
            .collect::<std::collections::BTreeSet<i64>>()
    };
    assert_eq!(named("face_labels.npy"), named("vertex_labels.npy"));
    assert_eq!(named("face_labels.npy").len(), 38);
}
