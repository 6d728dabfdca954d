//! Frame sources: anything that yields the vertex positions of one mesh frame after frame.
//!
//! Every format implements [`FrameSource`]; the reader thread in [`crate::stream`] drives it.

pub mod alembic;
pub mod dump;
mod exr_check;
pub mod mdd;
pub mod memory;
pub mod obj_seq;
pub mod open;
pub mod pc2;
pub mod vat;

use crate::error::{Error, Result};
use std::sync::Arc;

pub use memory::MemoryFrames;
pub use obj_seq::ObjSequence;
pub use open::{open_inputs_with, Format, InputOptions};

/// The positions of one frame, xyz interleaved: decoded into an owned buffer (recycled by the
/// reader), or read in place from a memory map.
#[derive(Debug)]
pub enum FrameBuf {
    Owned(Vec<f32>),
    /// Little-endian f32 triples starting at byte `offset` of the map, `len` floats long.
    Mapped {
        map: Arc<memmap2::Mmap>,
        offset: usize,
        len: usize,
    },
}

impl Default for FrameBuf {
    fn default() -> Self {
        FrameBuf::Owned(Vec::new())
    }
}

impl FrameBuf {
    pub fn as_slice(&self) -> &[f32] {
        match self {
            FrameBuf::Owned(v) => v,
            FrameBuf::Mapped { map, offset, len } => mapped_f32(&map[*offset..*offset + 4 * len]),
        }
    }

    /// The owned vector to decode into, replacing a mapped view if there was one.
    pub fn owned(&mut self) -> &mut Vec<f32> {
        if let FrameBuf::Mapped { .. } = self {
            *self = FrameBuf::Owned(Vec::new());
        }
        match self {
            FrameBuf::Owned(v) => v,
            FrameBuf::Mapped { .. } => unreachable!("replaced above"),
        }
    }
}

/// Views little-endian f32 bytes in place. Callers only build `Mapped` buffers on
/// little-endian targets and at 4-byte aligned offsets (maps are page aligned).
fn mapped_f32(bytes: &[u8]) -> &[f32] {
    // SAFETY: every bit pattern is a valid f32; align_to only yields the aligned middle part.
    let (head, floats, tail) = unsafe { bytes.align_to::<f32>() };
    assert!(
        head.is_empty() && tail.is_empty(),
        "mapped frame must be 4-byte aligned"
    );
    floats
}

/// Frame numbers beyond ± this are refused: no animation is a billion frames long (at 24 fps,
/// 16 months), and a header that gives such numbers is damaged or misread.
pub const MAX_FRAME_NUMBER: f64 = 1e9;

/// What is wrong with the frame numbers a header gives, if anything ([`frame_number_problem`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameProblem {
    /// Frame `index` (from 0) would be numbered `number`: not finite, or beyond
    /// ±[`MAX_FRAME_NUMBER`].
    Implausible { index: usize, number: f64 },
    /// Frames `index` and `index + 1` are closer than 1/1024 of a frame (the frame sampler's
    /// resolution), or not increasing.
    TooClose { index: usize, a: f64, b: f64 },
}

impl FrameProblem {
    /// The problem in words, after "HEADER FIELD gives ".
    pub fn describe(&self, frames: usize) -> String {
        match *self {
            FrameProblem::Implausible { index, number } => format!(
                "frame number {} for frame {} of {frames}, beyond ±1e9",
                short_number(number),
                index + 1
            ),
            FrameProblem::TooClose { index, a, b } if b >= a => format!(
                "frames closer than 1/1024 of a frame (frames {} and {} of {frames}: {})",
                index + 1,
                index + 2,
                if a == b {
                    format!("both {}", short_number(a))
                } else {
                    format!("{} and {}", short_number(a), short_number(b))
                }
            ),
            FrameProblem::TooClose { index, a, b } => format!(
                "frame numbers that do not increase (frames {} and {} of {frames}: {} and {})",
                index + 1,
                index + 2,
                short_number(a),
                short_number(b)
            ),
        }
    }
}

/// A number as a message shows it: 24, 0.5, 3e38, 1e-30 (not 39 digits).
pub fn short_number(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        // Through f32 where it fits: the headers' numbers are f32, and 3e38 reads better than
        // its f64 widening 3.0000000054977558e38.
        match x as f32 {
            y if y.is_finite() && y != 0.0 => format!("{y:e}"),
            _ => format!("{x:e}"),
        }
    } else {
        format!("{x}")
    }
}

