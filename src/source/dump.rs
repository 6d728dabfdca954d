//! The USD dump stream that scripts/usd_dump.py writes: per mesh a header with the topology and
//! the time codes, then the points frame after frame (layout in the script's docstring and the
//! README). Read from a file, stdin or a child's stdout, front to back, one frame at a time.
//!
//! A stream may hold several meshes back to back, and [`crate::stream::accumulate`] consumes the
//! source it is given, so the byte stream lives in a shared [`DumpStream`] that outlasts each
//! mesh's [`DumpSource`].

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use std::io::Read;
use std::sync::{Arc, Mutex, MutexGuard};

pub const MAGIC: &[u8; 8] = b"RSEGDUMP";
/// The version written; version 1 (no rest pose) is read too.
pub const VERSION: u32 = 2;
/// Header flag: the dump came from `usd_dump.py --all-meshes`.
pub const FLAG_ALL_MESHES: u32 = 1;
/// Header flag (version 2): the rest pose follows the hole indices (a skinned mesh's bind pose).
pub const FLAG_REST: u32 = 2;
/// Header flag (version 2): the mesh's Z axis points up in the stage, for pictures.
pub const FLAG_Z_UP: u32 = 4;
/// Header flag (version 2): the mesh's X axis points up in the stage (neither flag: its Y axis).
pub const FLAG_X_UP: u32 = 8;
/// Header flag (version 2): the record is several meshes together (`usd_dump.py --together`),
/// listed after the hole indices.
pub const FLAG_TOGETHER: u32 = 16;
/// Corrupt headers must not make us allocate the machine away: limits far above any real mesh.
const MAX_COUNT: u64 = 1 << 31;
const MAX_PATH: u32 = 1 << 16;

/// One mesh's header: which prim, its topology and its frames' time codes.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpHeader {
    pub flags: u32,
    pub mesh_index: u32,
    pub mesh_count: u32,
    pub prim: String,
    pub vertex_count: usize,
    pub face_vertex_counts: Vec<u32>,
    pub face_vertex_indices: Vec<u32>,
    pub hole_indices: Vec<u32>,
    pub time_codes: Vec<f64>,
    /// The rest pose (xyz per vertex) when the stream carries one ([`FLAG_REST`]).
    pub rest: Option<Vec<f32>>,
    /// The meshes of a [`FLAG_TOGETHER`] record, their vertices and faces one after another.
    pub members: Vec<DumpMember>,
}

/// One mesh of a record of several ([`FLAG_TOGETHER`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DumpMember {
    pub prim: String,
    pub vertex_count: usize,
    pub face_count: usize,
}

impl DumpHeader {
    /// The mesh to segment: its positions are the stream's rest pose, or zeros without one (the
    /// caller then takes the first frame read as the rest pose).
    pub fn mesh(&self) -> std::result::Result<Mesh, String> {
        let mut face_starts = Vec::with_capacity(self.face_vertex_counts.len() + 1);
        let mut end = 0u64;
        face_starts.push(0);
        for &c in &self.face_vertex_counts {
            end += c as u64;
            face_starts
                .push(u32::try_from(end).map_err(|_| "too many face-vertex indices".to_string())?);
        }
        if end != self.face_vertex_indices.len() as u64 {
            return Err(format!(
                "faceVertexCounts sum to {end} but there are {} faceVertexIndices",
                self.face_vertex_indices.len()
            ));
        }
        let mesh = Mesh {
            positions: self
                .rest
                .clone()
                .unwrap_or_else(|| vec![0.0; 3 * self.vertex_count]),
            face_starts,
            face_vertices: self.face_vertex_indices.clone(),
        };
        mesh.validate()?;
        Ok(mesh)
    }

    pub fn frame_bytes(&self) -> u64 {
        8 + 12 * self.vertex_count as u64
    }

