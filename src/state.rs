//! The compact state `segment` leaves in OUTDIR so the hierarchy can be explored without
//! re-reading frames: topology, rest positions, tree arcs with weights, thresholds, merge order
//! and the segment run's report (no frame data).

use crate::checksum::words64;
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::segmentation::Segmentation;
use crate::tree::{self, TreeArc};
use std::path::Path;

pub const STATE_FILE: &str = "state.rsg";
const MAGIC: &[u8; 8] = b"RGSTATE\0";
/// Version 2 added rest positions (face areas for `eval`), the base and t1 labels (so loading
/// and relabelling need no union-find pass over faces), the segment report (for `relabel`) and a faster checksum.
pub const STATE_VERSION: u32 = 2;
/// Magic, version, eight counts, three f64s.
const HEADER_LEN: usize = 8 + 4 + 4 * 8 + 8 * 3;

/// Everything in the state file.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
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
}

impl State {
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.segmentation;
        let words = 4 * s.tree.len()
            + s.merges.len()
            + self.face_starts.len()
            + self.face_vertices.len()
            + self.positions.len()
            + 2 * s.face_count;
        let mut b = Vec::with_capacity(HEADER_LEN + 4 * words + self.report.len() + 8);
        b.extend_from_slice(MAGIC);
        put_u32(&mut b, STATE_VERSION);
        let counts = [
            self.vertex_count,
            s.face_count,
            self.arc_count,
            s.components,
            s.tree.len(),
            s.merges.len(),
            self.face_vertices.len(),
            self.report.len(),
        ];
        for n in counts {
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
        for &v in s
            .merges
            .iter()
            .chain(&self.face_starts)
            .chain(&self.face_vertices)
        {
            put_u32(&mut b, v);
        }
        for &p in &self.positions {
            put_u32(&mut b, p.to_bits());
        }
        for &l in s.face_labels.iter().chain(&self.t1_labels) {
            put_u32(&mut b, l);
        }
        b.extend_from_slice(self.report.as_bytes());
        let sum = words64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    pub fn load(path: &Path) -> Result<State> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        State::from_bytes(&bytes).map_err(|e| Error::file(path, e))
    }

    /// The state of OUTDIR, with a message pointing at `segment` when there is none.
    pub fn load_dir(outdir: &Path) -> Result<State> {
        let path = outdir.join(STATE_FILE);
        if !path.exists() {
            let what = if outdir.is_dir() {
                "no state file; run `rigidseg segment -o` into this directory first"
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

    /// The rest mesh.
    pub fn mesh(&self) -> Mesh {
        Mesh {
            positions: self.positions.clone(),
            face_starts: self.face_starts.clone(),
            face_vertices: self.face_vertices.clone(),
        }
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
        if bytes.len() < HEADER_LEN + 8 {
            return Err(damaged());
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        if words64(body) != u64::from_le_bytes(sum.try_into().map_err(|_| damaged())?) {
            return Err(damaged());
        }
        let mut r = Reader {
            bytes: body,
            at: 12,
        };
        let counts = r.u32s(8).ok_or_else(damaged)?;
        let [vertex_count, face_count, arc_count, components, tree_len, merges_len, fv_len, report_len] =
            std::array::from_fn(|i| counts[i] as usize);
        let t1 = r.f64().ok_or_else(damaged)?;
        let t2 = r.f64().ok_or_else(damaged)?;
        let dual_mean = r.f64().ok_or_else(damaged)?;
        let words =
            4 * tree_len + merges_len + face_count + 1 + fv_len + 3 * vertex_count + 2 * face_count;
        if body.len() != HEADER_LEN + 4 * words + report_len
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
        let report = r
            .bytes(report_len)
            .and_then(|b| String::from_utf8(b.to_vec()).ok())
            .ok_or_else(damaged)?;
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
        Ok(State {
            vertex_count,
            face_starts,
            face_vertices,
            positions,
            arc_count,
            dual_mean,
            segmentation: seg,
            t1_labels,
            report,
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
    fn bytes(&mut self, n: usize) -> Option<&[u8]> {
        let v = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(v)
    }

    fn u32s(&mut self, n: usize) -> Option<Vec<u32>> {
        let v = self.bytes(n.checked_mul(4)?)?;
        // Fill a zeroed vector in place: a collect over chunks cannot size itself up front and
        // decodes several times slower.
        let mut out = vec![0u32; n];
        for (o, c) in out.iter_mut().zip(v.chunks_exact(4)) {
            *o = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Some(out)
    }

    fn f64(&mut self) -> Option<f64> {
        let v = self.bytes(8)?;
        Some(f64::from_le_bytes(v.try_into().ok()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tree::minimum_spanning_forest;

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
            vertex_count: mesh.vertex_count(),
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
            positions: mesh.positions.clone(),
            arc_count: 5,
            dual_mean: 1.08,
            t1_labels: crate::hierarchy::t1_labels(&seg),
            segmentation: seg,
            report: "{\"faces\": 6}".into(),
        }
    }

    #[test]
    fn round_trips_byte_for_byte() {
        let s = small_state();
        let bytes = s.to_bytes();
        let back = State::from_bytes(&bytes).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.to_bytes(), bytes);
    }

    #[test]
    fn refuses_other_versions_damage_and_truncation() {
        let bytes = small_state().to_bytes();
        let mut old = bytes.clone();
        old[8..12].copy_from_slice(&1u32.to_le_bytes());
        let e = State::from_bytes(&old).unwrap_err();
        assert!(
            e.contains("version 1") && e.contains("reads version 2"),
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
