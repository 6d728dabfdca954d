//! The mesh as plain arrays: rest positions and polygon faces in compressed rows.

use crate::error::{Error, Result};

/// A polygon mesh. Faces are stored as compressed rows: face `f` is
/// `face_vertices[face_starts[f]..face_starts[f + 1]]`, in the winding the file gave.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Rest positions, xyz interleaved (3 × vertex count).
    pub positions: Vec<f32>,
    pub face_starts: Vec<u32>,
    pub face_vertices: Vec<u32>,
}

impl Mesh {
    /// Builds a mesh from a list of polygons, checking indices.
    pub fn from_polygons(positions: Vec<f32>, polygons: &[Vec<u32>]) -> Result<Mesh> {
        let mut face_starts = Vec::with_capacity(polygons.len() + 1);
        let mut face_vertices = Vec::new();
        face_starts.push(0);
        for p in polygons {
            face_vertices.extend_from_slice(p);
            face_starts.push(face_vertices.len() as u32);
        }
        let mesh = Mesh {
            positions,
            face_starts,
            face_vertices,
        };
        mesh.validate().map_err(Error::msg)?;
        Ok(mesh)
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len() / 3
    }

    pub fn face_count(&self) -> usize {
        self.face_starts.len().saturating_sub(1)
    }

    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_vertices[self.face_starts[f] as usize..self.face_starts[f + 1] as usize]
    }

    /// Checks the structural invariants; the message names the first problem.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !self.positions.len().is_multiple_of(3) {
            return Err("positions are not xyz triples".into());
        }
        if self.face_count() == 0 {
            return Err("the mesh has no faces".into());
        }
        let n = self.vertex_count() as u32;
        for f in 0..self.face_count() {
            let face = self.face(f);
            if face.len() < 3 {
                return Err(format!(
                    "face {f} has {} vertices; a face needs at least 3",
                    face.len()
                ));
            }
            if let Some(&v) = face.iter().find(|&&v| v >= n) {
                return Err(format!(
                    "face {f} uses vertex {v} but the mesh has {n} vertices"
                ));
            }
        }
        if let Some(i) = self.positions.iter().position(|x| !x.is_finite()) {
            return Err(format!("vertex {} has a non-finite coordinate", i / 3));
        }
        Ok(())
    }

    /// A 64-bit FNV-1a hash of the face-vertex lists: identifies the connectivity.
    pub fn topology_hash(&self) -> u64 {
        let mut h = crate::io::checksum::Fnv64::new();
        h.write(&(self.vertex_count() as u64).to_le_bytes());
        h.write(&(self.face_count() as u64).to_le_bytes());
        for &s in &self.face_starts {
            h.write(&s.to_le_bytes());
        }
        for &v in &self.face_vertices {
            h.write(&v.to_le_bytes());
        }
        h.finish()
    }
}
