//! `relabel`: new labels and report from the stored state, without re-reading frames — at any
//! count of the hierarchy, or re-cut/re-merged at new thresholds.

use crate::error::{Error, Result};
use crate::hierarchy;
use crate::io::state::State;
use crate::mesh::Mesh;
use crate::method::face_labels::EdgeLinks;
use crate::method::piece_sums::PieceSums;
use crate::method::robust_labels::LabelSetup;
use crate::method::Method;
use serde_json::{json, Map, Value};
use std::path::Path;
use std::time::Instant;

/// What to derive the labels from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// The hierarchy level with this many segments.
    Segments(usize),
    /// Re-cut at `t1` (default: stored) and re-merge at `t2` (default: refitted).
    Thresholds { t1: Option<f64>, t2: Option<f64> },
}

#[derive(Debug, Clone)]
pub struct Relabelled {
    pub face_labels: Vec<u32>,
    pub vertex_labels: Vec<i32>,
    /// report.json: the segment run's report with the segmentation fields replaced.
    pub report: Value,
}

/// Labels and report for `request`. `from` and `load_seconds` only go into the report.
pub fn relabel(
    state: &State,
    request: Request,
    from: &Path,
    load_seconds: f64,
) -> Result<Relabelled> {
    let base = &state.segmentation;
    let mut report = match serde_json::from_str::<Value>(&state.report) {
        Ok(Value::Object(m)) => m,
        _ => {
            return Err(Error::msg(
                "the state's stored report is not a JSON object; re-run `rigidseg segment`",
            ))
        }
    };
    // A level `segment --segments` wrote is replaced by this one.
    report.remove("level");
    let start = Instant::now();
    let (lo, hi) = hierarchy::count_range(base);
    let mut detail = Map::new();
    detail.insert("from".into(), json!(from.display().to_string()));
    detail.insert(
        "base".into(),
        json!({"t1": base.t1, "t2": base.t2, "d1": base.d1, "d2": base.d2}),
    );
    detail.insert("hierarchy_segments".into(), json!({"min": lo, "max": hi}));
    let face_labels = match request {
        Request::Segments(d) => {
            let labels = hierarchy::labels_at(base, &state.t1_labels, d)?;
            report.insert("labels_from".into(), json!("relabel --segments"));
            labels
        }
        Request::Thresholds { t1, t2 } => {
            // The rigid method's t1 is its merge-cost threshold; it merges no small segments.
            let t2 = if state.method == Method::Rigid {
                if t2.is_some() {
                    return Err(Error::msg(
                        "--t2: a rigid-method run merges no small segments; use --segments N or --t1 (a merge-cost threshold, see `rigidseg levels`)",
                    ));
                }
                Some(0.0)
            } else {
                t2
            };
            let seg = hierarchy::rethreshold(base, &state.t1_labels, t1, t2)?;
            if t1.is_some() {
                report.insert("t1_source".into(), json!("user (relabel)"));
            }
            // A rigid run's t2 stays what it was: it merges no small segments.
            if state.method != Method::Rigid {
                let t2_source = if t2.is_some() {
                    "user (relabel)"
                } else {
                    "gaussian fit to t1 segment sizes"
                };
                report.insert("t2_source".into(), json!(t2_source));
            }
            for (k, v) in [
                ("t1", json!(seg.t1)),
                ("t2", json!(seg.t2)),
                ("d1", json!(seg.d1)),
                ("d2", json!(seg.d2)),
            ] {
                report.insert(k.into(), v);
            }
            report.insert("merges".into(), json!(seg.merges.len()));
            detail.insert("t1".into(), json!(t1));
            detail.insert("t2".into(), json!(t2));
            let how = match (state.method, t1) {
                (Method::Rigid, _) => {
                    "the merge order cut at the new t1: the merges costing more (ΔE) undone"
                }
                (_, Some(_)) => {
                    "tree re-cut at the new t1, then merged at t2 from the new t1 components"
                }
                (_, None) => "stored t1 components re-merged at the new t2",
            };
            detail.insert("how".into(), json!(how));
            report.insert(
                "labels_from".into(),
                json!(if t1.is_some() {
                    "relabel --t1"
                } else {
                    "relabel --t2"
                }),
            );
            seg.face_labels
        }
    };
    let label_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let (face_labels, vertex_labels) = level_labels(state, face_labels);
    let vertex_seconds = start.elapsed().as_secs_f64();
    let sizes = crate::method::labels::label_sizes(&face_labels);
    let segments = sizes.len();
    if let Request::Segments(d) = request {
        detail.extend(level_detail(state, d, segments));
    }
    report.insert("segments".into(), json!(segments));
    report.insert("segment_sizes".into(), json!(sizes));
    report.insert("relabel".into(), Value::Object(detail));
    if let Some(seconds) = report.remove("seconds") {
        report.insert("segment_seconds".into(), seconds);
    }
    report.insert(
        "seconds".into(),
        json!({"load_state": load_seconds, "labels": label_seconds, "vertex_labels": vertex_seconds}),
    );
    Ok(Relabelled {
        face_labels,
        vertex_labels,
        report: Value::Object(report),
    })
}

