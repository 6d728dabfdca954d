//! The compact state `segment` leaves in OUTDIR so the hierarchy can be explored without
//! re-reading frames: topology, rest positions, tree arcs with weights, thresholds, merge order
//! and the segment run's report; for the rigid method also its sample of at most
//! [`FRAME_BUDGET`] frames, so any level of the hierarchy gets vertex labels by fit.

use crate::error::{Error, Result};
use crate::io::checksum::Words64;
use crate::mesh::Mesh;
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::piece_sums::{PieceSums, PER_FRAME, STATIC};
use crate::method::segmentation::Segmentation;
use crate::method::tree::{self, TreeArc};
use crate::method::Method;
use std::path::Path;

pub const STATE_FILE: &str = "state.rsg";
const MAGIC: &[u8; 8] = b"RGSTATE\0";
/// Version 2 added rest positions (face areas for `eval`), the base and t1 labels (so loading
/// and relabelling need no union-find pass over faces), the segment report (for `relabel`) and a faster checksum.
/// Version 3 added the method (rigid: the join tree is the rigidity merge order, t1 its
/// merge-cost threshold). Version 4 added the weld's label groups and the rigid method's frame
/// sample and piece moments.
pub const STATE_VERSION: u32 = 4;
/// Magic, version, method, eleven counts, three f64s.
const HEADER_LEN: usize = 8 + 4 + 4 + 4 * 11 + 8 * 3;

/// Everything in the state file.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub method: Method,
    pub vertex_count: usize,
    pub face_starts: Vec<u32>,
    pub face_vertices: Vec<u32>,
    /// Rest positions, xyz interleaved (3 × vertex count).
    pub positions: Vec<f32>,
    pub arc_count: usize,
    /// Mean of every arc weight (for refitting t1 over the dual graph).
    pub dual_mean: f64,
    pub segmentation: Segmentation,
    /// The t1 component of every face (`hierarchy::t1_labels`): relabelling starts from it.
    pub t1_labels: Vec<u32>,
    /// The report.json `segment` wrote, so later commands can report the same facts.
    pub report: String,
    /// The vertex groups labels were given by (welded copies share their lowest member);
    /// empty when every vertex is its own group.
    pub label_groups: Vec<u32>,
    /// The rigid method's sampled frames (none for the paper's): `relabel` and `eval` fit
    /// border vertices at any level with them, as `segment` does at its own.
    pub sample: FrameSample,
    /// The rigid method's pieces (every level up to their count is a union of them) and their
    /// moments over the sample, so a level's motions cost no pass over the faces.
    pub pieces: Option<StoredPieces>,
}

/// The rigid method's pieces as the state keeps them.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredPieces {
    pub of_face: Vec<u32>,
    /// Rows of [`PieceSums`] (count = pieces, frames = the sample's).
    pub rows: Vec<f64>,
}

/// What the state file holds, borrowed: `segment` writes its run's state without copying the
/// mesh, the sample and the piece moments first (megabytes for a rigid run).
pub struct StateView<'a> {
    pub method: Method,
    pub vertex_count: usize,
    pub face_starts: &'a [u32],
    pub face_vertices: &'a [u32],
    pub positions: &'a [f32],
    pub arc_count: usize,
    pub dual_mean: f64,
    pub segmentation: &'a Segmentation,
    pub t1_labels: &'a [u32],
    pub report: &'a str,
    pub label_groups: &'a [u32],
    pub sample: &'a FrameSample,
    pub pieces: Option<&'a StoredPieces>,
}

