//! Welding for topology: meshes split along seams segment like the welded mesh; seams that open
//! over time stay cut; farm partials stay exact; the warnings fire on degenerate results.

mod common;

use common::{chain, frames, rigidseg, same_partition, segment_frames};
use rigidseg::farm::mapreduce::{self, ReduceOptions};
use rigidseg::pipeline::{self, SegmentOptions};
use rigidseg::progress::ProgressMode;
use rigidseg::source::MemoryFrames;
use rigidseg::Mesh;

/// Every face takes its own copies of its corners, numbered face by face (as a glTF imported
/// with default options gives): no two faces share a vertex. Returns the mesh and, per new
/// vertex, the original it copies.
fn unweld_all(mesh: &Mesh) -> (Mesh, Vec<u32>) {
    let origin: Vec<u32> = mesh.face_vertices.clone();
    let positions = copy_frame(&mesh.positions, &origin);
    let unwelded = Mesh {
        positions,
        face_starts: mesh.face_starts.clone(),
        face_vertices: (0..origin.len() as u32).collect(),
    };
    (unwelded, origin)
}

/// Faces where `split` holds take their own copies of their corners (a UV seam or hard edges
/// around them); the others keep the original vertices, copies come after them.
fn unweld_some(mesh: &Mesh, split: impl Fn(usize) -> bool) -> (Mesh, Vec<u32>) {
    let mut origin: Vec<u32> = (0..mesh.vertex_count() as u32).collect();
    let mut face_vertices = mesh.face_vertices.clone();
    for f in 0..mesh.face_count() {
        if split(f) {
            let corners = mesh.face_starts[f] as usize..mesh.face_starts[f + 1] as usize;
            for (slot, &v) in face_vertices[corners.clone()]
                .iter_mut()
                .zip(&mesh.face_vertices[corners])
            {
                origin.push(v);
                *slot = origin.len() as u32 - 1;
            }
        }
    }
    let mesh = Mesh {
        positions: copy_frame(&mesh.positions, &origin),
        face_starts: mesh.face_starts.clone(),
        face_vertices,
    };
    (mesh, origin)
}

fn copy_frame(frame: &[f32], origin: &[u32]) -> Vec<f32> {
    origin
        .iter()
        .flat_map(|&o| frame[3 * o as usize..3 * o as usize + 3].to_vec())
        .collect()
}

fn face_labels_of(run: &pipeline::SegmentRun) -> Vec<u32> {
    run.segmentation.face_labels.clone()
}

#[test]
fn a_fully_unwelded_chain_gives_the_welded_labels() {
    let anim = chain(4);
    let fr = frames(&anim, 16);
    let welded = segment_frames(&anim.mesh, fr.clone(), &SegmentOptions::default());
    let (mesh, origin) = unweld_all(&anim.mesh);
    let split: Vec<Vec<f32>> = fr.iter().map(|f| copy_frame(f, &origin)).collect();
    let run = segment_frames(&mesh, split.clone(), &SegmentOptions::default());
    assert_eq!(run.arc_count, welded.arc_count, "every arc across a seam");
    assert_eq!(
        run.weld.welded_vertices,
        mesh.vertex_count() - anim.mesh.vertex_count()
    );
    assert_eq!(run.weld.apart_pairs.len(), 0);
    assert!(
        same_partition(&face_labels_of(&run), &face_labels_of(&welded)),
        "face labels differ: {} vs {} segments",
        run.segmentation.d2,
        welded.segmentation.d2
    );
    assert_eq!(
        run.segmentation.t1.to_bits(),
        welded.segmentation.t1.to_bits()
    );
    // Every copy carries its welded vertex's label (under the bijection of face labels).
    let mut to_run = vec![u32::MAX; welded.segmentation.d2];
    for (f, &l) in welded.segmentation.face_labels.iter().enumerate() {
        to_run[l as usize] = run.segmentation.face_labels[f];
    }
    for (v, &o) in origin.iter().enumerate() {
        let w = welded.vertex_labels[o as usize];
        assert_eq!(
            run.vertex_labels[v], to_run[w as usize] as i32,
            "vertex {v}"
        );
    }
    assert!(run.warnings.is_empty(), "{:?}", run.warnings);

    // Without welding: no arcs, a segment per face, and a warning saying why.
    let off = SegmentOptions {
        weld: false,
        ..Default::default()
    };
    let raw = segment_frames(&mesh, split, &off);
    assert_eq!(raw.arc_count, 0);
    assert_eq!(raw.segmentation.d2, mesh.face_count());
    assert!(raw.warnings[0].contains("no arcs"), "{:?}", raw.warnings);
    assert_eq!(raw.report()["warnings"][0], raw.warnings[0].as_str());
}

