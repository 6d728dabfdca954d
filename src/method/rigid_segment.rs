//! The rigidity method end to end over plain arrays: pieces, their moments over the sampled
//! frames, the Ward merge, the automatic count, and the result as a [`Segmentation`] whose join
//! tree is the merge order (so the hierarchy, relabel and levels work on it unchanged).

use crate::mesh::Mesh;
use crate::method::frame_sample::FrameSample;
use crate::method::piece_sums::{face_shares, piece_sums};
use crate::method::pieces::capped_pieces;
use crate::method::rigid_merge::{agglomerate, heights, Join};
use crate::method::segmentation::Segmentation;
use crate::method::stopping::automatic_count;
use crate::method::topology::DualGraph;
use crate::method::tree::TreeArc;

/// What the rigidity method found besides the segmentation.
#[derive(Debug, Clone)]
pub struct RigidRun {
    pub segmentation: Segmentation,
    /// The merges after the pieces, in order.
    pub joins: Vec<Join>,
    pub pieces: usize,
    /// The merge cost (ΔE) the automatic count stops below.
    pub threshold: f64,
    pub rule: &'static str,
    pub frames_sampled: Vec<f64>,
}

/// Segments `mesh` by rigidity over `sample`; `dihedral` (the arcs' dihedral ranges) only shapes
/// the starting pieces of fine meshes.
pub fn rigid_segmentation(
    mesh: &Mesh,
    graph: &DualGraph,
    dihedral: &[f32],
    sample: &FrameSample,
    threads: usize,
) -> RigidRun {
    let faces = mesh.face_count();
    let arc_faces: Vec<[u32; 2]> = graph.arcs.iter().map(|a| a.faces).collect();
    let shares = face_shares(mesh);
    let pieces = capped_pieces(&shares, &arc_faces, dihedral);
    let mut sums = piece_sums(mesh, &pieces.of_face, pieces.count, sample, threads);
    let links: Vec<(u32, u32, u32)> = arc_faces
        .iter()
        .enumerate()
        .map(|(i, f)| {
            (
                pieces.of_face[f[0] as usize],
                pieces.of_face[f[1] as usize],
                i as u32,
            )
        })
        .collect();
    let joins = agglomerate(&mut sums, &links);
    let (ward_applied, threshold, rule) = automatic_count(&joins);
    let costs = pieces
        .joins
        .iter()
        .map(|_| 0.0)
        .chain(joins.iter().map(|j| j.cost));
    let tree: Vec<TreeArc> = pieces
        .joins
        .iter()
        .copied()
        .chain(joins.iter().map(|j| j.arc))
        .zip(heights(costs))
        .map(|(arc, weight)| TreeArc {
            arc,
            faces: arc_faces[arc as usize],
            weight,
        })
        .collect();
    let applied = pieces.joins.len() + ward_applied;
    let t1 = if applied == 0 {
        0.0
    } else {
        tree[applied - 1].weight as f64
    };
    let segmentation = Segmentation::from_tree(faces, graph.components, tree, t1, Some(0.0));
    RigidRun {
        segmentation,
        joins,
        pieces: pieces.count,
        threshold,
        rule,
        frames_sampled: sample.numbers.clone(),
    }
}
