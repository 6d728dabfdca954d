//! The meshes of an archive: which objects are PolyMesh or SubD meshes, and the mesh (faces and
//! first points) of one, with the checks that its faces stay the same through the animation.

use super::abc::{self, Archive, Object, Property, PropertyKind, POD_FLOAT32, POD_INT32};
use super::AlembicFile;
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// A property with more samples than this is taken for corrupt (a day at 192 fps): frame
/// numbers are listed per sample.
pub(super) const MAX_SAMPLES: u32 = 1 << 24;

/// An animated or static mesh of the archive, as listed in messages.
#[derive(Debug, Clone)]
pub struct MeshInfo {
    pub path: String,
    pub schema: &'static str,
    pub vertices: usize,
    pub faces: usize,
    pub samples: usize,
    pub(super) p: Property,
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

impl AlembicFile {
    /// The mesh's faces and its first sample's points, after checking that the faces stay the
    /// same through every sample (the points' size is checked frame by frame as they stream).
    pub fn mesh(&self, m: &MeshInfo) -> Result<Mesh> {
        let fail = |p: String| Error::file(&self.name, format!("{}: {p}", m.path));
        let a = &self.archive;
        let counts = self.ints(&m.counts, 0).map_err(fail)?;
        let indices = self.ints(&m.indices, 0).map_err(fail)?;
        self.check_constant(&m.counts, &fail)?;
        self.check_constant(&m.indices, &fail)?;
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

    /// A topology property must hold one value through the animation (`fail` words an error
    /// about the mesh; a change is marked [`Error::topology_changes`]).
    fn check_constant(&self, p: &Property, fail: &dyn Fn(String) -> Error) -> Result<()> {
        let a = &self.archive;
        let first = a.container.bytes(a.stored_values(p, 0).map_err(fail)?);
        for s in 1..p.stored_samples() {
            if a.container.bytes(a.stored_values(p, s).map_err(fail)?) != first {
                let i = p.sample_of_stored(s);
                let frames = frame_numbers(a, p).0;
                let frame = frames.get(i).map_or(format!("sample {i}"), |f| {
                    format!("frame {} (sample {i})", fmt_frame(*f))
                });
                // Same face counts, other indices: most often a triangulated export splitting
                // each quad along its shorter diagonal, which flips as the mesh moves.
                let hint = if p.name == ".faceIndices" {
                    "; if it was exported triangulated, the quads' diagonals flip between frames: export without triangulation (rigidseg reads quads and n-gons), or split them the same way in every frame, e.g. bpy.ops.wm.alembic_export(..., triangulate=True, quad_method='FIXED')"
                } else {
                    ""
                };
                let change = format!(
                    "{} differs from frame {} at {frame}",
                    p.name,
                    frames.first().map_or("?".into(), |f| fmt_frame(*f))
                );
                return Err(fail(format!(
                    "the topology changes over time: {change}; rigidseg needs one mesh through the animation{hint}"
                ))
                .topology_changes(format!("topology changes over time ({change})")));
            }
        }
        Ok(())
    }
}

/// Shows 24.0 as "24" and 1.5 as "1.5".
pub(super) fn fmt_frame(f: f64) -> String {
    format!("{f}")
}

/// Frame numbers of every sample of `p`: time × fps, snapped to whole frames within 1e-6.
pub(super) fn frame_numbers(a: &Archive, p: &Property) -> (Vec<f64>, Vec<String>) {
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
pub(super) fn mesh_info(a: &Archive, o: &Object) -> std::result::Result<Option<MeshInfo>, String> {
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
        if p.next_sample > MAX_SAMPLES {
            return Err(format!(
                "truncated or corrupt Alembic archive: {}: {name} claims {} samples",
                o.path, p.next_sample
            ));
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
