//! What one run produced ([`SegmentRun`]): its report, its summary, and the files it writes
//! (labels, report.json and the state) as one atomic set.

use crate::error::{Error, Result};
use crate::io::output::{npy_i32, AtomicFiles};
use crate::io::state::{State, StateView, StoredPieces, STATE_FILE};
use crate::mesh::Mesh;
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::segmentation::Segmentation;
use crate::method::weld;
use crate::method::Method;
use crate::stream::StreamReport;
use serde_json::{json, Value};
use std::path::Path;

/// Everything one run produced.
#[derive(Debug, Clone)]
pub struct SegmentRun {
    pub vertex_count: usize,
    pub arc_count: usize,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    /// Edges with more faces than [`crate::method::topology::MAX_FACES_PER_EDGE`]: their faces are chained, not paired.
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
    /// Links between pieces of the mesh that share no edge ([`crate::method::bridges::bridge_arcs`]): tree arcs past
    /// the dual graph's own are these, in order.
    pub bridges: usize,
    /// The mesh's pieces that share no edge (the dual graph's components, before the links).
    pub separate_pieces: usize,
    /// Vertices far from the rest, left out of the boxes that centre and scale the fits.
    pub far_vertices: usize,
    /// The whole mesh's RMS distance from one rigid motion over the sample, as a fraction of
    /// the rest diagonal ([`crate::method::rigid_segment::misfit_as_one`]).
    pub misfit_as_one: f64,
    /// The faces' labels as written: they follow the fitted vertex labels
    /// ([`crate::method::face_labels`]); the segmentation keeps the hierarchy's cut.
    pub face_labels: Vec<u32>,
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
    pub(super) fn level_of(&self, mesh: &Mesh, d: usize) -> Result<WrittenLevel> {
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
                "misfit_as_one": r.misfit_as_one,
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
            let asked = level.detail["segments"].as_u64().unwrap_or(written as u64);
            let mut how = format!(
                "{} method, {written} segments, the level of {asked} asked for ({}; the automatic count is {automatic})",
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
    let write_state = || {
        state.map(|state| {
            staging.stage(&format!("{prefix}{STATE_FILE}"), |f| {
                state.write_to(f).map(|_| ())
            })
        })
    };
    let others = || {
        let bytes = |name: &str, bytes: &[u8]| {
            staging.stage(&format!("{prefix}{name}"), |f| {
                std::io::Write::write_all(f, bytes)
            })
        };
        let faces = bytes("face_labels.npy", &faces);
        let vertices = bytes("vertex_labels.npy", &vertices);
        let report = bytes("report.json", text.as_bytes());
        (faces, vertices, report)
    };
    let (state, (faces, vertices, report)) = match state {
        Some(_) => crate::threads::beside(write_state, others),
        None => (None, others()),
    };
    let staged = [Some(faces), Some(vertices), state, Some(report)];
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
