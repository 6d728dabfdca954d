//! The rigid motion of every segment in one frame: the least-squares rotation and translation
//! from the rest pose ([`super::rigid`]) over the segment's vertices, then each vertex's
//! distance from where that motion puts it. O(vertices) per frame, nothing kept per vertex.
//!
//! A vertex whose faces all carry its segment's label is a core vertex: segments are fitted to
//! their core vertices (or to all their vertices when fewer than 3 are core). A border vertex
//! (faces of several segments) is measured against the motion of each of those segments, so the
//! caller can bind it to whichever explains it best over the whole animation.

use super::rigid::{RigidFit, RigidSums};
use crate::mesh::Mesh;
use glam::{DMat3, DVec3};

/// Vertex sets of a segment: indices and rest positions centred on the segment's centroid.
#[derive(Debug, Clone, Default)]
struct Group {
    order: Vec<u32>,
    starts: Vec<usize>,
    centred: Vec<DVec3>,
}

impl Group {
    fn range(&self, s: usize) -> std::ops::Range<usize> {
        self.starts[s]..self.starts[s + 1]
    }
}

/// The vertices of every segment, grouped for fitting and measuring.
#[derive(Debug, Clone)]
pub struct Parts {
    /// Per segment, the vertices its motion is fitted to.
    fit: Group,
    /// Per segment, its core vertices (the residual set).
    core: Group,
    centroid: Vec<DVec3>,
    /// Σ p and Σ |p|² of the centred rest positions of the fit set (the same every frame).
    sum_p: Vec<DVec3>,
    sum_pp: Vec<f64>,
    /// Rest bounding-box diagonal of the vertices labelled with each segment.
    size: Vec<f64>,
    /// Border vertices, their rest positions, and the segments of their faces
    /// (`candidates[candidate_starts[b]..candidate_starts[b + 1]]`, ascending).
    border: Vec<u32>,
    border_rest: Vec<DVec3>,
    candidate_starts: Vec<usize>,
    candidates: Vec<u32>,
}

/// One frame's motion: per segment, the fit (rest → frame, absolute coordinates), Σ |R p + t − q|²
/// and max |R p + t − q| over its core vertices; per border candidate, |R p + t − q|².
#[derive(Debug, Clone)]
pub struct FrameMotion {
    pub fits: Vec<RigidFit>,
    pub sum_sq: Vec<f64>,
    pub max: Vec<f64>,
    pub border_sq: Vec<f64>,
}

fn point(xyz: &[f32], v: u32) -> DVec3 {
    let i = 3 * v as usize;
    DVec3::new(xyz[i] as f64, xyz[i + 1] as f64, xyz[i + 2] as f64)
}

/// Groups `members(s)` per segment, centred on `centroid[s]`.
fn group(rest: &[f32], lists: &[Vec<u32>], centroid: &[DVec3]) -> Group {
    let mut g = Group {
        starts: vec![0],
        ..Group::default()
    };
    for (s, list) in lists.iter().enumerate() {
        for &v in list {
            g.order.push(v);
            g.centred.push(point(rest, v) - centroid[s]);
        }
        g.starts.push(g.order.len());
    }
    g
}

