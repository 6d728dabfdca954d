//! The whole `segment` job as library calls: mesh + frame source → labels, report and state.

use crate::error::{Error, Result};
use crate::io::output::{npy_i32, AtomicFiles};
use crate::io::state::{State, STATE_FILE};
use crate::mesh::Mesh;
use crate::method::accumulate::{Accumulator, ArcTable};
use crate::method::labels::vertex_labels;
use crate::method::segmentation::{auto_t1, Segmentation, T1Fit};
use crate::method::topology::{dual_graph, DualGraph};
use crate::method::tree::minimum_spanning_forest;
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
    pub degenerate_faces: usize,
    pub stream: StreamReport,
    pub weights: Vec<f32>,
    pub segmentation: Segmentation,
    pub vertex_labels: Vec<i32>,
    /// (stage, seconds), in order.
    pub seconds: Vec<(&'static str, f64)>,
    pub t1_source: &'static str,
    pub t2_source: &'static str,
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
    check_threads(opts.threads)?;
    let total = Instant::now();
    let prepared = prepare(mesh);
    let (acc, report) = stream::accumulate(
        &prepared.table,
        source,
        &opts.selection,
        opts.threads,
        opts.progress,
    )?;
    let mut run = segment_accumulated(mesh, &prepared, &acc, report, opts)?;
    run.seconds.insert(0, ("topology", prepared.seconds));
    run.seconds.push(("total", total.elapsed().as_secs_f64()));
    Ok(run)
}

/// Tree, thresholds, merge and labels from accumulated extremes.
pub fn segment_accumulated(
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
        json!({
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
        })
    }

    /// Writes report.json, face_labels.npy, vertex_labels.npy and the state file, as one set.
    pub fn write(&self, outdir: &Path, mesh: &Mesh) -> Result<()> {
        let mut files = AtomicFiles::new(outdir)?;
        self.add_outputs(&mut files, "", mesh)?;
        files.commit()
    }

    /// Adds this run's files to `files`, under the subfolder `prefix` ("" or "World/Body/").
    pub fn add_outputs(&self, files: &mut AtomicFiles, prefix: &str, mesh: &Mesh) -> Result<()> {
        let report = self.report();
        let state = State {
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
        add_labels(
            files,
            prefix,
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
    add_labels(&mut files, "", report, face_labels, vertex_labels, state)?;
    files.commit()
}

/// Adds the label files and the report (and state, when given) to an output set.
pub fn add_labels(
    files: &mut AtomicFiles,
    prefix: &str,
    report: &Value,
    face_labels: &[u32],
    vertex_labels: &[i32],
    state: Option<&State>,
) -> Result<()> {
    files.add(
        &format!("{prefix}face_labels.npy"),
        &npy_i32(face_labels.iter().map(|&l| l as i32)),
    )?;
    files.add(
        &format!("{prefix}vertex_labels.npy"),
        &npy_i32(vertex_labels.iter().copied()),
    )?;
    if let Some(state) = state {
        files.add(&format!("{prefix}{STATE_FILE}"), &state.to_bytes())?;
    }
    let mut text = serde_json::to_string_pretty(report).map_err(|e| Error::msg(e.to_string()))?;
    text.push('\n');
    files.add(&format!("{prefix}report.json"), text.as_bytes())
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
