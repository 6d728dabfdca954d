//! Frames already in memory (for library users and tests).

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};

pub struct MemoryFrames {
    frames: Vec<Vec<f32>>,
    numbers: Vec<f64>,
    vertex_count: usize,
}

impl MemoryFrames {
    /// Frames numbered 1..=k; each must hold 3 × `vertex_count` floats.
    pub fn new(frames: Vec<Vec<f32>>, vertex_count: usize) -> Result<MemoryFrames> {
        if let Some(i) = frames.iter().position(|f| f.len() != 3 * vertex_count) {
            return Err(Error::msg(format!(
                "in-memory frame {} holds {} floats; expected {} (3 per vertex)",
                i + 1,
                frames[i].len(),
                3 * vertex_count
            )));
        }
        let numbers = (1..=frames.len()).map(|i| i as f64).collect();
        Ok(MemoryFrames {
            frames,
            numbers,
            vertex_count,
        })
    }
}

impl FrameSource for MemoryFrames {
    fn name(&self) -> &str {
        "in-memory frames"
    }

    fn format(&self) -> &'static str {
        "memory"
    }

    fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        let out = buf.owned();
        out.clear();
        out.extend_from_slice(&self.frames[index]);
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        0
    }
}