impl StateView<'_> {
    /// An owned copy: what loading this view's file gives, without the file.
    pub fn to_state(&self) -> State {
        State {
            method: self.method,
            vertex_count: self.vertex_count,
            face_starts: self.face_starts.to_vec(),
            face_vertices: self.face_vertices.to_vec(),
            positions: self.positions.to_vec(),
            arc_count: self.arc_count,
            dual_mean: self.dual_mean,
            segmentation: self.segmentation.clone(),
            t1_labels: self.t1_labels.to_vec(),
            report: self.report.to_string(),
            label_groups: self.label_groups.to_vec(),
            sample: self.sample.clone(),
            pieces: self.pieces.cloned(),
        }
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.write_to(Vec::with_capacity(self.byte_len()))
            .expect("a Vec takes any bytes")
    }

    /// The size of the state file.
    pub fn byte_len(&self) -> usize {
        let s = self.segmentation;
        let words = 4 * s.tree.len()
            + s.merges.len()
            + self.face_starts.len()
            + self.face_vertices.len()
            + self.positions.len()
            + 2 * s.face_count
            + self.sample.len() * (2 + self.positions.len())
            + self.label_groups.len()
            + self
                .pieces
                .map_or(0, |p| p.of_face.len() + 2 * p.rows.len());
        HEADER_LEN + 4 * words + self.report.len() + 8
    }

    /// How many pieces the stored moments are of (0 without them).
    pub fn piece_count(&self) -> usize {
        self.pieces.map_or(0, |p| {
            p.rows.len() / (STATIC + self.sample.len() * PER_FRAME)
        })
    }

    /// Writes the state file's bytes to `out` a buffer at a time (a rigid run's frames and
    /// moments are megabytes: one allocation of the whole file cost a page fault per 4 KB).
    pub fn write_to<W: std::io::Write>(&self, out: W) -> std::io::Result<W> {
        let s = self.segmentation;
        let mut b = Sink::new(out);
        b.bytes(MAGIC)?;
        b.u32(STATE_VERSION)?;
        b.u32(self.method as u32)?;
        let counts = [
            self.vertex_count,
            s.face_count,
            self.arc_count,
            s.components,
            s.tree.len(),
            s.merges.len(),
            self.face_vertices.len(),
            self.report.len(),
            self.sample.len(),
            self.label_groups.len(),
            self.piece_count(),
        ];
        for n in counts {
            b.u32(n as u32)?;
        }
        for x in [s.t1, s.t2, self.dual_mean] {
            b.bytes(&x.to_le_bytes())?;
        }
        for a in &s.tree {
            for v in [a.arc, a.faces[0], a.faces[1], a.weight.to_bits()] {
                b.u32(v)?;
            }
        }
        for words in [&s.merges[..], self.face_starts, self.face_vertices] {
            b.words(words, u32::to_le_bytes)?;
        }
        b.words(self.positions, f32::to_le_bytes)?;
        b.words(&s.face_labels, u32::to_le_bytes)?;
        b.words(self.t1_labels, u32::to_le_bytes)?;
        b.words(&self.sample.numbers, f64::to_le_bytes)?;
        for frame in &self.sample.positions {
            b.words(frame, f32::to_le_bytes)?;
        }
        b.words(self.label_groups, u32::to_le_bytes)?;
        if let Some(p) = self.pieces {
            b.words(&p.of_face, u32::to_le_bytes)?;
            b.words(&p.rows, f64::to_le_bytes)?;
        }
        b.bytes(self.report.as_bytes())?;
        b.finish()
    }
}

