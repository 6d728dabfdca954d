//! The rigid motion of every segment in one frame: the least-squares rotation and translation
//! from the rest pose ([`super::rigid`]) over the segment's vertices, then each vertex's
//! distance from where that motion puts it. O(vertices) per frame, nothing kept per vertex.

use super::rigid::{RigidFit, RigidSums};
use glam::{DMat3, DVec3};

/// The vertices of each segment (by vertex label), grouped, with rest positions centred on
/// their segment's rest centroid so the sums stay well conditioned far from the origin.
#[derive(Debug, Clone)]
pub struct Parts {
    /// Vertex indices, segment after segment.
    order: Vec<u32>,
    /// `order[starts[s]..starts[s + 1]]` are segment s's vertices.
    starts: Vec<usize>,
    /// Rest position − segment centroid, in `order`.
    centred: Vec<DVec3>,
    centroid: Vec<DVec3>,
    /// Σ p and Σ |p|² of the centred rest positions, per segment (the same every frame).
    sum_p: Vec<DVec3>,
    sum_pp: Vec<f64>,
    /// Rest bounding-box diagonal per segment.
    size: Vec<f64>,
}

/// One frame's motion: per segment, the fit (rest → frame, absolute coordinates), Σ |R p + t − q|²
/// and max |R p + t − q| over its vertices.
#[derive(Debug, Clone)]
pub struct FrameMotion {
    pub fits: Vec<RigidFit>,
    pub sum_sq: Vec<f64>,
    pub max: Vec<f64>,
}

impl Parts {
    /// Groups the vertices by label; a label outside 0..segments (−1: on no face) is left out.
    pub fn new(rest: &[f32], vertex_labels: &[i32], segments: usize) -> Parts {
        let mut counts = vec![0usize; segments + 1];
        for &l in vertex_labels {
            if l >= 0 && (l as usize) < segments {
                counts[l as usize + 1] += 1;
            }
        }
        for s in 0..segments {
            counts[s + 1] += counts[s];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut order = vec![0u32; starts[segments]];
        for (v, &l) in vertex_labels.iter().enumerate() {
            if l >= 0 && (l as usize) < segments {
                order[fill[l as usize]] = v as u32;
                fill[l as usize] += 1;
            }
        }
        let at = |v: u32| {
            let i = 3 * v as usize;
            DVec3::new(rest[i] as f64, rest[i + 1] as f64, rest[i + 2] as f64)
        };
        let mut centred = Vec::with_capacity(order.len());
        let (mut centroid, mut sum_p, mut sum_pp, mut size) = (vec![], vec![], vec![], vec![]);
        for s in 0..segments {
            let vs = &order[starts[s]..starts[s + 1]];
            let c = vs.iter().map(|&v| at(v)).sum::<DVec3>() / vs.len().max(1) as f64;
            let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            let (mut sp, mut spp) = (DVec3::ZERO, 0.0);
            for &v in vs {
                let p = at(v);
                lo = lo.min(p);
                hi = hi.max(p);
                let d = p - c;
                sp += d;
                spp += d.length_squared();
                centred.push(d);
            }
            centroid.push(c);
            sum_p.push(sp);
            sum_pp.push(spp);
            size.push(if vs.is_empty() {
                0.0
            } else {
                (hi - lo).length()
            });
        }
        Parts {
            order,
            starts,
            centred,
            centroid,
            sum_p,
            sum_pp,
            size,
        }
    }

    pub fn segments(&self) -> usize {
        self.centroid.len()
    }

    /// Vertices labelled with segment `s`.
    pub fn vertices(&self, s: usize) -> usize {
        self.starts[s + 1] - self.starts[s]
    }

    /// The diagonal of segment `s`'s rest bounding box (0 for a segment without vertices).
    pub fn size(&self, s: usize) -> f64 {
        self.size[s]
    }

    /// Fits every segment to `frame` (xyz interleaved, all vertices) and measures the residuals.
    pub fn fit_frame(&self, frame: &[f32]) -> FrameMotion {
        let n = self.segments();
        let mut out = FrameMotion {
            fits: Vec::with_capacity(n),
            sum_sq: Vec::with_capacity(n),
            max: Vec::with_capacity(n),
        };
        let at = |v: u32| {
            let i = 3 * v as usize;
            DVec3::new(frame[i] as f64, frame[i + 1] as f64, frame[i + 2] as f64)
        };
        for s in 0..n {
            let range = self.starts[s]..self.starts[s + 1];
            let (vs, ps) = (&self.order[range.clone()], &self.centred[range]);
            let Some(&first) = vs.first() else {
                out.fits.push(RigidSums::default().fit());
                out.sum_sq.push(0.0);
                out.max.push(0.0);
                continue;
            };
            // The frame side is centred on the segment's first vertex in this frame.
            let origin = at(first);
            let mut sums = RigidSums {
                weight: vs.len() as f64,
                sum_p: self.sum_p[s],
                sum_pp: self.sum_pp[s],
                ..RigidSums::default()
            };
            let (mut sq, mut sqq) = (DVec3::ZERO, 0.0);
            let (mut cx, mut cy, mut cz) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            for (&v, &p) in vs.iter().zip(ps) {
                let q = at(v) - origin;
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
            let (mut total, mut worst) = (0.0f64, 0.0f64);
            for (&v, &p) in vs.iter().zip(ps) {
                let d = (r * p + local.translation - (at(v) - origin)).length_squared();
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
        let parts = Parts::new(&rest, &labels, 2);
        assert_eq!(parts.vertices(0) + parts.vertices(1), 199);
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