    /// Serialises the header as usd_dump.py writes it (for tests and tools).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        let rest_flag = if self.rest.is_some() { FLAG_REST } else { 0 };
        for v in [
            VERSION,
            self.flags | rest_flag,
            self.mesh_index,
            self.mesh_count,
            self.prim.len() as u32,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(self.prim.as_bytes());
        let counts = [
            self.vertex_count,
            self.face_vertex_counts.len(),
            self.face_vertex_indices.len(),
            self.hole_indices.len(),
            self.time_codes.len(),
        ];
        for v in counts {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for t in &self.time_codes {
            out.extend_from_slice(&t.to_le_bytes());
        }
        for list in [
            &self.face_vertex_counts,
            &self.face_vertex_indices,
            &self.hole_indices,
        ] {
            for &v in list {
                out.extend_from_slice(&(v as i32).to_le_bytes());
            }
        }
        if self.flags & FLAG_TOGETHER != 0 {
            out.extend_from_slice(&(self.members.len() as u32).to_le_bytes());
            for m in &self.members {
                out.extend_from_slice(&(m.prim.len() as u32).to_le_bytes());
                out.extend_from_slice(m.prim.as_bytes());
                out.extend_from_slice(&(m.vertex_count as u64).to_le_bytes());
                out.extend_from_slice(&(m.face_count as u64).to_le_bytes());
            }
        }
        for p in self.rest.iter().flatten() {
            out.extend_from_slice(&p.to_le_bytes());
        }
        out
    }
}

/// Serialises one frame record (for tests and tools).
pub fn frame_bytes(time_code: f64, points: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + 4 * points.len());
    out.extend_from_slice(&time_code.to_le_bytes());
    for p in points {
        out.extend_from_slice(&p.to_le_bytes());
    }
    out
}

/// The byte stream and where in it we are.
pub struct DumpStream {
    name: String,
    reader: Box<dyn Read + Send>,
    bytes_read: u64,
    /// The current mesh and how many of its frames have been consumed.
    header: Option<DumpHeader>,
    next_frame: usize,
    hit_eof: bool,
    scratch: Vec<u8>,
    /// Frame 0's points, read with the header: the vertex count is then backed by bytes that
    /// arrived before anything the size of the mesh is allocated.
    first: Option<Vec<u8>>,
}

impl DumpStream {
    pub fn new(name: &str, reader: Box<dyn Read + Send>) -> DumpStream {
        DumpStream {
            name: name.to_string(),
            reader,
            bytes_read: 0,
            header: None,
            next_frame: 0,
            hit_eof: false,
            scratch: Vec::new(),
            first: None,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether a read found the end of the stream early (the writer died or was cut off).
    pub fn hit_eof(&self) -> bool {
        self.hit_eof
    }

    /// Fills `buf`, or says how many bytes there were.
    fn read_full(&mut self, buf: &mut [u8]) -> Result<std::result::Result<(), usize>> {
        let mut got = 0;
        while got < buf.len() {
            match self.reader.read(&mut buf[got..]) {
                Ok(0) => {
                    self.hit_eof = true;
                    return Ok(Err(got));
                }
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&self.name, &e)),
            }
        }
        self.bytes_read += got as u64;
        Ok(Ok(()))
    }

    /// Reads `len` bytes into `buf`, growing it a piece at a time as data arrives, so a lying
    /// count fails at the end of the stream instead of allocating. Err(bytes got) when cut.
    fn read_growing(
        &mut self,
        buf: &mut Vec<u8>,
        len: usize,
    ) -> Result<std::result::Result<(), usize>> {
        const PIECE: usize = 1 << 20;
        buf.clear();
        while buf.len() < len {
            let at = buf.len();
            let n = (len - at).min(PIECE.max(at));
            buf.resize(at + n, 0);
            if let Err(got) = self.read_full(&mut buf[at..])? {
                buf.truncate(at + got);
                return Ok(Err(at + got));
            }
        }
        Ok(Ok(()))
    }

