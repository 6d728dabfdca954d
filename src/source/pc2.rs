//! 3ds Max Point Cache 2 (PC2), read in place from memory maps.
//!
//! Layout, little-endian: 12-byte "POINTCACHE2\0", i32 version (1), i32 points, f32 start frame,
//! f32 sample rate (frames between samples), i32 samples, then f32 xyz per point per sample.
//!
//! The file is mapped a window of a few frames at a time, never whole: a frame buffer keeps its
//! window mapped, and the window is unmapped when its last buffer is recycled. Resident memory
//! then stays at the frames in flight however long the cache is (a whole-file map would keep
//! every page read, and the kernel maps file pages a large folio at a time).

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub const MAGIC: &[u8; 12] = b"POINTCACHE2\0";
const HEADER_BYTES: usize = 32;
/// Windows hold at least one frame and at most about this many bytes.
const WINDOW_BYTES: usize = 256 * 1024;

pub struct Pc2 {
    path: PathBuf,
    name: String,
    file: File,
    points: usize,
    numbers: Vec<f64>,
    frames_per_window: usize,
    /// (window index, its map): the window frames are being handed out from.
    window: Option<(usize, Arc<memmap2::Mmap>)>,
    bytes_read: u64,
}

impl Pc2 {
    pub fn open(path: &Path) -> Result<Pc2> {
        let mut file = File::open(path).map_err(|e| Error::io(path, &e))?;
        let size = file.metadata().map_err(|e| Error::io(path, &e))?.len();
        let mut header = [0u8; HEADER_BYTES];
        if file.read_exact(&mut header).is_err() {
            return Err(Error::file(
                path,
                format!("only {size} bytes: too short for a PC2 header (32 bytes)"),
            ));
        }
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
        if size != expected {
            return Err(Error::file(
                path,
                super::size_mismatch(size, expected, points, samples),
            ));
        }
        Ok(Pc2 {
            path: path.to_path_buf(),
            name: path.display().to_string(),
            file,
            points,
            numbers: (0..samples)
                .map(|i| start as f64 + i as f64 * rate as f64)
                .collect(),
            frames_per_window: (WINDOW_BYTES / (12 * points)).max(1),
            window: None,
            bytes_read: HEADER_BYTES as u64,
        })
    }

    /// Maps window `w` (frames w·k .. w·k + k) and its pages, in one call each.
    fn map_window(&self, w: usize) -> Result<Arc<memmap2::Mmap>> {
        let frame_bytes = 12 * self.points;
        let first = w * self.frames_per_window;
        let count = self.frames_per_window.min(self.numbers.len() - first);
        let offset = (HEADER_BYTES + first * frame_bytes) as u64;
        // SAFETY: a read-only map; a cache rewritten under a running job is outside our control,
        // as it is for every reader of the file.
        let map = unsafe {
            memmap2::MmapOptions::new()
                .offset(offset)
                .len(count * frame_bytes)
                .map(&self.file)
        }
        .map_err(|e| Error::io(&self.path, &e))?;
        #[cfg(target_os = "linux")]
        let _ = map.advise(memmap2::Advice::PopulateRead);
        Ok(Arc::new(map))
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
        let w = index / self.frames_per_window;
        let map = match &self.window {
            Some((current, map)) if *current == w => map.clone(),
            _ => {
                let map = self.map_window(w)?;
                self.window = Some((w, map.clone()));
                map
            }
        };
        let offset = (index - w * self.frames_per_window) * 4 * len;
        if cfg!(target_endian = "little") {
            // Replacing the buffer drops its old window; the last buffer out unmaps it.
            *buf = FrameBuf::Mapped { map, offset, len };
        } else {
            let out = buf.owned();
            out.clear();
            let bytes = &map[offset..offset + 4 * len];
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
