//! The whole `segment` job as library calls: mesh + frame source → labels, report and state.

use crate::error::{Error, Result};
use crate::io::state::StoredPieces;
use crate::mesh::Mesh;
use crate::method::accumulate::{Accumulator, ArcTable};
use crate::method::bridges::bridge_arcs;
use crate::method::face_labels::{faces_following_vertices, EdgeLinks};
use crate::method::float_scale::{diagonal_of, measured_vertices};
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::reassign::label_mesh;
use crate::method::rigid_segment::{misfit_as_one, rigid_segmentation};
use crate::method::segmentation::{auto_t1, Segmentation, T1Fit};
use crate::method::topology::{dual_graph_welded, DualGraph};
use crate::method::tree::{minimum_spanning_forest, TreeArc};
use crate::method::unionfind::UnionFind;
use crate::method::weld::{self, Weld};
use crate::method::Method;
use crate::progress::ProgressMode;
use crate::source::{FrameSelection, FrameSource};
use crate::stream::{self, StreamReport};
use std::time::Instant;

mod run;
mod warnings;

pub use run::{
    add_labels, frame_list, write_labels, RigidFacts, SegmentRun, WeldReport, WrittenLevel,
};
use warnings::{barely_moves_warning, degenerate_warnings};

/// Weights below this many radians (about 0.006°) are float noise on a rigid part, not motion.
pub const DEFAULT_NOISE_FLOOR: f32 = 1e-4;

#[derive(Debug, Clone)]
pub struct SegmentOptions {
    pub method: Method,
    pub t1: Option<f64>,
    pub t2: Option<f64>,
    pub t1_fit: T1Fit,
    pub noise_floor: f32,
    pub threads: usize,
    pub selection: FrameSelection,
    pub progress: ProgressMode,
    /// Weld coincident vertices for topology (default; `--no-weld` turns it off).
    pub weld: bool,
    /// Segment a single pose instead of refusing it (`--allow-one-pose`).
    pub allow_one_pose: bool,
    /// Write the hierarchy's level with this many segments, not the automatic one
    /// (`--segments N`).
    pub segments: Option<usize>,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        SegmentOptions {
            method: Method::default(),
            t1: None,
            t2: None,
            t1_fit: T1Fit::Tree,
            noise_floor: DEFAULT_NOISE_FLOOR,
            threads: default_threads(),
            selection: FrameSelection::default(),
            progress: ProgressMode::Quiet,
            weld: true,
            allow_one_pose: false,
            segments: None,
        }
    }
}

impl SegmentOptions {
    /// The defaults with the paper's method.
    pub fn paper() -> SegmentOptions {
        SegmentOptions {
            method: Method::Paper,
            ..Default::default()
        }
    }
}

/// Accumulator threads at most: each holds a copy of the per-arc extremes.
pub const MAX_THREADS: usize = 1024;

pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(MAX_THREADS)
}

/// Checks a `--threads` value: 1 ..= [`MAX_THREADS`].
pub fn check_threads(threads: usize) -> Result<()> {
    match threads {
        0 => Err(Error::msg("--threads 0: need at least one thread")),
        t if t > MAX_THREADS => Err(Error::msg(format!(
            "--threads {t}: at most {MAX_THREADS} (labels do not depend on it)"
        ))),
        _ => Ok(()),
    }
}

/// `groups` as the state keeps them: empty when every vertex is its own group.
fn stored_groups(groups: Vec<u32>) -> Vec<u32> {
    if groups.iter().enumerate().all(|(v, &g)| g as usize == v) {
        Vec::new()
    } else {
        groups
    }
}

/// The prepared mesh: the (welded) dual graph every method gets, and the packed arc table the
/// accumulator reads.
pub struct Prepared {
    pub graph: DualGraph,
    pub table: ArcTable,
    pub welded: bool,
    /// The rest pose's bounding-box diagonal over its median polygon side (0 when unknown).
    pub extent_in_sides: f64,
    /// Vertices far from the rest, which the boxes that scale the steps leave out
    /// ([`measured_vertices`]).
    pub far_vertices: usize,
    pub seconds: f64,
}

