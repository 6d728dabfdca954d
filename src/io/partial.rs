//! Farm partials: the accumulator of one frame chunk, as a self-checking file.
//!
//! Per-arc min/max is a commutative, idempotent fold, so chunks accumulated on different nodes
//! merge exactly. A partial holds everything `reduce` needs to check and merge it: the mesh it
//! belongs to (topology hash and counts), the frames it read and the cache frames on either side
//! (to find gaps), the source, the diamond-angle extremes, the measured/degenerate flags and,
//! per welded vertex pair, whether its copies moved apart (OR-merged: exact with welding).
//! Version 2 added the pair count (header, after the frame count) and the apart bits; version 3
//! the sample count (header, after the pair count) and the sampled frames (last); version 5 the
//! sample's origin (after `after`).
//!
//! Layout, little endian: magic, format version, then the header fields in the order of
//! [`Partial`], the arrays, and an FNV-1a checksum of everything before it. Nothing depends on
//! the time, the process or the thread count, so re-running a chunk writes identical bytes.

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_then;
use crate::io::checksum::words64;
use crate::method::accumulate::Accumulator;
use crate::method::frame_sample::FrameSample;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RSGPART\0";
/// Version 2 added the welded pairs that moved apart; 3 the sampled frames (the rigid method's
/// input); 4 the word-wise checksum (FNV-1a byte by byte was most of a reduce's parse time);
/// 5 the sample's origin (a shot numbered from 1001 samples as one numbered from 1).
pub const PARTIAL_VERSION: u32 = 5;
/// The extension `reduce` looks for when given a directory.
pub const PARTIAL_EXTENSION: &str = "rsp";

#[derive(Debug, Clone, PartialEq)]
pub struct Partial {
    pub topology_hash: u64,
    pub vertex_count: u64,
    pub face_count: u64,
    pub arc_count: u64,
    /// The frame range the chunk asked for (the whole cache when it asked for none).
    pub range: (f64, f64),
    /// The frame numbers read, ascending: a contiguous run of the cache's frames.
    pub frames: Vec<f64>,
    /// The cache's last frame before the first one read (−∞ when there is none).
    pub before: f64,
    /// The cache's first frame after the last one read (+∞ when there is none).
    pub after: f64,
    /// The cache's first frame, from which the rigidity sample counts frames
    /// ([`frame_sample::origin_of`](crate::method::frame_sample::origin_of)): the same in every
    /// chunk of one cache.
    pub sample_origin: f64,
    /// Size in bytes of the source file(s).
    pub source_size: u64,
    pub source_format: String,
    pub source_name: String,
    /// Diamond-angle extremes per arc (min > max: never measured).
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    /// Faces that had zero area in at least one frame read.
    pub degenerate: Vec<bool>,
    /// Per welded vertex pair: its copies were farther apart than the weld tolerance.
    pub apart: Vec<bool>,
    /// The chunk's frames in the rigidity sample (at most the frame budget): reduce keeps
    /// the budget's worth with the smallest keys over all partials, as `segment` would.
    pub sample: FrameSample,
}

impl Partial {
    /// The partial of an accumulator. Signed zeros are folded to +0 so that the bytes do not
    /// depend on which worker saw which frame (−0 and +0 give the same weights).
    pub fn from_accumulator(acc: &Accumulator, header: Partial) -> Partial {
        Partial {
            min: acc.min.iter().map(|&x| x + 0.0).collect(),
            max: acc.max.iter().map(|&x| x + 0.0).collect(),
            degenerate: acc.degenerate.clone(),
            apart: acc.apart.clone(),
            ..header
        }
    }

    pub fn first_frame(&self) -> f64 {
        self.frames.first().copied().unwrap_or(f64::NAN)
    }

