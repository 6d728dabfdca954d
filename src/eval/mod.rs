//! `eval`: how close an OUTDIR's segments come to ground-truth labels, per face (weighted by
//! rest-pose area) or per vertex (each counts once). The metrics live in [`crate::eval::metrics`].

pub mod metrics;

use crate::error::{Error, Result};
use crate::eval::metrics::{compare, Comparison};
use crate::hierarchy;
use crate::io::output::{parse_npy_ints, read_npy_ints};
use crate::io::state::State;
use crate::method::accumulate::newell_normal;
use crate::method::topology::dual_graph_welded;
use crate::method::unionfind::UnionFind;
use glam::Vec3;
use serde_json::{json, Value};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    Face,
    Vertex,
}

impl Domain {
    pub fn name(self) -> &'static str {
        match self {
            Domain::Face => "face",
            Domain::Vertex => "vertex",
        }
    }

    /// The plural, for messages: "faces", "vertices".
    pub fn plural(self) -> &'static str {
        match self {
            Domain::Face => "faces",
            Domain::Vertex => "vertices",
        }
    }
}

/// Ground-truth labels: an NPY integer array, or text with one integer per line; −1 = unlabelled.
pub fn read_truth(path: &Path) -> Result<Vec<i64>> {
    let bytes = crate::io::read_input(path)?;
    let labels = if bytes.starts_with(b"\x93NUMPY") {
        parse_npy_ints(&bytes)
    } else {
        parse_text_labels(&bytes)
    };
    let labels = labels.map_err(|e| Error::file(path, e))?;
    check_labels(path, &labels)?;
    Ok(labels)
}

/// Labels are ≥ 0, or −1 for unlabelled: any other negative number is an error naming its
/// position (from 0), in truth and predictions alike.
fn check_labels(path: &Path, labels: &[i64]) -> Result<()> {
    match labels.iter().position(|&l| l < -1) {
        Some(i) => Err(Error::file(
            path,
            format!(
                "label {} at position {i}: labels are ≥ 0, or −1 for unlabelled",
                labels[i]
            ),
        )),
        None => Ok(()),
    }
}

fn parse_text_labels(bytes: &[u8]) -> std::result::Result<Vec<i64>, String> {
    let bytes = bytes
        .strip_prefix(crate::io::obj::UTF8_BOM)
        .unwrap_or(bytes);
    let text = std::str::from_utf8(bytes)
        .map_err(|_| "not UTF-8 text (expected one integer per line, or .npy)".to_string())?;
    let text = text.trim_end();
    if text.is_empty() {
        return Err("no labels".into());
    }
    text.lines()
        .enumerate()
        .map(|(i, line)| {
            line.trim().parse::<i64>().map_err(|_| {
                format!(
                    "line {}: {} is not an integer label",
                    i + 1,
                    crate::error::quoted(line.trim().as_bytes())
                )
            })
        })
        .collect()
}

/// Rest-pose area of every face (half the length of Newell's normal).
pub fn face_areas(state: &State) -> Vec<f64> {
    let p = |v: u32| Vec3::from_slice(&state.positions[3 * v as usize..3 * v as usize + 3]);
    state
        .face_starts
        .windows(2)
        .map(|w| {
            0.5 * newell_normal(
                state.face_vertices[w[0] as usize..w[1] as usize]
                    .iter()
                    .map(|&v| p(v)),
            )
            .length() as f64
        })
        .collect()
}

/// How many labels (≥ 0) of `labels` cover more than one connected piece of the mesh: faces
/// connect across shared edges, vertices along face edges.
pub fn disconnected_segments(state: &State, domain: Domain, labels: &[i64]) -> usize {
    let mut uf = UnionFind::new(labels.len());
    let mut join = |a: u32, b: u32| {
        if labels[a as usize] >= 0 && labels[a as usize] == labels[b as usize] {
            uf.union(a, b);
        }
    };
    // Copies welded for topology are one vertex here too.
    let groups = state.vertex_groups();
    match domain {
        Domain::Face => {
            let weld = crate::method::weld::Weld {
                rep: groups,
                tolerance: 0.0,
                welded: 0,
            };
            dual_graph_welded(&state.mesh(), &weld)
                .arcs
                .iter()
                .for_each(|a| join(a.faces[0], a.faces[1]))
        }
        Domain::Vertex => {
            for (v, &g) in groups.iter().enumerate() {
                join(v as u32, g);
            }
            for w in state.face_starts.windows(2) {
                let face = &state.face_vertices[w[0] as usize..w[1] as usize];
                for i in 0..face.len() {
                    join(face[i], face[(i + 1) % face.len()]);
                }
            }
        }
    }
    // Count distinct (label, piece) pairs and distinct labels.
    let mut pieces: Vec<(i64, u32)> = (0..labels.len() as u32)
        .filter(|&e| labels[e as usize] >= 0)
        .map(|e| (labels[e as usize], uf.find(e)))
        .collect();
    pieces.sort_unstable();
    pieces.dedup();
    let mut split = 0;
    let mut i = 0;
    while i < pieces.len() {
        let j = pieces[i..]
            .iter()
            .position(|p| p.0 != pieces[i].0)
            .map_or(pieces.len(), |k| i + k);
        split += usize::from(j - i > 1);
        i = j;
    }
    split
}

