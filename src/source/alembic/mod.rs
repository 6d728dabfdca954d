//! Alembic (.abc, Ogawa) archives: the animated PolyMesh or SubD meshes they hold, as a mesh
//! and a [`FrameSource`] streaming its `P` samples from a memory map.
//!
//! - Faces are `.faceCounts` / `.faceIndices` as stored (SubD: the control cage), polygons of any
//!   size; labels follow that face order.
//! - Positions are `P` in the mesh's own space: parent transforms are not applied (an animated
//!   parent moves the whole mesh rigidly and changes no label).
//! - Frames are the samples of `P`, numbered as a DCC shows them: time × frames per second of
//!   their time sampling (1 / time per cycle; 24 fps from 1/24 s is frame 24). Acyclic sampling
//!   has no rate: its samples are numbered 1, 2, … (`source.notes` says so).
//! - Samples are copied out of the map one at a time and the pages they occupied are released
//!   right after, so resident memory does not grow with the number of frames.

pub mod abc;
pub mod ogawa;

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use abc::{Archive, Object, Property, PropertyKind, POD_FLOAT32, POD_INT32};
use ogawa::Container;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

/// An animated or static mesh of the archive, as listed in messages.
#[derive(Debug, Clone)]
pub struct MeshInfo {
    pub path: String,
    pub schema: &'static str,
    pub vertices: usize,
    pub faces: usize,
    pub samples: usize,
    p: Property,
    counts: Property,
    indices: Property,
}

impl MeshInfo {
    /// Samples of the points actually stored (the others repeat a neighbour).
    pub fn stored_samples(&self) -> usize {
        self.p.stored_samples()
    }

    pub fn is_animated(&self) -> bool {
        self.samples > 1 && !self.p.is_constant()
    }

    /// "/Tube/Tube (PolyMesh, 156 vertices, 146 faces, 12 samples)".
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {} vertices, {} faces, {} sample{})",
            self.path,
            self.schema,
            self.vertices,
            self.faces,
            self.samples,
            if self.samples == 1 { "" } else { "s" }
        )
    }
}

/// An open archive: the map and the meshes in it.
pub struct AlembicFile {
    name: String,
    archive: Archive,
    /// Pages of a file map can be dropped after use (they fault back in from the page cache);
    /// those of an anonymous map cannot (they would read back as zeros).
    file_backed: bool,
    pub meshes: Vec<MeshInfo>,
}

impl AlembicFile {
    pub fn open(path: &Path) -> Result<AlembicFile> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
        // SAFETY: the file is only read; a cache rewritten while we read it can yield wrong
        // numbers (every offset is still checked), as with any reader.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, &e))?;
        AlembicFile::from_map(&path.display().to_string(), map, true)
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
                        "{} animated meshes: {}; choose one with --prim PATH (or --object PATH), or --all-meshes",
                        several.len(),
                        Self::listing(several)
                    ),
                )),
            },
        }
    }

    /// The mesh's faces and its first sample's points, after checking that the faces stay the
    /// same through every sample (the points' size is checked frame by frame as they stream).
    pub fn mesh(&self, m: &MeshInfo) -> Result<Mesh> {
        let fail = |p: String| Error::file(&self.name, format!("{}: {p}", m.path));
        let a = &self.archive;
        let counts = self.ints(&m.counts, 0).map_err(fail)?;
        let indices = self.ints(&m.indices, 0).map_err(fail)?;
        self.check_constant(&m.counts).map_err(fail)?;
        self.check_constant(&m.indices).map_err(fail)?;
        // The other samples' sizes are checked as they are read: touching them all here would
        // map most of a long cache at once (the kernel maps pages around every fault).
        let r = a.stored_values(&m.p, 0).map_err(fail)?;
        if r.len() != 12 * m.vertices {
            return Err(fail(format!("P holds {} bytes, not xyz float32s", r.len())));
        }
        let mut starts = Vec::with_capacity(counts.len() + 1);
        starts.push(0u32);
        let mut total: u64 = 0;
        for (f, &c) in counts.iter().enumerate() {
            if c < 0 {
                return Err(fail(format!("face {f} has a negative vertex count ({c})")));
            }
            total += c as u64;
            if total > indices.len() as u64 {
                return Err(fail(format!(
                    ".faceCounts add up to more than the {} entries of .faceIndices",
                    indices.len()
                )));
            }
            starts.push(total as u32);
        }
        if total != indices.len() as u64 {
            return Err(fail(format!(
                ".faceCounts add up to {total} but .faceIndices has {} entries",
                indices.len()
            )));
        }
        if let Some(v) = indices.iter().find(|&&v| v < 0 || v as usize >= m.vertices) {
            return Err(fail(format!(
                "a face uses vertex {v} but the mesh has {} vertices",
                m.vertices
            )));
        }
        let r = a.stored_values(&m.p, 0).map_err(fail)?;
        let positions = floats(a.container.bytes(r));
        let mesh = Mesh {
            positions,
            face_starts: starts,
            face_vertices: indices.iter().map(|&v| v as u32).collect(),
        };
        mesh.validate().map_err(fail)?;
        Ok(mesh)
    }

    /// Stored sample `s` of an int32 property.
    fn ints(&self, p: &Property, s: usize) -> std::result::Result<Vec<i32>, String> {
        let b = self
            .archive
            .container
            .bytes(self.archive.stored_values(p, s)?);
        if !b.len().is_multiple_of(4) {
            return Err(format!(
                "{} holds {} bytes, not whole int32s",
                p.name,
                b.len()
            ));
        }
        Ok(b.chunks_exact(4)
            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// A topology property must hold one value through the animation.
    fn check_constant(&self, p: &Property) -> std::result::Result<(), String> {
        let a = &self.archive;
        let first = a.container.bytes(a.stored_values(p, 0)?);
        for s in 1..p.stored_samples() {
            if a.container.bytes(a.stored_values(p, s)?) != first {
                let i = p.sample_of_stored(s);
                let frames = frame_numbers(a, p).0;
                let frame = frames.get(i).map_or(format!("sample {i}"), |f| {
                    format!("frame {} (sample {i})", fmt_frame(*f))
                });
                return Err(format!(
                    "the topology changes over time: {} differs from frame {} at {frame}; rigidseg needs one mesh through the animation",
                    p.name,
                    frames.first().map_or("?".into(), |f| fmt_frame(*f))
                ));
            }
        }
        Ok(())
    }

    /// The mesh and a frame source over its points.
    pub fn open_mesh(self: &Arc<Self>, m: &MeshInfo) -> Result<(Mesh, AlembicSource)> {
        let mesh = self.mesh(m)?;
        let (frames, notes) = frame_numbers(&self.archive, &m.p);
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
                bytes_read: 0,
            },
        ))
    }
}

