//! The whole `segment` job as library calls: mesh + frame source → labels, report and state.

use crate::error::{Error, Result};
use crate::io::output::{npy_i32, AtomicFiles};
use crate::io::state::{State, StateView, StoredPieces, STATE_FILE};
use crate::mesh::Mesh;
use crate::method::accumulate::{Accumulator, ArcTable};
use crate::method::bridges::bridge_arcs;
use crate::method::face_labels::{faces_following_vertices, EdgeLinks};
use crate::method::float_scale::{diagonal_of, measured_vertices, FAR_FROM_THE_REST};
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::rigid_segment::rigid_segmentation;
use crate::method::segmentation::{auto_t1, Segmentation, T1Fit};
use crate::method::topology::{dual_graph_welded, DualGraph, MAX_FACES_PER_EDGE};
use crate::method::tree::{minimum_spanning_forest, TreeArc};
use crate::method::unionfind::UnionFind;
use crate::method::weld::{self, Weld};
use crate::method::Method;
use crate::progress::ProgressMode;
use crate::source::{FrameSelection, FrameSource};
use crate::stream::{self, StreamReport};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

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

/// Everything one run produced.
#[derive(Debug, Clone)]
pub struct SegmentRun {
    pub vertex_count: usize,
    pub arc_count: usize,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    /// Edges with more faces than [`MAX_FACES_PER_EDGE`]: their faces are chained, not paired.
    pub crowded_edges: usize,
    pub degenerate_faces: usize,
    pub stream: StreamReport,
    /// Per arc of the dual graph.
    pub weights: Vec<f32>,
    /// Per arc: dropped because welded copies it relies on moved apart.
    pub cut_arcs: Vec<bool>,
    pub segmentation: Segmentation,
    pub vertex_labels: Vec<i32>,
    /// The vertex groups the labels were given by (welded copies: their lowest member); empty
    /// when every vertex is its own. The state keeps them for later levels.
    pub label_groups: Vec<u32>,
    /// (stage, seconds), in order.
    pub seconds: Vec<(&'static str, f64)>,
    pub t1_source: &'static str,
    pub t2_source: &'static str,
    /// Welding: whether it ran, vertices welded, pairs checked and seen apart, arcs cut.
    pub weld: WeldReport,
    /// Degenerate results and other things the user should know (also on stderr).
    pub warnings: Vec<String>,
    pub method: Method,
    /// The rigidity method's own facts (None for the paper's method).
    pub rigid: Option<RigidFacts>,
    /// With `--segments N`: the level written instead of the automatic one.
    pub level: Option<WrittenLevel>,
}

/// A level of the hierarchy written in place of the automatic count (`--segments N`), labelled
/// as `relabel --segments N` labels it. The state still holds the whole hierarchy and its base.
#[derive(Debug, Clone)]
pub struct WrittenLevel {
    pub face_labels: Vec<u32>,
    pub vertex_labels: Vec<i32>,
    /// report.json's "level": the count asked for, how it stands to the base, slivers.
    pub detail: Value,
}

/// What report.json says about a rigidity run.
#[derive(Debug, Clone)]
pub struct RigidFacts {
    pub pieces: usize,
    pub threshold: f64,
    pub rule: &'static str,
    /// The sampled frames, and the pieces with their moments over them: the state keeps both
    /// for vertex labels by fit at any level.
    pub sample: FrameSample,
    pub stored_pieces: StoredPieces,
    /// Links between pieces of the mesh that share no edge ([`bridge_arcs`]): tree arcs past
    /// the dual graph's own are these, in order.
    pub bridges: usize,
    /// The mesh's pieces that share no edge (the dual graph's components, before the links).
    pub separate_pieces: usize,
    /// Vertices far from the rest, left out of the boxes that centre and scale the fits.
    pub far_vertices: usize,
    /// The faces' labels as written: they follow the fitted vertex labels
    /// ([`crate::method::face_labels`]); the segmentation keeps the hierarchy's cut.
    pub face_labels: Vec<u32>,
}

/// `groups` as the state keeps them: empty when every vertex is its own group.
fn stored_groups(groups: Vec<u32>) -> Vec<u32> {
    if groups.iter().enumerate().all(|(v, &g)| g as usize == v) {
        Vec::new()
    } else {
        groups
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct WeldReport {
    pub enabled: bool,
    pub tolerance: f32,
    pub welded_vertices: usize,
    pub seam_arcs: usize,
    pub pairs: usize,
    /// The pairs seen apart (ascending): needed to give copies labels again in `relabel`.
    pub apart_pairs: Vec<[u32; 2]>,
    pub arcs_cut: usize,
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

/// A rest pose whose box diagonal is more than this many median edges long is warned about: a
/// far piece makes the fits about the box centre lose precision (film meshes are at about 10⁴).
const FAR_APART_SIDES: f64 = 1e5;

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
    let bridges = if prepared.welded {
        bridge_arcs(mesh, &prepared.graph)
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
        std::thread::scope(|scope| {
            let links = scope.spawn(edges);
            let rigid = segment();
            let links = links
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e));
            (rigid, links)
        })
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
    let warnings = degenerate_warnings(
        &rigid.segmentation,
        &live_weights,
        stream.frames.len(),
        &weld,
        linked,
        prepared,
        opts,
    );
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

/// Weights above this (radians, about 11°) on some arc: the mesh clearly bends somewhere.
const CLEARLY_BENDS: f32 = 0.2;

/// Warnings for results that are almost certainly not what the user wanted (`weights`: those of
/// the arcs left after cuts; `linked`: the mesh's separate pieces when bridges joined them).
fn degenerate_warnings(
    s: &Segmentation,
    weights: &[f32],
    frames: usize,
    weld: &WeldReport,
    linked: Option<usize>,
    prepared: &Prepared,
    opts: &SegmentOptions,
) -> Vec<String> {
    let method = opts.method;
    let mut out = Vec::new();
    let far = prepared.far_vertices;
    if method == Method::Rigid && far > 0 {
        out.push(format!(
            "{far} vertices of the rest pose lie beyond an empty gap over {FAR_FROM_THE_REST} times the size of the rest of the mesh (a piece parked far away?): the rigid fits measure and centre the mesh without them, so the rest of the mesh segments as it would alone, while their own fits, far from the centre, may split them (check `rigid.far_vertices`; remove them or segment them apart)"
        ));
    } else if prepared.extent_in_sides > FAR_APART_SIDES {
        out.push(format!(
            "the rest pose's bounding box is {:.0} times its median edge long: is a stray vertex or a piece far from the rest? Moments are taken about the box centre, so rigid fits far from it lose precision (from about 1,000 sizes of a part away); remove it or segment the pieces apart",
            prepared.extent_in_sides
        ));
    }
    let crowded_edges = prepared.graph.crowded_edges;
    if crowded_edges > 0 {
        out.push(format!(
            "{crowded_edges} edges are shared by more than {MAX_FACES_PER_EDGE} faces each (stacked copies or a collapsed part?): each of their faces is joined to the next one on the edge, not to every other (check `crowded_edges`; remove duplicate faces in the DCC)"
        ));
    }
    let hint = if weld.enabled {
        "the mesh may be split into pieces that share no edges even after welding (check `boundary_edges`)"
    } else {
        "the mesh may be split along seams (welding is off: drop --no-weld)"
    };
    if let Some(pieces) = linked.filter(|&p| s.face_count >= 4 && 2 * p > s.face_count) {
        out.push(format!(
            "{pieces} pieces for {} faces share no edge even after welding: the parts come from joining nearby pieces by their motion (`rigid.bridges`), not from shared edges; if the export is cracked, weld it in the DCC for boundaries along edges (check `boundary_edges`)",
            s.face_count
        ));
    } else if s.face_count > 1 && weights.is_empty() {
        out.push(format!(
            "the dual graph has no arcs: no two faces share an edge, so every face is its own segment; {hint}"
        ));
    } else if s.face_count >= 4 && 2 * s.components > s.face_count {
        out.push(format!(
            "{} connected components for {} faces: most faces share no edge with another; {hint}",
            s.components, s.face_count
        ));
    }
    if s.d2 == 1 && frames > 1 && !weights.is_empty() && weights.iter().all(|&w| w == 0.0) {
        // The rigid method found one part by its own fits too; the paper's measure is blind
        // to motion that bends no edge (a twist along a strip, a stretch).
        let what = match method {
            Method::Rigid => "the whole mesh moves as one rigid part",
            Method::Paper => "the mesh is one segment: every frame is a rigid copy of the rest, or the motion only twists or stretches faces, which dihedral angles do not see (the default method, `--method rigid`, does)",
        };
        out.push(format!(
            "nothing bends: no dihedral angle changes over the {frames} frames, so {what}; if it should not, check that the frames read are the animation (`--frames`; a cache holding the rest pose repeated reads like this)"
        ));
    }
    let bends = weights.iter().fold(0.0f32, |m, &w| m.max(w));
    // Unless a level of more segments is written (`--segments`).
    let one_written = opts.segments.is_none_or(|d| d == 1);
    if s.d2 == 1 && one_written && s.face_count > 1 && frames > 1 && bends > CLEARLY_BENDS {
        out.push(format!(
            "one segment, although some arc bends by {:.1}° over the frames: the thresholds found no rigid parts (try a lower --t1 or `rigidseg levels`)",
            bends.to_degrees()
        ));
    }
    out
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

impl SegmentRun {
    /// The faces' labels as written: the rigid method's follow its vertex labels, the paper's
    /// are the segmentation's.
    /// With `--segments N`, the level's.
    pub fn face_labels(&self) -> &[u32] {
        match (&self.level, &self.rigid) {
            (Some(l), _) => &l.face_labels,
            (None, Some(r)) => &r.face_labels,
            (None, None) => &self.segmentation.face_labels,
        }
    }

    /// The vertices' labels as written (with `--segments N`, the level's).
    pub fn written_vertex_labels(&self) -> &[i32] {
        self.level
            .as_ref()
            .map_or(&self.vertex_labels, |l| &l.vertex_labels)
    }

    /// How many faces each written label holds.
    pub fn segment_sizes(&self) -> Vec<u32> {
        match (&self.level, &self.rigid) {
            (None, None) => self.segmentation.sizes.clone(),
            _ => crate::method::labels::label_sizes(self.face_labels()),
        }
    }

    /// The level of `d` segments of this run's hierarchy, labelled from the state this run
    /// writes exactly as `relabel --segments d` labels it from the file.
    fn level_of(&self, mesh: &Mesh, d: usize) -> Result<WrittenLevel> {
        let t1_labels = crate::hierarchy::t1_labels(&self.segmentation);
        let no_sample = FrameSample::default();
        let state = self.state_view(mesh, &t1_labels, "", &no_sample).to_state();
        let cut = crate::hierarchy::labels_at(&state.segmentation, &state.t1_labels, d)?;
        let (face_labels, vertex_labels) = crate::hierarchy::relabel::level_labels(&state, cut);
        let written = crate::method::labels::label_sizes(&face_labels).len();
        let detail = crate::hierarchy::relabel::level_detail(&state, d, written);
        Ok(WrittenLevel {
            face_labels,
            vertex_labels,
            detail: Value::Object(detail),
        })
    }

    /// The warnings on stderr, one line each (also in report.json's "warnings").
    pub fn print_warnings(&self) {
        for w in &self.warnings {
            eprintln!("rigidseg: warning: {w}");
        }
    }

    /// Weights of the arcs not cut at a seam.
    pub fn live_weights(&self) -> impl Iterator<Item = f32> + '_ {
        self.weights
            .iter()
            .zip(&self.cut_arcs)
            .filter(|(_, &c)| !c)
            .map(|(&w, _)| w)
    }

    pub fn report(&self) -> Value {
        let s = &self.segmentation;
        let frames = self.stream.frames.len();
        let frame_secs = self.stream.seconds.max(1e-9);
        let mut seconds = serde_json::Map::new();
        for (k, v) in &self.seconds {
            seconds.insert(k.to_string(), json!(v));
        }
        let sizes = self.segment_sizes();
        let mut report = json!({
            "rigidseg_version": env!("CARGO_PKG_VERSION"),
            "faces": s.face_count,
            "vertices": self.vertex_count,
            "arcs": self.arc_count,
            "poses": frames,
            "boundary_edges": self.boundary_edges,
            "nonmanifold_edges": self.nonmanifold_edges,
            "crowded_edges": self.crowded_edges,
            "degenerate_faces": self.degenerate_faces,
            "components": s.components,
            "t1": s.t1,
            "t1_source": self.t1_source,
            "t2": s.t2,
            "t2_source": self.t2_source,
            "d1": s.d1,
            "d2": s.d2,
            "segments": sizes.len(),
            "segment_sizes": sizes,
            "merges": s.merges.len(),
            "labels_from": "segment",
            "weld": {
                "enabled": self.weld.enabled,
                "tolerance": self.weld.tolerance,
                "relative_tolerance": weld::WELD_TOLERANCE,
                "welded_vertices": self.weld.welded_vertices,
                "seam_arcs": self.weld.seam_arcs,
                "pairs_checked": self.weld.pairs,
                "pairs_apart": self.weld.apart_pairs.len(),
                "apart_pairs": self.weld.apart_pairs,
                "arcs_cut": self.weld.arcs_cut,
            },
            "warnings": self.warnings,
            "method": self.method.name(),
            "source": {
                "format": self.stream.format,
                "name": self.stream.source,
                "frames_read": frames,
                "frames": frame_list(&self.stream.frames),
                "bytes_read": self.stream.bytes_read,
                "frames_per_second": frames as f64 / frame_secs,
                "arc_updates_per_second": (frames * self.arc_count) as f64 / frame_secs,
                "notes": self.stream.notes,
            },
            "seconds": seconds,
        });
        if let Some(level) = &self.level {
            report["labels_from"] = json!("segment --segments");
            report["level"] = level.detail.clone();
        }
        if let Some(r) = &self.rigid {
            report["rigid"] = json!({
                "threshold": r.threshold,
                "rule": r.rule,
                "pieces": r.pieces,
                "separate_pieces": r.separate_pieces,
                "bridges": r.bridges,
                "far_vertices": r.far_vertices,
                "frame_budget": FRAME_BUDGET,
                "frames_sampled": r.sample.len(),
                "sampled_frames": frame_list(&r.sample.numbers),
            });
        }
        report
    }

    /// One phrase saying what the method fitted and the count it gave (terminal summaries).
    pub fn how_segmented(&self) -> String {
        let s = &self.segmentation;
        if let Some(level) = &self.level {
            let written = self.segment_sizes().len();
            let automatic = match &self.rigid {
                Some(r) => crate::method::labels::label_sizes(&r.face_labels).len(),
                None => s.d2,
            };
            let mut how = format!(
                "{} method, {written} segments, the level asked for ({}; the automatic count is {automatic})",
                self.method.name(),
                level.detail["how"].as_str().unwrap_or_default()
            );
            if let Some(note) = level.detail["note"].as_str() {
                how = format!("{how}; {note}");
            }
            return how;
        }
        match &self.rigid {
            Some(r) => {
                let written = crate::method::labels::label_sizes(&r.face_labels).len();
                // A blend sliver of the hierarchy's base that holds no vertex is not written.
                let base = if written == s.d2 {
                    String::new()
                } else {
                    format!(
                        "; the hierarchy's base has {}, a sliver without vertices",
                        s.d2
                    )
                };
                format!(
                    "rigid method, {written} segments (merge cost up to {:.3e} over {} sampled frames{base}; `rigidseg levels` lists the others)",
                    r.threshold,
                    r.sample.len()
                )
            }
            None => format!(
                "t1 = {:.4} rad cut {} segments, t2 = {:.1} faces merged to {}",
                s.t1, s.d1, s.t2, s.d2
            ),
        }
    }

    /// Writes report.json, face_labels.npy, vertex_labels.npy and the state file, as one set.
    pub fn write(&self, outdir: &Path, mesh: &Mesh) -> Result<()> {
        self.write_with(outdir, mesh, &self.report(), &[])
    }

    /// [`SegmentRun::write`] with a report the caller extended (the USD route adds where the
    /// labels belong; the state keeps it for `relabel`) and `extra` files (name, bytes) in the
    /// same atomic output set.
    pub fn write_with(
        &self,
        outdir: &Path,
        mesh: &Mesh,
        report: &Value,
        extra: &[(&str, &[u8])],
    ) -> Result<()> {
        let mut files = AtomicFiles::new(outdir)?;
        for (name, bytes) in extra {
            files.add(name, bytes)?;
        }
        self.add_outputs(&mut files, "", mesh, report)?;
        files.commit()
    }

    /// Adds this run's files to `files`, under the subfolder `prefix` ("" or "World/Body/").
    pub fn add_outputs(
        &self,
        files: &mut AtomicFiles,
        prefix: &str,
        mesh: &Mesh,
        report: &Value,
    ) -> Result<()> {
        let t1_labels = crate::hierarchy::t1_labels(&self.segmentation);
        let report_text = report.to_string();
        let no_sample = FrameSample::default();
        let state = self.state_view(mesh, &t1_labels, &report_text, &no_sample);
        add_labels(
            files,
            prefix,
            report,
            self.face_labels(),
            self.written_vertex_labels(),
            Some(&state),
        )
    }

    /// The state this run writes, borrowed (`no_sample` stands in for a paper run's sample).
    fn state_view<'a>(
        &'a self,
        mesh: &'a Mesh,
        t1_labels: &'a [u32],
        report: &'a str,
        no_sample: &'a FrameSample,
    ) -> StateView<'a> {
        StateView {
            method: self.method,
            vertex_count: mesh.vertex_count(),
            face_starts: &mesh.face_starts,
            face_vertices: &mesh.face_vertices,
            positions: &mesh.positions,
            arc_count: self.arc_count + self.rigid.as_ref().map_or(0, |r| r.bridges),
            dual_mean: self.live_weights().map(|w| w as f64).sum::<f64>()
                / self.live_weights().count().max(1) as f64,
            segmentation: &self.segmentation,
            t1_labels,
            report,
            label_groups: &self.label_groups,
            pieces: self.rigid.as_ref().map(|r| &r.stored_pieces),
            sample: self.rigid.as_ref().map_or(no_sample, |r| &r.sample),
        }
    }
}

/// Writes the label files and the report (and state, when given) atomically into `outdir`.
pub fn write_labels(
    outdir: &Path,
    report: &Value,
    face_labels: &[u32],
    vertex_labels: &[i32],
    state: Option<&State>,
) -> Result<()> {
    let mut files = AtomicFiles::new(outdir)?;
    let view = state.map(State::view);
    add_labels(
        &mut files,
        "",
        report,
        face_labels,
        vertex_labels,
        view.as_ref(),
    )?;
    files.commit()
}

/// Adds the label files and the report (and state, when given) to an output set. The state
/// (megabytes for a rigid run: its sample and piece moments) is written on a thread of its own
/// while the others are written.
pub fn add_labels(
    files: &mut AtomicFiles,
    prefix: &str,
    report: &Value,
    face_labels: &[u32],
    vertex_labels: &[i32],
    state: Option<&StateView>,
) -> Result<()> {
    let mut text = serde_json::to_string_pretty(report).map_err(|e| Error::msg(e.to_string()))?;
    text.push('\n');
    let faces = npy_i32(face_labels.iter().map(|&l| l as i32));
    let vertices = npy_i32(vertex_labels.iter().copied());
    let staging = &*files;
    let staged = std::thread::scope(|scope| {
        let state = state.map(|state| {
            scope.spawn(move || {
                staging.stage(&format!("{prefix}{STATE_FILE}"), |f| {
                    state.write_to(f).map(|_| ())
                })
            })
        });
        let bytes = |name: &str, bytes: &[u8]| {
            staging.stage(&format!("{prefix}{name}"), |f| {
                std::io::Write::write_all(f, bytes)
            })
        };
        let faces = bytes("face_labels.npy", &faces);
        let vertices = bytes("vertex_labels.npy", &vertices);
        let report = bytes("report.json", text.as_bytes());
        let state = state.map(|job| job.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        [Some(faces), Some(vertices), state, Some(report)]
    });
    // The first failure in the files' order is the one reported.
    for rel in staged.into_iter().flatten() {
        files.record(rel?);
    }
    Ok(())
}

/// Frame numbers as a compact list of runs: {"first", "last", "step", "count"}.
pub fn frame_list(frames: &[f64]) -> Value {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < frames.len() {
        let mut j = i + 1;
        let step = if j < frames.len() {
            frames[j] - frames[i]
        } else {
            1.0
        };
        while j < frames.len() && ((frames[j] - frames[j - 1]) - step).abs() < 1e-9 {
            j += 1;
        }
        runs.push(json!({"first": frames[i], "last": frames[j - 1], "step": step, "count": j - i}));
        i = j;
    }
    Value::Array(runs)
}