/// What to evaluate and against what.
#[derive(Debug, Clone)]
pub struct EvalRequest<'a> {
    pub outdir: &'a Path,
    pub truth_path: &'a Path,
    pub on: Option<Domain>,
    /// Evaluate the hierarchy level with as many segments as the truth has.
    pub segments_from_truth: bool,
    /// Labels to score instead of OUTDIR's own (e.g. a peer's), same domain as the truth.
    pub predicted: Option<&'a Path>,
}

#[derive(Debug, Clone)]
pub struct Evaluation {
    pub domain: Domain,
    pub predicted_from: String,
    /// With --segments-from-truth: the level's segment count and how many of them no vertex
    /// label shows (vertex truth only).
    pub level: Option<(usize, usize)>,
    pub comparison: Comparison,
    pub predicted_not_connected: usize,
    pub truth_not_connected: usize,
}

pub fn evaluate(req: &EvalRequest) -> Result<Evaluation> {
    let state = State::load_dir(req.outdir)?;
    let truth = read_truth(req.truth_path)?;
    let (faces, vertices) = (state.segmentation.face_count, state.vertex_count);
    let domain = match req.on {
        Some(d) => d,
        None if truth.len() == faces && truth.len() == vertices => {
            return Err(Error::file(
                req.truth_path,
                format!(
                    "{faces} labels fit both faces and vertices; say which with --on face|vertex"
                ),
            ))
        }
        None if truth.len() == faces => Domain::Face,
        None if truth.len() == vertices => Domain::Vertex,
        None => {
            return Err(Error::file(
                req.truth_path,
                format!(
                    "{} labels, but the mesh has {faces} faces and {vertices} vertices",
                    truth.len()
                ),
            ))
        }
    };
    let expected = if domain == Domain::Face {
        faces
    } else {
        vertices
    };
    if truth.len() != expected {
        return Err(Error::file(
            req.truth_path,
            format!(
                "{} labels, but --on {1} needs {expected}, one per {1} of the segmented mesh (a truth for a welded copy of an unwelded export, or the other way round, has another count)",
                truth.len(),
                domain.name()
            ),
        ));
    }
    if truth.iter().all(|&l| l < 0) {
        return Err(Error::file(
            req.truth_path,
            format!(
                "no labelled {0} to score: all {1} labels are −1 (unlabelled); give labels ≥ 0 for the {2} to score",
                domain.name(),
                truth.len(),
                domain.plural()
            ),
        ));
    }
    let (predicted, predicted_from, level) = if req.segments_from_truth {
        let mut distinct: Vec<i64> = truth.iter().copied().filter(|&l| l >= 0).collect();
        distinct.sort_unstable();
        distinct.dedup();
        let d = distinct.len();
        let (lo, hi) = hierarchy::count_range(&state.segmentation);
        if d < lo || d > hi {
            return Err(Error::file(
                req.truth_path,
                format!("the truth has {d} segments; the hierarchy offers {lo} to {hi}"),
            ));
        }
        let cut = hierarchy::labels_at(&state.segmentation, &state.t1_labels, d)?;
        // The level's labels as `relabel --segments` writes them.
        let (face_labels, vertex_labels) = crate::hierarchy::relabel::level_labels(&state, cut);
        let labels: Vec<i64> = match domain {
            Domain::Face => face_labels.iter().map(|&l| l as i64).collect(),
            Domain::Vertex => vertex_labels.into_iter().map(i64::from).collect(),
        };
        let mut seen: Vec<i64> = labels.iter().copied().filter(|&l| l >= 0).collect();
        seen.sort_unstable();
        seen.dedup();
        let lost = d - seen.len().min(d);
        let mut from = format!("hierarchy level with {d} segments (the truth's count)");
        if lost > 0 {
            // A vertex takes the label of its faces (the majority, or on a rigid run the best
            // fit among them): a segment too small to win any vertex never shows there.
            // The rigid method writes faces that follow its vertex labels, so they lack them too.
            let faces = if state.method == crate::method::Method::Rigid {
                "; the written faces follow the vertex labels, so those segments are not among the faces either"
            } else {
                "; score face truth with --on face to see them all"
            };
            from.push_str(&format!(
                "; {lost} of them win no vertex (each is too small to be the label of any vertex's faces), so only {} appear in the labels{faces}",
                seen.len()
            ));
        }
        (labels, from, Some((d, lost)))
    } else {
        let name = if domain == Domain::Face {
            "face_labels.npy"
        } else {
            "vertex_labels.npy"
        };
        let path = req
            .predicted
            .map_or(req.outdir.join(name), Path::to_path_buf);
        let labels = if req.predicted.is_some() {
            read_truth(&path)?
        } else {
            let labels = read_npy_ints(&path)?;
            check_labels(&path, &labels)?;
            labels
        };
        if labels.len() != expected {
            return Err(Error::file(
                &path,
                format!(
                    "{} labels, but the state's mesh has {expected}; re-run `rigidseg segment`",
                    labels.len()
                ),
            ));
        }
        (
            labels,
            req.predicted
                .map_or(name.to_string(), |p| p.display().to_string()),
            None,
        )
    };
    let weight = match domain {
        Domain::Face => face_areas(&state),
        Domain::Vertex => vec![1.0; vertices],
    };
    let comparison = compare(&truth, &predicted, &weight);
    if comparison.elements == 0 {
        return Err(Error::file(
            req.truth_path,
            format!(
                "no labelled {0} to score: every {0} the truth labels is unlabelled (−1) in the prediction",
                domain.name()
            ),
        ));
    }
    Ok(Evaluation {
        domain,
        predicted_from,
        level,
        comparison,
        predicted_not_connected: disconnected_segments(&state, domain, &predicted),
        truth_not_connected: disconnected_segments(&state, domain, &truth),
    })
}

