//! Alembic (.abc, Ogawa) archives: the animated PolyMesh or SubD meshes they hold, as a mesh
//! and a [`FrameSource`] streaming its `P` samples from a memory map.
//!
//! - Faces are `.faceCounts` / `.faceIndices` as stored (SubD: the control cage), polygons of any
//!   size; labels follow that face order.
//! - Positions are `P` in the mesh's own space: parent transforms are not applied (an animated
//!   parent moves the whole mesh rigidly and changes no label).
//! - Frames are the samples of `P`, numbered as a DCC shows them: time × frames per second of
//!   their time sampling (1 / time per cycle: at 24 fps the sample at 1/24 s is frame 1). Acyclic sampling
//!   has no rate: its samples are numbered 1, 2, … (`source.notes` says so).
//! - Samples are copied out of the map one at a time and the pages they occupied are released
//!   right after, so resident memory does not grow with the number of frames.

pub mod abc;
mod mesh;
pub mod ogawa;
mod together;
pub mod xform;

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use abc::{Archive, Property};
pub use mesh::MeshInfo;
use mesh::{fmt_frame, frame_numbers, mesh_info};
use ogawa::Container;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
pub use together::{Member, Together, TogetherSource};

/// An open archive: the map and the meshes in it.
pub struct AlembicFile {
    name: String,
    archive: Archive,
    /// Pages of a file map can be dropped after use (they fault back in from the page cache);
    /// those of an anonymous map cannot (they would read back as zeros).
    file_backed: bool,
    /// The mapped file, to see it shrink before a frame is read from the map (a mapped page
    /// past the end of a truncated file would raise SIGBUS).
    handle: Option<std::fs::File>,
    pub meshes: Vec<MeshInfo>,
}

impl AlembicFile {
    pub fn open(path: &Path) -> Result<AlembicFile> {
        let (file, _) = crate::io::open_regular(path)?;
        // SAFETY: the file is only read; a cache rewritten while we read it can yield wrong
        // numbers (every offset is still checked), as with any reader.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, &e))?;
        let mut archive = AlembicFile::from_map(&path.display().to_string(), map, true)?;
        archive.handle = Some(file);
        Ok(archive)
    }

    /// An error if the file is now shorter than when it was mapped (truncated or rewritten
    /// under the reader): checked before every frame, so a cache cut mid-run is one clear line.
    fn check_unchanged(&self) -> Result<()> {
        let Some(file) = &self.handle else {
            return Ok(());
        };
        let mapped = self.archive.container.map().len() as u64;
        let now = file
            .metadata()
            .map_err(|e| Error::io(&self.name, &e))?
            .len();
        if now < mapped {
            return Err(Error::file(
                &self.name,
                format!("changed while being read: now {now} bytes, {mapped} when opened"),
            ));
        }
        Ok(())
    }

    /// An archive held in memory (`bytes` is copied into an anonymous map).
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<AlembicFile> {
        let map = ogawa::map_bytes(bytes).map_err(|e| Error::file(name, e))?;
        AlembicFile::from_map(name, map, false)
    }