#[test]
fn a_seam_split_chain_gives_the_same_labels_bit_for_bit() {
    // Copies numbered after the originals: the welded arcs come in the same order, so the run
    // is the welded one exactly (seam arcs use each face's own corners, which coincide).
    let anim = chain(3);
    let fr = frames(&anim, 12);
    let welded = segment_frames(&anim.mesh, fr.clone(), &SegmentOptions::default());
    let (mesh, origin) = unweld_some(&anim.mesh, |f| f % 5 == 0 || f % 7 == 3);
    let split: Vec<Vec<f32>> = fr.iter().map(|f| copy_frame(f, &origin)).collect();
    let run = segment_frames(&mesh, split, &SegmentOptions::default());
    assert!(run.weld.seam_arcs > 0);
    assert_eq!(
        run.segmentation.face_labels,
        welded.segmentation.face_labels
    );
    let bits = |w: &[f32]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&run.weights), bits(&welded.weights));
    for (v, &o) in origin.iter().enumerate() {
        assert_eq!(
            run.vertex_labels[v], welded.vertex_labels[o as usize],
            "vertex {v}"
        );
    }
    // On the welded mesh itself welding finds nothing.
    assert_eq!(welded.weld.welded_vertices, 0);
    assert_eq!(welded.weld.seam_arcs, 0);
}

/// The chain with each link a separate piece, shrunk by 1 % about its centre in every frame
/// (a robot's rigid meshes): its joints are gaps the bridges cross. Returns the mesh and frames.
fn separate_links(links: usize, count: usize) -> (Mesh, Vec<Vec<f32>>) {
    let anim = chain(links);
    let mut copy_of = std::collections::HashMap::new();
    let (mut origin, mut part) = (Vec::new(), Vec::new());
    let mut face_vertices = Vec::new();
    for f in 0..anim.mesh.face_count() {
        let p = anim.face_part[f];
        for &v in anim.mesh.face(f) {
            face_vertices.push(*copy_of.entry((v, p)).or_insert_with(|| {
                origin.push(v);
                part.push(p as usize);
                origin.len() as u32 - 1
            }));
        }
    }
    let shrink = |frame: &[f32]| {
        let points = copy_frame(frame, &origin);
        let mut centre = vec![[0.0f64; 4]; links];
        for (c, &p) in part.iter().enumerate() {
            for k in 0..3 {
                centre[p][k] += points[3 * c + k] as f64;
            }
            centre[p][3] += 1.0;
        }
        (0..points.len())
            .map(|i| {
                let (c, k) = (i / 3, i % 3);
                let m = centre[part[c]][k] / centre[part[c]][3];
                (m + 0.99 * (points[i] as f64 - m)) as f32
            })
            .collect::<Vec<f32>>()
    };
    let mesh = Mesh {
        positions: shrink(&anim.mesh.positions),
        face_starts: anim.mesh.face_starts.clone(),
        face_vertices,
    };
    let frames = frames(&anim, count).iter().map(|f| shrink(f)).collect();
    (mesh, frames)
}