/// [`prepare_with`] welding (the default).
pub fn prepare(mesh: &Mesh) -> Prepared {
    prepare_with(mesh, true)
}

/// Welds coincident rest-pose vertices (unless `weld` is false), then builds the dual graph on
/// the welded vertices and the arc table on the original ones.
pub fn prepare_with(mesh: &Mesh, weld: bool) -> Prepared {
    let start = Instant::now();
    let median = weld::median_side(&mesh.positions, &mesh.face_starts, &mesh.face_vertices);
    let w = if weld {
        weld::find_coincident_with(
            &mesh.positions,
            &mesh.face_starts,
            &mesh.face_vertices,
            median,
        )
    } else {
        Weld::identity(mesh.vertex_count())
    };
    let graph = dual_graph_welded(mesh, &w);
    let table = ArcTable::new(mesh, &graph);
    let (measured, far_vertices) = measured_vertices(&mesh.positions, &mesh.face_vertices);
    Prepared {
        graph,
        table,
        welded: weld,
        extent_in_sides: median.map_or(0.0, |m| diagonal_of(&mesh.positions, &measured) / m as f64),
        far_vertices,
        seconds: start.elapsed().as_secs_f64(),
    }
}

impl Prepared {
    /// Per arc: dropped because its shared edge relies on welded copies that moved apart in
    /// some frame (a real cut). Every method must skip these arcs.
    pub fn cut_arcs(&self, acc: &Accumulator) -> Vec<bool> {
        weld::cut_arcs(self.graph.arcs.len(), &self.graph.seams.arcs, &acc.apart)
    }
}

/// Streams the frames of `source` and segments the mesh.
pub fn segment(
    mesh: &Mesh,
    source: Box<dyn FrameSource>,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    check_threads(opts.threads)?;
    check_segments(mesh, opts)?;
    let total = Instant::now();
    check_pose_count(source.as_ref(), opts)?;
    let prepared = prepare_with(mesh, opts.weld);
    let budget = match opts.method {
        Method::Paper => 0,
        Method::Rigid => FRAME_BUDGET,
    };
    let (acc, report, sample) = stream::accumulate_sampled(
        &prepared.table,
        source,
        &opts.selection,
        opts.threads,
        opts.progress,
        budget,
    )?;
    let mut run = segment_accumulated(mesh, &prepared, &acc, sample, report, opts)?;
    run.seconds.insert(0, ("topology", prepared.seconds));
    run.seconds.push(("total", total.elapsed().as_secs_f64()));
    Ok(run)
}

/// Tree, thresholds, merge and labels from accumulated extremes (and, for the rigidity method,
/// the sampled frames).
pub fn segment_accumulated(
    mesh: &Mesh,
    prepared: &Prepared,
    acc: &Accumulator,
    sample: FrameSample,
    stream: StreamReport,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    let mut run = match opts.method {
        Method::Rigid => segment_rigid(mesh, prepared, acc, sample, stream, opts)?,
        Method::Paper => segment_paper(mesh, prepared, acc, stream, opts)?,
    };
    if let Some(d) = opts.segments {
        let start = Instant::now();
        run.level = Some(run.level_of(mesh, d)?);
        run.seconds.push(("level", start.elapsed().as_secs_f64()));
    }
    Ok(run)
}