impl State {
    /// The state borrowed, as it is written.
    pub fn view(&self) -> StateView<'_> {
        StateView {
            method: self.method,
            vertex_count: self.vertex_count,
            face_starts: &self.face_starts,
            face_vertices: &self.face_vertices,
            positions: &self.positions,
            arc_count: self.arc_count,
            dual_mean: self.dual_mean,
            segmentation: &self.segmentation,
            t1_labels: &self.t1_labels,
            report: &self.report,
            label_groups: &self.label_groups,
            sample: &self.sample,
            pieces: self.pieces.as_ref(),
        }
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.view().to_bytes()
    }

    /// Reads and checks a state file. The file goes through a small buffer rather than into
    /// one allocation the size of the file: on a 10 MB state that saves a few thousand page
    /// faults, a good part of the load time.
    pub fn load(path: &Path) -> Result<State> {
        let (file, len) = crate::io::open_regular(path)?;
        let len = len as usize;
        let source = Source::File {
            file,
            buf: vec![0; CHUNK],
            start: 0,
            end: 0,
        };
        let mut r = Reader {
            source,
            left: len.saturating_sub(8),
            hash: Words64::new(),
        };
        if len < 12 {
            return Err(Error::file(path, BAD_MAGIC));
        }
        let header = r
            .bytes(12)
            .ok_or_else(damaged)
            .map_err(|e| Error::file(path, e))?;
        check_header(header).map_err(|e| Error::file(path, e))?;
        parse(r, len).map_err(|e| Error::file(path, e))
    }

    /// The state of OUTDIR, with a message pointing at `segment` when there is none (or at the
    /// per-mesh folders of an `--all-meshes` run).
    pub fn load_dir(outdir: &Path) -> Result<State> {
        let path = outdir.join(STATE_FILE);
        if let Some(e) = per_mesh_folders(outdir, "give one of them") {
            return Err(e);
        }
        if !path.exists() {
            let what = if outdir.is_dir() {
                "no state file; run `rigidseg segment -o` into this directory first"
            } else if outdir.exists() {
                "is not a directory; give the OUTDIR `rigidseg segment -o` wrote"
            } else {
                "no such directory"
            };
            return Err(Error::file(
                if outdir.is_dir() { &path } else { outdir },
                what,
            ));
        }
        State::load(&path)
    }

    /// How many pieces the rigid method stored (0: none).
    pub fn piece_count(&self) -> usize {
        self.view().piece_count()
    }

    /// The stored piece moments as [`PieceSums`].
    pub fn piece_sums(&self) -> Option<PieceSums> {
        self.pieces.as_ref().map(|p| PieceSums {
            count: self.piece_count(),
            frames: self.sample.len(),
            data: p.rows.clone(),
        })
    }

    /// The group of every vertex (itself unless welded to a lower copy).
    pub fn vertex_groups(&self) -> Vec<u32> {
        if self.label_groups.is_empty() {
            (0..self.vertex_count as u32).collect()
        } else {
            self.label_groups.clone()
        }
    }

    /// The rest mesh.
    pub fn mesh(&self) -> Mesh {
        Mesh {
            positions: self.positions.clone(),
            face_starts: self.face_starts.clone(),
            face_vertices: self.face_vertices.clone(),
        }
    }

    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<State, String> {
        check_header(bytes.get(..12).ok_or(BAD_MAGIC)?)?;
        let mut r = Reader {
            source: Source::Slice(bytes),
            left: bytes.len().saturating_sub(8),
            hash: Words64::new(),
        };
        r.bytes(12).ok_or_else(damaged)?;
        parse(r, bytes.len())
    }
}

const BAD_MAGIC: &str = "not a rigidseg state file (bad magic)";

fn damaged() -> String {
    "state file is damaged (checksum mismatch or truncated); re-run `rigidseg segment`".to_string()
}

fn check_header(header: &[u8]) -> std::result::Result<(), String> {
    if &header[..8] != MAGIC {
        return Err(BAD_MAGIC.into());
    }
    let version = u32::from_le_bytes([header[8], header[9], header[10], header[11]]);
    if version != STATE_VERSION {
        return Err(format!(
            "state format version {version}, but this rigidseg reads version {STATE_VERSION}; re-run `rigidseg segment`"
        ));
    }
    Ok(())
}

