//! The viewer page: one HTML file holding the mesh, the hierarchy's joins down from d1 (on a
//! rigid-method run, from up to 256 segments) and the
//! viewer's script (plain WebGL 2, no libraries, nothing fetched). Arrays are embedded as base64
//! of little-endian binary; the page computes the labels of any count from 1 (or the component
//! count) to d1 with a union-find over the t1 components, the hierarchy's cut. A rigid run's
//! written labels are not its cut (faces follow fitted vertices): the page carries them at the
//! file's count and near it as corrections of the cut ([`super::written`]).

use super::{preview, Scene};
use crate::error::{Error, Result};
use crate::hierarchy::turns::split_turns;
use serde_json::{json, Value};

const TEMPLATE: &str = include_str!("viewer.html");
const DATA_MARK: &str = "/*RIGIDSEG_DATA*/";
/// At most this many animation frames are embedded...
pub const MAX_FRAMES: usize = 32;
/// ...and at most this many bytes of them (before base64), so a page stays openable.
pub const MAX_FRAME_BYTES: usize = 48 << 20;

/// `count` frames of `source`, evenly spaced from the first to the last (all when it has fewer).
pub fn sample_frames(
    mut source: Box<dyn crate::source::FrameSource>,
    count: usize,
) -> Result<Vec<Vec<f32>>> {
    if !(1..=MAX_FRAMES).contains(&count) {
        return Err(Error::msg(format!(
            "--play-frames {count}: give 1 to {MAX_FRAMES}"
        )));
    }
    let total = source.frame_numbers().len();
    let bytes = count.min(total) * 12 * source.vertex_count();
    if bytes > MAX_FRAME_BYTES {
        return Err(Error::msg(format!(
            "--play-frames {count}: {} MB of positions, more than the page's {} MB cap; give fewer",
            bytes >> 20,
            MAX_FRAME_BYTES >> 20
        )));
    }
    let mut picks: Vec<usize> = if total <= count {
        (0..total).collect()
    } else if count == 1 {
        vec![0]
    } else {
        (0..count).map(|i| i * (total - 1) / (count - 1)).collect()
    };
    picks.dedup();
    let mut buf = crate::source::FrameBuf::Owned(Vec::new());
    let mut frames = Vec::with_capacity(picks.len());
    for i in picks {
        source.read_frame(i, &mut buf)?;
        frames.push(buf.as_slice().to_vec());
    }
    Ok(frames)
}

/// What the slider moves over.
struct Hierarchy {
    /// Per face: its t1 component (the finest level the slider offers), numbered by lowest face.
    components: Vec<u32>,
    /// Component pairs joined in order: the first `max − D` give D segments.
    joins: Vec<u32>,
    min: usize,
    max: usize,
    automatic: usize,
}

/// The finest count the slider offers on a rigid-method run, whose t1 level is its automatic
/// count (finer parts are still meaningful there: they split the least rigid joints first).
const RIGID_FINEST: usize = 256;

fn hierarchy(scene: &Scene) -> Result<Hierarchy> {
    match &scene.state {
        Some(s) => {
            let seg = &s.segmentation;
            let max = match s.method {
                crate::method::Method::Paper => seg.d1,
                crate::method::Method::Rigid => seg.face_count.min(seg.d1.max(RIGID_FINEST)),
            };
            let components = if max == seg.d1 {
                s.t1_labels.clone()
            } else {
                crate::hierarchy::labels_at(seg, &s.t1_labels, max)?
            };
            let order = seg.join_order();
            let joins = order[seg.face_count - max..]
                .iter()
                .flat_map(|&j| {
                    let a = seg.tree[j as usize];
                    [
                        components[a.faces[0] as usize],
                        components[a.faces[1] as usize],
                    ]
                })
                .collect();
            Ok(Hierarchy {
                components,
                joins,
                min: seg.min_segments(),
                max,
                automatic: seg.d2,
            })
        }
        // Labels without a state: that one count only.
        None => Ok(Hierarchy {
            components: scene.face_labels.clone(),
            joins: Vec::new(),
            min: scene.segments,
            max: scene.segments,
            automatic: scene.segments,
        }),
    }
}

/// On a rigid run, per count from `min` to `max`: how far apart the two sides of the split that
/// reaches it turn, `[degrees, faces of the smaller side]` ([`split_turns`]), null where it is
/// not known (the fewest count; a split inside a piece). Null without pieces.
fn turns_json(scene: &Scene, min: usize, max: usize) -> Value {
    match scene.state.as_ref().and_then(|s| split_turns(s, min..=max)) {
        Some(turns) => turns
            .iter()
            .map(|t| t.map_or(Value::Null, |t| json!([t.degrees, t.faces[0]])))
            .collect(),
        None => Value::Null,
    }
}

