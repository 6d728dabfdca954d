//! Vertex labels by fit, in the style of SSDR's initialisation (Le & Deng 2012, what Dem Bones
//! does): one rigid motion per segment and sampled frame, then every vertex on a segment border
//! takes the segment, among those of its own faces, whose motions best explain its trajectory.
//! A majority vote of the incident faces puts a whole ring of joint vertices on one side; the
//! fit splits the ring where the skin follows one bone more than the other (the argmax of the
//! blend). Face labels, hence face-connected segments and the hierarchy, are left as they are.

use crate::mesh::Mesh;
use crate::method::frame_sample::FrameSample;
use crate::method::labels::vertex_labels;
use crate::method::piece_sums::{frame_box, piece_sums, point, used_vertices, PieceSums};
use crate::method::refine::frame_sums;
use crate::method::rigid::RigidFit;
use crate::method::robust_labels::{robust_vertex_labels_with, LabelSetup};
use std::borrow::Cow;

/// The vertex labels of any labelling of the faces (a hierarchy level, by `relabel` and `eval`
/// from the state's sample as much as by `segment`): [`fitted_vertex_labels`], then
/// [`robust_vertex_labels`]. `vertex_groups` (welded copies, by
/// lowest member) makes each group one vertex fitted on every face around it, so an unwelded
/// export gets the welded labels. `mesh` is the rest pose fitted against
/// ([`crate::method::piece_sums::rest_for_fit`]).
pub fn fitted_labels_at(
    mesh: &Mesh,
    sample: &FrameSample,
    face_labels: &[u32],
    vertex_groups: Option<&[u32]>,
    segment_sums: Option<&PieceSums>,
    threads: usize,
) -> Vec<i32> {
    let fitted = label_mesh(mesh, vertex_groups);
    let setup = LabelSetup::new(&fitted, sample, threads);
    fitted_labels_with(
        &setup,
        sample,
        face_labels,
        vertex_groups,
        segment_sums,
        threads,
    )
}

/// The mesh vertex labels are fitted on: `mesh`, or with `vertex_groups` every group one vertex
/// (its lowest member).
pub fn label_mesh<'a>(mesh: &'a Mesh, vertex_groups: Option<&[u32]>) -> Cow<'a, Mesh> {
    match vertex_groups {
        None => Cow::Borrowed(mesh),
        Some(groups) => Cow::Owned(Mesh {
            face_vertices: mesh
                .face_vertices
                .iter()
                .map(|&v| groups[v as usize])
                .collect(),
            ..mesh.clone()
        }),
    }
}

/// [`fitted_labels_at`] with the setup of the [`label_mesh`] found beforehand.
pub fn fitted_labels_with(
    setup: &LabelSetup,
    sample: &FrameSample,
    face_labels: &[u32],
    vertex_groups: Option<&[u32]>,
    segment_sums: Option<&PieceSums>,
    threads: usize,
) -> Vec<i32> {
    // With groups the segments' moments come from the welded corners (copies may differ in
    // the last bits), so the caller's sums are not used.
    let sums = segment_sums.filter(|_| vertex_groups.is_none());
    let labels = fitted_vertex_labels(setup.mesh(), sample, face_labels, sums, threads);
    let labels = robust_vertex_labels_with(setup, labels, threads);
    match vertex_groups {
        None => labels,
        Some(groups) => groups.iter().map(|&g| labels[g as usize]).collect(),
    }
}

/// The label of every vertex (−1 for a vertex on no face): inside a segment its label, on a
/// border the incident segment with the smallest Σ over sampled frames of |R p + t − q|² (ties
/// and a sample without frames keep the majority of its faces). `segment_sums`: the segments'
/// moments over `sample` when the caller has them (else they are computed on `threads`).
pub fn fitted_vertex_labels(
    mesh: &Mesh,
    sample: &FrameSample,
    face_labels: &[u32],
    segment_sums: Option<&PieceSums>,
    threads: usize,
) -> Vec<i32> {
    let vertices = mesh.vertex_count();
    let mut labels = vertex_labels(
        &mesh.face_starts,
        &mesh.face_vertices,
        vertices,
        face_labels,
    );
    let frames = sample.len();
    if frames == 0 {
        return labels;
    }
    // The segments of each border vertex: (vertex, label) corners, sorted and deduplicated.
    // Border vertices are found first, so only their corners are sorted.
    let mut first = vec![u32::MAX; vertices];
    let mut on_border = vec![false; vertices];
    for (f, w) in mesh.face_starts.windows(2).enumerate() {
        for &v in &mesh.face_vertices[w[0] as usize..w[1] as usize] {
            let seen = &mut first[v as usize];
            if *seen == u32::MAX {
                *seen = face_labels[f];
            } else if *seen != face_labels[f] {
                on_border[v as usize] = true;
            }
        }
    }
    let mut corners: Vec<(u32, u32)> = Vec::new();
    for (f, w) in mesh.face_starts.windows(2).enumerate() {
        for &v in &mesh.face_vertices[w[0] as usize..w[1] as usize] {
            if on_border[v as usize] {
                corners.push((v, face_labels[f]));
            }
        }
    }
    corners.sort_unstable();
    corners.dedup();
    let border: Vec<(u32, u32)> = corners
        .chunk_by(|a, b| a.0 == b.0)
        .filter(|run| run.len() > 1)
        .flatten()
        .copied()
        .collect();
    if border.is_empty() {
        return labels;
    }
    let count = face_labels.iter().max().map_or(0, |&m| m as usize + 1);
    let owned;
    let sums = match segment_sums {
        Some(s) if s.count == count && s.frames == frames => s,
        _ => {
            owned = piece_sums(mesh, face_labels, count, sample, threads);
            &owned
        }
    };
    let fits: Vec<Vec<RigidFit>> = (0..count)
        .map(|s| {
            (0..frames)
                .map(|k| frame_sums(sums.row(s), k).fit())
                .collect()
        })
        .collect();
    // The same coordinates as the moments: rest and frames centred on their boxes, rest scale.
    let used = used_vertices(mesh);
    let (rc, rs) = frame_box(&mesh.positions, used.as_deref());
    // Each frame's misfits on the threads, summed in frame order (the bits do not depend on them).
    let per_frame: Vec<Vec<f64>> = crate::method::piece_sums::parallel_map(frames, threads, |k| {
        let q = &sample.positions[k];
        let (qc, _) = frame_box(q, used.as_deref());
        border
            .iter()
            .map(|&(v, s)| {
                let p = point(&mesh.positions, v, rc, rs);
                (fits[s as usize][k].apply(p) - point(q, v, qc, rs)).length_squared()
            })
            .collect()
    });
    let mut cost = vec![0.0f64; border.len()];
    for frame in &per_frame {
        for (c, x) in cost.iter_mut().zip(frame) {
            *c += x;
        }
    }
    let mut start = 0;
    for run in border.chunk_by(|a, b| a.0 == b.0) {
        let costs = &cost[start..start + run.len()];
        start += run.len();
        let v = run[0].0 as usize;
        let min = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let majority = run.iter().zip(costs).find(|(c, _)| c.1 as i32 == labels[v]);
        if majority.is_some_and(|(_, &m)| m <= min) {
            continue;
        }
        if let Some((c, _)) = run.iter().zip(costs).find(|(_, &x)| x <= min) {
            labels[v] = c.1 as i32;
        }
    }
    labels
}