    pub fn last_frame(&self) -> f64 {
        self.frames.last().copied().unwrap_or(f64::NAN)
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let arcs = self.min.len();
        let mut b = Vec::with_capacity(
            136 + 8 * self.frames.len()
                + 8 * arcs
                + arcs / 8
                + self.degenerate.len() / 8
                + self.apart.len() / 8,
        );
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&PARTIAL_VERSION.to_le_bytes());
        for n in [
            self.topology_hash,
            self.vertex_count,
            self.face_count,
            self.arc_count,
            self.frames.len() as u64,
            self.apart.len() as u64,
            self.sample.len() as u64,
        ] {
            b.extend_from_slice(&n.to_le_bytes());
        }
        for &x in [self.range.0, self.range.1]
            .iter()
            .chain(&self.frames)
            .chain([&self.before, &self.after, &self.sample_origin])
        {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&self.source_size.to_le_bytes());
        for s in [&self.source_format, &self.source_name] {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        for &x in self.min.iter().chain(&self.max) {
            b.extend_from_slice(&x.to_le_bytes());
        }
        let measured: Vec<bool> = self
            .min
            .iter()
            .zip(&self.max)
            .map(|(lo, hi)| lo <= hi)
            .collect();
        put_bits(&mut b, &measured);
        put_bits(&mut b, &self.degenerate);
        put_bits(&mut b, &self.apart);
        for (n, frame) in self.sample.numbers.iter().zip(&self.sample.positions) {
            b.extend_from_slice(&n.to_le_bytes());
            for x in frame {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        let sum = words64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    /// Writes the partial to a temporary name in the same directory and renames it into place.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic_then(path, &self.to_bytes(), || {
            failpoint("partial-before-rename")
        })
    }

    /// The topology hash a partial file says it is for, from its first bytes alone (None when
    /// they are not a partial of this version: [`Partial::load`] then says what is wrong).
    pub fn peek_topology_hash(path: &Path) -> Option<u64> {
        use std::io::Read;
        let mut head = [0u8; 20];
        crate::io::open_regular(path)
            .ok()?
            .0
            .read_exact(&mut head)
            .ok()?;
        let version = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
        if &head[..8] != MAGIC || version != PARTIAL_VERSION {
            return None;
        }
        let mut hash = [0u8; 8];
        hash.copy_from_slice(&head[12..20]);
        Some(u64::from_le_bytes(hash))
    }