/// The paper's method: spanning tree, t1 cut, t2 merge.
fn segment_paper(
    mesh: &Mesh,
    prepared: &Prepared,
    acc: &Accumulator,
    stream: StreamReport,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    for (flag, v) in [("--t1", opts.t1), ("--t2", opts.t2)] {
        if let Some(v) = v {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::msg(format!(
                    "{flag} {v}: must be a finite number ≥ 0"
                )));
            }
        }
    }
    let start = Instant::now();
    let weights = acc.weights(opts.noise_floor);
    let cut = prepared.cut_arcs(acc);
    let (tree, live_weights) = spanning_forest_without(mesh.face_count(), prepared, &weights, &cut);
    let tree_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let t1 = opts
        .t1
        .unwrap_or_else(|| auto_t1(opts.t1_fit, &tree, &live_weights));
    // A spanning forest has one arc fewer than faces per component.
    let components = mesh.face_count() - tree.len();
    let segmentation = Segmentation::from_tree(mesh.face_count(), components, tree, t1, opts.t2);
    let merge_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let groups = label_groups(mesh, prepared, acc);
    let vertex_labels = weld::vertex_labels_welded(
        &mesh.face_starts,
        &mesh.face_vertices,
        &groups,
        &segmentation.face_labels,
    );
    let weld = weld_report(prepared, acc, &cut);
    let label_seconds = start.elapsed().as_secs_f64();
    let warnings = degenerate_warnings(
        &segmentation,
        &live_weights,
        stream.frames.len(),
        &weld,
        None,
        prepared,
        opts,
    );
    Ok(SegmentRun {
        label_groups: stored_groups(groups),
        vertex_count: mesh.vertex_count(),
        arc_count: prepared.graph.arcs.len(),
        boundary_edges: prepared.graph.boundary_edges,
        nonmanifold_edges: prepared.graph.nonmanifold_edges,
        crowded_edges: prepared.graph.crowded_edges,
        degenerate_faces: acc.degenerate_faces(),
        seconds: vec![
            ("frames", stream.seconds),
            ("tree", tree_seconds),
            ("merge", merge_seconds),
            ("labels", label_seconds),
        ],
        stream,
        weights,
        cut_arcs: cut,
        segmentation,
        vertex_labels,
        t1_source: match (opts.t1, opts.t1_fit) {
            (Some(_), _) => "user",
            (None, T1Fit::Tree) => "exponential fit to tree arc weights",
            (None, T1Fit::Dual) => "exponential fit to all arc weights",
        },
        t2_source: if opts.t2.is_some() {
            "user"
        } else {
            "gaussian fit to t1 segment sizes"
        },
        weld,
        warnings,
        method: Method::Paper,
        rigid: None,
        level: None,
    })
}

