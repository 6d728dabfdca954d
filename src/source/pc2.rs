//! 3ds Max Point Cache 2 (PC2), read in place from a memory map.
//!
//! Layout, little-endian: 12-byte "POINTCACHE2\0", i32 version (1), i32 points, f32 start frame,
//! f32 sample rate (frames between samples), i32 samples, then f32 xyz per point per sample.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use std::path::Path;
use std::sync::Arc;

pub const MAGIC: &[u8; 12] = b"POINTCACHE2\0";
const HEADER_BYTES: usize = 32;

pub struct Pc2 {
    name: String,
    map: Arc<memmap2::Mmap>,
    points: usize,
    numbers: Vec<f64>,
    bytes_read: u64,
}

impl Pc2 {
    pub fn open(path: &Path) -> Result<Pc2> {
        let name = path.display().to_string();
        let map = super::map_file(path)?;
        let header = map.get(..HEADER_BYTES).ok_or_else(|| {
            Error::file(
                path,
                format!(
                    "only {} bytes: too short for a PC2 header (32 bytes)",
                    map.len()
                ),
            )
        })?;
        if &header[..12] != MAGIC {
            return Err(Error::file(
                path,
                "not a PC2 file: it does not start with \"POINTCACHE2\\0\"",
            ));
        }
        let int = |at: usize| {
            i32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
        };
        let float = |at: usize| {
            f32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
        };
        let (version, points, start, rate, samples) =
            (int(12), int(16), float(20), float(24), int(28));
        if version != 1 {
            return Err(Error::file(
                path,
                format!("PC2 version {version} is not supported (only version 1)"),
            ));
        }
        if points <= 0 {
            return Err(Error::file(
                path,
                format!("the header gives {points} points per sample"),
            ));
        }
        if samples < 0 {
            return Err(Error::file(
                path,
                format!("the header gives {samples} samples"),
            ));
        }
        if !(start.is_finite() && rate.is_finite() && rate > 0.0) {
            return Err(Error::file(
                path,
                format!("start frame {start} and sample rate {rate}: need finite numbers and a rate > 0"),
            ));
        }
        let (points, samples) = (points as usize, samples as usize);
        let expected = (HEADER_BYTES as u128 + 12 * points as u128 * samples as u128)
            .min(u64::MAX as u128) as u64;
        if map.len() as u64 != expected {
            return Err(Error::file(
                path,
                super::size_mismatch(map.len() as u64, expected, points, samples),
            ));
        }
        let numbers = (0..samples)
            .map(|i| start as f64 + i as f64 * rate as f64)
            .collect();
        // Frames are read once, front to back: let the kernel read ahead.
        #[cfg(unix)]
        let _ = map.advise(memmap2::Advice::Sequential);
        Ok(Pc2 {
            name,
            map: Arc::new(map),
            points,
            numbers,
            bytes_read: HEADER_BYTES as u64,
        })
    }
}

impl FrameSource for Pc2 {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "pc2"
    }

    fn vertex_count(&self) -> usize {
        self.points
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        let len = 3 * self.points;
        let offset = HEADER_BYTES + index * 4 * len;
        if let FrameBuf::Mapped { map, offset, len } = buf {
            super::release_pages(map, *offset, 4 * *len);
        }
        if cfg!(target_endian = "little") {
            // Map the frame's pages now, in one call, rather than one fault per page later.
            #[cfg(target_os = "linux")]
            let _ = self
                .map
                .advise_range(memmap2::Advice::PopulateRead, offset, 4 * len);
            *buf = FrameBuf::Mapped {
                map: self.map.clone(),
                offset,
                len,
            };
        } else {
            let out = buf.owned();
            out.clear();
            let bytes = &self.map[offset..offset + 4 * len];
            out.extend(
                bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            );
        }
        self.bytes_read += 4 * len as u64;
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}