/// Everything after the 12 header bytes; `len` is the whole file's. Sizes are checked against
/// `len` before anything is allocated, and the checksum once everything is read.
fn parse(mut r: Reader, len: usize) -> std::result::Result<State, String> {
    if len < HEADER_LEN + 8 {
        return Err(damaged());
    }
    let method = match r.u32s(1).ok_or_else(damaged)?[0] {
        0 => Method::Rigid,
        1 => Method::Paper,
        _ => return Err(damaged()),
    };
    let counts = r.u32s(11).ok_or_else(damaged)?;
    let [vertex_count, face_count, arc_count, components, tree_len, merges_len, fv_len, report_len, frames, groups_len, piece_count] =
        std::array::from_fn(|i| counts[i] as usize);
    if frames > FRAME_BUDGET
        || (groups_len != 0 && groups_len != vertex_count)
        || piece_count > face_count
    {
        return Err(damaged());
    }
    let row_len = STATIC + frames * PER_FRAME;
    let piece_words = if piece_count == 0 {
        0
    } else {
        face_count + 2 * piece_count * row_len
    };
    let t1 = r.f64().ok_or_else(damaged)?;
    let t2 = r.f64().ok_or_else(damaged)?;
    let dual_mean = r.f64().ok_or_else(damaged)?;
    let words = 4 * tree_len
        + merges_len
        + face_count
        + 1
        + fv_len
        + 3 * vertex_count
        + 2 * face_count
        + frames * (2 + 3 * vertex_count)
        + groups_len
        + piece_words;
    if len - 8 != HEADER_LEN + 4 * words + report_len
        || tree_len >= face_count.max(1)
        || components + tree_len != face_count
    {
        return Err(damaged());
    }
    let raw = r.u32s(4 * tree_len).ok_or_else(damaged)?;
    let tree: Vec<TreeArc> = raw
        .chunks_exact(4)
        .map(|c| TreeArc {
            arc: c[0],
            faces: [c[1], c[2]],
            weight: f32::from_bits(c[3]),
        })
        .collect();
    let ascending = tree
        .windows(2)
        .all(|w| (w[0].weight, w[0].arc) < (w[1].weight, w[1].arc));
    let in_range = tree
        .iter()
        .all(|a| (a.faces[0] as usize) < face_count && (a.faces[1] as usize) < face_count);
    if !ascending || !in_range {
        return Err(damaged());
    }
    let merges = r.u32s(merges_len).ok_or_else(damaged)?;
    let face_starts = r.u32s(face_count + 1).ok_or_else(damaged)?;
    let face_vertices = r.u32s(fv_len).ok_or_else(damaged)?;
    let positions: Vec<f32> = r
        .u32s(3 * vertex_count)
        .ok_or_else(damaged)?
        .into_iter()
        .map(f32::from_bits)
        .collect();
    let face_labels = r.u32s(face_count).ok_or_else(damaged)?;
    let t1_labels = r.u32s(face_count).ok_or_else(damaged)?;
    let mut sample = FrameSample::default();
    for _ in 0..frames {
        sample.numbers.push(r.f64().ok_or_else(damaged)?);
    }
    for _ in 0..frames {
        let frame = r.u32s(3 * vertex_count).ok_or_else(damaged)?;
        sample
            .positions
            .push(frame.into_iter().map(f32::from_bits).collect());
    }
    let label_groups = r.u32s(groups_len).ok_or_else(damaged)?;
    let pieces = if piece_count == 0 {
        None
    } else {
        let of_face = r.u32s(face_count).ok_or_else(damaged)?;
        let rows = r
            .u32s(2 * piece_count * row_len)
            .ok_or_else(damaged)?
            .chunks_exact(2)
            .map(|w| f64::from_bits(u64::from(w[0]) | (u64::from(w[1]) << 32)))
            .collect();
        Some(StoredPieces { of_face, rows })
    };
    let report = r
        .vec(report_len)
        .and_then(|b| String::from_utf8(b).ok())
        .ok_or_else(damaged)?;
    if r.trailer() != Some(r.hash.finish()) {
        return Err(damaged());
    }
    if merges.iter().any(|&m| m as usize >= tree_len)
        || face_starts.windows(2).any(|w| w[0] > w[1])
        || face_starts.last() != Some(&(fv_len as u32))
        || face_vertices.iter().any(|&v| v as usize >= vertex_count)
    {
        return Err(damaged());
    }
    // The derived counts, as `Segmentation::from_tree` gives them.
    let uncut = tree::uncut_count(&tree, t1);
    let d1 = face_count - uncut;
    let d2 = d1
        .checked_sub(merges_len)
        .filter(|&d2| d2 >= components)
        .ok_or_else(damaged)?;
    let mut sizes = vec![0u32; d2];
    for &l in &face_labels {
        *sizes.get_mut(l as usize).ok_or_else(damaged)? += 1;
    }
    if sizes.contains(&0) || t1_labels.iter().any(|&c| c as usize >= d1) {
        return Err(damaged());
    }
    let seg = Segmentation {
        face_count,
        components,
        tree,
        t1,
        t2,
        uncut,
        merges,
        d1,
        d2,
        face_labels,
        sizes,
    };
    let state = State {
        method,
        vertex_count,
        face_starts,
        face_vertices,
        positions,
        arc_count,
        dual_mean,
        segmentation: seg,
        t1_labels,
        report,
        label_groups,
        sample,
        pieces,
    };
    state.validate()?;
    Ok(state)
}