impl Evaluation {
    pub fn to_json(&self) -> Value {
        let c = &self.comparison;
        let spread =
            |s: crate::eval::metrics::Spread| json!({"mean": s.mean, "min": s.min, "max": s.max});
        json!({
            "on": self.domain.name(),
            "weights": if self.domain == Domain::Face { "rest-pose face area" } else { "one per vertex" },
            "predicted_from": self.predicted_from,
            "elements": c.elements,
            "unlabelled": c.unlabelled,
            "unassigned": c.unassigned,
            "total_weight": c.total_weight,
            "segments": {
                "truth": c.truth_segments,
                "predicted": c.predicted_segments,
                "predicted_not_connected": self.predicted_not_connected,
                "truth_not_connected": self.truth_not_connected,
                "level": self.level.map(|l| l.0),
                "level_segments_without_vertices": self.level.map(|l| l.1),
            },
            "coverage": spread(c.coverage),
            "purity": spread(c.purity),
            "ari": c.adjusted_rand_index,
            "rand_index": c.rand_index,
            "rand_index_error": 1.0 - c.rand_index,
            "hamming": {"distance": c.hamming_distance, "missing_rate": c.missing_rate, "false_alarm_rate": c.false_alarm_rate},
            "gce": c.gce,
            "lce": c.lce,
            "truth_detail": c.truth_detail.iter().map(|t| json!({
                "label": t.label, "weight": t.weight, "best_predicted": t.best_predicted, "covered": t.covered,
            })).collect::<Vec<_>>(),
        })
    }

    /// A few lines for a terminal.
    pub fn summary(&self) -> String {
        let c = &self.comparison;
        let pct = |x: f64| format!("{:.1}%", 100.0 * x);
        let weights = if self.domain == Domain::Face {
            "faces, area-weighted"
        } else {
            "vertices"
        };
        [
            format!("rigidseg eval: {} {weights} ({} unlabelled, {} unassigned left out); predicted: {}", c.elements, c.unlabelled, c.unassigned, self.predicted_from),
            format!(
                "  segments: truth {}, predicted {} ({} not connected)",
                c.truth_segments, c.predicted_segments, self.predicted_not_connected
            ),
            format!("  coverage (truth segment in its best predicted one): mean {} min {} max {}", pct(c.coverage.mean), pct(c.coverage.min), pct(c.coverage.max)),
            format!("  purity (predicted segment in its best truth one):   mean {} min {} max {}", pct(c.purity.mean), pct(c.purity.min), pct(c.purity.max)),
            format!(
                "  adjusted Rand index {:.4}; Rand index {:.4}; Hamming {:.4} (missing {:.4}, false alarm {:.4}); GCE {:.4}; LCE {:.4}",
                c.adjusted_rand_index, c.rand_index, c.hamming_distance, c.missing_rate, c.false_alarm_rate, c.gce, c.lce
            ),
        ]
        .join("\n")
    }
}