    fn read_exact_or(&mut self, buf: &mut [u8], what: impl Fn(usize) -> String) -> Result<()> {
        match self.read_full(buf)? {
            Ok(()) => Ok(()),
            Err(got) => Err(Error::file(&self.name, what(got))),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        let mut b = [0u8; 4];
        self.read_exact_or(&mut b, |_| {
            format!("the dump stream ends inside the header ({what})")
        })?;
        Ok(u32::from_le_bytes(b))
    }

    fn u64(&mut self, what: &str) -> Result<u64> {
        let mut b = [0u8; 8];
        self.read_exact_or(&mut b, |_| {
            format!("the dump stream ends inside the header ({what})")
        })?;
        let v = u64::from_le_bytes(b);
        if v > MAX_COUNT {
            return Err(Error::file(
                &self.name,
                format!("dump header: {what} {v} is not plausible; the stream is corrupt"),
            ));
        }
        Ok(v)
    }

    /// `count` little-endian 4- or 8-byte words, read in pieces so a lying count fails at EOF
    /// instead of allocating.
    fn words(&mut self, count: u64, size: usize, what: &str) -> Result<Vec<[u8; 8]>> {
        let mut out = Vec::with_capacity(count.min(1 << 16) as usize);
        let mut chunk = vec![0u8; size * 8192];
        let mut left = count as usize;
        while left > 0 {
            let n = left.min(8192);
            let bytes = &mut chunk[..n * size];
            let name = self.name.clone();
            match self.read_full(bytes)? {
                Ok(()) => {}
                Err(_) => {
                    return Err(Error::file(
                        name,
                        format!("the dump stream ends inside the header ({what})"),
                    ))
                }
            }
            out.extend(bytes.chunks_exact(size).map(|c| {
                let mut w = [0u8; 8];
                w[..size].copy_from_slice(c);
                w
            }));
            left -= n;
        }
        Ok(out)
    }

    fn indices(&mut self, count: u64, what: &str) -> Result<Vec<u32>> {
        let words = self.words(count, 4, what)?;
        words
            .into_iter()
            .map(|w| {
                let v = i32::from_le_bytes([w[0], w[1], w[2], w[3]]);
                u32::try_from(v).map_err(|_| {
                    Error::file(
                        &self.name,
                        format!("dump header: negative value {v} in {what}"),
                    )
                })
            })
            .collect()
    }

    /// Reads the next mesh header; `None` at a clean end of the stream (after the last mesh).
    pub fn next_header(&mut self) -> Result<Option<DumpHeader>> {
        if let Some(h) = &self.header {
            if self.next_frame < h.time_codes.len() {
                return Err(Error::msg(
                    "internal: next_header before the frames of the previous mesh were read",
                ));
            }
        }
        let mut magic = [0u8; 8];
        match self.read_full(&mut magic)? {
            Ok(()) => {}
            Err(0) => match &self.header {
                Some(h) if h.mesh_index + 1 < h.mesh_count => {
                    return Err(Error::file(
                        &self.name,
                        format!(
                            "the dump stream ends after mesh {} of {} ({}): the other meshes are missing (did usd_dump.py fail? run it again)",
                            h.mesh_index + 1,
                            h.mesh_count,
                            h.prim
                        ),
                    ))
                }
                Some(_) => return Ok(None),
                None => {
                    return Err(Error::file(
                        &self.name,
                        "the dump stream is empty (did usd_dump.py fail?)",
                    ))
                }
            },
            Err(_) => {
                return Err(Error::file(
                    &self.name,
                    "the dump stream ends inside the header (magic)",
                ))
            }
        }
        if &magic != MAGIC {
            let what = if self.header.is_some() {
                "after the last frame of the previous mesh"
            } else {
                "at the start"
            };
            return Err(Error::file(
                &self.name,
                format!(
                    "not a rigidseg USD dump: wrong magic {} {what} (expected \"RSEGDUMP\")",
                    show_bytes(&magic)
                ),
            ));
        }
        let version = self.u32("version")?;
        if !(1..=VERSION).contains(&version) {
            return Err(Error::file(
                &self.name,
                format!(
                    "dump stream version {version}; this rigidseg reads versions 1 to {VERSION}"
                ),
            ));
        }
        let (flags, mesh_index, mesh_count) = (
            self.u32("flags")?,
            self.u32("mesh index")?,
            self.u32("mesh count")?,
        );
        let known = if version == 1 {
            FLAG_ALL_MESHES
        } else {
            FLAG_ALL_MESHES | FLAG_REST | FLAG_Z_UP | FLAG_X_UP | FLAG_TOGETHER
        };
        if flags & !known != 0 {
            return Err(Error::file(
                &self.name,
                format!("dump header: unknown flags {flags:#x} for version {version}; the stream is corrupt or newer than this rigidseg"),
            ));
        }
        let expected_index = self.header.as_ref().map_or(0, |h| h.mesh_index + 1);
        if mesh_index != expected_index || mesh_index >= mesh_count {
            return Err(Error::file(&self.name, format!("dump header: mesh {mesh_index} of {mesh_count}, expected mesh {expected_index}")));
        }
        let path_len = self.u32("prim path length")?;
        let prim = self.prim_path(path_len)?;
        let vertex_count = self.u64("vertex count")? as usize;
        let (faces, indices, holes, frames) = (
            self.u64("face count")?,
            self.u64("index count")?,
            self.u64("hole count")?,
            self.u64("frame count")?,
        );
        let time_codes: Vec<f64> = self
            .words(frames, 8, "time codes")?
            .into_iter()
            .map(f64::from_le_bytes)
            .collect();
        if time_codes.iter().any(|t| !t.is_finite()) || time_codes.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(Error::file(
                &self.name,
                format!("{prim}: the dump's time codes are not finite and ascending"),
            ));
        }
        if let Some(problem) = super::frame_number_problem(&time_codes) {
            return Err(Error::file(
                &self.name,
                format!(
                    "{prim}: the dump's time codes give {} (give the stage's samples whole or sub-frame time codes)",
                    problem.describe(time_codes.len())
                ),
            ));
        }
        let mut header = DumpHeader {
            flags: flags & !FLAG_REST,
            mesh_index,
            mesh_count,
            vertex_count,
            face_vertex_counts: self.indices(faces, "faceVertexCounts")?,
            face_vertex_indices: self.indices(indices, "faceVertexIndices")?,
            hole_indices: self.indices(holes, "holeIndices")?,
            time_codes,
            prim,
            rest: None,
            members: Vec::new(),
        };
        if flags & FLAG_TOGETHER != 0 {
            header.members = self.members(&header)?;
        }
        if flags & FLAG_REST != 0 {
            header.rest = Some(self.rest_pose(&header.prim, vertex_count)?);
        }
        if let Some(&h) = header.hole_indices.iter().find(|&&h| h as u64 >= faces) {
            return Err(Error::file(
                &self.name,
                format!(
                    "{}: hole index {h} but the mesh has {faces} faces",
                    header.prim
                ),
            ));
        }
        if header.time_codes.is_empty() {
            return Err(Error::file(
                &self.name,
                format!("{}: the dump holds no frames", header.prim),
            ));
        }
        // The stream keeps the header without the rest pose (only the caller's mesh needs it).
        self.header = Some(DumpHeader {
            rest: None,
            ..header.clone()
        });
        self.next_frame = 0;
        self.first = None;
        let mut first = Vec::new();
        self.read_frame_bytes(0, &mut first)?;
        self.first = Some(first);
        Ok(Some(header))
    }