/// The word types the state stores: plain numbers whose memory is their bytes.
trait Plain: Copy {}
impl Plain for u32 {}
impl Plain for f32 {}
impl Plain for f64 {}

/// Bytes on their way out: gathered in a buffer of [`CHUNK`], hashed and written a buffer at a
/// time; `finish` appends the checksum.
struct Sink<W: std::io::Write> {
    out: W,
    buf: Vec<u8>,
    hash: Words64,
}

impl<W: std::io::Write> Sink<W> {
    fn new(out: W) -> Self {
        Sink {
            out,
            buf: Vec::with_capacity(CHUNK),
            hash: Words64::new(),
        }
    }

    fn bytes(&mut self, b: &[u8]) -> std::io::Result<()> {
        if self.buf.len() + b.len() > CHUNK {
            self.flush()?;
        }
        if b.len() > CHUNK {
            self.hash.update(b);
            return self.out.write_all(b);
        }
        self.buf.extend_from_slice(b);
        Ok(())
    }

    fn u32(&mut self, v: u32) -> std::io::Result<()> {
        self.bytes(&v.to_le_bytes())
    }

    /// `xs` as little-endian words, converted a buffer at a time; on a little-endian machine
    /// they are their own bytes, hashed and written in place (megabytes of moments and frames).
    fn words<T: Plain, const N: usize>(
        &mut self,
        xs: &[T],
        bytes: impl Fn(T) -> [u8; N],
    ) -> std::io::Result<()> {
        if cfg!(target_endian = "little") {
            debug_assert_eq!(std::mem::size_of::<T>(), N);
            // SAFETY: T is u32, f32 or f64 (the `Plain` types): no padding, every byte
            // initialised, and on a little-endian machine its memory is `bytes(x)`.
            let raw = unsafe {
                std::slice::from_raw_parts(xs.as_ptr().cast::<u8>(), std::mem::size_of_val(xs))
            };
            return self.bytes(raw);
        }
        self.converted(xs, bytes)
    }