/// Checks the frame numbers a source computed from its header: each finite and within
/// ±[`MAX_FRAME_NUMBER`], each at least 1/1024 of a frame after the one before (the frame
/// sampler keys frames in 1/1024-frame ticks, so closer frames would be one frame to it: a PC2
/// with a sample rate of 1e-30 numbered every frame alike, and one frame was sampled).
pub fn frame_number_problem(numbers: &[f64]) -> Option<FrameProblem> {
    use crate::method::frame_sample::ticks;
    if let Some((index, &number)) = numbers
        .iter()
        .enumerate()
        .find(|(_, n)| !n.is_finite() || n.abs() > MAX_FRAME_NUMBER)
    {
        return Some(FrameProblem::Implausible { index, number });
    }
    numbers
        .windows(2)
        .position(|w| ticks(w[1]) <= ticks(w[0]))
        .map(|index| FrameProblem::TooClose {
            index,
            a: numbers[index],
            b: numbers[index + 1],
        })
}

/// A source of frames over one mesh's vertices.
pub trait FrameSource: Send {
    /// The file (or "stdin") frames come from, for messages.
    fn name(&self) -> &str;
    /// Short format name for the report ("obj", "pc2", ...).
    fn format(&self) -> &'static str;
    fn vertex_count(&self) -> usize;
    /// The number of every frame the cache holds, as the cache numbers them.
    fn frame_numbers(&self) -> &[f64];
    /// Reads the frame at position `index` of [`frame_numbers`](Self::frame_numbers) into
    /// `buf`. Calls come with strictly increasing indices; a source may skip what lies between.
    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()>;
    /// Bytes read from the source so far.
    fn bytes_read(&self) -> u64;
    /// Things worth telling the user about the file (e.g. a skipped rest frame).
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// The frame rate the file states (an Alembic time sampling's), None when it has none.
    fn frames_per_second(&self) -> Option<f64> {
        None
    }
}

/// A source whose first selected frame was read ahead (for a stream with no rest pose, whose
/// first frame stands in for it, e.g. for welding); later reads go to the inner source.
pub struct Peeked {
    inner: Box<dyn FrameSource>,
    index: usize,
    first: Option<Vec<f32>>,
}

impl Peeked {
    /// Reads the first frame `selection` chooses; returns the source and that frame.
    pub fn new(
        mut inner: Box<dyn FrameSource>,
        selection: &FrameSelection,
    ) -> Result<(Peeked, Vec<f32>)> {
        let index = selection.select(inner.name(), inner.frame_numbers())?[0];
        let mut buf = FrameBuf::default();
        inner.read_frame(index, &mut buf)?;
        let frame = buf.as_slice().to_vec();
        crate::stream::check_finite(inner.name(), inner.frame_numbers()[index], &frame)?;
        Ok((
            Peeked {
                inner,
                index,
                first: Some(frame.clone()),
            },
            frame,
        ))
    }
}

impl FrameSource for Peeked {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn format(&self) -> &'static str {
        self.inner.format()
    }
    fn vertex_count(&self) -> usize {
        self.inner.vertex_count()
    }
    fn frame_numbers(&self) -> &[f64] {
        self.inner.frame_numbers()
    }
    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        if index == self.index {
            if let Some(frame) = self.first.take() {
                *buf = FrameBuf::Owned(frame);
                return Ok(());
            }
        }
        self.inner.read_frame(index, buf)
    }
    fn bytes_read(&self) -> u64 {
        self.inner.bytes_read()
    }
    fn notes(&self) -> Vec<String> {
        self.inner.notes()
    }
    fn frames_per_second(&self) -> Option<f64> {
        self.inner.frames_per_second()
    }
}

/// Which frames to read: an inclusive range of frame numbers and a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSelection {
    pub range: Option<(f64, f64)>,
    pub step: usize,
}

impl FrameSelection {
    /// Parses `START-END` (inclusive; numbers may be negative or fractional, e.g. `-5--1`).
    pub fn parse_range(text: &str) -> Result<(f64, f64)> {
        let bad = || Error::msg(format!("--frames {text:?}: expected START-END, e.g. 1-100"));
        let split = text
            .char_indices()
            .skip(1)
            .find(|&(_, c)| c == '-')
            .map(|(i, _)| i)
            .ok_or_else(bad)?;
        let (a, b) = (&text[..split], &text[split + 1..]);
        let a: f64 = a.trim().parse().map_err(|_| bad())?;
        let b: f64 = b.trim().parse().map_err(|_| bad())?;
        if !(a.is_finite() && b.is_finite()) {
            return Err(bad());
        }
        if a > b {
            return Err(Error::msg(format!(
                "--frames {text}: the end ({b}) is before the start ({a})"
            )));
        }
        Ok((a, b))
    }