    /// A prim path of `len` bytes (read after its length).
    fn prim_path(&mut self, len: u32) -> Result<String> {
        if len > MAX_PATH {
            return Err(Error::file(
                &self.name,
                format!("dump header: prim path of {len} bytes is not plausible"),
            ));
        }
        let mut path = vec![0u8; len as usize];
        self.read_exact_or(&mut path, |_| {
            "the dump stream ends inside the header (prim path)".into()
        })?;
        String::from_utf8(path)
            .map_err(|_| Error::file(&self.name, "dump header: the prim path is not UTF-8"))
    }

    /// The member list of a [`FLAG_TOGETHER`] record; their counts must add up to the record's.
    fn members(&mut self, header: &DumpHeader) -> Result<Vec<DumpMember>> {
        let faces = header.face_vertex_counts.len();
        let count = self.u32("member count")? as usize;
        if count == 0 || count > faces {
            return Err(Error::file(
                &self.name,
                format!(
                    "{}: dump header: {count} meshes together but {faces} faces; the stream is corrupt",
                    header.prim
                ),
            ));
        }
        let mut members = Vec::with_capacity(count.min(1 << 12));
        for _ in 0..count {
            let len = self.u32("member path length")?;
            let prim = self.prim_path(len)?;
            let vertex_count = self.u64("member vertex count")? as usize;
            let face_count = self.u64("member face count")? as usize;
            members.push(DumpMember {
                prim,
                vertex_count,
                face_count,
            });
        }
        let vertices: usize = members.iter().map(|m| m.vertex_count).sum();
        let member_faces: usize = members.iter().map(|m| m.face_count).sum();
        if vertices != header.vertex_count || member_faces != faces {
            return Err(Error::file(
                &self.name,
                format!(
                    "{}: dump header: the meshes together hold {vertices} vertices and {member_faces} faces, the record {} and {faces}; the stream is corrupt",
                    header.prim, header.vertex_count
                ),
            ));
        }
        // Each mesh's faces must index its own points only (usd.members slices them apart).
        let (mut first_vertex, mut first_face, mut first_index) = (0usize, 0usize, 0usize);
        for m in &members {
            let counts = &header.face_vertex_counts[first_face..first_face + m.face_count];
            let index_count: usize = counts.iter().map(|&c| c as usize).sum();
            let outside = header
                .face_vertex_indices
                .get(first_index..first_index + index_count)
                .map(|ix| {
                    ix.iter().any(|&v| {
                        (v as usize) < first_vertex || v as usize >= first_vertex + m.vertex_count
                    })
                });
            if outside != Some(false) {
                return Err(Error::file(
                    &self.name,
                    format!(
                        "{}: dump header: the faces of {} reach outside its points; the stream is corrupt",
                        header.prim, m.prim
                    ),
                ));
            }
            first_vertex += m.vertex_count;
            first_face += m.face_count;
            first_index += index_count;
        }
        Ok(members)
    }