/// The rigidity method: Ward merge on rigid-fit residual, its count fitted to the merge costs.
fn segment_rigid(
    mesh: &Mesh,
    prepared: &Prepared,
    acc: &Accumulator,
    sample: FrameSample,
    stream: StreamReport,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    if opts.t1.is_some() || opts.t2.is_some() {
        return Err(Error::msg(
            "--t1 and --t2 are thresholds of --method paper; the rigid method fits its own (relabel --segments N or --t1 on its run picks another count)",
        ));
    }
    let start = Instant::now();
    let weights = acc.weights(opts.noise_floor);
    let cut = prepared.cut_arcs(acc);
    let groups =
        (!prepared.graph.seams.pairs.is_empty()).then(|| label_groups(mesh, prepared, acc));
    let (live, live_weights) = live_arcs(&weights, &cut);
    // Pieces that share no edge (eyes, spikes) are linked to the pieces near them, unless the
    // user keeps seams apart (--no-weld).
    // On the welded vertices: an unwelded export's copies of one corner would each link their
    // own face, and the pieces (hence the parts) would differ from the welded mesh's.
    let bridges = if prepared.welded {
        bridge_arcs(&label_mesh(mesh, groups.as_deref()), &prepared.graph)
    } else {
        Vec::new()
    };
    let segment = || {
        if live.len() < weights.len() {
            // Seams that opened are real cuts: merge only along the arcs left.
            let graph = live_graph(mesh.face_count(), &prepared.graph, &live);
            let mut run = rigid_segmentation(
                mesh,
                &graph,
                &live_weights,
                &bridges,
                &sample,
                groups.as_deref(),
                opts.threads,
            );
            let all = prepared.graph.arcs.len() as u32;
            for a in &mut run.segmentation.tree {
                a.arc = match live.get(a.arc as usize) {
                    Some(&arc) => arc,
                    None => all + (a.arc - live.len() as u32),
                };
            }
            run
        } else {
            rigid_segmentation(
                mesh,
                &prepared.graph,
                &weights,
                &bridges,
                &sample,
                groups.as_deref(),
                opts.threads,
            )
        }
    };
    // Written faces follow the fitted vertices; the links between faces they need do not
    // depend on the merge, so they are found beside it (the merge is mostly one thread).
    let identity: Vec<u32>;
    let vertex_groups = match &groups {
        Some(g) => &g[..],
        None => {
            identity = (0..mesh.vertex_count() as u32).collect();
            &identity[..]
        }
    };
    let edges = || EdgeLinks::new(&mesh.face_starts, &mesh.face_vertices, vertex_groups);
    let (mut rigid, edges) = if opts.threads > 1 {
        let (links, rigid) = crate::threads::beside(edges, segment);
        (rigid, links)
    } else {
        (segment(), edges())
    };
    let merge_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let weld = weld_report(prepared, acc, &cut);
    // The state keeps the hierarchy's cut.
    let (face_labels, vertex_labels) = faces_following_vertices(
        &mesh.face_starts,
        &mesh.face_vertices,
        &edges,
        &rigid.segmentation.tree,
        &rigid.vertex_labels,
        &rigid.segmentation.face_labels,
    );
    let label_seconds = start.elapsed().as_secs_f64();
    let linked = (!bridges.is_empty()).then_some(prepared.graph.components);
    let mut warnings = degenerate_warnings(
        &rigid.segmentation,
        &live_weights,
        stream.frames.len(),
        &weld,
        linked,
        prepared,
        opts,
    );
    let misfit = misfit_as_one(&rigid.piece_rows);
    warnings.extend(barely_moves_warning(
        misfit,
        &live_weights,
        rigid.segmentation.d2,
        sample.len(),
    ));
    let stored_pieces = StoredPieces {
        of_face: std::mem::take(&mut rigid.piece_of_face),
        rows: std::mem::take(&mut rigid.piece_rows.data),
    };
    Ok(SegmentRun {
        label_groups: stored_groups(groups.unwrap_or_default()),
        vertex_count: mesh.vertex_count(),
        arc_count: prepared.graph.arcs.len(),
        boundary_edges: prepared.graph.boundary_edges,
        nonmanifold_edges: prepared.graph.nonmanifold_edges,
        crowded_edges: prepared.graph.crowded_edges,
        degenerate_faces: acc.degenerate_faces(),
        seconds: vec![
            ("frames", stream.seconds),
            ("merge", merge_seconds),
            ("labels", label_seconds),
        ],
        stream,
        weights,
        cut_arcs: cut,
        segmentation: rigid.segmentation,
        vertex_labels,
        t1_source: "merge cost (ΔE) threshold of the automatic count",
        t2_source: "none (the rigid method merges no small segments)",
        weld,
        warnings,
        method: Method::Rigid,
        rigid: Some(RigidFacts {
            pieces: rigid.pieces,
            threshold: rigid.threshold,
            rule: rigid.rule,
            sample,
            stored_pieces,
            bridges: bridges.len(),
            separate_pieces: prepared.graph.components,
            far_vertices: prepared.far_vertices,
            misfit_as_one: misfit,
            face_labels,
        }),
        level: None,
    })
}

/// Vertex groups for labels: welded copies that stayed together, by lowest member.
fn label_groups(mesh: &Mesh, prepared: &Prepared, acc: &Accumulator) -> Vec<u32> {
    weld::label_groups(mesh.vertex_count(), &prepared.graph.seams.pairs, &acc.apart)
}