/// What report.json says of the level of `d` segments of `state`'s hierarchy, written with
/// `written` segments: the count, the joins it takes from single faces, how it stands to the
/// base, and why it holds fewer segments when it does.
pub fn level_detail(state: &State, d: usize, written: usize) -> Map<String, Value> {
    let base = &state.segmentation;
    let mut detail = Map::new();
    detail.insert("segments".into(), json!(d));
    detail.insert("joins".into(), json!(base.face_count - d));
    detail.insert(
        "how".into(),
        json!(describe_level(state.method, base.d1, base.d2, d)),
    );
    if written < d {
        let mut note = sliver_note(d, written);
        if let Some((finer, count)) = first_level_writing(state, d) {
            note.push_str(&format!("; `--segments {finer}` writes {count}"));
            detail.insert("writes_that_many_at".into(), json!(finer));
        }
        detail.insert("note".into(), json!(note));
    }
    detail
}

/// How far finer than the level asked for to look for one written with as many segments.
const FINER_LEVELS_TRIED: usize = 16;

/// The first level finer than `d` (within [`FINER_LEVELS_TRIED`]) written with at least `d`
/// segments, and how many: what to ask for when the level of `d` writes fewer (a rigger who
/// wants one part per bone).
fn first_level_writing(state: &State, d: usize) -> Option<(usize, usize)> {
    let fit = LevelFit::new(state)?;
    let setup = fit.setup();
    let (_, finest) = hierarchy::count_range(&state.segmentation);
    (d + 1..=finest.min(d + FINER_LEVELS_TRIED)).find_map(|e| {
        let cut = hierarchy::labels_at(&state.segmentation, &state.t1_labels, e).ok()?;
        let (faces, _) = fit.labels(&setup, cut);
        let count = crate::method::labels::label_sizes(&faces).len();
        (count >= d).then_some((e, count))
    })
}

/// Why a rigid level of `level` segments is written with fewer (`written`).
fn sliver_note(level: usize, written: usize) -> String {
    let lost = match level - written {
        1 => "one of its segments holds no vertex of its own (a blend sliver".to_string(),
        k => format!("{k} of its segments hold no vertex of their own (blend slivers"),
    };
    format!(
        "the level with {level} segments is written with {written}: {lost} whose vertices fit their neighbours better), and faces follow the vertex labels"
    )
}

/// The labels a level of `state`'s hierarchy is written with, from its cut (`face_labels`): the
/// vertex labels ([`level_vertex_labels`]) and, on a rigid run, faces that follow them
/// ([`crate::method::face_labels`]), as `segment` writes its own level.
pub fn level_labels(state: &State, face_labels: Vec<u32>) -> (Vec<u32>, Vec<i32>) {
    if let Some(fit) = LevelFit::new(state) {
        return fit.labels(&fit.setup(), face_labels);
    }
    let vertex_labels = level_vertex_labels(state, &face_labels);
    if state.method != Method::Rigid {
        return (face_labels, vertex_labels);
    }
    // A rigid run without its frame sample: faces follow the majority labels.
    faces_following(state, &edge_links(state), &vertex_labels, &face_labels)
}

fn edge_links(state: &State) -> EdgeLinks {
    EdgeLinks::new(
        &state.face_starts,
        &state.face_vertices,
        &state.vertex_groups(),
    )
}

/// Faces of a rigid level (its cut `face_labels`) following its `vertex_labels`.
fn faces_following(
    state: &State,
    edges: &EdgeLinks,
    vertex_labels: &[i32],
    face_labels: &[u32],
) -> (Vec<u32>, Vec<i32>) {
    crate::method::face_labels::faces_following_vertices(
        &state.face_starts,
        &state.face_vertices,
        edges,
        &state.segmentation.tree,
        vertex_labels,
        face_labels,
    )
}

/// Vertex labels of a level (`face_labels`) of `state`'s hierarchy: on a rigid run with its
/// frame sample, border vertices by fit, as `segment` labels its own level (so `relabel` at
/// the base count gives `segment`'s labels); otherwise the majority of each vertex's faces.
/// Welded copies share a label either way.
pub fn level_vertex_labels(state: &State, face_labels: &[u32]) -> Vec<i32> {
    match LevelFit::new(state) {
        Some(fit) => fit.vertex_labels(&fit.setup(), face_labels),
        None => crate::method::weld::vertex_labels_welded(
            &state.face_starts,
            &state.face_vertices,
            &state.vertex_groups(),
            face_labels,
        ),
    }
}

