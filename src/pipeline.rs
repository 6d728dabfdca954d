//! The whole `segment` job as library calls: mesh + frame source → labels, report and state.

use crate::error::{Error, Result};
use crate::io::output::{npy_i32, AtomicFiles};
use crate::io::state::{State, STATE_FILE};
use crate::mesh::Mesh;
use crate::method::accumulate::{Accumulator, ArcTable};
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::labels::vertex_labels;
use crate::method::rigid_segment::rigid_segmentation;
use crate::method::segmentation::{auto_t1, Segmentation, T1Fit};
use crate::method::topology::{dual_graph, DualGraph};
use crate::method::tree::minimum_spanning_forest;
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

pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Everything one run produced.
#[derive(Debug, Clone)]
pub struct SegmentRun {
    pub vertex_count: usize,
    pub arc_count: usize,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    pub degenerate_faces: usize,
    pub stream: StreamReport,
    pub weights: Vec<f32>,
    pub segmentation: Segmentation,
    pub vertex_labels: Vec<i32>,
    /// (stage, seconds), in order.
    pub seconds: Vec<(&'static str, f64)>,
    pub t1_source: &'static str,
    pub t2_source: &'static str,
    pub method: Method,
    /// The rigidity method's own facts (None for the paper's method).
    pub rigid: Option<RigidFacts>,
}

/// What report.json says about a rigidity run.
#[derive(Debug, Clone)]
pub struct RigidFacts {
    pub pieces: usize,
    pub threshold: f64,
    pub rule: &'static str,
    pub frames_sampled: Vec<f64>,
}

/// The prepared mesh: dual graph and the packed arc table the accumulator reads.
pub struct Prepared {
    pub graph: DualGraph,
    pub table: ArcTable,
    pub seconds: f64,
}

pub fn prepare(mesh: &Mesh) -> Prepared {
    let start = Instant::now();
    let graph = dual_graph(mesh);
    let table = ArcTable::new(mesh, &graph);
    Prepared {
        graph,
        table,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Streams the frames of `source` and segments the mesh.
pub fn segment(
    mesh: &Mesh,
    source: Box<dyn FrameSource>,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    let total = Instant::now();
    let prepared = prepare(mesh);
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
    let mut run = segment_accumulated(mesh, &prepared, &acc, &sample, report, opts)?;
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
    sample: &FrameSample,
    stream: StreamReport,
    opts: &SegmentOptions,
) -> Result<SegmentRun> {
    if opts.method == Method::Rigid {
        return segment_rigid(mesh, prepared, acc, sample, stream, opts);
    }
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
    let arc_faces: Vec<[u32; 2]> = prepared.graph.arcs.iter().map(|a| a.faces).collect();
    let tree = minimum_spanning_forest(mesh.face_count(), &arc_faces, &weights);
    let tree_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let t1 = opts
        .t1
        .unwrap_or_else(|| auto_t1(opts.t1_fit, &tree, &weights));
    let segmentation = Segmentation::from_tree(
        mesh.face_count(),
        prepared.graph.components,
        tree,
        t1,
        opts.t2,
    );
    let merge_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let vertex_labels = vertex_labels(
        &mesh.face_starts,
        &mesh.face_vertices,
        mesh.vertex_count(),
        &segmentation.face_labels,
    );
    let label_seconds = start.elapsed().as_secs_f64();
    Ok(SegmentRun {
        vertex_count: mesh.vertex_count(),
        arc_count: prepared.graph.arcs.len(),
        boundary_edges: prepared.graph.boundary_edges,
        nonmanifold_edges: prepared.graph.nonmanifold_edges,
        degenerate_faces: acc.degenerate_faces(),
        seconds: vec![
            ("frames", stream.seconds),
            ("tree", tree_seconds),
            ("merge", merge_seconds),
            ("labels", label_seconds),
        ],
        stream,
        weights,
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
        method: Method::Paper,
        rigid: None,
    })
}

/// The rigidity method: Ward merge on rigid-fit residual, its count fitted to the merge costs.
fn segment_rigid(
    mesh: &Mesh,
    prepared: &Prepared,
    acc: &Accumulator,
    sample: &FrameSample,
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
    let rigid = rigid_segmentation(mesh, &prepared.graph, &weights, sample, opts.threads);
    let merge_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let vertex_labels = rigid.vertex_labels.clone();
    let label_seconds = start.elapsed().as_secs_f64();
    Ok(SegmentRun {
        vertex_count: mesh.vertex_count(),
        arc_count: prepared.graph.arcs.len(),
        boundary_edges: prepared.graph.boundary_edges,
        nonmanifold_edges: prepared.graph.nonmanifold_edges,
        degenerate_faces: acc.degenerate_faces(),
        seconds: vec![
            ("frames", stream.seconds),
            ("merge", merge_seconds),
            ("labels", label_seconds),
        ],
        stream,
        weights,
        segmentation: rigid.segmentation,
        vertex_labels,
        t1_source: "merge cost (ΔE) threshold of the automatic count",
        t2_source: "none (the rigid method merges no small segments)",
        method: Method::Rigid,
        rigid: Some(RigidFacts {
            pieces: rigid.pieces,
            threshold: rigid.threshold,
            rule: rigid.rule,
            frames_sampled: rigid.frames_sampled,
        }),
    })
}

impl SegmentRun {
    pub fn report(&self) -> Value {
        let s = &self.segmentation;
        let frames = self.stream.frames.len();
        let frame_secs = self.stream.seconds.max(1e-9);
        let mut seconds = serde_json::Map::new();
        for (k, v) in &self.seconds {
            seconds.insert(k.to_string(), json!(v));
        }
        let mut report = json!({
            "rigidseg_version": env!("CARGO_PKG_VERSION"),
            "faces": s.face_count,
            "vertices": self.vertex_count,
            "arcs": self.arc_count,
            "poses": frames,
            "boundary_edges": self.boundary_edges,
            "nonmanifold_edges": self.nonmanifold_edges,
            "degenerate_faces": self.degenerate_faces,
            "components": s.components,
            "t1": s.t1,
            "t1_source": self.t1_source,
            "t2": s.t2,
            "t2_source": self.t2_source,
            "d1": s.d1,
            "d2": s.d2,
            "segments": s.d2,
            "segment_sizes": s.sizes,
            "merges": s.merges.len(),
            "labels_from": "segment",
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
        if let Some(r) = &self.rigid {
            report["rigid"] = json!({
                "threshold": r.threshold,
                "rule": r.rule,
                "pieces": r.pieces,
                "frame_budget": FRAME_BUDGET,
                "frames_sampled": r.frames_sampled.len(),
                "sampled_frames": frame_list(&r.frames_sampled),
            });
        }
        report
    }

    /// Writes report.json, face_labels.npy, vertex_labels.npy and the state file.
    pub fn write(&self, outdir: &Path, mesh: &Mesh) -> Result<()> {
        let report = self.report();
        let state = State {
            method: self.method,
            vertex_count: mesh.vertex_count(),
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
            positions: mesh.positions.clone(),
            arc_count: self.arc_count,
            dual_mean: self.weights.iter().map(|&w| w as f64).sum::<f64>()
                / self.weights.len().max(1) as f64,
            segmentation: self.segmentation.clone(),
            t1_labels: crate::hierarchy::t1_labels(&self.segmentation),
            report: report.to_string(),
        };
        write_labels(
            outdir,
            &report,
            &self.segmentation.face_labels,
            &self.vertex_labels,
            Some(&state),
        )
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
    files.add(
        "face_labels.npy",
        &npy_i32(face_labels.iter().map(|&l| l as i32)),
    )?;
    files.add("vertex_labels.npy", &npy_i32(vertex_labels.iter().copied()))?;
    if let Some(state) = state {
        files.add(STATE_FILE, &state.to_bytes())?;
    }
    let mut text = serde_json::to_string_pretty(report).map_err(|e| Error::msg(e.to_string()))?;
    text.push('\n');
    files.add("report.json", text.as_bytes())?;
    files.commit()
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
