//! The rigidity method end to end over plain arrays: pieces, their moments over the sampled
//! frames, the Ward merge, the automatic count, and the result as a [`Segmentation`] whose join
//! tree is the merge order (so the hierarchy, relabel and levels work on it unchanged).

use crate::mesh::Mesh;
use crate::method::coarser_levels::{coarser_joins, ring_followers};
use crate::method::finer_levels::inside_tree;
use crate::method::frame_sample::FrameSample;
use crate::method::ownership::{owned_and_touched, VertexPieces};
use crate::method::piece_sums::{piece_sums, rest_for_fit, PieceSums};
use crate::method::pieces::capped_pieces;
use crate::method::reassign::{fitted_labels_with, label_mesh};
use crate::method::refine::{connect_segments, dissolve_blends, settle_boundaries};
use crate::method::robust_labels::LabelSetup;

/// Rounds of boundary settling after the blend zones are split (it converges in 2–3).
const SETTLE_ROUNDS: usize = 3;
/// A base segment owning fewer than this share of the vertices its faces touch is thin: a
/// band a face or two wide whose vertices are mostly its neighbours' (the game bipeds' rings
/// between hip and thigh own 16 %, their links 28 % and more, a dense mesh's segments most).
const THIN_RING: f64 = 0.25;
use crate::method::rigid_merge::{agglomerate, heights, CostMemo, Join};
use crate::method::segmentation::Segmentation;
use crate::method::stopping::automatic_count;
use crate::method::topology::DualGraph;
use crate::method::tree::TreeArc;
use crate::method::unionfind::UnionFind;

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
    /// Vertex labels of the base segmentation, border vertices by fit
    /// ([`crate::method::reassign::fitted_vertex_labels`]).
    pub vertex_labels: Vec<i32>,
    /// The piece of every face, and the pieces' moments over the sample (every level of the
    /// hierarchy up to the piece count is a union of pieces).
    pub piece_of_face: Vec<u32>,
    pub piece_rows: PieceSums,
}

