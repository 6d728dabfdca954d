//! The rigidity method (the default): skinned characters with known parts, low and high poly,
//! limbs of very different sizes; resolution independence; determinism.

mod common;

use rigidseg::pipeline::SegmentOptions;
use rigidseg::synth::Articulated;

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
    // two links are a tenth of the body's length; merging them is the one mistake allowed.
    for (detail, min_ari) in [(4, 0.7), (24, 0.9), (48, 0.9)] {
        let anim = character(detail);
        let (labels, count) = vertex_labels(&anim, 16);
        let score = ari(&labels, &anim.vertex_part);
        let parts = anim.part_count();
        assert!(
            score > min_ari && count.abs_diff(parts) <= 1,
            "detail {detail}: ARI {score:.3} with {count} segments for {parts} parts ({} faces)",
            anim.mesh.face_count()
        );
    }
}

#[test]
fn the_count_and_the_parts_do_not_depend_on_resolution() {
    // 1,056 and 15,264 faces of the same shape.
    let (coarse, fine) = (character(12), character(48));
    let (a, na) = vertex_labels(&coarse, 16);
    let (b, nb) = vertex_labels(&fine, 16);
    assert_eq!(
        na,
        nb,
        "{} vs {} faces",
        coarse.mesh.face_count(),
        fine.mesh.face_count()
    );
    let (sa, sb) = (ari(&a, &coarse.vertex_part), ari(&b, &fine.vertex_part));
    assert!((sa - sb).abs() < 0.06 && sa > 0.9, "ARI {sa:.3} vs {sb:.3}");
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