#[test]
fn an_unwelded_export_of_separate_pieces_links_them_as_the_welded_mesh() {
    // Seam copies (every fifth face's corners its own, as a glTF's UV seams) used to link their
    // own faces across the gaps too, so the pieces and then the parts came out otherwise than
    // on the welded mesh.
    let (pieces, fr) = separate_links(4, 12);
    let welded = segment_frames(&pieces, fr.clone(), &SegmentOptions::default());
    let (mesh, origin) = unweld_some(&pieces, |f| f % 5 == 0);
    let split: Vec<Vec<f32>> = fr.iter().map(|f| copy_frame(f, &origin)).collect();
    let run = segment_frames(&mesh, split, &SegmentOptions::default());
    let (w, r) = (welded.rigid.as_ref().unwrap(), run.rigid.as_ref().unwrap());
    assert!(
        w.separate_pieces == 4 && w.bridges > 0,
        "{} {}",
        w.separate_pieces,
        w.bridges
    );
    assert_eq!(
        (r.separate_pieces, r.bridges),
        (w.separate_pieces, w.bridges)
    );
    assert_eq!(r.pieces, w.pieces);
    assert_eq!(
        run.segmentation.face_labels,
        welded.segmentation.face_labels
    );
}

/// Frames of a fully unwelded chain where, from frame `open_at` on, the copies on the faces of
/// the last link move by `gap` along x: the seam around that link opens.
fn opening_seam(open_at: usize, gap: f32) -> (Mesh, Vec<Vec<f32>>, Vec<bool>) {
    let anim = chain(3);
    let (mesh, origin) = unweld_all(&anim.mesh);
    let last = anim.part_count() as u32 - 1;
    let moving: Vec<bool> = (0..mesh.vertex_count())
        .map(|v| anim.face_part[v / 3] == last) // three copies per face, face by face
        .collect();
    let fr = (0..12)
        .map(|t| {
            let mut f = copy_frame(&anim.frame(t), &origin);
            if t >= open_at {
                for v in 0..mesh.vertex_count() {
                    if moving[v] {
                        f[3 * v] += gap;
                    }
                }
            }
            f
        })
        .collect();
    let faces = (0..mesh.face_count())
        .map(|f| anim.face_part[f] == last)
        .collect();
    (mesh, fr, faces)
}