/// Segments `mesh` by rigidity over `sample`; `dihedral` (the arcs' dihedral ranges) only shapes
/// the starting pieces of fine meshes. `vertex_groups` (welded copies, by lowest member) makes
/// each group one vertex for the vertex labels, so an unwelded export gets the welded labels.
/// `bridges` link pieces that share no edge ([`crate::method::bridges`]), as extra arcs.
pub fn rigid_segmentation(
    mesh: &Mesh,
    graph: &DualGraph,
    dihedral: &[f32],
    bridges: &[[u32; 2]],
    sample: &FrameSample,
    vertex_groups: Option<&[u32]>,
    threads: usize,
) -> RigidRun {
    let faces = mesh.face_count();
    // Bridges are arcs past the graph's own.
    let arc_faces: Vec<[u32; 2]> = graph
        .arcs
        .iter()
        .map(|a| a.faces)
        .chain(bridges.iter().copied())
        .collect();
    let (rest, shares) = rest_for_fit(mesh, sample);
    let mesh: &Mesh = &rest;
    // A bridge bends as much as any arc can (2π), so pieces cross one only when nothing else
    // is left to join and both sides are small (a cracked export's triangles, a spike).
    let bends: Vec<f32> = dihedral
        .iter()
        .copied()
        .chain(bridges.iter().map(|_| std::f32::consts::TAU))
        .collect();
    let pieces = capped_pieces(&shares, &arc_faces, &bends);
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
    let pristine = sums.clone();
    // The first merge's costs, which the second merge meets again inside the parts.
    let mut memo = CostMemo::default();
    // What depends on the pieces or the mesh alone (the pieces around every vertex, for the
    // finer levels; the vertex labels' setup) on the side: the merge is mostly one thread.
    let fitted = label_mesh(mesh, vertex_groups);
    let ((around, setup), (first, _)) = crate::threads::beside(
        || {
            (
                VertexPieces::new(mesh, vertex_groups, &pieces.of_face),
                LabelSetup::new(&fitted, sample, 1),
            )
        },
        || agglomerate(&mut sums, &links, None, &mut memo, threads),
    );
    let (stop, _, _) = automatic_count(&first, sample.len());
    // The parts at the automatic count, blend zones split among their neighbours; then the
    // merge again, inside those parts first, so that they are a level of the hierarchy.
    let mut group = piece_groups(pieces.count, &first[..stop], &arc_faces, &pieces.of_face);
    let adjacency = piece_adjacency(pieces.count, &links);
    dissolve_blends(&pristine, &adjacency, &mut group);
    settle_boundaries(&pristine, &adjacency, &mut group, SETTLE_ROUNDS);
    connect_segments(&pristine, &adjacency, &mut group);
    // The second merge works in the first's rows, reset: memory already touched, where a
    // fresh copy of megabytes costs a page fault per 4 KB.
    sums.data.clone_from(&pristine.data);
    let piece_rows = pristine;
    let (mut joins, ward_applied) =
        agglomerate(&mut sums, &links, Some(&group), &mut memo, threads);
    joins.truncate(ward_applied);
    let mut inside = inside_tree(
        &joins,
        &piece_rows,
        (&arc_faces, &pieces.of_face),
        &around,
        threads,
    );
    inside.undo_blend_splits(&piece_rows, &adjacency);
    inside.split_clean_joints(&piece_rows, (&arc_faces, &pieces.of_face));
    // The base: the pieces and the inside joins but the rigid splits. Its vertices are labelled
    // while the finer levels are ordered (the merge above is mostly one thread).
    let mut uf = UnionFind::new(faces);
    for &arc in &pieces.joins {
        let [a, b] = arc_faces[arc as usize];
        uf.union(a, b);
    }
    let mut threshold = 0.0f64;
    for join in inside.base_joins() {
        let [a, b] = arc_faces[join.arc as usize];
        uf.union(a, b);
        threshold = threshold.max(join.cost);
    }
    let base_labels = uf.labels();
    // The base segments' moments: their pieces' rows added (pieces lie inside base segments;
    // were one not to, the vertex labels compute the moments afresh, and below the base such a
    // piece counts in its first face's segment).
    let (label_of_piece, nested) = piece_segments(&pieces.of_face, &base_labels, pieces.count);
    let base_rows = group_sums(&piece_rows, &label_of_piece);
    // The base's skin rings merge into the links they follow; the base takes the finer order's
    // next splits instead, so the count stays.
    let thin: Vec<bool> = owned_and_touched(mesh, vertex_groups, &base_labels, base_rows.count)
        .iter()
        .map(|&[owned, touched]| (owned as f64) < THIN_RING * touched as f64)
        .collect();
    let mut rings = ring_followers(&base_rows, &segment_links(&links, &label_of_piece), &thin);
    let rows = &piece_rows;
    let adjacency = &adjacency;
    // Without rings the base is the automatic level: its vertices are labelled while the finer
    // levels are ordered (the merge above is mostly one thread). With rings the level is known
    // only from the order; it is labelled below.
    let ((mut joins, rigid_splits), base_vertex_labels) = if rings.is_empty() {
        // The labels go on the side (`order` takes `inside`, so it runs here).
        let (labels, order) = crate::threads::beside(
            || {
                fitted_labels_with(
                    &setup,
                    sample,
                    &base_labels,
                    vertex_groups,
                    nested.then_some(&base_rows),
                    threads,
                )
            },
            move || inside.order(rows, adjacency, threads),
        );
        (order, Some(labels))
    } else {
        (inside.order(rows, adjacency, threads), None)
    };
    rings.truncate(joins.len());
    let base_count = base_rows.count;
    // The base's own inside joins (the levels above it undo them).
    let inside_applied = joins.len();
    debug_assert_eq!(inside_applied + rigid_splits, ward_applied);
    // Below the base, the base segments (the rings merged) merge afresh: followers first, then
    // Ward's (undoing the base's splits would give a split-off ring back to the neighbour the
    // first merge put it with).
    let (coarse_rows, coarse_of_piece) = if rings.is_empty() {
        (base_rows, label_of_piece)
    } else {
        let mut uf = UnionFind::new(base_rows.count);
        for j in &rings {
            let [a, b] = arc_faces[j.arc as usize];
            uf.union(base_labels[a as usize], base_labels[b as usize]);
        }
        let merged = uf.labels();
        let of_piece: Vec<u32> = label_of_piece.iter().map(|&l| merged[l as usize]).collect();
        (group_sums(&base_rows, &merged), of_piece)
    };
    joins.extend(coarser_joins(
        &coarse_rows,
        &segment_links(&links, &coarse_of_piece),
    ));
    let rule =
        "last doubling of merge costs; blend zones split; rigid bodies and hidden joints split; clean joints followed down";
    // The rings join like the pieces' own joins, before every other.
    let costs = pieces
        .joins
        .iter()
        .chain(rings.iter().map(|j| &j.arc))
        .map(|_| 0.0)
        .chain(joins.iter().map(|j| j.cost));
    let tree: Vec<TreeArc> = pieces
        .joins
        .iter()
        .copied()
        .chain(rings.iter().chain(&joins).map(|j| j.arc))
        .zip(heights(costs))
        .map(|(arc, weight)| TreeArc {
            arc,
            faces: arc_faces[arc as usize],
            weight,
        })
        .collect();
    let applied = pieces.joins.len() + inside_applied;
    let t1 = if applied == 0 {
        0.0
    } else {
        tree[applied - 1].weight as f64
    };
    let segmentation = Segmentation::from_tree(
        faces,
        linked_components(faces, &arc_faces),
        tree,
        t1,
        Some(0.0),
    );
    // With rings, the automatic level is the base with its rings merged and as many finer
    // splits made.
    let vertex_labels = base_vertex_labels.unwrap_or_else(|| {
        let labels = &segmentation.face_labels;
        let (of_piece, nested) = piece_segments(&pieces.of_face, labels, pieces.count);
        let sums = nested.then(|| group_sums(&piece_rows, &of_piece));
        fitted_labels_with(
            &setup,
            sample,
            labels,
            vertex_groups,
            sums.as_ref(),
            threads,
        )
    });
    debug_assert!(!rings.is_empty() || segmentation.face_labels == base_labels);
    debug_assert_eq!(
        segmentation
            .face_labels
            .iter()
            .max()
            .map_or(0, |&m| m as usize + 1),
        base_count
    );
    RigidRun {
        segmentation,
        vertex_labels,
        piece_of_face: pieces.of_face,
        piece_rows,
        joins,
        pieces: pieces.count,
        threshold,
        rule,
    }
}

