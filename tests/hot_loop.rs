//! The accumulator's hot loop: every instruction-set path, batch size and thread count gives
//! bitwise the same extremes, and the triangle path agrees with the general per-face path.

mod common;

use common::*;
use rigidseg::method::accumulate::{Accumulator, ArcTable};
use rigidseg::method::topology::dual_graph;
use rigidseg::progress::ProgressMode;
use rigidseg::source::{FrameSelection, MemoryFrames};
use rigidseg::Mesh;

/// The creature plus one isolated triangle (in no arc), with frames where some faces collapse
/// to zero area: the rare paths of the kernel get exercised too.
fn fixture() -> (Mesh, Vec<Vec<f32>>, usize) {
    let anim = rigidseg::synth::Articulated::creature();
    let n = anim.mesh.vertex_count() as u32;
    let mut polys: Vec<Vec<u32>> = (0..anim.mesh.face_count())
        .map(|f| anim.mesh.face(f).to_vec())
        .collect();
    polys.push(vec![n, n + 1, n + 2]);
    let mut positions = anim.mesh.positions.clone();
    positions.extend([5.0, 0.0, 0.0, 6.0, 0.0, 0.0, 5.0, 1.0, 0.0]);
    let mesh = Mesh::from_polygons(positions, &polys).unwrap();
    let collapsed = anim.mesh.face(40)[0] as usize;
    let frames = (0..30)
        .map(|t| {
            let mut f = anim.frame(t);
            f.extend([5.0, 0.0, 0.0, 6.0, 0.0, 0.0, 5.0, 1.0, 0.0]);
            if t % 7 == 3 {
                // Move one vertex onto its neighbour: the faces around that edge lose their area.
                let other = anim.mesh.face(40)[1] as usize;
                let (a, b) = (3 * collapsed, 3 * other);
                let p = [f[b], f[b + 1], f[b + 2]];
                f[a..a + 3].copy_from_slice(&p);
            }
            if t == 11 {
                // The isolated triangle collapses to a line.
                let len = f.len();
                f[len - 2] = 0.0;
                f[len - 3] = 5.5;
            }
            f
        })
        .collect();
    (mesh, frames, polys.len() - 1)
}

fn bits(acc: &Accumulator) -> (Vec<u32>, Vec<u32>, Vec<bool>, u64) {
    (
        acc.min.iter().map(|x| x.to_bits()).collect(),
        acc.max.iter().map(|x| x.to_bits()).collect(),
        acc.degenerate.clone(),
        acc.frames,
    )
}

fn fold(table: &ArcTable, frames: &[Vec<f32>], batch: usize) -> Accumulator {
    let mut acc = Accumulator::new(table);
    for chunk in frames.chunks(batch) {
        let views: Vec<&[f32]> = chunk.iter().map(Vec::as_slice).collect();
        acc.add_frames(table, &views);
    }
    acc
}

#[test]
fn every_instruction_set_and_batch_size_gives_bitwise_the_same_extremes() {
    let (mesh, frames, isolated) = fixture();
    let graph = dual_graph(&mesh);
    let mut table = ArcTable::new(&mesh, &graph);
    assert!(
        table.triangle_path_mut().is_some(),
        "an all-triangle mesh takes the triangle path"
    );
    let best = fold(&table, &frames, 1);
    assert!(
        best.degenerate[isolated],
        "the isolated triangle collapsed in frame 11"
    );
    let collapsed = best.degenerate.iter().filter(|d| **d).count();
    assert!(
        collapsed >= 3,
        "faces around the collapsed edge are degenerate: {collapsed}"
    );
    assert!(
        best.min.iter().zip(&best.max).all(|(lo, hi)| lo <= hi),
        "every arc measured"
    );
    for batch in [2, 3, 4, 30] {
        assert_eq!(
            bits(&fold(&table, &frames, batch)),
            bits(&best),
            "batch {batch}"
        );
    }
    let mut avx2 = table.clone();
    if avx2.triangle_path_mut().unwrap().force_avx2() {
        assert_eq!(bits(&fold(&avx2, &frames, 4)), bits(&best), "AVX2");
    }
    table.triangle_path_mut().unwrap().force_scalar();
    for batch in [1, 4] {
        assert_eq!(
            bits(&fold(&table, &frames, batch)),
            bits(&best),
            "scalar, batch {batch}"
        );
    }
}

#[test]
fn streamed_extremes_are_bitwise_identical_for_any_thread_count() {
    let (mesh, frames, _) = fixture();
    let table = ArcTable::new(&mesh, &dual_graph(&mesh));
    let run = |threads: usize| {
        let source = MemoryFrames::new(frames.clone(), mesh.vertex_count()).unwrap();
        let (acc, report) = rigidseg::stream::accumulate(
            &table,
            Box::new(source),
            &FrameSelection::default(),
            threads,
            ProgressMode::Quiet,
        )
        .unwrap();
        assert_eq!(report.frames.len(), frames.len());
        bits(&acc)
    };
    let one = run(1);
    assert_eq!(
        one,
        bits(&fold(&table, &frames, 1)),
        "the stream folds every frame once"
    );
    for threads in [2, 3, 5] {
        assert_eq!(run(threads), one, "{threads} threads");
    }
}

#[test]
fn triangle_path_agrees_with_the_per_face_path() {
    let (mesh, frames, _) = fixture();
    let graph = dual_graph(&mesh);
    let fast = fold(&ArcTable::new(&mesh, &graph), &frames, 4);
    let general = fold(&ArcTable::without_triangle_path(&mesh, &graph), &frames, 4);
    assert_eq!(fast.degenerate, general.degenerate);
    let (a, b) = (fast.weights(0.0), general.weights(0.0));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "weights differ by up to {worst} rad");
    assert!(a.iter().any(|&w| w > 0.3), "the joints bend");
}

#[test]
fn labels_match_between_the_two_paths() {
    let anim = chain(4);
    let fr = frames(&anim, 16);
    let graph = dual_graph(&anim.mesh);
    let fast = fold(&ArcTable::new(&anim.mesh, &graph), &fr, 1);
    let general = fold(&ArcTable::without_triangle_path(&anim.mesh, &graph), &fr, 1);
    let labels = |acc: &Accumulator| {
        let weights = acc.weights(rigidseg::pipeline::DEFAULT_NOISE_FLOOR);
        let faces: Vec<[u32; 2]> = graph.arcs.iter().map(|a| a.faces).collect();
        let tree = rigidseg::method::tree::minimum_spanning_forest(
            anim.mesh.face_count(),
            &faces,
            &weights,
        );
        let t1 = rigidseg::method::segmentation::auto_t1(
            rigidseg::method::segmentation::T1Fit::Tree,
            &tree,
            &weights,
        );
        rigidseg::method::segmentation::Segmentation::from_tree(
            anim.mesh.face_count(),
            graph.components,
            tree,
            t1,
            None,
        )
        .face_labels
    };
    let (a, b) = (labels(&fast), labels(&general));
    assert!(same_partition(&a, &b));
    assert_eq!(a.iter().max(), Some(&3), "four links, four segments");
}
