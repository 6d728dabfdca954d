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

/// Vertex sets of a segment: indices and rest positions centred on the segment's centroid,
/// as f32 columns so the per-frame loops run in SIMD lanes.
#[derive(Debug, Clone, Default)]
struct Group {
    order: Vec<u32>,
    starts: Vec<usize>,
    centred: [Vec<f32>; 3],
}

impl Group {
    fn range(&self, s: usize) -> std::ops::Range<usize> {
        self.starts[s]..self.starts[s + 1]
    }

    fn rest(&self, s: usize) -> [&[f32]; 3] {
        let r = self.range(s);
        [
            &self.centred[0][r.clone()],
            &self.centred[1][r.clone()],
            &self.centred[2][r],
        ]
    }
}

/// Lanes of the per-vertex loops, and vertices per lane summed in f32 before adding to f64
/// (centred coordinates: 32 terms keep f32's relative error near 2e-6 at worst). Four lanes of
/// 13 sums fit the 16 SSE registers of any x86-64.
const LANES: usize = 4;
const BLOCK: usize = LANES * 32;

/// Σ q, Σ |q|² and Σ p qᵀ (as 9 entries p_i q_j, row i) over columns of p and q.
fn moments(p: [&[f32]; 3], q: [&[f32]; 3]) -> [f64; 13] {
    let mut total = [0f64; 13];
    let n = q[0].len();
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let mut acc = [[0f32; LANES]; 13];
        let mut i = start;
        #[inline(always)]
        fn add(acc: &mut [[f32; LANES]; 13], p: [&[f32]; 3], q: [&[f32]; 3], k: usize, j: usize) {
            let (a, b, c) = (p[0][j], p[1][j], p[2][j]);
            let (x, y, z) = (q[0][j], q[1][j], q[2][j]);
            let terms = [
                x,
                y,
                z,
                x * x + y * y + z * z,
                a * x,
                a * y,
                a * z,
                b * x,
                b * y,
                b * z,
                c * x,
                c * y,
                c * z,
            ];
            for (m, t) in terms.into_iter().enumerate() {
                acc[m][k] += t;
            }
        }
        while i + LANES <= end {
            for k in 0..LANES {
                add(&mut acc, p, q, k, i + k);
            }
            i += LANES;
        }
        for j in i..end {
            add(&mut acc, p, q, 0, j);
        }
        for (t, lanes) in total.iter_mut().zip(&acc) {
            *t += lanes.iter().map(|&v| v as f64).sum::<f64>();
        }
        start = end;
    }
    total
}

/// Σ and max of |R p + t − q|² over columns of p and q (f32: the residual of a fit, not the fit).
fn residuals(r: &[[f32; 3]; 3], t: [f32; 3], p: [&[f32]; 3], q: [&[f32]; 3]) -> (f64, f32) {
    let n = q[0].len();
    let (mut total, mut worst) = (0f64, 0f32);
    #[inline(always)]
    fn d2(r: &[[f32; 3]; 3], t: [f32; 3], p: [&[f32]; 3], q: [&[f32]; 3], j: usize) -> f32 {
        let (a, b, c) = (p[0][j], p[1][j], p[2][j]);
        let dx = r[0][0] * a + r[0][1] * b + r[0][2] * c + t[0] - q[0][j];
        let dy = r[1][0] * a + r[1][1] * b + r[1][2] * c + t[1] - q[1][j];
        let dz = r[2][0] * a + r[2][1] * b + r[2][2] * c + t[2] - q[2][j];
        dx * dx + dy * dy + dz * dz
    }
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (mut sum, mut max) = ([0f32; LANES], [0f32; LANES]);
        let mut i = start;
        while i + LANES <= end {
            for k in 0..LANES {
                let d = d2(r, t, p, q, i + k);
                sum[k] += d;
                max[k] = max[k].max(d);
            }
            i += LANES;
        }
        for j in i..end {
            let d = d2(r, t, p, q, j);
            sum[0] += d;
            max[0] = max[0].max(d);
        }
        total += sum.iter().map(|&v| v as f64).sum::<f64>();
        worst = max.iter().fold(worst, |m, &v| m.max(v));
        start = end;
    }
    (total, worst)
}

