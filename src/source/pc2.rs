//! 3ds Max Point Cache 2 (PC2), read in place from memory maps.
//!
//! Layout, little-endian: 12-byte "POINTCACHE2\0", i32 version (1), i32 points, f32 start frame,
//! f32 sample rate (frames between samples), i32 samples, then f32 xyz per point per sample.
//!
//! Frames are read with `pread` into the reader's recycled buffers, not memory-mapped: a mapped
//! file truncated under the job kills the process with SIGBUS, while a short read is an error
//! naming the frame ("changed while being read"). Measured on the cat ×16 1,000-frame PC2
//! (README, Reliability), the copy costs little next to the accumulation it overlaps with.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

pub const MAGIC: &[u8; 12] = b"POINTCACHE2\0";
const HEADER_BYTES: usize = 32;

pub struct Pc2 {
    path: PathBuf,
    name: String,
    file: File,
    points: usize,
    numbers: Vec<f64>,
    /// The file's size when opened (checked against the header).
    size: u64,
    bytes_read: u64,
}

impl Pc2 {
    pub fn open(path: &Path) -> Result<Pc2> {
        let (mut file, size) = crate::io::open_regular(path)?;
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
        let numbers: Vec<f64> = (0..samples)
            .map(|i| start as f64 + i as f64 * rate as f64)
            .collect();
        if let Some(problem) = super::frame_number_problem(&numbers) {
            // The header's f32 as written (1e-30, not its f64 widening 1.0000000031710769e-30).
            let short = |x: f32| super::short_number(x.to_string().parse().unwrap_or(x as f64));
            let field = match problem {
                super::FrameProblem::Implausible { .. } => {
                    format!(
                        "start frame {} and sample rate {} give",
                        short(start),
                        short(rate)
                    )
                }
                super::FrameProblem::TooClose { .. } => {
                    format!("sample rate {} gives", short(rate))
                }
            };
            return Err(Error::file(
                path,
                format!(
                    "{field} {} (the header is damaged or was written wrong: re-export the cache, or set the header's start frame and sample rate, e.g. to 1 and 1)",
                    problem.describe(samples)
                ),
            ));
        }
        Ok(Pc2 {
            path: path.to_path_buf(),
            name: path.display().to_string(),
            file,
            points,
            numbers,
            size,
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
        let offset = HEADER_BYTES as u64 + index as u64 * 4 * len as u64;
        let out = buf.owned();
        out.resize(len, 0.0);
        // SAFETY: f32 has no invalid bit patterns and no padding; the byte view covers `out`.
        let bytes = unsafe { std::slice::from_raw_parts_mut(out.as_mut_ptr() as *mut u8, 4 * len) };
        self.file.read_exact_at(bytes, offset).map_err(|e| {
            super::changed_while_read(&self.path, index, self.numbers.len(), self.size, &e)
        })?;
        if cfg!(target_endian = "big") {
            for v in out.iter_mut() {
                *v = f32::from_bits(v.to_bits().swap_bytes());
            }
        }
        self.bytes_read += 4 * len as u64;
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}