impl Parts {
    /// Groups the vertices of `mesh` (rest positions) by `vertex_labels`; a label outside
    /// 0..segments (−1: on no face) is left out. `face_labels` tell core from border vertices.
    pub fn new(mesh: &Mesh, face_labels: &[u32], vertex_labels: &[i32], segments: usize) -> Parts {
        let rest = &mesh.positions;
        let n = vertex_labels.len();
        // The distinct segments of each vertex's faces, as (vertex, label) pairs sorted.
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(mesh.face_vertices.len());
        for (f, &l) in face_labels.iter().enumerate().take(mesh.face_count()) {
            pairs.extend(mesh.face(f).iter().map(|&v| (v, l)));
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut labelled: Vec<Vec<u32>> = vec![Vec::new(); segments];
        let mut core: Vec<Vec<u32>> = vec![Vec::new(); segments];
        let (mut border, mut candidate_starts, mut candidates) = (vec![], vec![0], vec![]);
        let mut i = 0;
        for v in 0..n as u32 {
            let start = i;
            while i < pairs.len() && pairs[i].0 == v {
                i += 1;
            }
            let l = vertex_labels[v as usize];
            if l < 0 || l as usize >= segments {
                continue;
            }
            labelled[l as usize].push(v);
            if i - start <= 1 {
                core[l as usize].push(v);
            } else {
                border.push(v);
                candidates.extend(pairs[start..i].iter().map(|p| p.1));
                candidate_starts.push(candidates.len());
            }
        }
        let centroid: Vec<DVec3> = labelled
            .iter()
            .map(|vs| vs.iter().map(|&v| point(rest, v)).sum::<DVec3>() / vs.len().max(1) as f64)
            .collect();
        let size = labelled
            .iter()
            .map(|vs| {
                let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
                for &v in vs {
                    lo = lo.min(point(rest, v));
                    hi = hi.max(point(rest, v));
                }
                if vs.is_empty() {
                    0.0
                } else {
                    (hi - lo).length()
                }
            })
            .collect();
        let fit_lists: Vec<Vec<u32>> = (0..segments)
            .map(|s| {
                if core[s].len() >= 3 {
                    core[s].clone()
                } else {
                    labelled[s].clone()
                }
            })
            .collect();
        let fit = group(rest, &fit_lists, &centroid);
        let mut sum_p = Vec::with_capacity(segments);
        let mut sum_pp = Vec::with_capacity(segments);
        for s in 0..segments {
            let ps = &fit.centred[fit.range(s)];
            sum_p.push(ps.iter().sum::<DVec3>());
            sum_pp.push(ps.iter().map(|p| p.length_squared()).sum::<f64>());
        }
        let core = group(rest, &core, &centroid);
        let border_rest = border.iter().map(|&v| point(rest, v)).collect();
        Parts {
            fit,
            core,
            centroid,
            sum_p,
            sum_pp,
            size,
            border,
            border_rest,
            candidate_starts,
            candidates,
        }
    }

    pub fn segments(&self) -> usize {
        self.centroid.len()
    }

    /// Core vertices of segment `s`.
    pub fn core_vertices(&self, s: usize) -> usize {
        self.core.range(s).len()
    }

    /// The diagonal of segment `s`'s rest bounding box (0 for a segment without vertices).
    pub fn size(&self, s: usize) -> f64 {
        self.size[s]
    }

    /// Border vertices and, for border vertex b, its candidate segments (ascending) as a range
    /// into [`FrameMotion::border_sq`].
    pub fn border(&self) -> &[u32] {
        &self.border
    }

    /// All candidates of all border vertices (the length of [`FrameMotion::border_sq`]).
    pub fn candidate_count(&self) -> usize {
        self.candidates.len()
    }

    pub fn candidates(&self, b: usize) -> (std::ops::Range<usize>, &[u32]) {
        let r = self.candidate_starts[b]..self.candidate_starts[b + 1];
        (r.clone(), &self.candidates[r])
    }

    /// Fits every segment to `frame` (xyz interleaved, all vertices) and measures the residuals.
    pub fn fit_frame(&self, frame: &[f32]) -> FrameMotion {
        let n = self.segments();
        let mut out = FrameMotion {
            fits: Vec::with_capacity(n),
            sum_sq: Vec::with_capacity(n),
            max: Vec::with_capacity(n),
            border_sq: Vec::with_capacity(self.candidates.len()),
        };
        for s in 0..n {
            let range = self.fit.range(s);
            let (vs, ps) = (&self.fit.order[range.clone()], &self.fit.centred[range]);
            let Some(&first) = vs.first() else {
                out.fits.push(RigidSums::default().fit());
                out.sum_sq.push(0.0);
                out.max.push(0.0);
                continue;
            };
            // The frame side is centred on the segment's first vertex in this frame.
            let origin = point(frame, first);
            let mut sums = RigidSums {
                weight: vs.len() as f64,
                sum_p: self.sum_p[s],
                sum_pp: self.sum_pp[s],
                ..RigidSums::default()
            };
            let (mut sq, mut sqq) = (DVec3::ZERO, 0.0);
            let (mut cx, mut cy, mut cz) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            for (&v, &p) in vs.iter().zip(ps) {
                let q = point(frame, v) - origin;
                sq += q;
                sqq += q.length_squared();
                cx += p * q.x;
                cy += p * q.y;
                cz += p * q.z;
            }
            sums.sum_q = sq;
            sums.sum_qq = sqq;
            sums.sum_pq = DMat3::from_cols(cx, cy, cz);
            let local = sums.fit();
            let r = DMat3::from_quat(local.rotation);
            let range = self.core.range(s);
            let (vs, ps) = (&self.core.order[range.clone()], &self.core.centred[range]);
            let (mut total, mut worst) = (0.0f64, 0.0f64);
            for (&v, &p) in vs.iter().zip(ps) {
                let d = (r * p + local.translation - (point(frame, v) - origin)).length_squared();
                total += d;
                worst = worst.max(d);
            }
            // Back to absolute coordinates: q = R (p − c) + t' + o.
            out.fits.push(RigidFit {
                rotation: local.rotation,
                translation: local.translation + origin - r * self.centroid[s],
                residual: total,
            });
            out.sum_sq.push(total);
            out.max.push(worst.sqrt());
        }
        for (b, &v) in self.border.iter().enumerate() {
            let q = point(frame, v);
            let p = self.border_rest[b];
            for &c in &self.candidates[self.candidate_starts[b]..self.candidate_starts[b + 1]] {
                out.border_sq
                    .push((out.fits[c as usize].apply(p) - q).length_squared());
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn rigid_parts_far_from_the_origin_fit_exactly() {
        // Two parts of a small cloud placed 1000 units out, each moved rigidly.
        let mut rest = Vec::new();
        let mut labels = Vec::new();
        let mut rng = crate::synth::Lcg(7);
        for i in 0..200i32 {
            for _ in 0..3 {
                rest.push((1000.0 + rng.next()) as f32);
            }
            labels.push(i % 2);
        }
        labels[5] = -1; // on no face: ignored
        let moves = [
            (
                DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 2.5),
                DVec3::new(-3.0, 4.0, 50.0),
            ),
            (DQuat::from_rotation_x(0.3), DVec3::new(1.0, 0.0, 0.0)),
        ];
        let frame: Vec<f32> = rest
            .chunks(3)
            .zip(&labels)
            .flat_map(|(p, &l)| {
                let (r, t) = moves[l.max(0) as usize];
                let q = r * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) + t;
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        // No faces: every labelled vertex is a core vertex.
        let mesh = Mesh {
            positions: rest.clone(),
            face_starts: vec![0],
            face_vertices: vec![],
        };
        let parts = Parts::new(&mesh, &[], &labels, 2);
        assert_eq!(parts.core_vertices(0) + parts.core_vertices(1), 199);
        let m = parts.fit_frame(&frame);
        for (s, (r, t)) in moves.iter().enumerate() {
            // Only the f32 rounding of the frame (≈ 1e-4 at 1000 units) is left.
            assert!(m.max[s] < 2e-4, "{}", m.max[s]);
            assert!(m.fits[s].rotation.dot(*r).abs() > 1.0 - 1e-9);
            // Far from the origin the translation takes the rotation's rounding × 1000; the
            // motion of the part itself is what must be exact.
            let c = parts.centroid[s];
            assert!((m.fits[s].apply(c) - (*r * c + *t)).length() < 2e-4);
        }
    }
}
