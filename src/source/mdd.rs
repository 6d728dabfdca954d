//! LightWave MDD point caches.
//!
//! Layout, big-endian: i32 frames, i32 points, f32 time per frame, then f32 xyz per point per
//! frame. Older Blender exporters wrote one extra, uncounted rest frame before the first counted
//! one; such files are recognised by their size, and the rest frame is skipped.
//!
//! Frame numbers come from the stored times when they are uniformly spaced: frame = time × the
//! rate they imply (1 / spacing), as the DCC showed them (Blender writes frame / fps, so its
//! export of frames 0–28 numbers 0–28). Otherwise (one frame, equal or uneven times) 1..N.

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
    numbering: String,
    /// The frame rate the stored times imply ([`frame_rate`]), None when they imply none.
    fps: Option<f64>,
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
        let (file, size) = crate::io::open_regular(path)?;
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
        // The size check above bounds the time table by the file's length.
        let mut raw = vec![0u8; 4 * frames];
        read_at(&file, &mut raw, times_start).map_err(|e| Error::io(path, &e))?;
        let times: Vec<f32> = raw
            .chunks_exact(4)
            .map(|b| f32::from_be_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let (numbers, numbering) = frame_numbers(&times);
        let fps = frame_rate(&times);
        if let Some(problem) = super::frame_number_problem(&numbers) {
            let (t0, tn) = (times[0], times[times.len() - 1]);
            let short = |x: f32| super::short_number(x.to_string().parse().unwrap_or(x as f64));
            return Err(Error::file(
                path,
                format!(
                    "the stored times ({} to {} s, {} frames) give {} (the time table is damaged or was written wrong: re-export the cache)",
                    short(t0),
                    short(tn),
                    times.len(),
                    problem.describe(times.len())
                ),
            ));
        }
        Ok(Mdd {
            path: path.to_path_buf(),
            name,
            file,
            points,
            numbers,
            data_start,
            rest_frame,
            numbering,
            fps,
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
        let mut notes = vec![self.numbering.clone()];
        if self.rest_frame {
            notes.push(
                "skipped an uncounted leading rest frame (written by older Blender exporters)"
                    .to_string(),
            );
        }
        notes
    }

    fn frames_per_second(&self) -> Option<f64> {
        self.fps
    }
}

/// Frame numbers from the stored times, and a note saying how they were chosen: uniformly
/// spaced increasing times give time × rate (rate = 1 / spacing, numbers rounded to 1e-3 of
/// a frame, the f32 times' precision), anything else 1..N.
pub fn frame_numbers(times: &[f32]) -> (Vec<f64>, String) {
    let n = times.len();
    let counted = || (1..=n).map(|i| i as f64).collect();
    if n < 2 {
        return (counted(), "one frame: numbered 1".to_string());
    }
    let Some(dt) = uniform_spacing(times) else {
        return (
            counted(),
            "stored times are not uniformly spaced: frames numbered 1..N".to_string(),
        );
    };
    let t0 = times[0] as f64;
    let rate = 1.0 / dt;
    let snap = |x: f64| {
        let r = x.round();
        if (x - r).abs() < 1e-3 {
            r
        } else {
            (x * 1e3).round() / 1e3
        }
    };
    let start = snap(t0 * rate);
    let numbers: Vec<f64> = (0..n).map(|i| start + i as f64).collect();
    let note = format!(
        "frames numbered from the stored times: {:.4} s apart ({:.3} frames/s), so {}-{}",
        dt,
        rate,
        numbers[0],
        numbers[n - 1]
    );
    (numbers, note)
}

/// The frame rate uniformly spaced stored times imply, in frames per second (1 / spacing, to
/// 1e-3 of a frame per second, as the note prints it), for a stage of its own
/// (`motion --usd-out`). None when the times are not uniformly spaced (numbered 1..N), or are
/// 1 s or more apart: those are frame numbers written as times, not seconds, and state no rate.
pub fn frame_rate(times: &[f32]) -> Option<f64> {
    let rate = (1e3 / uniform_spacing(times)?).round() / 1e3;
    (rate > 1.0 && rate <= MAX_FRAME_RATE).then_some(rate)
}

/// Frame rates above this are not a DCC's (a damaged time table, or times in another unit).
const MAX_FRAME_RATE: f64 = 1e5;

/// The spacing of two or more finite, increasing, uniformly spaced times (each within 1e-3 of
/// a step of its place), else None.
fn uniform_spacing(times: &[f32]) -> Option<f64> {
    let n = times.len();
    if n < 2 {
        return None;
    }
    let (t0, tn) = (times[0] as f64, times[n - 1] as f64);
    let dt = (tn - t0) / (n - 1) as f64;
    let uniform = dt > 0.0
        && times.iter().all(|t| t.is_finite())
        && times
            .iter()
            .enumerate()
            .all(|(i, &t)| ((t as f64 - t0) / dt - i as f64).abs() < 1e-3);
    uniform.then_some(dt)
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

#[cfg(test)]
mod tests {
    use super::{frame_numbers, frame_rate};

    #[test]
    fn seconds_apart_state_a_rate_and_frame_numbers_or_uneven_times_do_not() {
        let blender: Vec<f32> = (0..29).map(|f| f as f32 / 24.0).collect();
        assert_eq!(frame_rate(&blender), Some(24.0));
        let ntsc: Vec<f32> = (1..50).map(|f| f as f32 * 1001.0 / 30000.0).collect();
        assert_eq!(frame_rate(&ntsc), Some(29.97));
        // Times that are frame numbers (1 apart), uneven times, one frame: no rate.
        assert_eq!(frame_rate(&[10.0, 11.0, 12.0]), None);
        assert_eq!(frame_rate(&[0.0, 0.1, 0.5]), None);
        assert_eq!(frame_rate(&[0.5]), None);
        assert_eq!(frame_rate(&[1e-38, 2e-38, 3e-38]), None);
    }

    #[test]
    fn blender_times_number_from_zero_and_uneven_ones_count() {
        let blender: Vec<f32> = (0..29).map(|f| f as f32 / 24.0).collect();
        let (numbers, note) = frame_numbers(&blender);
        assert_eq!(numbers, (0..29).map(|f| f as f64).collect::<Vec<_>>());
        assert!(note.contains("0-28"), "{note}");
        let offset: Vec<f32> = (10..14).map(|f| f as f32 / 30.0).collect();
        assert_eq!(frame_numbers(&offset).0, vec![10.0, 11.0, 12.0, 13.0]);
        let uneven = [0.0, 0.1, 0.5, 0.6];
        assert_eq!(frame_numbers(&uneven).0, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(frame_numbers(&[0.0; 5]).0, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(frame_numbers(&[3.0]).0, vec![1.0]);
    }
}
