//! A sequence of OBJ files, one pose each, numbered 1..=k.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use std::path::PathBuf;

pub struct ObjSequence {
    paths: Vec<PathBuf>,
    numbers: Vec<f64>,
    vertex_count: usize,
    bytes_read: u64,
    name: String,
}

impl ObjSequence {
    /// Poses in the given order; each must have `vertex_count` vertices.
    pub fn new(paths: Vec<PathBuf>, vertex_count: usize) -> Result<ObjSequence> {
        if paths.is_empty() {
            return Err(Error::msg("no pose files given"));
        }
        let numbers = (1..=paths.len()).map(|i| i as f64).collect();
        let name = match paths.len() {
            1 => paths[0].display().to_string(),
            n => format!("{} (+{} more OBJ files)", paths[0].display(), n - 1),
        };
        Ok(ObjSequence {
            paths,
            numbers,
            vertex_count,
            bytes_read: 0,
            name,
        })
    }
}

impl FrameSource for ObjSequence {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "obj"
    }

    fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        let path = &self.paths[index];
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        self.bytes_read += bytes.len() as u64;
        let out = buf.owned();
        crate::obj::parse_positions(&bytes, out).map_err(|e| Error::file(path, e))?;
        let n = out.len() / 3;
        if n != self.vertex_count {
            return Err(Error::file(
                path,
                format!("has {n} vertices but the mesh has {}; every pose needs the same vertices in the same order", self.vertex_count),
            ));
        }
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}