    /// Reads the rest pose after the header's arrays, growing as bytes arrive (the vertex count
    /// is not trusted until they do); it must be finite.
    fn rest_pose(&mut self, prim: &str, vertex_count: usize) -> Result<Vec<f32>> {
        let name = self.name.clone();
        let len = vertex_count.checked_mul(12).ok_or_else(|| {
            Error::file(
                &name,
                format!("{prim}: {vertex_count} vertices is not plausible"),
            )
        })?;
        let mut bytes = Vec::new();
        if self.read_growing(&mut bytes, len)?.is_err() {
            return Err(Error::file(
                name,
                format!("{prim}: the dump stream ends inside the rest pose"),
            ));
        }
        let rest: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        if let Some(i) = rest.iter().position(|p| !p.is_finite()) {
            return Err(Error::file(
                name,
                format!(
                    "{prim}: the rest pose's vertex {} is not finite ({})",
                    i / 3,
                    rest[i]
                ),
            ));
        }
        Ok(rest)
    }

    /// Reads frame `index` of the current mesh into `out`, skipping the frames before it.
    fn read_frame(&mut self, index: usize, out: &mut Vec<f32>) -> Result<()> {
        while self.next_frame <= index {
            let i = self.next_frame;
            let mut bytes = std::mem::take(&mut self.scratch);
            match self.first.take() {
                Some(first) if i == 0 => bytes = first,
                _ => self.read_frame_bytes(i, &mut bytes)?,
            }
            if i == index {
                out.clear();
                out.extend(
                    bytes
                        .chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
            self.scratch = bytes;
            self.next_frame += 1;
        }
        Ok(())
    }

    /// Reads frame `i`'s time code (checked against the header) and its points' bytes.
    fn read_frame_bytes(&mut self, i: usize, bytes: &mut Vec<u8>) -> Result<()> {
        let header = self
            .header
            .as_ref()
            .ok_or_else(|| Error::msg("internal: frame read before a header"))?;
        let (prim, times, n) = (
            header.prim.clone(),
            header.time_codes.clone(),
            header.vertex_count,
        );
        let name = self.name.clone();
        let cut = |got: usize| -> String {
            if got == 0 {
                format!(
                    "{prim}: the dump stream ends before frame {} of {} (time code {})",
                    i + 1,
                    times.len(),
                    times[i]
                )
            } else {
                format!(
                    "{prim}: the dump stream ends in the middle of frame {} (time code {})",
                    i + 1,
                    times[i]
                )
            }
        };
        let mut tc = [0u8; 8];
        self.read_exact_or(&mut tc, cut)?;
        let t = f64::from_le_bytes(tc);
        if t != times[i] {
            return Err(Error::file(
                name,
                format!(
                    "{prim}: frame {} has time code {} but the header lists {}; the stream is corrupt",
                    i + 1,
                    super::short_number(t),
                    super::short_number(times[i])
                ),
            ));
        }
        let len = n
            .checked_mul(12)
            .ok_or_else(|| Error::file(&name, format!("{prim}: {n} vertices is not plausible")))?;
        if let Err(got) = self.read_growing(bytes, len)? {
            return Err(Error::file(name, cut(got + 8)));
        }
        Ok(())
    }

    /// Reads past the current mesh's remaining frames (those after the last one selected).
    pub fn finish_mesh(&mut self) -> Result<()> {
        if let Some(h) = &self.header {
            let frames = h.time_codes.len();
            if self.next_frame < frames {
                let mut sink = Vec::new();
                self.read_frame(frames - 1, &mut sink)?;
            }
        }
        Ok(())
    }
}

fn show_bytes(b: &[u8]) -> String {
    let text: String = b
        .iter()
        .map(|&c| if c.is_ascii_graphic() { c as char } else { '.' })
        .collect();
    format!("{text:?}")
}

/// The frames of the current mesh of a [`DumpStream`], as a [`FrameSource`].
pub struct DumpSource {
    stream: Arc<Mutex<DumpStream>>,
    name: String,
    vertex_count: usize,
    numbers: Vec<f64>,
    notes: Vec<String>,
    bytes_at_start: u64,
    bytes_read: u64,
}

impl DumpSource {
    pub fn new(stream: Arc<Mutex<DumpStream>>, header: &DumpHeader) -> DumpSource {
        let (name, bytes_at_start) = {
            let s = lock(&stream);
            // Frame 0 was read with the header; count it as this source's.
            let preread = s.first.as_ref().map_or(0, |f| 8 + f.len() as u64);
            (s.name.clone(), s.bytes_read - preread)
        };
        let mut notes = vec![format!("USD prim {}", header.prim)];
        if header.rest.is_some() {
            notes.push("rest pose: the skinned mesh's bind pose (usd_dump.py --no-bind-pose leaves it out)".to_string());
        }
        if !header.hole_indices.is_empty() {
            notes.push(format!(
                "{} hole faces (holeIndices) segmented like the other faces",
                header.hole_indices.len()
            ));
        }
        DumpSource {
            stream,
            name,
            vertex_count: header.vertex_count,
            numbers: header.time_codes.clone(),
            notes,
            bytes_at_start,
            bytes_read: 0,
        }
    }
}

/// Locks the shared stream; a panic elsewhere cannot leave it half-updated in a way we rely on.
pub fn lock(stream: &Mutex<DumpStream>) -> MutexGuard<'_, DumpStream> {
    stream.lock().unwrap_or_else(|e| e.into_inner())
}

impl FrameSource for DumpSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "usd-dump"
    }

    fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        let mut s = lock(&self.stream);
        s.read_frame(index, buf.owned())?;
        self.bytes_read = s.bytes_read - self.bytes_at_start;
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(frames: usize) -> DumpHeader {
        DumpHeader {
            flags: 0,
            mesh_index: 0,
            mesh_count: 1,
            prim: "/M".into(),
            vertex_count: 4,
            face_vertex_counts: vec![3, 3],
            face_vertex_indices: vec![0, 1, 2, 0, 2, 3],
            hole_indices: vec![],
            time_codes: (0..frames).map(|i| 10.0 + 0.5 * i as f64).collect(),
            rest: None,
            members: Vec::new(),
        }
    }

    /// Two triangles as two meshes together: /A holds vertices 0-2, /B vertex 3 and A's 0, 2
    /// unless `crossing` is false (then B is given its own three vertices).
    fn together(crossing: bool) -> DumpHeader {
        let mut h = header(2);
        h.flags = FLAG_TOGETHER;
        let (b_vertices, b_face) = if crossing {
            (1, vec![0, 2, 3])
        } else {
            (3, vec![3, 4, 5])
        };
        h.vertex_count = 3 + b_vertices;
        h.face_vertex_indices = [vec![0, 1, 2], b_face].concat();
        h.members = vec![
            DumpMember {
                prim: "/A".into(),
                vertex_count: 3,
                face_count: 1,
            },
            DumpMember {
                prim: "/B".into(),
                vertex_count: b_vertices,
                face_count: 1,
            },
        ];
        h
    }

    fn whole_of(h: &DumpHeader) -> Vec<u8> {
        let mut bytes = h.to_bytes();
        for &t in &h.time_codes {
            bytes.extend(frame_bytes(t, &vec![1.0; 3 * h.vertex_count]));
        }
        bytes
    }

    #[test]
    fn meshes_together_round_trip_and_must_add_up() {
        let h = together(false);
        let mut s = stream(whole_of(&h));
        assert_eq!(s.next_header().unwrap().unwrap(), h);

        let mut short = together(false);
        short.members[1].vertex_count = 2;
        let err = stream(whole_of(&short)).next_header().unwrap_err();
        assert!(
            err.message()
                .contains("the meshes together hold 5 vertices and 2 faces, the record 6 and 2"),
            "{}",
            err.message()
        );

        // B's face uses A's points: its slice of the labels could not be written back alone.
        let err = stream(whole_of(&together(true))).next_header().unwrap_err();
        assert!(
            err.message()
                .contains("the faces of /B reach outside its points"),
            "{}",
            err.message()
        );

        let mut none = together(false);
        none.members.clear();
        let err = stream(whole_of(&none)).next_header().unwrap_err();
        assert!(
            err.message().contains("0 meshes together but 2 faces"),
            "{}",
            err.message()
        );
    }

    fn stream(bytes: Vec<u8>) -> DumpStream {
        DumpStream::new("test.dump", Box::new(std::io::Cursor::new(bytes)))
    }

    fn whole(h: &DumpHeader) -> Vec<u8> {
        let mut bytes = h.to_bytes();
        for (i, &t) in h.time_codes.iter().enumerate() {
            bytes.extend(frame_bytes(t, &[i as f32; 12]));
        }
        bytes
    }

    #[test]
    fn header_and_frames_round_trip_with_skips() {
        let h = header(3);
        let mut s = stream(whole(&h));
        assert_eq!(s.next_header().unwrap().unwrap(), h);
        let mut out = Vec::new();
        s.read_frame(2, &mut out).unwrap();
        assert_eq!(out, vec![2.0; 12]);
        assert_eq!(s.next_header().unwrap(), None);
        assert_eq!(h.mesh().unwrap().face_count(), 2);
    }

    #[test]
    fn a_rest_pose_is_the_meshs_positions_and_version_1_still_reads() {
        let mut h = header(2);
        let rest: Vec<f32> = (0..12).map(|i| i as f32 * 0.25).collect();
        h.rest = Some(rest.clone());
        let mut s = stream(whole(&h));
        let read = s.next_header().unwrap().unwrap();
        assert_eq!(read, h);
        assert_eq!(read.mesh().unwrap().positions, rest);
        let mut out = Vec::new();
        s.read_frame(1, &mut out).unwrap();
        assert_eq!(out, vec![1.0; 12], "the frames follow the rest pose");
        // Without one the positions are zeros (the caller takes the first frame).
        assert_eq!(header(2).mesh().unwrap().positions, vec![0.0; 12]);

        // Version 1 (before rest poses) is read; there the rest flag is unknown.
        let mut v1 = whole(&header(2));
        v1[8..12].copy_from_slice(&1u32.to_le_bytes());
        assert_eq!(
            stream(v1.clone()).next_header().unwrap().unwrap(),
            header(2)
        );
        v1[12..16].copy_from_slice(&FLAG_REST.to_le_bytes());
        let err = stream(v1.clone()).next_header().unwrap_err().to_string();
        assert!(err.contains("unknown flags 0x2 for version 1"), "{err}");
        v1[12..16].copy_from_slice(&FLAG_Z_UP.to_le_bytes());
        let err = stream(v1).next_header().unwrap_err().to_string();
        assert!(err.contains("unknown flags 0x4 for version 1"), "{err}");
        let mut z_up = header(2);
        z_up.flags = FLAG_Z_UP;
        assert_eq!(stream(whole(&z_up)).next_header().unwrap().unwrap(), z_up);
        let mut x_up = header(2);
        x_up.flags = FLAG_X_UP;
        assert_eq!(stream(whole(&x_up)).next_header().unwrap().unwrap(), x_up);
        let mut unknown = whole(&header(2));
        unknown[12..16].copy_from_slice(&32u32.to_le_bytes());
        let err = stream(unknown).next_header().unwrap_err().to_string();
        assert!(err.contains("unknown flags 0x20 for version 2"), "{err}");
        let mut v3 = whole(&header(2));
        v3[8..12].copy_from_slice(&3u32.to_le_bytes());
        let err = stream(v3).next_header().unwrap_err().to_string();
        assert!(err.contains("reads versions 1 to 2"), "{err}");
    }

    #[test]
    fn a_cut_or_unfinite_rest_pose_is_refused() {
        let mut h = header(2);
        h.rest = Some(vec![0.5; 12]);
        let bytes = h.to_bytes();
        // Cut inside the rest pose: after the header's arrays, before its 48 bytes are in.
        let err = stream(bytes[..bytes.len() - 20].to_vec())
            .next_header()
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("test.dump: /M: the dump stream ends inside the rest pose"),
            "{err}"
        );
        let mut bad = h.clone();
        bad.rest.as_mut().unwrap()[7] = f32::NAN;
        let err = stream(whole(&bad)).next_header().unwrap_err().to_string();
        assert!(
            err.contains("/M: the rest pose's vertex 2 is not finite"),
            "{err}"
        );
    }

    #[test]
    fn cut_streams_and_wrong_magic_are_named() {
        let h = header(2);
        let bytes = whole(&h);
        let mut s = stream(bytes[..bytes.len() - 5].to_vec());
        s.next_header().unwrap();
        let err = s.read_frame(1, &mut Vec::new()).unwrap_err().to_string();
        assert!(
            err.starts_with(
                "test.dump: /M: the dump stream ends in the middle of frame 2 (time code 10.5)"
            ),
            "{err}"
        );
        assert!(s.hit_eof());

        let mut s = stream(bytes[..bytes.len() - h.frame_bytes() as usize].to_vec());
        s.next_header().unwrap();
        let err = s.read_frame(1, &mut Vec::new()).unwrap_err().to_string();
        assert!(err.contains("ends before frame 2 of 2"), "{err}");

        let mut bad = bytes.clone();
        bad[0] = b'X';
        let err = stream(bad).next_header().unwrap_err().to_string();
        assert!(
            err.contains("wrong magic") && err.starts_with("test.dump: "),
            "{err}"
        );
        let err = stream(bytes[..30].to_vec())
            .next_header()
            .unwrap_err()
            .to_string();
        assert!(err.contains("ends inside the header"), "{err}");
        assert!(stream(Vec::new())
            .next_header()
            .unwrap_err()
            .to_string()
            .contains("empty"));
    }

    #[test]
    fn corrupt_headers_fail_without_huge_allocations() {
        let mut bytes = header(2).to_bytes();
        // The frame count (fifth u64 after the path) claims 2^31 frames.
        let at = 8 + 4 * 5 + 2 + 8 * 4;
        bytes[at..at + 8].copy_from_slice(&(1u64 << 31).to_le_bytes());
        let err = stream(bytes).next_header().unwrap_err().to_string();
        assert!(err.contains("ends inside the header (time codes)"), "{err}");

        let mut h = header(2);
        h.face_vertex_indices[5] = 9;
        let err = h.mesh().unwrap_err();
        assert!(err.contains("vertex 9"), "{err}");
        let mut h = header(2);
        h.time_codes = vec![3.0, 3.0];
        assert!(stream(whole(&h))
            .next_header()
            .unwrap_err()
            .to_string()
            .contains("ascending"));
    }

    #[test]
    fn a_frame_with_the_wrong_time_code_is_corrupt() {
        let h = header(2);
        let mut bytes = h.to_bytes();
        bytes.extend(frame_bytes(10.0, &[0.0; 12]));
        bytes.extend(frame_bytes(99.0, &[0.0; 12]));
        let mut s = stream(bytes);
        s.next_header().unwrap();
        let err = s.read_frame(1, &mut Vec::new()).unwrap_err().to_string();
        assert!(err.contains("frame 2 has time code 99"), "{err}");
    }

    #[test]
    fn meshes_follow_each_other_and_finish_skips_unread_frames() {
        let mut a = header(3);
        a.mesh_count = 2;
        a.flags = FLAG_ALL_MESHES;
        let mut b = a.clone();
        b.mesh_index = 1;
        b.prim = "/N".into();
        let mut bytes = whole(&a);
        bytes.extend(whole(&b));
        let shared = Arc::new(Mutex::new(stream(bytes)));
        let h = lock(&shared).next_header().unwrap().unwrap();
        let mut src = DumpSource::new(shared.clone(), &h);
        let mut buf = FrameBuf::default();
        src.read_frame(0, &mut buf).unwrap();
        assert_eq!(src.bytes_read(), h.frame_bytes());
        assert_eq!(src.frame_numbers(), &[10.0, 10.5, 11.0]);
        lock(&shared).finish_mesh().unwrap();
        assert_eq!(lock(&shared).next_header().unwrap().unwrap().prim, "/N");
        let err = lock(&shared).next_header().unwrap_err().to_string();
        assert!(err.contains("internal"), "{err}");
    }
}