/// Per-segment rigid residuals from report.json's "motion" section, when there is one:
/// `motion.segments` as objects with a label (`label` or `segment`) and a residual
/// (`rms_residual`, `residual`, `rms` or `max_residual`), or `motion.residuals` indexed by label.
/// They describe face_labels.npy, so they are shown only at its count.
fn residuals(report: Option<&Value>, segments: usize) -> Value {
    let Some(motion) = report.and_then(|r| r.get("motion")) else {
        return Value::Null;
    };
    let mut values = vec![Value::Null; segments];
    if let Some(list) = motion.get("residuals").and_then(Value::as_array) {
        for (v, r) in values.iter_mut().zip(list) {
            *v = r.clone();
        }
    }
    if let Some(list) = motion.get("segments").and_then(Value::as_array) {
        for item in list {
            let label = ["label", "segment"]
                .iter()
                .find_map(|k| item.get(*k)?.as_u64());
            let residual = ["rms_residual", "residual", "rms", "max_residual"]
                .iter()
                .find_map(|k| item.get(*k).filter(|v| v.is_number()));
            if let (Some(l), Some(r)) = (label, residual) {
                if let Some(slot) = values.get_mut(l as usize) {
                    *slot = r.clone();
                }
            }
        }
    }
    let units = motion.get("units").cloned().unwrap_or(Value::Null);
    json!({"values": values, "units": units})
}

fn le_u32(values: &[u32]) -> String {
    base64(
        &values
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )
}