/// What writing levels of a rigid run with a frame sample needs that is the same at every
/// level (the rest pose fitted against, the mesh the labels are fitted on, the pieces' moments,
/// the links between faces): found once when many levels are written (the viewer's).
pub struct LevelFit<'a> {
    state: &'a State,
    /// The rest pose fitted against ([`crate::method::piece_sums::rest_for_fit`]).
    rest: Mesh,
    /// With welded copies, the mesh with every group one vertex
    /// ([`crate::method::reassign::label_mesh`]).
    welded: Option<(Mesh, Vec<u32>)>,
    piece_rows: Option<PieceSums>,
    /// Found on first use (vertex labels alone do not need them).
    edges: std::sync::OnceLock<EdgeLinks>,
}

impl<'a> LevelFit<'a> {
    /// None unless `state` is a rigid run with its frame sample.
    pub fn new(state: &'a State) -> Option<LevelFit<'a>> {
        if state.method != Method::Rigid || state.sample.is_empty() {
            return None;
        }
        let mesh = state.mesh();
        let rest = crate::method::piece_sums::rest_for_fit(&mesh, &state.sample)
            .0
            .into_owned();
        let welded = (!state.label_groups.is_empty()).then(|| {
            let groups = state.vertex_groups();
            let fitted = crate::method::reassign::label_mesh(&rest, Some(&groups)).into_owned();
            (fitted, groups)
        });
        Some(LevelFit {
            state,
            rest,
            welded,
            piece_rows: state.piece_sums(),
            edges: std::sync::OnceLock::new(),
        })
    }

    /// The vertex labels' setup on the mesh they are fitted on (it borrows this).
    pub fn setup(&self) -> LabelSetup<'_> {
        let mesh = self.welded.as_ref().map_or(&self.rest, |(m, _)| m);
        LabelSetup::new(mesh, &self.state.sample, crate::pipeline::default_threads())
    }

    /// [`level_vertex_labels`] with this fit's `setup`.
    pub fn vertex_labels(&self, setup: &LabelSetup, face_labels: &[u32]) -> Vec<i32> {
        // A level made of whole pieces takes its segments' moments from the stored pieces'
        // rows (a sum over pieces, no pass over the faces), as `segment` does at its own level.
        let level_sums = match (&self.state.pieces, &self.piece_rows) {
            (Some(p), Some(rows)) if self.welded.is_none() => {
                level_of_pieces(&p.of_face, face_labels, rows.count)
                    .map(|of_piece| crate::method::rigid_segment::group_sums(rows, &of_piece))
            }
            _ => None,
        };
        crate::method::reassign::fitted_labels_with(
            setup,
            &self.state.sample,
            face_labels,
            self.welded.as_ref().map(|(_, g)| &g[..]),
            level_sums.as_ref(),
            crate::pipeline::default_threads(),
        )
    }

    /// [`level_labels`] with this fit's `setup`.
    pub fn labels(&self, setup: &LabelSetup, face_labels: Vec<u32>) -> (Vec<u32>, Vec<i32>) {
        let vertex_labels = self.vertex_labels(setup, &face_labels);
        let edges = self.edges.get_or_init(|| edge_links(self.state));
        faces_following(self.state, edges, &vertex_labels, &face_labels)
    }
}

/// The label of every piece, when each piece lies inside one segment of `face_labels`.
fn level_of_pieces(of_face: &[u32], face_labels: &[u32], pieces: usize) -> Option<Vec<u32>> {
    let mut of_piece = vec![u32::MAX; pieces];
    for (&p, &l) in of_face.iter().zip(face_labels) {
        let slot = of_piece.get_mut(p as usize)?;
        if *slot != u32::MAX && *slot != l {
            return None;
        }
        *slot = l;
    }
    (!of_piece.contains(&u32::MAX)).then_some(of_piece)
}

/// Which of the method's moves a level amounts to, relative to the base.
fn describe_level(method: Method, d1: usize, d2: usize, d: usize) -> String {
    if method == Method::Rigid {
        // The join tree is the rigidity merge order: a level undoes or adds merges.
        let merges = |n: usize| {
            if n == 1 {
                "merge".to_string()
            } else {
                format!("{n} merges")
            }
        };
        return match d.cmp(&d2) {
            std::cmp::Ordering::Equal => "the base segmentation".into(),
            std::cmp::Ordering::Greater => {
                format!("the base with its last {} undone", merges(d - d2))
            }
            std::cmp::Ordering::Less => {
                format!("the base joined further by the next {}", merges(d2 - d))
            }
        };
    }
    if d == d2 {
        "the base segmentation (d2)".into()
    } else if d == d1 {
        "the t1 cut before merging (d1)".into()
    } else if d > d2 && d < d1 {
        format!("the last {} of the base's t2 merges undone", d - d2)
    } else if d > d1 {
        format!(
            "the t1 cut with its {} heaviest uncut tree arcs also cut",
            d - d1
        )
    } else {
        format!(
            "the base merged further along its {} lightest remaining cut arcs",
            d2 - d
        )
    }
}