/// The vertices of every segment, grouped for fitting and measuring.
#[derive(Debug, Clone)]
pub struct Parts {
    /// Per segment, the vertices its motion is fitted to.
    fit: Group,
    /// Per segment, its core vertices (the residual set).
    core: Group,
    /// Whether segment s is fitted to its core vertices (3 or more), so one gather serves both.
    fit_is_core: Vec<bool>,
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

fn cols(q: &[Vec<f32>; 3]) -> [&[f32]; 3] {
    [&q[0][..], &q[1][..], &q[2][..]]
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
            let d = point(rest, v) - centroid[s];
            for (col, x) in g.centred.iter_mut().zip([d.x, d.y, d.z]) {
                col.push(x as f32);
            }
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
        // A vertex is on a border when its faces carry more than one label.
        let mut first = vec![u32::MAX; n];
        let mut on_border = vec![false; n];
        let corners = || {
            face_labels
                .iter()
                .enumerate()
                .take(mesh.face_count())
                .flat_map(|(f, &l)| mesh.face(f).iter().map(move |&v| (v as usize, l)))
        };
        for (v, l) in corners() {
            if first[v] == u32::MAX {
                first[v] = l;
            } else if first[v] != l {
                on_border[v] = true;
            }
        }
        // The distinct segments of each border vertex's faces, as (vertex, label) pairs sorted.
        let mut pairs: Vec<(u32, u32)> = corners()
            .filter(|&(v, _)| on_border[v])
            .map(|(v, l)| (v as u32, l))
            .collect();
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
        let fit_is_core: Vec<bool> = (0..segments).map(|s| core[s].len() >= 3).collect();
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
            let [x, y, z] = fit.rest(s);
            let ps = || (0..x.len()).map(|j| DVec3::new(x[j] as f64, y[j] as f64, z[j] as f64));
            sum_p.push(ps().sum::<DVec3>());
            sum_pp.push(ps().map(|p| p.length_squared()).sum::<f64>());
        }
        let core = group(rest, &core, &centroid);
        let border_rest = border.iter().map(|&v| point(rest, v)).collect();
        Parts {
            fit,
            core,
            fit_is_core,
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
        let mut q: [Vec<f32>; 3] = Default::default();
        // The frame side of segment s's `group` as columns relative to `origin`.
        let gather = |q: &mut [Vec<f32>; 3], group: &Group, s: usize, origin: [f32; 3]| {
            let order = &group.order[group.range(s)];
            for col in q.iter_mut() {
                col.resize(order.len(), 0.0);
            }
            let [x, y, z] = q;
            for (j, &v) in order.iter().enumerate() {
                let i = 3 * v as usize;
                let p = &frame[i..i + 3];
                x[j] = p[0] - origin[0];
                y[j] = p[1] - origin[1];
                z[j] = p[2] - origin[2];
            }
        };
        for s in 0..n {
            let Some(&first) = self.fit.order[self.fit.range(s)].first() else {
                out.fits.push(RigidSums::default().fit());
                out.sum_sq.push(0.0);
                out.max.push(0.0);
                continue;
            };
            // The frame side is centred on the segment's first vertex in this frame.
            let i = 3 * first as usize;
            let origin = [frame[i], frame[i + 1], frame[i + 2]];
            gather(&mut q, &self.fit, s, origin);
            let m = moments(self.fit.rest(s), cols(&q));
            let sums = RigidSums {
                weight: q[0].len() as f64,
                sum_p: self.sum_p[s],
                sum_pp: self.sum_pp[s],
                sum_q: DVec3::new(m[0], m[1], m[2]),
                sum_qq: m[3],
                // Column j is Σ p q_j.
                sum_pq: DMat3::from_cols(
                    DVec3::new(m[4], m[7], m[10]),
                    DVec3::new(m[5], m[8], m[11]),
                    DVec3::new(m[6], m[9], m[12]),
                ),
            };
            let local = sums.fit();
            let r = DMat3::from_quat(local.rotation);
            let r32 = [0, 1, 2].map(|row| [0, 1, 2].map(|col| r.col(col)[row] as f32));
            let t = local.translation;
            if !self.fit_is_core[s] {
                gather(&mut q, &self.core, s, origin);
            }
            let (total, worst) = residuals(
                &r32,
                [t.x as f32, t.y as f32, t.z as f32],
                self.core.rest(s),
                cols(&q),
            );
            let origin = DVec3::new(origin[0] as f64, origin[1] as f64, origin[2] as f64);
            // Back to absolute coordinates: q = R (p − c) + t' + o.
            out.fits.push(RigidFit {
                rotation: local.rotation,
                translation: t + origin - r * self.centroid[s],
                residual: total,
            });
            out.sum_sq.push(total);
            out.max.push((worst as f64).sqrt());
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