fn le_f32(values: &[f32]) -> String {
    base64(
        &values
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(A[(n >> (18 - 6 * i)) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A viewer page and how many of its levels carry their written labels.
pub struct Page {
    pub html: String,
    pub fitted_levels: usize,
}

/// The level a folder's labels were written at by `segment --segments N` or `relabel
/// --segments N` (its report says which), where the slider starts unless told otherwise.
fn level_written(scene: &Scene) -> Option<usize> {
    let report = scene.report.as_ref()?;
    let level = report.get("level").or_else(|| report.get("relabel"))?;
    level.get("segments")?.as_u64().map(|d| d as usize)
}

/// The page for `scene`, the slider starting at `initial` (default: the level the folder's
/// labels were written at, else the automatic count), with `frames` (positions, 3 × vertices
/// each) to play.
pub fn page(
    scene: &Scene,
    name: &str,
    initial: Option<usize>,
    frames: &[Vec<f32>],
    fitted_levels: usize,
    progress: crate::progress::ProgressMode,
) -> Result<Page> {
    let h = hierarchy(scene)?;
    let start = initial
        .or_else(|| level_written(scene).filter(|&d| (h.min..=h.max).contains(&d)))
        .unwrap_or(h.automatic);
    if start < h.min || start > h.max {
        return Err(Error::msg(format!(
            "--segments {start}: the viewer's slider offers {} to {} segments",
            h.min, h.max
        )));
    }
    let mesh = &scene.mesh;
    let mut indices = Vec::with_capacity(3 * mesh.face_count());
    let mut tri_face = Vec::with_capacity(mesh.face_count());
    for f in 0..mesh.face_count() {
        let face = mesh.face(f);
        for i in 1..face.len().saturating_sub(1) {
            indices.extend_from_slice(&[face[0], face[i], face[i + 1]]);
            tri_face.push(f as u32);
        }
    }
    let all_triangles = tri_face.iter().enumerate().all(|(t, &f)| t == f as usize);
    let dual = crate::method::topology::dual_graph(mesh);
    let comp_pairs: Vec<u32> =
        super::palette::adjacent_pairs(dual.arcs.iter().map(|a| a.faces), &h.components)
            .into_iter()
            .flatten()
            .collect();
    let (up, front) = preview::upright_axes(&mesh.positions, scene.up_axis());
    // A rigid run's written labels are not a cut of its hierarchy (its faces follow its fitted
    // vertices): the page carries them at face_labels.npy's count and near it, as corrections
    // of the cut.
    let in_range = scene.segments >= h.min && scene.segments <= h.max;
    let rigid = scene
        .state
        .as_ref()
        .is_some_and(|s| s.method == crate::method::Method::Rigid);
    let arcs: Vec<[u32; 2]> = dual.arcs.iter().map(|a| a.faces).collect();
    let file_cut = match &scene.state {
        Some(s) if in_range => {
            crate::hierarchy::labels_at(&s.segmentation, &s.t1_labels, scene.segments).ok()
        }
        _ => None,
    };
    let same_as_cut = file_cut.as_ref().is_some_and(|c| *c == scene.face_labels);
    let file_level = match &file_cut {
        Some(cut) if rigid => {
            super::written::correction(scene.segments, cut, &scene.face_labels, &arcs)
        }
        _ => None,
    };
    // Near the file's count (and the slider's start), the levels as relabel writes them.
    let near = |n: usize| {
        n.abs_diff(scene.segments) <= fitted_levels || n.abs_diff(start) <= fitted_levels
    };
    let counts: Vec<usize> = (h.min..=h.max)
        .filter(|&n| near(n) && n != scene.segments)
        .collect();
    let written = match &scene.state {
        Some(s) if rigid && fitted_levels > 0 => super::written::written_levels(
            s,
            counts.iter().copied(),
            &arcs,
            crate::pipeline::default_threads(),
            progress,
        )?,
        _ => None,
    };
    // Levels shown as relabel writes them: those fitted (a level whose cut is what relabel
    // writes carries no correction) and face_labels.npy's own.
    let fitted = written
        .as_ref()
        .map_or(0, |_| counts.len() + in_range as usize);
    // Residuals belong to face_labels.npy's labels: shown at that count when the page shows
    // those labels there.
    let shown = scene.state.is_none() || file_level.is_some() || same_as_cut;
    let residual_count = shown.then_some(scene.segments);
    let written: Vec<_> = file_level
        .into_iter()
        .chain(written.unwrap_or_default())
        .collect();
    let written: Vec<Value> = written
        .iter()
        .map(|w| {
            json!({
                "count": w.count,
                "segments": w.segments,
                "remap": le_u32(&w.remap),
                "faces": le_u32(&w.faces),
                "labels": le_u32(&w.labels),
                "pairs": le_u32(&w.pairs),
            })
        })
        .collect();
    let data = json!({
        "name": name,
        "faces": mesh.face_count(),
        "vertices": mesh.vertex_count(),
        "min": h.min,
        "max": h.max,
        // The slider's finest count is the t1 cut only on the paper's method (a rigid run
        // offers finer levels than its cut).
        "max_is_d1": scene.state.as_ref().is_some_and(|s| h.max == s.segmentation.d1),
        "automatic": h.automatic,
        "initial": start,
        "hierarchy": scene.state.is_some(),
        "up": up.to_array(),
        "front": front.to_array(),
        "palette": super::palette::PALETTE,
        "positions": le_f32(&mesh.positions),
        "indices": le_u32(&indices),
        "triFace": if all_triangles { Value::Null } else { json!(le_u32(&tri_face)) },
        "components": le_u32(&h.components),
        "joins": le_u32(&h.joins),
        "componentPairs": le_u32(&comp_pairs),
        "written": written,
        "turns": turns_json(scene, h.min, h.max),
        "residuals": residuals(scene.report.as_ref(), scene.segments),
        "residualCount": residual_count,
        "frames": frames.len(),
        "framePositions": le_f32(&frames.concat()),
    });
    // Inside <script>, "</" could end the element early.
    let text = data.to_string().replace("</", "<\\/");
    Ok(Page {
        html: TEMPLATE.replacen(DATA_MARK, &text, 1),
        fitted_levels: fitted,
    })
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    #[test]
    fn residuals_come_from_either_motion_layout_and_are_null_without_one() {
        assert_eq!(
            super::residuals(Some(&json!({"segments": 2})), 2),
            json!(null)
        );
        assert_eq!(super::residuals(None, 2), json!(null));
        let listed = json!({"motion": {"segments": [{"label": 1, "rms_residual": 0.5}, {"segment": 0, "residual": 2}]}});
        assert_eq!(
            super::residuals(Some(&listed), 3)["values"],
            json!([2, 0.5, null])
        );
        let indexed = json!({"motion": {"residuals": [0.1, 0.2], "units": "cm"}});
        assert_eq!(
            super::residuals(Some(&indexed), 2),
            json!({"values": [0.1, 0.2], "units": "cm"})
        );
    }

    #[test]
    fn base64_matches_the_rfc_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(super::base64(raw.as_bytes()), enc);
        }
    }
}
