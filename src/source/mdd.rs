//! LightWave MDD point caches.
//!
//! Layout, big-endian: i32 frames, i32 points, f32 time per frame, then f32 xyz per point per
//! frame. Older Blender exporters wrote one extra, uncounted rest frame before the first counted
//! one; such files are recognised by their size, and the rest frame is skipped.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use std::fs::File;
use std::path::{Path, PathBuf};

pub struct Mdd {
    path: PathBuf,
    name: String,
    file: File,
    points: usize,
    numbers: Vec<f64>,
    /// Byte offset of the first counted frame.
    data_start: u64,
    rest_frame: bool,
    bytes: Vec<u8>,
    bytes_read: u64,
}

/// (frames, points) from the first 8 bytes, and the file sizes they allow: without and with an
/// extra rest frame. Shared with format detection.
pub fn header_sizes(head: &[u8]) -> Option<(usize, usize, u64, u64)> {
    let int = |at: usize| {
        head.get(at..at + 4)
            .map(|b| i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (frames, points) = (int(0)?, int(4)?);
    if frames < 0 || points <= 0 {
        return None;
    }
    // u128: a header of random bytes must not overflow.
    let (f, p) = (frames as u128, points as u128);
    let plain = u64::try_from(8 + 4 * f + 12 * p * f).ok()?;
    let p = u64::try_from(p).ok()?;
    Some((
        frames as usize,
        points as usize,
        plain,
        plain.checked_add(12 * p)?,
    ))
}

impl Mdd {
    pub fn open(path: &Path) -> Result<Mdd> {
        let name = path.display().to_string();
        let file = File::open(path).map_err(|e| Error::io(path, &e))?;
        let size = file.metadata().map_err(|e| Error::io(path, &e))?.len();
        let mut head = [0u8; 8];
        read_at(&file, &mut head, 0).map_err(|_| {
            Error::file(
                path,
                format!("only {size} bytes: too short for an MDD header (8 bytes)"),
            )
        })?;
        let Some((frames, points, plain, with_rest)) = header_sizes(&head) else {
            let frames = i32::from_be_bytes([head[0], head[1], head[2], head[3]]);
            let points = i32::from_be_bytes([head[4], head[5], head[6], head[7]]);
            return Err(Error::file(
                path,
                format!("not an MDD file: the header gives {frames} frames of {points} points"),
            ));
        };
        let rest_frame = match size {
            s if s == plain => false,
            s if s == with_rest && frames > 0 => true,
            s => {
                return Err(Error::file(
                    path,
                    super::size_mismatch(s, plain, points, frames),
                ))
            }
        };
        let times_start = 8u64;
        let first = times_start + 4 * frames as u64;
        let data_start = first + if rest_frame { 12 * points as u64 } else { 0 };
        Ok(Mdd {
            path: path.to_path_buf(),
            name,
            file,
            points,
            numbers: (1..=frames).map(|i| i as f64).collect(),
            data_start,
            rest_frame,
            bytes: Vec::new(),
            bytes_read: first,
        })
    }
}

impl FrameSource for Mdd {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "mdd"
    }

    fn vertex_count(&self) -> usize {
        self.points
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        let frame_bytes = 12 * self.points;
        self.bytes.resize(frame_bytes, 0);
        let at = self.data_start + (index * frame_bytes) as u64;
        read_at(&self.file, &mut self.bytes, at).map_err(|e| {
            let size = self.data_start + (self.numbers.len() * frame_bytes) as u64;
            super::changed_while_read(&self.path, index, self.numbers.len(), size, &e)
        })?;
        self.bytes_read += frame_bytes as u64;
        let out = buf.owned();
        out.clear();
        out.extend(
            self.bytes
                .chunks_exact(4)
                .map(|b| f32::from_be_bytes([b[0], b[1], b[2], b[3]])),
        );
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    fn notes(&self) -> Vec<String> {
        if self.rest_frame {
            vec![
                "skipped an uncounted leading rest frame (written by older Blender exporters)"
                    .to_string(),
            ]
        } else {
            Vec::new()
        }
    }
}

/// Positioned read (no shared cursor, no page-cache pages counted against this process).
fn read_at(file: &File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
    }
    #[cfg(not(unix))]
    {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = file;
        f.seek(SeekFrom::Start(offset))?;
        f.read_exact(buf)
    }
}