/// Connected components of the faces over `arc_faces` (the dual graph's arcs and bridges).
fn linked_components(faces: usize, arc_faces: &[[u32; 2]]) -> usize {
    let mut uf = UnionFind::new(faces);
    arc_faces.iter().for_each(|&[a, b]| {
        uf.union(a, b);
    });
    uf.set_count()
}

/// The group of every piece after `joins`, numbered 0.. by lowest piece.
fn piece_groups(count: usize, joins: &[Join], arc_faces: &[[u32; 2]], of_face: &[u32]) -> Vec<u32> {
    let mut uf = UnionFind::new(count);
    for j in joins {
        let [a, b] = arc_faces[j.arc as usize];
        uf.union(of_face[a as usize], of_face[b as usize]);
    }
    uf.labels()
}

/// The segment of every piece under `labels` (its first face's), and whether every piece lies
/// inside one segment.
fn piece_segments(of_face: &[u32], labels: &[u32], pieces: usize) -> (Vec<u32>, bool) {
    let mut of_piece = vec![u32::MAX; pieces];
    let mut nested = true;
    for (f, &l) in labels.iter().enumerate() {
        let p = &mut of_piece[of_face[f] as usize];
        nested &= *p == u32::MAX || *p == l;
        if *p == u32::MAX {
            *p = l;
        }
    }
    (of_piece, nested)
}

/// The links between pieces as links between their segments (`of_piece`).
fn segment_links(links: &[(u32, u32, u32)], of_piece: &[u32]) -> Vec<(u32, u32, u32)> {
    links
        .iter()
        .map(|&(a, b, arc)| (of_piece[a as usize], of_piece[b as usize], arc))
        .collect()
}

/// How far the whole mesh is from moving as one rigid body: the RMS distance, as a fraction of
/// the rest diagonal, between its points and their best single rigid motion, over the sampled
/// frames (area-weighted, so independent of the triangulation).
pub fn misfit_as_one(rows: &PieceSums) -> f64 {
    if rows.frames == 0 || rows.count == 0 {
        return 0.0;
    }
    let whole = group_sums(rows, &vec![0; rows.count]);
    let weight = whole.row(0)[0];
    if weight <= 0.0 {
        return 0.0;
    }
    let e = crate::method::piece_sums::residual(whole.row(0), None, rows.frames);
    (e.max(0.0) / (weight * rows.frames as f64)).sqrt()
}

/// The rows of `sums` added by group (row `i` into row `group[i]`).
pub fn group_sums(sums: &PieceSums, group: &[u32]) -> PieceSums {
    let count = group.iter().max().map_or(0, |&m| m as usize + 1);
    let n = sums.row_len();
    let mut data = vec![0.0; count * n];
    for (i, &g) in group.iter().enumerate() {
        for (d, s) in data[g as usize * n..][..n].iter_mut().zip(sums.row(i)) {
            *d += s;
        }
    }
    PieceSums {
        count,
        frames: sums.frames,
        data,
    }
}

fn piece_adjacency(count: usize, links: &[(u32, u32, u32)]) -> Vec<Vec<u32>> {
    let mut adj = vec![Vec::new(); count];
    for &(a, b, _) in links {
        if a != b {
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
    }
    for l in &mut adj {
        l.sort_unstable();
        l.dedup();
    }
    adj
}