    /// [`Sink::words`] converting each word (a big-endian machine's path).
    fn converted<T: Copy, const N: usize>(
        &mut self,
        xs: &[T],
        bytes: impl Fn(T) -> [u8; N],
    ) -> std::io::Result<()> {
        for chunk in xs.chunks(CHUNK / N) {
            if self.buf.len() + N * chunk.len() > CHUNK {
                self.flush()?;
            }
            let start = self.buf.len();
            self.buf.resize(start + N * chunk.len(), 0);
            for (out, &x) in self.buf[start..].chunks_exact_mut(N).zip(chunk) {
                out.copy_from_slice(&bytes(x));
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.hash.update(&self.buf);
        self.out.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }

    fn finish(mut self) -> std::io::Result<W> {
        self.flush()?;
        self.out.write_all(&self.hash.finish().to_le_bytes())?;
        Ok(self.out)
    }
}

/// Bytes a file is read in; also the most `Reader::bytes` hands out at once.
const CHUNK: usize = 1 << 18;

/// Where the bytes come from: all in memory, or a file read through a buffer.
enum Source<'a> {
    Slice(&'a [u8]),
    File {
        file: std::fs::File,
        buf: Vec<u8>,
        start: usize,
        end: usize,
    },
}

impl Source<'_> {
    /// The next `n` bytes, unhashed.
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        match self {
            Source::Slice(s) => {
                let (v, rest) = s.split_at_checked(n)?;
                *s = rest;
                Some(v)
            }
            Source::File {
                file,
                buf,
                start,
                end,
            } => {
                if *end - *start < n {
                    buf.copy_within(*start..*end, 0);
                    *end -= *start;
                    *start = 0;
                    while *end < n {
                        let got = std::io::Read::read(file, &mut buf[*end..]).ok()?;
                        if got == 0 {
                            return None;
                        }
                        *end += got;
                    }
                }
                *start += n;
                Some(&buf[*start - n..*start])
            }
        }
    }
}

/// The body of a state file, hashed as it is read; `left` counts body bytes not yet read (the
/// 8-byte checksum after the body is not part of it).
struct Reader<'a> {
    source: Source<'a>,
    left: usize,
    hash: Words64,
}

impl Reader<'_> {
    /// The next `n` bytes of the body (n ≤ CHUNK).
    fn bytes(&mut self, n: usize) -> Option<&[u8]> {
        if n > self.left {
            return None;
        }
        self.left -= n;
        let v = self.source.take(n)?;
        self.hash.update(v);
        Some(v)
    }

    /// The stored checksum after the body.
    fn trailer(&mut self) -> Option<u64> {
        if self.left != 0 {
            return None;
        }
        Some(u64::from_le_bytes(self.source.take(8)?.try_into().ok()?))
    }

    fn vec(&mut self, n: usize) -> Option<Vec<u8>> {
        let mut out = Vec::with_capacity(n.min(self.left));
        while out.len() < n {
            let piece = (n - out.len()).min(CHUNK);
            out.extend_from_slice(self.bytes(piece)?);
        }
        Some(out)
    }

    fn u32s(&mut self, n: usize) -> Option<Vec<u32>> {
        if n.checked_mul(4)? > self.left {
            return None;
        }
        // Fill a zeroed vector in place: a collect over chunks cannot size itself up front and
        // decodes several times slower.
        let mut out = vec![0u32; n];
        for piece in out.chunks_mut(CHUNK / 4) {
            let v = self.bytes(4 * piece.len())?;
            for (o, c) in piece.iter_mut().zip(v.chunks_exact(4)) {
                *o = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            }
        }
        Some(out)
    }

    fn f64(&mut self) -> Option<f64> {
        let v = self.bytes(8)?;
        Some(f64::from_le_bytes(v.try_into().ok()?))
    }
}

