//! What a run owns in its OUTDIR. A `segment` run (and `relabel -o NEW`) leaves OUTDIR holding
//! exactly its own outputs: files rigidseg writes ([`OUTPUT_NAMES`]) that this run did not write
//! are removed once the new outputs are in place — at the top of OUTDIR and in the per-mesh
//! folders an earlier `--all-meshes` run listed in its meshes.json, which are then removed if
//! empty. Nothing else is touched: a file or folder rigidseg does not write stays, so OUTDIR may
//! be shared with a user's own files. A failed run removes nothing (the old outputs stay whole).

use crate::error::{Error, Result};
use std::path::{Component, Path, PathBuf};

/// Every file name rigidseg writes into an output folder.
pub const OUTPUT_NAMES: &[&str] = &[
    "face_labels.npy",
    "vertex_labels.npy",
    "report.json",
    crate::io::state::STATE_FILE,
    crate::usd::MESH_INDEX,
    "coverage.json",
    "preview.png",
    "motion.npy",
    "frames.npy",
    "motion_labels.npy",
];

/// Outputs that describe the labels (a picture, their rigid motion): stale once a `relabel`
/// in place changes the labels, so it removes them.
pub const FROM_LABELS: [&str; 4] = [
    "preview.png",
    "motion.npy",
    "frames.npy",
    "motion_labels.npy",
];

/// The files `segment` writes into one mesh's folder (the state last).
pub const SEGMENT_FILES: [&str; 4] = [
    "face_labels.npy",
    "vertex_labels.npy",
    "report.json",
    crate::io::state::STATE_FILE,
];

/// [`SEGMENT_FILES`] as the `written` list of a single-mesh run.
pub fn written_by_segment() -> Vec<PathBuf> {
    SEGMENT_FILES.iter().map(PathBuf::from).collect()
}

/// rigidseg outputs found in OUTDIR before a run wrote anything (paths relative to OUTDIR).
#[derive(Debug, Default)]
pub struct Previous {
    files: Vec<PathBuf>,
    folders: Vec<PathBuf>,
}

impl Previous {
    /// Looks at OUTDIR before the run writes: its top-level outputs and, through an earlier
    /// meshes.json, the per-mesh folders and their outputs.
    pub fn scan(outdir: &Path) -> Previous {
        let mut prev = Previous::default();
        prev.add_outputs(outdir, Path::new(""));
        for dir in listed_mesh_dirs(&outdir.join(crate::usd::MESH_INDEX)) {
            prev.add_outputs(outdir, &dir);
            let mut d = dir.as_path();
            while !d.as_os_str().is_empty() {
                if !prev.folders.iter().any(|f| f == d) {
                    prev.folders.push(d.to_path_buf());
                }
                d = d.parent().unwrap_or(Path::new(""));
            }
        }
        // Deepest first, so a parent is tried only after its children.
        prev.folders
            .sort_by_key(|f| std::cmp::Reverse(f.components().count()));
        prev
    }

    fn add_outputs(&mut self, outdir: &Path, dir: &Path) {
        for name in OUTPUT_NAMES {
            let rel = dir.join(name);
            if outdir.join(&rel).is_file() && !self.files.contains(&rel) {
                self.files.push(rel);
            }
        }
    }

    /// After the run's outputs are in place: removes the earlier outputs it did not rewrite
    /// (`written`, relative to OUTDIR) and the per-mesh folders left empty. Returns what went.
    pub fn remove_stale(&self, outdir: &Path, written: &[PathBuf]) -> Result<Vec<PathBuf>> {
        let mut removed = Vec::new();
        for rel in self.files.iter().filter(|f| !written.contains(f)) {
            let path = outdir.join(rel);
            match std::fs::remove_file(&path) {
                Ok(()) => removed.push(rel.clone()),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(Error::file(
                        &path,
                        format!("cannot remove this output of an earlier run: {e}"),
                    ))
                }
            }
        }
        for rel in &self.folders {
            // Only empty folders go: anything a user put there keeps its folder.
            let _ = std::fs::remove_dir(outdir.join(rel));
        }
        Ok(removed)
    }
}

/// The `dir` entries of an earlier meshes.json that stay inside OUTDIR; an unreadable index
/// lists nothing (its folders are then left alone).
fn listed_mesh_dirs(index: &Path) -> Vec<PathBuf> {
    let Ok(text) = crate::io::read_input(index) else {
        return Vec::new();
    };
    let Ok(value) = serde_json::from_slice::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    value["meshes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m["dir"].as_str())
        .map(PathBuf::from)
        .filter(|d| {
            !d.as_os_str().is_empty() && d.components().all(|c| matches!(c, Component::Normal(_)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_outputs_go_and_user_files_stay() {
        let dir = std::env::temp_dir().join(format!("rigidseg-owned-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mesh = dir.join("World/Body");
        std::fs::create_dir_all(&mesh).unwrap();
        for f in ["face_labels.npy", "report.json", "notes.txt"] {
            std::fs::write(dir.join(f), b"x").unwrap();
            std::fs::write(mesh.join(f), b"x").unwrap();
        }
        std::fs::write(
            dir.join("meshes.json"),
            br#"{"meshes": [{"dir": "World/Body"}, {"dir": "../escape"}]}"#,
        )
        .unwrap();
        let prev = Previous::scan(&dir);
        let written = [
            PathBuf::from("report.json"),
            PathBuf::from("face_labels.npy"),
        ];
        let removed = prev.remove_stale(&dir, &written).unwrap();
        assert_eq!(removed.len(), 3, "{removed:?}"); // meshes.json and the mesh's two outputs
        assert!(dir.join("report.json").exists() && dir.join("notes.txt").exists());
        assert!(!dir.join("meshes.json").exists());
        assert!(
            mesh.join("notes.txt").exists(),
            "user files stay, and so does their folder"
        );
        std::fs::remove_file(mesh.join("notes.txt")).unwrap();
        prev.remove_stale(&dir, &written).unwrap();
        assert!(!dir.join("World").exists(), "empty mesh folders go");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
