//! The compact state `segment` leaves in OUTDIR so the hierarchy can be explored without
//! re-reading frames: topology, tree arcs with weights, thresholds and merge order.

use crate::checksum::fnv64;
use crate::error::{Error, Result};
use crate::segmentation::Segmentation;
use crate::tree::TreeArc;
use std::path::Path;

pub const STATE_FILE: &str = "state.rsg";
const MAGIC: &[u8; 8] = b"RGSTATE\0";
pub const STATE_VERSION: u32 = 1;

/// Everything in the state file.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub vertex_count: usize,
    pub face_starts: Vec<u32>,
    pub face_vertices: Vec<u32>,
    pub arc_count: usize,
    /// Mean of every arc weight (for refitting t1 over the dual graph).
    pub dual_mean: f64,
    pub segmentation: Segmentation,
}

impl State {
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.segmentation;
        let mut b = Vec::with_capacity(
            64 + 16 * s.tree.len() + 4 * (self.face_starts.len() + self.face_vertices.len()),
        );
        b.extend_from_slice(MAGIC);
        put_u32(&mut b, STATE_VERSION);
        for n in [
            self.vertex_count,
            s.face_count,
            self.arc_count,
            s.components,
            s.tree.len(),
            s.merges.len(),
            self.face_vertices.len(),
        ] {
            put_u32(&mut b, n as u32);
        }
        for x in [s.t1, s.t2, self.dual_mean] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for a in &s.tree {
            for v in [a.arc, a.faces[0], a.faces[1], a.weight.to_bits()] {
                put_u32(&mut b, v);
            }
        }
        for &m in &s.merges {
            put_u32(&mut b, m);
        }
        for &v in self.face_starts.iter().chain(&self.face_vertices) {
            put_u32(&mut b, v);
        }
        let sum = fnv64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    pub fn load(path: &Path) -> Result<State> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        State::from_bytes(&bytes).map_err(|e| Error::file(path, e))
    }

    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<State, String> {
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err("not a rigidseg state file (bad magic)".into());
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != STATE_VERSION {
            return Err(format!(
                "state format version {version}, but this rigidseg reads version {STATE_VERSION}; re-run `rigidseg segment`"
            ));
        }
        let damaged = || {
            "state file is damaged (checksum mismatch or truncated); re-run `rigidseg segment`"
                .to_string()
        };
        if bytes.len() < 20 {
            return Err(damaged());
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        if fnv64(body) != u64::from_le_bytes(sum.try_into().map_err(|_| damaged())?) {
            return Err(damaged());
        }
        let mut r = Reader {
            bytes: body,
            at: 12,
        };
        let mut counts = [0usize; 7];
        for c in &mut counts {
            *c = r.u32().ok_or_else(damaged)? as usize;
        }
        let [vertex_count, face_count, arc_count, components, tree_len, merges_len, fv_len] =
            counts;
        let t1 = r.f64().ok_or_else(damaged)?;
        let t2 = r.f64().ok_or_else(damaged)?;
        let dual_mean = r.f64().ok_or_else(damaged)?;
        let expected =
            12 + 28 + 24 + 16 * tree_len + 4 * merges_len + 4 * (face_count + 1 + fv_len);
        if body.len() != expected
            || tree_len >= face_count.max(1)
            || components + tree_len != face_count
        {
            return Err(damaged());
        }
        let mut tree = Vec::with_capacity(tree_len);
        for _ in 0..tree_len {
            let (arc, f0, f1, w) = (r.u32(), r.u32(), r.u32(), r.u32());
            let (Some(arc), Some(f0), Some(f1), Some(w)) = (arc, f0, f1, w) else {
                return Err(damaged());
            };
            if f0 as usize >= face_count || f1 as usize >= face_count {
                return Err(damaged());
            }
            tree.push(TreeArc {
                arc,
                faces: [f0, f1],
                weight: f32::from_bits(w),
            });
        }
        let merges: Vec<u32> = (0..merges_len)
            .map(|_| r.u32().unwrap_or(u32::MAX))
            .collect();
        if merges.iter().any(|&m| m as usize >= tree_len) {
            return Err(damaged());
        }
        let face_starts: Vec<u32> = (0..=face_count)
            .map(|_| r.u32().unwrap_or(u32::MAX))
            .collect();
        let face_vertices: Vec<u32> = (0..fv_len).map(|_| r.u32().unwrap_or(u32::MAX)).collect();
        if face_starts.windows(2).any(|w| w[0] > w[1])
            || face_starts.last() != Some(&(fv_len as u32))
            || face_vertices.iter().any(|&v| v as usize >= vertex_count)
        {
            return Err(damaged());
        }
        // Rebuild the derived parts exactly as `segment` did.
        let mut seg = Segmentation::from_tree(face_count, components, tree, t1, Some(t2));
        if seg.merges != merges {
            return Err(damaged());
        }
        seg.merges = merges;
        Ok(State {
            vertex_count,
            face_starts,
            face_vertices,
            arc_count,
            dual_mean,
            segmentation: seg,
        })
    }
}

fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn u32(&mut self) -> Option<u32> {
        let v = self.bytes.get(self.at..self.at + 4)?;
        self.at += 4;
        Some(u32::from_le_bytes(v.try_into().ok()?))
    }

    fn f64(&mut self) -> Option<f64> {
        let v = self.bytes.get(self.at..self.at + 8)?;
        self.at += 8;
        Some(f64::from_le_bytes(v.try_into().ok()?))
    }
}