    fn from_map(name: &str, map: memmap2::Mmap, file_backed: bool) -> Result<AlembicFile> {
        let fail = |p: String| Error::file(name, p);
        let archive = Archive::new(Container::new(Arc::new(map)).map_err(fail)?).map_err(fail)?;
        let mut meshes = Vec::new();
        for o in archive.objects().map_err(fail)? {
            if let Some(m) = mesh_info(&archive, &o).map_err(fail)? {
                meshes.push(m);
            }
        }
        Ok(AlembicFile {
            name: name.to_string(),
            archive,
            file_backed,
            handle: None,
            meshes,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The animated meshes, in stored order.
    pub fn animated(&self) -> Vec<&MeshInfo> {
        self.meshes.iter().filter(|m| m.is_animated()).collect()
    }

    fn listing(meshes: &[&MeshInfo]) -> String {
        let all: Vec<String> = meshes.iter().map(|m| m.describe()).collect();
        all.join(", ")
    }

    /// The mesh `object` names, or the only animated one.
    pub fn choose(&self, object: Option<&str>) -> Result<&MeshInfo> {
        let all: Vec<&MeshInfo> = self.meshes.iter().collect();
        let animated = self.animated();
        match object {
            Some(path) => {
                let m = self.meshes.iter().find(|m| m.path == path).ok_or_else(|| {
                    let what = if all.is_empty() {
                        "no PolyMesh or SubD at all".to_string()
                    } else {
                        format!("its meshes: {}", Self::listing(&all))
                    };
                    Error::file(&self.name, format!("no mesh {path} in the archive; {what}"))
                })?;
                if !m.is_animated() {
                    return Err(Error::file(
                        &self.name,
                        format!("{}: the mesh is not animated (its points have one sample)", m.describe()),
                    ));
                }
                Ok(m)
            }
            None => match animated.as_slice() {
                [one] => Ok(one),
                [] if all.is_empty() => Err(Error::file(&self.name, "no animated mesh: the archive holds no PolyMesh or SubD")),
                [] => Err(Error::file(
                    &self.name,
                    format!("no animated mesh: the points of every mesh have one sample ({})", Self::listing(&all)),
                )),
                several => Err(Error::file(
                    &self.name,
                    format!(
                        "{} animated meshes: {}; choose one with --prim PATH (or --object PATH), or give --all-meshes (each on its own) or --together (as one)",
                        several.len(),
                        Self::listing(several)
                    ),
                )),
            },
        }
    }

    /// The mesh and a frame source over its points.
    pub fn open_mesh(self: &Arc<Self>, m: &MeshInfo) -> Result<(Mesh, AlembicSource)> {
        let mesh = self.mesh(m)?;
        let (frames, notes) = frame_numbers(&self.archive, &m.p);
        let fps = self.archive.time_samplings[m.p.time_sampling as usize].fps();
        if let Some(problem) = crate::source::frame_number_problem(&frames) {
            return Err(Error::file(
                &self.name,
                format!(
                    "{}: the time sampling of its points gives {} (re-export the archive with a frame rate and start time the DCC shows)",
                    m.path,
                    problem.describe(frames.len())
                ),
            ));
        }
        Ok((
            mesh,
            AlembicSource {
                file: self.clone(),
                name: format!("{} {}", self.name, m.path),
                path: m.path.clone(),
                p: m.p.clone(),
                vertices: m.vertices,
                frames,
                notes,
                fps,
                bytes_read: 0,
            },
        ))
    }
}

/// How far before a frame [`AlembicSource::release`] reaches (a PMD-sized folio).
const RELEASE_BEHIND: usize = 2 << 20;

/// Frames of one mesh of an open archive.
pub struct AlembicSource {
    file: Arc<AlembicFile>,
    name: String,
    path: String,
    p: Property,
    vertices: usize,
    frames: Vec<f64>,
    notes: Vec<String>,
    /// Frames per second of the points' time sampling (None: acyclic).
    fps: Option<f64>,
    bytes_read: u64,
}

impl AlembicFile {
    /// Drops the pages of a frame just copied out, and those before it: the kernel maps the
    /// pages around every fault (fault-around, large folios), so reading one frame also maps
    /// the tail of the previous one again.
    fn release(&self, r: Range<usize>) {
        if !self.file_backed {
            return;
        }
        let map = self.archive.container.map();
        let page = 4096;
        let start = r.start.saturating_sub(RELEASE_BEHIND) / page * page;
        let end = r.end / page * page;
        if end > start {
            // SAFETY: the map is a private read-only file map; dropping its pages only makes
            // later reads fault them in again from the page cache. Nothing borrows them: the
            // frame was copied out above.
            let _ = unsafe {
                map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, start, end - start)
            };
        }
    }
}

impl FrameSource for AlembicSource {
    fn name(&self) -> &str {
        &self.name
    }
    fn format(&self) -> &'static str {
        "abc"
    }
    fn vertex_count(&self) -> usize {
        self.vertices
    }
    fn frame_numbers(&self) -> &[f64] {
        &self.frames
    }
    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        self.file.check_unchanged()?;
        let a = &self.file.archive;
        let s = self.p.stored_index(index);
        let fail = |p: String| Error::file(&self.file.name, format!("{}: {p}", self.path));
        let r = a.stored_values(&self.p, s).map_err(fail)?;
        if r.len() != 12 * self.vertices {
            let change = format!(
                "frame {} (sample {index}) has {} bytes of points, not the {} of the {} vertices at frame {}",
                fmt_frame(self.frames[index]),
                r.len(),
                12 * self.vertices,
                self.vertices,
                fmt_frame(self.frames[0])
            );
            return Err(fail(format!("the topology changes over time: {change}"))
                .topology_changes(format!("topology changes over time ({change})")));
        }
        let out = buf.owned();
        out.clear();
        out.extend(
            a.container
                .bytes(r.clone())
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
        self.bytes_read += r.len() as u64;
        self.file.release(r);
        Ok(())
    }
    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }
    fn frames_per_second(&self) -> Option<f64> {
        self.fps
    }
}
