//! Warnings for results that are almost certainly not what the user wanted (report.json's
//! "warnings", also on stderr).

use super::{Prepared, SegmentOptions, WeldReport};
use crate::method::float_scale::FAR_FROM_THE_REST;
use crate::method::segmentation::Segmentation;
use crate::method::topology::MAX_FACES_PER_EDGE;
use crate::method::Method;

/// A rest pose whose box diagonal is more than this many median edges long is warned about: a
/// far piece makes the fits about the box centre lose precision (film meshes are at about 10⁴).
const FAR_APART_SIDES: f64 = 1e5;

/// Weights above this (radians, about 11°) on some arc: the mesh clearly bends somewhere.
const CLEARLY_BENDS: f32 = 0.2;

/// Warnings for results that are almost certainly not what the user wanted (`weights`: those of
/// the arcs left after cuts; `linked`: the mesh's separate pieces when bridges joined them).
pub(super) fn degenerate_warnings(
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

/// A whole-mesh misfit (RMS, fraction of the rest diagonal) under this, with no edge bending
/// by a degree, means the frames barely move: parts found there may be noise, not joints.
/// The articulated clips we have sit at 2.5–10 % from their bind poses and a Mixamo idle at
/// 0.27 % from its own first frame; a glTF clip keyed on two nearly equal frames at 0.05 %.
const BARELY_MOVES: f64 = 1e-3;
/// ... and no arc's weight above this (radians, 1°): a small part moving alone (a jaw) still
/// bends the edges at its border by degrees while the whole mesh hardly departs from one motion.
const HARDLY_BENDS: f32 = std::f32::consts::PI / 180.0;

/// A warning when the rigid method split a mesh that barely moves (`misfit`:
/// [`crate::method::rigid_segment::misfit_as_one`]; `weights`: the live arcs').
pub(super) fn barely_moves_warning(
    misfit: f64,
    weights: &[f32],
    segments: usize,
    frames: usize,
) -> Option<String> {
    let bends = weights.iter().fold(0.0f32, |m, &w| m.max(w));
    (segments > 1 && frames > 1 && misfit < BARELY_MOVES && bends < HARDLY_BENDS).then(|| {
        format!(
            "the frames barely move: the whole mesh follows one rigid motion within {:.3} % of its size (RMS over {frames} sampled frames) and no edge bends by more than {:.2}°, so these {segments} segments rest on motion too small to tell joints from noise; check that the frames read are the animation (`--frames`; a clip keyed on one or two frames, or a cache of the rest pose, reads like this)",
            misfit * 100.0,
            bends.to_degrees()
        )
    })
}