#[test]
fn a_seam_that_opens_over_time_stays_cut() {
    let (mesh, fr, last_link) = opening_seam(6, 0.05);
    let run = segment_frames(&mesh, fr.clone(), &SegmentOptions::default());
    assert!(!run.weld.apart_pairs.is_empty());
    assert!(run.weld.arcs_cut > 0);
    assert_eq!(
        run.segmentation.components, 2,
        "the opened seam splits the mesh"
    );
    let labels = run.face_labels();
    for (f, &l) in labels.iter().enumerate() {
        for (g, &m) in labels.iter().enumerate() {
            if l == m {
                assert_eq!(
                    last_link[f], last_link[g],
                    "faces {f} and {g} share a segment across the opened seam"
                );
            }
        }
    }
    let report = run.report();
    assert_eq!(report["weld"]["pairs_apart"], run.weld.apart_pairs.len());
    // The copies across the opened seam do not share labels: every vertex copy on the last
    // link takes a label of the last link.
    let last_labels: Vec<i32> = (0..labels.len())
        .filter(|&f| last_link[f])
        .map(|f| labels[f] as i32)
        .collect();
    for v in 0..mesh.vertex_count() {
        let on_last = last_link[v / 3]; // three copies per face, face by face
        assert_eq!(
            last_labels.contains(&run.vertex_labels[v]),
            on_last,
            "vertex {v}"
        );
    }
    // Copies apart by less than the tolerance (1e-6 × the diagonal, about 3e-6 here) are float
    // noise: still welded, and the seam arcs, now from each face's own copies, barely change.
    let (_, closed, _) = opening_seam(0, 0.0);
    let exact = segment_frames(&mesh, closed, &SegmentOptions::default());
    // Each copy nudged its own way (a rigid shift would not change any dihedral angle).
    let (_, mut fr, _) = opening_seam(0, 0.0);
    for f in &mut fr {
        for (i, x) in f.iter_mut().enumerate() {
            *x += 1e-6 * ((i * 7 % 5) as f32 - 2.0) / 2.0;
        }
    }
    let run = segment_frames(&mesh, fr, &SegmentOptions::default());
    assert_eq!(run.weld.apart_pairs.len(), 0);
    assert_eq!(run.segmentation.components, 1);
    let moved = run
        .weights
        .iter()
        .zip(&exact.weights)
        .filter(|(a, b)| a != b)
        .count();
    assert!(moved > 0, "the copies' own corners are used");
    let worst = run
        .weights
        .iter()
        .zip(&exact.weights)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn farm_partials_carry_the_opened_pairs_exactly() {
    let (mesh, fr, _) = opening_seam(9, 0.05);
    let whole = segment_frames(&mesh, fr.clone(), &SegmentOptions::default());
    let prepared = pipeline::prepare(&mesh);
    let dir = tempfile::tempdir().unwrap();
    // Chunks 1-4, 5-8 (seam closed) and 9-12 (open): only the last partial sees it apart.
    for (i, (a, b)) in [(1, 4), (5, 8), (9, 12)].into_iter().enumerate() {
        let source = MemoryFrames::new(fr.clone(), mesh.vertex_count()).unwrap();
        let p = mapreduce::map_source(
            &mesh,
            &prepared,
            Box::new(source),
            0,
            Some((a as f64, b as f64)),
            1,
            ProgressMode::Quiet,
        )
        .unwrap();
        assert_eq!(p.apart.iter().any(|&x| x), i == 2, "chunk {a}-{b}");
        let bytes = p.to_bytes();
        assert_eq!(
            rigidseg::io::partial::Partial::from_bytes(&bytes).unwrap(),
            p
        );
        p.write(&dir.path().join(format!("c{i}.rsp"))).unwrap();
    }
    let opts = ReduceOptions {
        segment: SegmentOptions::default(),
        expected: Some((1.0, 12.0)),
        allow_gaps: false,
    };
    let reduced = mapreduce::reduce(&mesh, &prepared, &[dir.path().to_path_buf()], &opts)
        .unwrap()
        .run;
    assert_eq!(
        reduced.segmentation.face_labels,
        whole.segmentation.face_labels
    );
    assert_eq!(reduced.vertex_labels, whole.vertex_labels);
    assert_eq!(reduced.weld, whole.weld);
    // A partial mapped without welding does not fit a welding reduce.
    let unwelded = pipeline::prepare_with(&mesh, false);
    let source = MemoryFrames::new(fr, mesh.vertex_count()).unwrap();
    let p = mapreduce::map_source(
        &mesh,
        &unwelded,
        Box::new(source),
        0,
        None,
        1,
        ProgressMode::Quiet,
    )
    .unwrap();
    let other = tempfile::tempdir().unwrap();
    p.write(&other.path().join("all.rsp")).unwrap();
    let err = mapreduce::reduce(&mesh, &prepared, &[other.path().to_path_buf()], &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("--no-weld"), "{err}");
}

/// The committed fixture: a skinned tube written by Blender 4.5 with a UV seam split into
/// separate vertices (see tests/data/blender_tube/make_tube.py).
fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/blender_tube")
        .join(name)
}

fn poses() -> Vec<String> {
    let mut p: Vec<String> = std::fs::read_dir(fixture(""))
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "obj").then(|| p.display().to_string())
        })
        .collect();
    p.sort();
    p
}

/// Welds an OBJ by exact coordinate text (the first copy wins); returns the text and, per
/// original vertex, its welded index.
fn weld_obj_text(text: &str, map: Option<&[usize]>) -> (String, Vec<usize>) {
    let mut keys: Vec<String> = Vec::new();
    let mut index: Vec<usize> = Vec::new();
    let mut vs: Vec<&str> = Vec::new();
    for l in text.lines().filter(|l| l.starts_with("v ")) {
        vs.push(l);
    }
    let map = match map {
        Some(m) => m.to_vec(),
        None => {
            for l in &vs {
                let k = l.to_string();
                match keys.iter().position(|x| *x == k) {
                    Some(i) => index.push(i),
                    None => {
                        keys.push(k);
                        index.push(keys.len() - 1);
                    }
                }
            }
            index
        }
    };
    let n = map.iter().max().map_or(0, |m| m + 1);
    let mut first = vec![usize::MAX; n];
    for (v, &w) in map.iter().enumerate().rev() {
        first[w] = v;
    }
    let mut out = String::new();
    for &v in &first {
        out.push_str(vs[v]);
        out.push('\n');
    }
    for l in text.lines().filter(|l| l.starts_with("f ")) {
        out.push('f');
        for c in l.split_whitespace().skip(1) {
            let v: usize = c.split('/').next().unwrap().parse().unwrap();
            out.push_str(&format!(" {}", map[v - 1] + 1));
        }
        out.push('\n');
    }
    (out, map)
}