    /// Positions (into `numbers`) of the frames to read. A range reaching outside the cache,
    /// or one that selects nothing, is an error naming the cache's own range.
    pub fn select(&self, name: &str, numbers: &[f64]) -> Result<Vec<usize>> {
        if numbers.is_empty() {
            return Err(Error::file(name, "the cache holds no frames"));
        }
        let step = self.step.max(1);
        let (first, last) = (numbers[0], numbers[numbers.len() - 1]);
        let chosen: Vec<usize> = match self.range {
            None => (0..numbers.len()).collect(),
            Some((a, b)) => {
                let eps = 1e-6;
                if a < first - eps || b > last + eps {
                    return Err(Error::file(
                        name,
                        format!("frames {a}-{b} lie outside the cache, which holds frames {first}-{last}"),
                    ));
                }
                (0..numbers.len())
                    .filter(|&i| numbers[i] >= a - eps && numbers[i] <= b + eps)
                    .collect()
            }
        };
        let chosen: Vec<usize> = chosen.into_iter().step_by(step).collect();
        if chosen.is_empty() {
            return Err(Error::file(name, "the frame selection holds no frames"));
        }
        Ok(chosen)
    }
}

/// Opens the frame source for the inputs of `rigidseg segment`: pose OBJ files, or one cache
/// whose format is detected from its content (see [`open_inputs_with`] for flags).
pub fn open_inputs(
    inputs: &[std::path::PathBuf],
    vertex_count: usize,
) -> Result<Box<dyn FrameSource>> {
    open_inputs_with(inputs, &InputOptions::default(), vertex_count)
}

/// The error for frame `index` (of `frames`) of a cache that no longer holds it in full: the
/// file was truncated or changed under the job.
pub(crate) fn changed_while_read(
    path: &std::path::Path,
    index: usize,
    frames: usize,
    size_when_opened: u64,
    err: &std::io::Error,
) -> Error {
    let why = if err.kind() == std::io::ErrorKind::UnexpectedEof {
        match std::fs::metadata(path) {
            Ok(m) => format!("truncated to {} bytes", m.len()),
            Err(e) => Error::reason(&e),
        }
    } else {
        Error::reason(err)
    };
    Error::file(
        path,
        format!(
            "changed while being read: frame {} of {frames} cannot be read ({why}; {size_when_opened} bytes when opened)",
            index + 1
        ),
    )
}

/// "size disagrees with the header" for caches of `frames` × `points` xyz f32.
pub(crate) fn size_mismatch(actual: u64, expected: u64, points: usize, frames: usize) -> String {
    let what = if actual < expected {
        "truncated"
    } else {
        "longer than its header says"
    };
    format!("{what}: {actual} bytes, but the header's {frames} frames of {points} points need {expected}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_select() {
        assert_eq!(FrameSelection::parse_range("3-7").unwrap(), (3.0, 7.0));
        assert_eq!(FrameSelection::parse_range("-5--1").unwrap(), (-5.0, -1.0));
        assert!(FrameSelection::parse_range("7-3").is_err());
        assert!(FrameSelection::parse_range("x").is_err());
        let numbers: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        let sel = FrameSelection {
            range: Some((2.0, 8.0)),
            step: 3,
        };
        assert_eq!(sel.select("c", &numbers).unwrap(), vec![1, 4, 7]);
        let sel = FrameSelection {
            range: Some((0.0, 8.0)),
            step: 1,
        };
        assert!(sel
            .select("c", &numbers)
            .unwrap_err()
            .to_string()
            .contains("outside"));
    }

    #[test]
    fn frame_numbers_must_be_plausible_and_a_sampler_tick_apart() {
        use super::{frame_number_problem as problem, FrameProblem as P};
        assert_eq!(problem(&[1.0, 2.0, 3.0]), None);
        assert_eq!(problem(&[-5.0, -5.0 + 1.0 / 1024.0, 1e9]), None);
        assert_eq!(problem(&[]), None);
        let close = problem(&[1.0, 1.0 + 1e-30]);
        assert_eq!(
            close,
            Some(P::TooClose {
                index: 0,
                a: 1.0,
                b: 1.0
            })
        );
        assert!(close
            .unwrap()
            .describe(2)
            .contains("closer than 1/1024 of a frame"));
        let back = problem(&[1.0, 2.0, 1.5]).unwrap();
        assert!(back
            .describe(3)
            .contains("do not increase (frames 2 and 3 of 3: 2 and 1.5)"));
        for bad in [f64::NAN, f64::INFINITY, -2e9, 3e38] {
            let p = problem(&[0.0, bad]).unwrap();
            assert!(matches!(p, P::Implausible { index: 1, .. }), "{bad}: {p:?}");
        }
        assert!(problem(&[3e38])
            .unwrap()
            .describe(1)
            .contains("frame number 3e38 for frame 1 of 1, beyond ±1e9"));
    }
}