/// An `--all-meshes` folder (meshes.json, no state of its own): the error naming its per-mesh
/// folders, `what_to_do` with them ("relabel one of them"); None for any other folder.
pub fn per_mesh_folders(outdir: &Path, what_to_do: &str) -> Option<Error> {
    let index = outdir.join(crate::usd::MESH_INDEX);
    if outdir.join(STATE_FILE).exists() || !index.is_file() {
        return None;
    }
    let text = match crate::io::read_input(&index) {
        Ok(text) => text,
        Err(e) => return Some(e),
    };
    let value: serde_json::Value = serde_json::from_slice(&text).unwrap_or_default();
    let dirs: Vec<String> = value["meshes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m["dir"].as_str())
        .map(|d| outdir.join(d).display().to_string())
        .collect();
    Some(Error::file(
        outdir,
        format!(
            "holds one folder per mesh (meshes.json); {what_to_do}: {}",
            dirs.join(", ")
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::tree::minimum_spanning_forest;

    #[test]
    fn words_in_place_are_the_converted_words() {
        // Small and large runs around the buffer's size, of every word type, in one stream.
        let small: Vec<u32> = (0..1000u32)
            .map(|i| i.wrapping_mul(2_654_435_761))
            .collect();
        let large: Vec<f64> = (0..CHUNK / 4).map(|i| (i as f64).sin() * 1e3).collect();
        let floats: Vec<f32> = (0..CHUNK / 8 + 3).map(|i| i as f32 / 7.0).collect();
        let write = |in_place: bool| {
            let mut sink = Sink::new(Vec::new());
            sink.u32(7).unwrap();
            if in_place {
                sink.words(&small, u32::to_le_bytes).unwrap();
                sink.words(&large, f64::to_le_bytes).unwrap();
                sink.words(&floats, f32::to_le_bytes).unwrap();
            } else {
                sink.converted(&small, u32::to_le_bytes).unwrap();
                sink.converted(&large, f64::to_le_bytes).unwrap();
                sink.converted(&floats, f32::to_le_bytes).unwrap();
            }
            sink.finish().unwrap()
        };
        assert_eq!(write(true), write(false));
    }

    /// A strip of 6 triangles (a path in the dual graph) with a few heavy arcs.
    fn small_state() -> State {
        let positions: Vec<f32> = (0..8)
            .flat_map(|i| [(i / 2) as f32, (i % 2) as f32, 0.0])
            .collect();
        let polys: Vec<Vec<u32>> = (0..6).map(|i| vec![i, i + 1, i + 2]).collect();
        let mesh = Mesh::from_polygons(positions, &polys).unwrap();
        let arcs: Vec<[u32; 2]> = (0..5).map(|i| [i, i + 1]).collect();
        let tree = minimum_spanning_forest(6, &arcs, &[0.1, 3.0, 0.2, 2.0, 0.1]);
        let seg = Segmentation::from_tree(6, 1, tree, 1.0, None);
        State {
            method: Method::Paper,
            vertex_count: mesh.vertex_count(),
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
            positions: mesh.positions.clone(),
            arc_count: 5,
            dual_mean: 1.08,
            t1_labels: crate::hierarchy::t1_labels(&seg),
            segmentation: seg,
            report: "{\"faces\": 6}".into(),
            label_groups: Vec::new(),
            sample: FrameSample::default(),
            pieces: None,
        }
    }

    #[test]
    fn a_rigid_state_keeps_its_frame_sample() {
        let mut state = small_state();
        state.method = Method::Rigid;
        let moved: Vec<f32> = state.positions.iter().map(|p| p + 0.5).collect();
        state.sample = FrameSample {
            numbers: vec![1.0, 9.0],
            positions: vec![state.positions.clone(), moved],
        };
        state.label_groups = (0..state.vertex_count as u32).collect();
        state.pieces = Some(StoredPieces {
            of_face: vec![0, 0, 1, 1, 1, 0],
            rows: (0..2 * (STATIC + 2 * PER_FRAME))
                .map(|i| i as f64)
                .collect(),
        });
        let bytes = state.to_bytes();
        assert_eq!(State::from_bytes(&bytes).unwrap().piece_count(), 2);
        assert_eq!(State::from_bytes(&bytes).unwrap(), state);
        // A frame count over the budget is refused before anything is allocated for it.
        let mut big = bytes.clone();
        big[16 + 4 * 8..16 + 4 * 9].copy_from_slice(&1000u32.to_le_bytes());
        assert!(State::from_bytes(&big).unwrap_err().contains("damaged"));
        // Well checksummed but inconsistent: a group naming a higher vertex, a piece out of
        // range, a frame sample out of order.
        let mut bad = state.clone();
        bad.label_groups[0] = 3;
        let e = State::from_bytes(&bad.to_bytes()).unwrap_err();
        assert!(e.contains("vertex groups"), "{e}");
        let mut bad = state.clone();
        bad.pieces.as_mut().unwrap().of_face[0] = 7;
        let e = State::from_bytes(&bad.to_bytes()).unwrap_err();
        assert!(e.contains("stored pieces"), "{e}");
        let mut bad = state.clone();
        bad.sample.numbers = vec![9.0, 1.0];
        let e = State::from_bytes(&bad.to_bytes()).unwrap_err();
        assert!(e.contains("frame sample"), "{e}");
    }

    #[test]
    fn round_trips_byte_for_byte() {
        let s = small_state();
        let bytes = s.to_bytes();
        let back = State::from_bytes(&bytes).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.to_bytes(), bytes);
        assert_eq!(s.view().to_state(), back);
    }

    #[test]
    fn files_larger_than_the_read_buffer_load_and_damage_is_found() {
        // A strip of 40,000 triangles: the tree alone is several read chunks.
        let n = 40_000u32;
        let positions: Vec<f32> = (0..n + 2)
            .flat_map(|i| [(i / 2) as f32, (i % 2) as f32, 0.0])
            .collect();
        let polys: Vec<Vec<u32>> = (0..n).map(|i| vec![i, i + 1, i + 2]).collect();
        let mesh = Mesh::from_polygons(positions, &polys).unwrap();
        let arcs: Vec<[u32; 2]> = (0..n - 1).map(|i| [i, i + 1]).collect();
        let weights: Vec<f32> = (0..n - 1)
            .map(|i| ((i * 7919) % 1000) as f32 / 100.0)
            .collect();
        let seg = Segmentation::from_tree(
            n as usize,
            1,
            minimum_spanning_forest(n as usize, &arcs, &weights),
            8.0,
            None,
        );
        let state = State {
            method: Method::Rigid,
            vertex_count: mesh.vertex_count(),
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
            positions: mesh.positions.clone(),
            arc_count: arcs.len(),
            dual_mean: 5.0,
            t1_labels: crate::hierarchy::t1_labels(&seg),
            segmentation: seg,
            report: format!("{{\"pad\": \"{}\"}}", "x".repeat(3 * CHUNK)),
            label_groups: Vec::new(),
            sample: FrameSample::default(),
            pieces: None,
        };
        let bytes = state.to_bytes();
        assert!(bytes.len() > 4 * CHUNK);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(STATE_FILE);
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(State::load(&path).unwrap(), state);
        for at in [CHUNK - 1, CHUNK + 3, bytes.len() - 9, bytes.len() - 1] {
            let mut bad = bytes.clone();
            bad[at] ^= 0x10;
            std::fs::write(&path, &bad).unwrap();
            assert!(
                State::load(&path)
                    .unwrap_err()
                    .to_string()
                    .contains("damaged"),
                "flip at {at}"
            );
        }
        std::fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
        assert!(State::load(&path)
            .unwrap_err()
            .to_string()
            .contains("damaged"));
        std::fs::write(&path, &bytes[..10]).unwrap();
        assert!(State::load(&path)
            .unwrap_err()
            .to_string()
            .contains("bad magic"));
    }

    #[test]
    fn refuses_other_versions_damage_and_truncation() {
        let bytes = small_state().to_bytes();
        let mut old = bytes.clone();
        old[8..12].copy_from_slice(&1u32.to_le_bytes());
        let e = State::from_bytes(&old).unwrap_err();
        assert!(
            e.contains("version 1") && e.contains("reads version 4"),
            "{e}"
        );
        for at in [20, HEADER_LEN + 5, bytes.len() - 20] {
            let mut bad = bytes.clone();
            bad[at] ^= 0x40;
            assert!(
                State::from_bytes(&bad).unwrap_err().contains("damaged"),
                "flip at {at}"
            );
        }
        assert!(State::from_bytes(&bytes[..bytes.len() - 3])
            .unwrap_err()
            .contains("damaged"));
        assert!(State::from_bytes(b"RGSTATE")
            .unwrap_err()
            .contains("bad magic"));
    }
}
