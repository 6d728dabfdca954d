//! Looking at a result: a PNG preview rendered in software ([`preview`]) and a self-contained
//! WebGL page with a part-count slider ([`html`]). Both read an output folder alone.

pub mod font;
pub mod html;
pub mod palette;
pub mod preview;
pub mod raster;
pub mod written;

use crate::error::{Error, Result};
use crate::io::state::{State, STATE_FILE};
use crate::mesh::Mesh;
use std::path::Path;

/// What the views show: a mesh, a label per face and, when the folder has one, the state (for
/// the hierarchy) and report.json.
pub struct Scene {
    pub mesh: Mesh,
    pub face_labels: Vec<u32>,
    pub segments: usize,
    pub state: Option<State>,
    pub report: Option<serde_json::Value>,
    /// The axis drawn upright when the user names it (`--up`), over the stage's.
    pub up: Option<glam::DVec3>,
}

/// The scene of `outdir`. The mesh is `mesh` (an OBJ with the run's faces, e.g. another pose)
/// when given, else the rest mesh in state.rsg. The labels are the hierarchy's level with
/// `segments` segments when given (needs state.rsg), else face_labels.npy.
pub fn load_scene(
    outdir: &Path,
    mesh_path: Option<&Path>,
    segments: Option<usize>,
) -> Result<Scene> {
    if !outdir.is_dir() {
        return Err(Error::file(outdir, "no such directory"));
    }
    if let Some(e) = crate::io::state::per_mesh_folders(outdir, "give one of them") {
        return Err(e);
    }
    let state = if outdir.join(STATE_FILE).exists() {
        Some(State::load_dir(outdir)?)
    } else {
        None
    };
    let mesh = match (mesh_path, &state) {
        (Some(path), _) => {
            crate::source::open::refuse_foreign(path)?;
            crate::io::obj::read_mesh(path)?
        }
        (None, Some(s)) => s.mesh(),
        (None, None) => {
            return Err(Error::file(
                outdir.join(STATE_FILE),
                "missing, so there is no rest mesh: give --mesh REST.obj",
            ))
        }
    };
    let faces = mesh.face_count();
    let labels_path = outdir.join("face_labels.npy");
    let face_labels = match (segments, &state) {
        (Some(d), Some(s)) => {
            let cut = crate::hierarchy::labels_at(&s.segmentation, &s.t1_labels, d)?;
            crate::hierarchy::relabel::level_labels(s, cut).0
        }
        (Some(_), None) => {
            return Err(Error::file(
                outdir.join(STATE_FILE),
                "missing: --segments needs the hierarchy a `rigidseg segment` run stores there",
            ))
        }
        (None, _) if labels_path.exists() => {
            let raw = crate::io::output::read_npy_ints(&labels_path)?;
            checked_labels(&raw, faces).map_err(|e| Error::file(&labels_path, e))?
        }
        (None, Some(s)) => s.segmentation.face_labels.clone(),
        (None, None) => return Err(Error::file(&labels_path, "missing")),
    };
    if face_labels.len() != faces {
        // Only reachable with --mesh: the state's labels are for the state's own mesh.
        return Err(Error::msg(format!(
            "{}: {faces} faces, but {} holds {} face labels (give the run's rest mesh)",
            mesh_path.map_or_else(|| outdir.display(), |m| m.display()),
            outdir.display(),
            face_labels.len()
        )));
    }
    let segments = face_labels.iter().max().map_or(0, |&m| m as usize + 1);
    let report = crate::io::read_input(&outdir.join("report.json"))
        .ok()
        .and_then(|t| serde_json::from_slice(&t).ok())
        .or_else(|| {
            state
                .as_ref()
                .and_then(|s| serde_json::from_str(&s.report).ok())
        });
    Ok(Scene {
        mesh,
        face_labels,
        segments,
        state,
        report,
        up: None,
    })
}

/// Labels from a file: one per face, each in 0..faces (so counts sized by them are bounded).
fn checked_labels(raw: &[i64], faces: usize) -> std::result::Result<Vec<u32>, String> {
    if raw.len() != faces {
        return Err(format!(
            "{} labels, but the mesh has {faces} faces",
            raw.len()
        ));
    }
    raw.iter()
        .enumerate()
        .map(|(i, &l)| {
            if l < 0 || l as usize >= faces {
                Err(format!("face {i}: label {l} is outside 0..{faces}"))
            } else {
                Ok(l as u32)
            }
        })
        .collect()
}

impl Scene {
    /// The axis drawn upright: the user's (`--up`), else the mesh's axis that points up in its
    /// USD stage (report.json's `usd.up_axis`).
    pub fn up_axis(&self) -> Option<glam::DVec3> {
        self.up
            .or_else(|| up_vector(self.report.as_ref()?["usd"]["up_axis"].as_str()?))
    }

    /// Faces in each segment, by label.
    pub fn sizes(&self) -> Vec<u32> {
        crate::method::labels::label_sizes(&self.face_labels)
    }

    /// A palette colour per segment, neighbours (faces sharing an edge) differing.
    pub fn colours(&self) -> Vec<[u8; 3]> {
        segment_colours(&self.mesh, &self.face_labels, &self.sizes())
    }
}

/// A palette colour per segment (labels 0..sizes.len()), neighbours (faces sharing an edge)
/// differing.
pub fn segment_colours(mesh: &Mesh, face_labels: &[u32], sizes: &[u32]) -> Vec<[u8; 3]> {
    let dual = crate::method::topology::dual_graph(mesh);
    let pairs = palette::adjacent_pairs(dual.arcs.iter().map(|a| a.faces), face_labels);
    palette::colour_segments(sizes, &pairs)
        .into_iter()
        .map(|c| palette::PALETTE[c as usize])
        .collect()
}

/// The axis report.json's `usd.up_axis` names ("X", "Y" or "Z").
pub fn up_vector(axis: &str) -> Option<glam::DVec3> {
    match axis {
        "Z" => Some(glam::DVec3::Z),
        "Y" => Some(glam::DVec3::Y),
        "X" => Some(glam::DVec3::X),
        _ => None,
    }
}