    pub fn load(path: &Path) -> Result<Partial> {
        let bytes = crate::io::read_input(path)?;
        Partial::from_bytes(&bytes).map_err(|e| Error::file(path, e))
    }

    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Partial, String> {
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err("not a rigidseg partial (bad magic)".into());
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != PARTIAL_VERSION {
            return Err(format!(
                "partial format version {version}, but this rigidseg reads version {PARTIAL_VERSION}; re-run `rigidseg map` for this chunk"
            ));
        }
        let expected = expected_len(bytes);
        let checksum_ok = bytes.len() >= 20 && {
            let (body, sum) = bytes.split_at(bytes.len() - 8);
            sum.try_into().ok().map(u64::from_le_bytes) == Some(words64(body))
        };
        if !checksum_ok {
            return Err(match expected {
                Some(n) if n > bytes.len() => format!(
                    "truncated partial ({} of {n} bytes); re-run `rigidseg map` for this chunk",
                    bytes.len()
                ),
                _ => "damaged partial (checksum mismatch); re-run `rigidseg map` for this chunk"
                    .into(),
            });
        }
        let damaged = || {
            "damaged partial (inconsistent contents); re-run `rigidseg map` for this chunk"
                .to_string()
        };
        if expected != Some(bytes.len()) {
            return Err(damaged());
        }
        let mut r = Reader { bytes, at: 12 };
        let topology_hash = r.u64().ok_or_else(damaged)?;
        let vertex_count = r.u64().ok_or_else(damaged)?;
        let face_count = r.u64().ok_or_else(damaged)?;
        let arc_count = r.u64().ok_or_else(damaged)?;
        let frame_count = r.u64().ok_or_else(damaged)? as usize;
        let pair_count = r.u64().ok_or_else(damaged)? as usize;
        let sampled = r.u64().ok_or_else(damaged)? as usize;
        let range = (r.f64().ok_or_else(damaged)?, r.f64().ok_or_else(damaged)?);
        let frames: Vec<f64> = (0..frame_count)
            .map(|_| r.f64().unwrap_or(f64::NAN))
            .collect();
        let before = r.f64().ok_or_else(damaged)?;
        let after = r.f64().ok_or_else(damaged)?;
        let sample_origin = r.f64().ok_or_else(damaged)?;
        let source_size = r.u64().ok_or_else(damaged)?;
        let source_format = r.string().ok_or_else(damaged)?;
        let source_name = r.string().ok_or_else(damaged)?;
        let arcs = arc_count as usize;
        let min: Vec<f32> = (0..arcs).map(|_| r.f32().unwrap_or(f32::NAN)).collect();
        let max: Vec<f32> = (0..arcs).map(|_| r.f32().unwrap_or(f32::NAN)).collect();
        let measured = r.bits(arcs).ok_or_else(damaged)?;
        let degenerate = r.bits(face_count as usize).ok_or_else(damaged)?;
        let apart = r.bits(pair_count).ok_or_else(damaged)?;
        let mut sample = FrameSample::default();
        for _ in 0..sampled {
            sample.numbers.push(r.f64().ok_or_else(damaged)?);
            let frame = r.f32s(3 * vertex_count as usize).ok_or_else(damaged)?;
            sample.positions.push(frame);
        }
        let sample_ok = sampled <= frame_count
            && sample.numbers.windows(2).all(|w| w[0] < w[1])
            && sample.numbers.iter().all(|n| frames.contains(n))
            && sample.positions.iter().flatten().all(|x| x.is_finite());
        let ascending = frames.windows(2).all(|w| w[0] < w[1]);
        let framed = frames.first().is_some_and(|&f| before < f && range.0 <= f)
            && frames.last().is_some_and(|&l| l < after && l <= range.1)
            && sample_origin.is_finite()
            && frames.first().is_some_and(|&f| sample_origin <= f)
            && (before.is_finite() || sample_origin == frames[0]);
        let consistent = min
            .iter()
            .zip(&max)
            .zip(&measured)
            .all(|((lo, hi), &m)| (lo <= hi) == m && !lo.is_nan() && !hi.is_nan());
        if frame_count == 0
            || !ascending
            || !framed
            || frames.iter().any(|f| !f.is_finite())
            || !consistent
            || !sample_ok
        {
            return Err(damaged());
        }
        Ok(Partial {
            topology_hash,
            vertex_count,
            face_count,
            arc_count,
            range,
            frames,
            before,
            after,
            sample_origin,
            source_size,
            source_format,
            source_name,
            min,
            max,
            degenerate,
            apart,
            sample,
        })
    }
}

/// The file length the header announces, if enough of the header is there to tell.
fn expected_len(bytes: &[u8]) -> Option<usize> {
    let mut r = Reader { bytes, at: 12 };
    let _hash = r.u64()?;
    let vertices = r.u64()? as usize;
    let faces = r.u64()? as usize;
    let arcs = r.u64()? as usize;
    let frames = r.u64()? as usize;
    let pairs = r.u64()? as usize;
    let sampled = r.u64()? as usize;
    r.at = r.at.checked_add(frames.checked_mul(8)?.checked_add(48)?)?;
    let format_len = r.u32()? as usize;
    r.at = r.at.checked_add(format_len)?;
    let name_len = r.u32()? as usize;
    let tail = arcs
        .checked_mul(8)?
        .checked_add(arcs.div_ceil(8))?
        .checked_add(faces.div_ceil(8))?
        .checked_add(pairs.div_ceil(8))?
        .checked_add(sampled.checked_mul(vertices.checked_mul(12)?.checked_add(8)?)?)?
        .checked_add(8)?;
    r.at.checked_add(name_len)?.checked_add(tail)
}

fn put_bits(b: &mut Vec<u8>, flags: &[bool]) {
    for chunk in flags.chunks(8) {
        b.push(
            chunk
                .iter()
                .enumerate()
                .fold(0u8, |acc, (i, &f)| acc | ((f as u8) << i)),
        );
    }
}

