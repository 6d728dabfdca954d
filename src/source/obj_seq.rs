//! A sequence of OBJ files, one pose each, numbered 1..=k.
//!
//! Parsing text dominates on small meshes, so the next few files are parsed ahead on helper
//! threads; frames still come out in order, so results do not change. A file whose helper thread
//! the system would not start is parsed when its frame is read.

use super::{FrameBuf, FrameSource};
use crate::error::{Error, Result};
use crate::io::obj::Faces;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;

type Parsed = Result<(Vec<f32>, u64)>;

pub struct ObjSequence {
    paths: Vec<PathBuf>,
    numbers: Vec<f64>,
    vertex_count: usize,
    bytes_read: u64,
    name: String,
    ahead: usize,
    /// (index, parse job) for files being parsed ahead, in index order.
    pending: VecDeque<(usize, JoinHandle<Parsed>)>,
    /// The mesh's faces, when poses' face records are to be checked against them.
    faces: Option<Arc<Faces>>,
}

impl ObjSequence {
    /// Poses in the given order; each must have `vertex_count` vertices.
    pub fn new(paths: Vec<PathBuf>, vertex_count: usize) -> Result<ObjSequence> {
        ObjSequence::with_faces(paths, vertex_count, None)
    }

    /// [`new`](Self::new), checking every pose's face records (when it has any) against
    /// `faces` (the mesh's).
    pub fn with_faces(
        paths: Vec<PathBuf>,
        vertex_count: usize,
        faces: Option<Arc<Faces>>,
    ) -> Result<ObjSequence> {
        if paths.is_empty() {
            return Err(Error::msg("no pose files given"));
        }
        let numbers = (1..=paths.len()).map(|i| i as f64).collect();
        let name = match paths.len() {
            1 => paths[0].display().to_string(),
            n => format!("{} (+{} more OBJ files)", paths[0].display(), n - 1),
        };
        let ahead = (crate::pipeline::default_threads() * 2).clamp(2, 8);
        let mut seq = ObjSequence {
            paths,
            numbers,
            vertex_count,
            bytes_read: 0,
            name,
            ahead,
            pending: VecDeque::new(),
            faces,
        };
        // Start parsing now: it overlaps with building the topology.
        for i in 0..seq.ahead.min(seq.paths.len()) {
            let Some(job) = seq.spawn(i) else { break };
            seq.pending.push_back((i, job));
        }
        Ok(seq)
    }

    /// A job parsing file `index`, or None when no thread could be started for it.
    fn spawn(&self, index: usize) -> Option<JoinHandle<Parsed>> {
        let (path, n) = (self.paths[index].clone(), self.vertex_count);
        let faces = self.faces.clone();
        crate::threads::spawn(move || parse_pose(&path, n, faces.as_deref())).ok()
    }
}

fn parse_pose(path: &std::path::Path, vertex_count: usize, faces: Option<&Faces>) -> Parsed {
    let bytes = crate::io::read_input(path)?;
    let mut out = Vec::with_capacity(3 * vertex_count);
    let face_problem =
        crate::io::obj::parse_pose(&bytes, &mut out, faces).map_err(|e| Error::file(path, e))?;
    let n = out.len() / 3;
    if n != vertex_count {
        return Err(Error::file(
            path,
            format!("has {n} vertices but the mesh has {vertex_count}; every pose needs the same vertices in the same order"),
        ));
    }
    if let Some(problem) = face_problem {
        return Err(Error::file(path, problem));
    }
    Ok((out, bytes.len() as u64))
}

impl FrameSource for ObjSequence {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> &'static str {
        "obj"
    }

    fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut FrameBuf) -> Result<()> {
        // Drop parse jobs for skipped files, then keep `ahead` jobs running past `index`.
        while self.pending.front().is_some_and(|(i, _)| *i < index) {
            self.pending.pop_front();
        }
        let mut next = self.pending.back().map_or(index, |(i, _)| i + 1).max(index);
        while self.pending.len() < self.ahead && next < self.paths.len() {
            let Some(job) = self.spawn(next) else { break };
            self.pending.push_back((next, job));
            next += 1;
        }
        let job = match self.pending.front() {
            Some((i, _)) if *i == index => self.pending.pop_front().map(|(_, j)| j),
            _ => None,
        };
        let parsed = match job {
            Some(job) => job
                .join()
                .unwrap_or_else(|_| Err(Error::file(&self.paths[index], "parser thread panicked"))),
            None => parse_pose(&self.paths[index], self.vertex_count, self.faces.as_deref()),
        };
        let (points, bytes) = parsed?;
        self.bytes_read += bytes;
        *buf.owned() = points;
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}