/// Shows 24.0 as "24" and 1.5 as "1.5".
fn fmt_frame(f: f64) -> String {
    format!("{f}")
}

/// Frame numbers of every sample of `p`: time × fps, snapped to whole frames within 1e-6.
fn frame_numbers(a: &Archive, p: &Property) -> (Vec<f64>, Vec<String>) {
    let ts = &a.time_samplings[p.time_sampling as usize];
    let n = p.next_sample as usize;
    match ts.fps() {
        Some(fps) => {
            let frames = (0..n)
                .map(|i| {
                    let f = ts.time(i).unwrap_or(0.0) * fps;
                    if (f - f.round()).abs() < 1e-6 {
                        f.round()
                    } else {
                        (f * 1e6).round() / 1e6
                    }
                })
                .collect();
            (frames, Vec::new())
        }
        None => (
            (1..=n).map(|i| i as f64).collect(),
            vec!["acyclic time sampling (no frame rate): samples are numbered 1, 2, …".into()],
        ),
    }
}

fn floats(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// The mesh behind an object, if it is a PolyMesh or SubD with P, .faceIndices, .faceCounts.
fn mesh_info(a: &Archive, o: &Object) -> std::result::Result<Option<MeshInfo>, String> {
    let schema = match abc::metadata_value(&o.meta, "schema") {
        Some(s) if s.starts_with("AbcGeom_PolyMesh_") => "PolyMesh",
        Some(s) if s.starts_with("AbcGeom_SubD_") => "SubD",
        _ => return Ok(None),
    };
    let props = a.object_properties(o)?;
    let geom = abc::find(&props, ".geom")
        .filter(|p| p.kind == PropertyKind::Compound)
        .ok_or_else(|| format!("{}: the {schema} has no .geom properties", o.path))?;
    let geom = a.properties(geom.group)?;
    let get = |name: &str, pod: u8, extent: u8| -> std::result::Result<Property, String> {
        let p = abc::find(&geom, name)
            .ok_or_else(|| format!("{}: the {schema} has no {name}", o.path))?;
        if p.kind != PropertyKind::Array || p.pod != pod || p.extent != extent {
            return Err(format!(
                "{}: {name} is a {} {:?} property, not the {} array Alembic writes",
                o.path,
                p.type_name(),
                p.kind,
                if pod == POD_FLOAT32 {
                    "float32×3"
                } else {
                    "int32×1"
                }
            ));
        }
        if p.next_sample == 0 {
            return Err(format!("{}: {name} has no samples", o.path));
        }
        if 2 * p.stored_samples() > p.group.count {
            return Err(format!(
                "truncated or corrupt Alembic archive: {}: {name} lists {} stored samples but its group holds {} entries",
                o.path,
                p.stored_samples(),
                p.group.count
            ));
        }
        Ok(p.clone())
    };
    let p = get("P", POD_FLOAT32, 3)?;
    let counts = get(".faceCounts", POD_INT32, 1)?;
    let indices = get(".faceIndices", POD_INT32, 1)?;
    let vertices = a.stored_values(&p, 0)?.len() / 12;
    let faces = a.stored_values(&counts, 0)?.len() / 4;
    Ok(Some(MeshInfo {
        path: o.path.clone(),
        schema,
        vertices,
        faces,
        samples: p.next_sample as usize,
        p,
        counts,
        indices,
    }))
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
    bytes_read: u64,
}

impl AlembicSource {
    /// Drops the pages of a frame just copied out, and those before it: the kernel maps the
    /// pages around every fault (fault-around, large folios), so reading one frame also maps
    /// the tail of the previous one again.
    fn release(&self, r: Range<usize>) {
        if !self.file.file_backed {
            return;
        }
        let map = self.file.archive.container.map();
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
        let a = &self.file.archive;
        let s = self.p.stored_index(index);
        let fail = |p: String| Error::file(&self.file.name, format!("{}: {p}", self.path));
        let r = a.stored_values(&self.p, s).map_err(fail)?;
        if r.len() != 12 * self.vertices {
            return Err(fail(format!(
                "the topology changes over time: frame {} (sample {index}) has {} bytes of points, not the {} of the {} vertices at frame {}",
                fmt_frame(self.frames[index]),
                r.len(),
                12 * self.vertices,
                self.vertices,
                fmt_frame(self.frames[0])
            )));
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
        self.release(r);
        Ok(())
    }
    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }
}