/// What welding did, for report.json.
fn weld_report(prepared: &Prepared, acc: &Accumulator, cut: &[bool]) -> WeldReport {
    let seams = &prepared.graph.seams;
    WeldReport {
        enabled: prepared.welded,
        tolerance: seams.tolerance,
        welded_vertices: seams.welded_vertices,
        seam_arcs: seams.arcs.len(),
        pairs: seams.pairs.len(),
        apart_pairs: seams
            .pairs
            .iter()
            .zip(&acc.apart)
            .filter(|(_, &a)| a)
            .map(|(&p, _)| p)
            .collect(),
        arcs_cut: cut.iter().filter(|c| **c).count(),
    }
}

/// The arcs not `cut` (their indices) and their weights.
fn live_arcs(weights: &[f32], cut: &[bool]) -> (Vec<u32>, Vec<f32>) {
    (0..weights.len() as u32)
        .filter(|&i| !cut[i as usize])
        .map(|i| (i, weights[i as usize]))
        .unzip()
}

/// The dual graph with only the `live` arcs, its components recounted.
fn live_graph(face_count: usize, graph: &DualGraph, live: &[u32]) -> DualGraph {
    let arcs: Vec<_> = live.iter().map(|&i| graph.arcs[i as usize]).collect();
    let mut uf = UnionFind::new(face_count);
    let mut components = face_count;
    for a in &arcs {
        if uf.union(a.faces[0], a.faces[1]) {
            components -= 1;
        }
    }
    DualGraph {
        arcs,
        components,
        seams: graph.seams.clone(),
        ..*graph
    }
}

/// The minimum spanning forest over the arcs not `cut`, with tree arcs numbered as in the full
/// graph (ties still break by that number), and the weights of those arcs.
fn spanning_forest_without(
    face_count: usize,
    prepared: &Prepared,
    weights: &[f32],
    cut: &[bool],
) -> (Vec<TreeArc>, Vec<f32>) {
    let arcs = &prepared.graph.arcs;
    if !cut.contains(&true) {
        let arc_faces: Vec<[u32; 2]> = arcs.iter().map(|a| a.faces).collect();
        return (
            minimum_spanning_forest(face_count, &arc_faces, weights),
            weights.to_vec(),
        );
    }
    let (live, live_weights) = live_arcs(weights, cut);
    let arc_faces: Vec<[u32; 2]> = live.iter().map(|&i| arcs[i as usize].faces).collect();
    let mut tree = minimum_spanning_forest(face_count, &arc_faces, &live_weights);
    for a in &mut tree {
        a.arc = live[a.arc as usize];
    }
    (tree, live_weights)
}

/// A `--segments` count no level of `mesh` can have (more than its faces), refused before any
/// frame is read; a count below the hierarchy's least is refused once it is known, before
/// anything is written.
pub fn check_segments(mesh: &Mesh, opts: &SegmentOptions) -> Result<()> {
    match opts.segments {
        Some(d) if d > mesh.face_count() => Err(Error::msg(format!(
            "--segments {d}: the mesh has {} faces, and a level has at most one segment per face",
            mesh.face_count()
        ))),
        _ => Ok(()),
    }
}

/// One pose cannot show motion: refused unless `--allow-one-pose` (before any frame is read).
pub fn check_pose_count(source: &dyn FrameSource, opts: &SegmentOptions) -> Result<()> {
    if opts.allow_one_pose {
        return Ok(());
    }
    let chosen = opts
        .selection
        .select(source.name(), source.frame_numbers())?;
    if chosen.len() == 1 {
        return Err(Error::file(
            source.name(),
            "only one pose: a single pose cannot show which parts move rigidly, so every arc would weigh 0 (give two or more poses or frames, or pass --allow-one-pose)",
        ));
    }
    Ok(())
}