#[test]
fn blender_tube_split_along_its_uv_seams_segments_as_the_welded_tube() {
    let poses = poses();
    assert_eq!(poses.len(), 4, "fixture poses: {poses:?}");
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &str, inputs: &[String], extra: &[&str]| {
        let out = dir.path().join(out);
        let mut args = vec!["segment", "-o", out.to_str().unwrap(), "-q"];
        args.extend(inputs.iter().map(String::as_str));
        args.extend_from_slice(extra);
        let r = rigidseg(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        let faces = common::read_labels(&out.join("face_labels.npy"));
        let vertices = common::read_labels(&out.join("vertex_labels.npy"));
        (report, faces, vertices)
    };
    let (split, split_faces, split_vertices) = run("split", &poses, &[]);
    // Blender split a line along the tube and a ring at each joint: 24 copies.
    assert_eq!(split["vertices"], 84);
    assert_eq!(split["weld"]["welded_vertices"], 24);
    assert_eq!(split["weld"]["pairs_apart"], 0);
    assert_eq!(split["components"], 1, "{split}");

    // The same poses welded by position give the same labels.
    let mut map = None;
    let welded_poses: Vec<String> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let text = std::fs::read_to_string(p).unwrap();
            let (out, m) = weld_obj_text(&text, map.as_deref());
            map.get_or_insert(m);
            let path = dir.path().join(format!("welded{i}.obj"));
            std::fs::write(&path, out).unwrap();
            path.display().to_string()
        })
        .collect();
    let map = map.unwrap();
    let (welded, welded_faces, welded_vertices) = run("welded", &welded_poses, &[]);
    assert_eq!(welded["vertices"], 60);
    assert_eq!(welded["arcs"], split["arcs"]);
    assert_eq!(welded["weld"]["welded_vertices"], 0);
    assert_eq!(split_faces, welded_faces);
    assert_eq!(split["t1"], welded["t1"]);
    for (v, &w) in map.iter().enumerate() {
        assert_eq!(split_vertices[v], welded_vertices[w], "vertex {v}");
    }

    // Another level from the state: the copies still share labels, as the welded tube's do.
    let level = |out: &str, src: &str| {
        common::relabel_segments(&dir.path().join(src), 3, &dir.path().join(out))
    };
    let (sf, sv) = level("split3", "split");
    let (wf, wv) = level("welded3", "welded");
    assert_eq!(sf, wf);
    for (v, &w) in map.iter().enumerate() {
        assert_eq!(sv[v], wv[w], "vertex {v} at 3 segments");
    }

    // Unwelded, the seams cut the tube into its three UV islands.
    let (raw, _, _) = run("raw", &poses, &["--no-weld"]);
    assert_eq!(raw["components"], 3);
    assert_eq!(raw["weld"]["enabled"], false);
}

#[test]
fn a_degenerate_result_warns_on_stderr_and_in_the_report() {
    let anim = chain(3);
    let dir = tempfile::tempdir().unwrap();
    let (mesh, origin) = unweld_all(&anim.mesh);
    let paths: Vec<String> = (0..4)
        .map(|t| {
            let f = copy_frame(&anim.frame(t * 3), &origin);
            let mut text = String::new();
            for p in f.chunks(3) {
                text.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
            }
            for tri in mesh.face_vertices.chunks(3) {
                text.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
            }
            let p = dir.path().join(format!("p{t}.obj"));
            std::fs::write(&p, text).unwrap();
            p.display().to_string()
        })
        .collect();
    let out = dir.path().join("out");
    let mut args = vec!["segment", "-o", out.to_str().unwrap(), "-q", "--no-weld"];
    args.extend(paths.iter().map(String::as_str));
    let r = rigidseg(&args);
    assert!(r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("rigidseg: warning:") && err.contains("no arcs"),
        "{err}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(report["warnings"][0]
        .as_str()
        .unwrap()
        .contains("--no-weld"));
}