/// A debug-build hook for fault tests: with `RIGIDSEG_FAILPOINT=<name>` the process stops
/// here (the temporary file written, the rename not yet done) until it is killed.
fn failpoint(name: &str) {
    #[cfg(debug_assertions)]
    if std::env::var("RIGIDSEG_FAILPOINT").as_deref() == Ok(name) {
        eprintln!("rigidseg: failpoint {name}: waiting to be killed");
        loop {
            std::thread::sleep(std::time::Duration::from_secs(1));
        }
    }
    let _ = name;
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let v = self.bytes.get(self.at..self.at.checked_add(N)?)?;
        self.at += N;
        v.try_into().ok()
    }

    fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }

    fn f32(&mut self) -> Option<f32> {
        self.take().map(f32::from_le_bytes)
    }

    fn f64(&mut self) -> Option<f64> {
        self.take().map(f64::from_le_bytes)
    }

    /// `n` f32s at once (the sampled frames: most of a partial's bytes).
    fn f32s(&mut self, n: usize) -> Option<Vec<f32>> {
        let end = self.at.checked_add(n.checked_mul(4)?)?;
        let v = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(
            v.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        )
    }

    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        let v = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        String::from_utf8(v.to_vec()).ok()
    }

    fn bits(&mut self, n: usize) -> Option<Vec<bool>> {
        let v = self
            .bytes
            .get(self.at..self.at.checked_add(n.div_ceil(8))?)?;
        self.at += n.div_ceil(8);
        Some((0..n).map(|i| v[i / 8] >> (i % 8) & 1 == 1).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Partial {
        Partial {
            topology_hash: 0x1234_5678_9abc_def0,
            vertex_count: 4,
            face_count: 3,
            arc_count: 3,
            range: (5.0, 9.0),
            frames: vec![5.0, 6.0, 7.0],
            before: 4.0,
            after: f64::INFINITY,
            sample_origin: 1.0,
            source_size: 999,
            source_format: "obj".into(),
            source_name: "poses/a.obj (+2 more OBJ files)".into(),
            min: vec![-0.5, f32::INFINITY, 0.25],
            max: vec![0.5, f32::NEG_INFINITY, 0.25],
            degenerate: vec![false, true, false],
            apart: vec![true, false, false, true, false, false, false, false, true],
            sample: FrameSample {
                numbers: vec![6.0],
                positions: vec![(0..12).map(|i| i as f32).collect()],
            },
        }
    }

    #[test]
    fn round_trips() {
        let p = sample();
        assert_eq!(Partial::from_bytes(&p.to_bytes()).unwrap(), p);
    }

    #[test]
    fn every_flipped_byte_and_every_truncation_is_refused() {
        let bytes = sample().to_bytes();
        for i in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[i] ^= 0x10;
            assert!(Partial::from_bytes(&bad).is_err(), "flip at {i} accepted");
            assert!(
                Partial::from_bytes(&bytes[..i]).is_err(),
                "truncation to {i} accepted"
            );
        }
        let msg = Partial::from_bytes(&bytes[..bytes.len() - 5]).unwrap_err();
        assert!(msg.contains("truncated"), "{msg}");
        let mut bad = bytes.clone();
        bad[bytes.len() - 20] ^= 1;
        assert!(Partial::from_bytes(&bad).unwrap_err().contains("checksum"));
    }

    #[test]
    fn signed_zeros_are_folded() {
        let anim = crate::synth::Articulated::new(vec![crate::synth::TubeChain::default()], 8);
        let prepared = crate::pipeline::prepare(&anim.mesh);
        let mut acc = Accumulator::new(&prepared.table);
        acc.min[0] = -0.0;
        acc.max[0] = 0.0;
        let p = Partial::from_accumulator(&acc, sample());
        assert_eq!(p.min[0].to_bits(), 0.0f32.to_bits());
        assert_eq!(p.min.len(), prepared.table.arc_count());
    }
}
