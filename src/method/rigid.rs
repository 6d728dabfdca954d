//! Least-squares rigid fit of a weighted point set's motion, rest `p` → frame `q` (Horn 1987,
//! unit quaternions), from sums that simply add when two sets merge: the residual of a union costs
//! O(1) per frame, not O(points). A proper rotation always (no reflection, no scale).

use crate::method::rigid_lanes;
use glam::{DMat3, DQuat, DVec3};
use std::ops::{Add, AddAssign};

/// The moments of a weighted correspondence set {(w, p, q)} that a rigid fit needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidSums {
    /// Σ w.
    pub weight: f64,
    /// Σ w p and Σ w q.
    pub sum_p: DVec3,
    pub sum_q: DVec3,
    /// Σ w |p|² and Σ w |q|².
    pub sum_pp: f64,
    pub sum_qq: f64,
    /// Σ w p qᵀ (column j is Σ w p q_j).
    pub sum_pq: DMat3,
}

impl Default for RigidSums {
    /// The empty set (not glam's default matrix, which is the identity).
    fn default() -> Self {
        RigidSums {
            weight: 0.0,
            sum_p: DVec3::ZERO,
            sum_q: DVec3::ZERO,
            sum_pp: 0.0,
            sum_qq: 0.0,
            sum_pq: DMat3::ZERO,
        }
    }
}

/// The best rigid motion of a set and what it leaves unexplained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    pub rotation: DQuat,
    pub translation: DVec3,
    /// Σ w |R p + t − q|² at the optimum (never negative).
    pub residual: f64,
}

impl RigidFit {
    /// The fitted motion applied to a rest position.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// Column-major 4×4 matrix (rotation, then translation) mapping rest to frame.
    pub fn matrix(&self) -> glam::DMat4 {
        glam::DMat4::from_rotation_translation(self.rotation, self.translation)
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

impl RigidSums {
    /// One point of weight `w`.
    pub fn add_point(&mut self, w: f64, p: DVec3, q: DVec3) {
        self.weight += w;
        self.sum_p += w * p;
        self.sum_q += w * q;
        self.sum_pp += w * p.length_squared();
        self.sum_qq += w * q.length_squared();
        self.sum_pq += outer(w * p, q);
    }

    /// The rest side of [`add_point`](Self::add_point) alone (the same for every frame).
    pub fn add_rest_point(&mut self, w: f64, p: DVec3) {
        self.weight += w;
        self.sum_p += w * p;
        self.sum_pp += w * p.length_squared();
    }

    /// The moving side of [`add_point`](Self::add_point) alone, `weighted_p` = `w * p`:
    /// with [`add_rest_point`](Self::add_rest_point) the same bits as `add_point`.
    pub fn add_moved_point(&mut self, w: f64, weighted_p: DVec3, q: DVec3) {
        self.sum_q += w * q;
        self.sum_qq += w * q.length_squared();
        self.sum_pq += outer(weighted_p, q);
    }

    /// A triangle of total weight `w` (e.g. its rest area) with uniform density, its corners moving
    /// from `p` to `q`: the exact integrals, so a mesh's sums do not depend on how finely it is
    /// triangulated (∫ p qᵀ = w/12 · (Σ p_i q_iᵀ + (Σ p_i)(Σ q_i)ᵀ), likewise for |p|²).
    pub fn add_triangle(&mut self, w: f64, p: [DVec3; 3], q: [DVec3; 3]) {
        let sp = p[0] + p[1] + p[2];
        let sq = q[0] + q[1] + q[2];
        let k = w / 12.0;
        self.weight += w;
        self.sum_p += (w / 3.0) * sp;
        self.sum_q += (w / 3.0) * sq;
        self.sum_pp +=
            k * (p.iter().map(|v| v.length_squared()).sum::<f64>() + sp.length_squared());
        self.sum_qq +=
            k * (q.iter().map(|v| v.length_squared()).sum::<f64>() + sq.length_squared());
        let mut pq = outer(sp, sq);
        for i in 0..3 {
            pq += outer(p[i], q[i]);
        }
        self.sum_pq += pq * k;
    }

    /// The best rigid motion and its residual. An empty set fits the identity exactly. By QCP
    /// ([`rotation`](Self::rotation)): λmax by Newton, the residual spread_p + spread_q − 2λmax
    /// (what [`residual`](Self::residual) gives), the rotation from the adjugate; where that is
    /// degenerate, the Jacobi eigensolve.
    pub fn fit(&self) -> RigidFit {
        if self.weight <= 0.0 {
            return RigidFit {
                rotation: DQuat::IDENTITY,
                translation: DVec3::ZERO,
                residual: 0.0,
            };
        }
        let (residual, rotation) = self.qcp();
        let Some(rotation) = rotation else {
            return self.fit_by_eigensolve();
        };
        let mean_p = self.sum_p / self.weight;
        let mean_q = self.sum_q / self.weight;
        RigidFit {
            rotation,
            translation: mean_q - rotation * mean_p,
            residual,
        }
    }

    /// [`fit`](Self::fit) by the Jacobi eigensolve of Horn's matrix (for a repeated λmax).
    fn fit_by_eigensolve(&self) -> RigidFit {
        let mean_p = self.sum_p / self.weight;
        let mean_q = self.sum_q / self.weight;
        let spread_p = self.sum_pp - self.sum_p.dot(mean_p);
        let spread_q = self.sum_qq - self.sum_q.dot(mean_q);
        let cov = self.sum_pq - outer(self.sum_p, mean_q);
        let (lambda, quat) = largest_eigen(&horn_matrix(&cov));
        let rotation = DQuat::from_xyzw(quat[1], quat[2], quat[3], quat[0]).normalize();
        RigidFit {
            rotation,
            translation: mean_q - rotation * mean_p,
            residual: (spread_p + spread_q - 2.0 * lambda).max(0.0),
        }
    }
}

impl RigidSums {
    /// The residual alone (what [`fit`](Self::fit) reports), by Theobald's quaternion
    /// characteristic polynomial (QCP, 2005): Newton on det(N − λI) from the upper bound
    /// (spread_p + spread_q) / 2 instead of a Jacobi eigensolve, several times faster. The
    /// agglomeration evaluates it for every candidate merge and frame.
    pub fn residual(&self) -> f64 {
        if self.weight <= 0.0 {
            return 0.0;
        }
        let mean_q = self.sum_q / self.weight;
        let spread_p = self.sum_pp - self.sum_p.dot(self.sum_p) / self.weight;
        let spread_q = self.sum_qq - self.sum_q.dot(mean_q);
        let cov = self.sum_pq - outer(self.sum_p, mean_q);
        residual_from_moments(spread_p.max(0.0), spread_q.max(0.0), &cov)
    }
}

/// Least-squares residual spread_p + spread_q − 2 λmax(N(cov)), λmax by Newton on the quartic.
pub fn residual_from_moments(spread_p: f64, spread_q: f64, cov: &DMat3) -> f64 {
    let [r] = rigid_lanes::residuals(spread_p, [spread_q], &lanes_of(cov));
    r
}

/// A covariance as one lane of [`rigid_lanes`].
fn lanes_of(cov: &DMat3) -> [[f64; 1]; 9] {
    cov.to_cols_array().map(|e| [e])
}

impl RigidSums {
    /// The best rotation alone, by QCP (Liu, Agrafiotis & Theobald 2010): λmax by the Newton
    /// step of [`residual`](Self::residual), the quaternion a column of the adjugate of N − λI.
    /// Where every column vanishes (λmax repeated: a set without extent, or one
    /// that fits two rotations equally), the Jacobi eigensolve. [`fit`](Self::fit) is this
    /// rotation with its translation and residual; the eigensolve agrees with it to rounding
    /// and is several times slower.
    pub fn rotation(&self) -> DQuat {
        if self.weight <= 0.0 {
            return DQuat::IDENTITY;
        }
        match self.qcp() {
            (_, Some(rotation)) => rotation,
            (_, None) => self.fit_by_eigensolve().rotation,
        }
    }

    /// The residual by QCP's Newton step for λmax (bit for bit [`residual`](Self::residual)'s)
    /// and the rotation from a column of the adjugate of N − λI (None when every column
    /// vanishes). The weight must be positive.
    fn qcp(&self) -> (f64, Option<DQuat>) {
        let mean_q = self.sum_q / self.weight;
        let spread_p = (self.sum_pp - self.sum_p.dot(self.sum_p) / self.weight).max(0.0);
        let spread_q = (self.sum_qq - self.sum_q.dot(mean_q)).max(0.0);
        let cov = self.sum_pq - outer(self.sum_p, mean_q);
        let n = horn_matrix(&cov);
        let g = 0.5 * (spread_p + spread_q);
        let [lambda] = rigid_lanes::largest_roots(&lanes_of(&cov), [g]);
        let mut m = n;
        for (i, row) in m.iter_mut().enumerate() {
            row[i] -= lambda;
        }
        // Column k of adj(M): the cofactors C_ik (M is symmetric).
        // The three indices other than `skip`.
        let others =
            |skip: usize| -> [usize; 3] { std::array::from_fn(|i| i + (i >= skip) as usize) };
        let minor = |skip_row: usize, skip_col: usize| {
            let (r, c) = (others(skip_row), others(skip_col));
            let e = |i: usize, j: usize| m[r[i]][c[j]];
            e(0, 0) * (e(1, 1) * e(2, 2) - e(1, 2) * e(2, 1))
                - e(0, 1) * (e(1, 0) * e(2, 2) - e(1, 2) * e(2, 0))
                + e(0, 2) * (e(1, 0) * e(2, 1) - e(1, 1) * e(2, 0))
        };
        let sign = |i: usize, k: usize| if (i + k).is_multiple_of(2) { 1.0 } else { -1.0 };
        // The first column well above rounding (QCP's test); none such only when λmax is
        // repeated (about as often as a degenerate set), then the eigensolve.
        let scale = n.iter().flatten().map(|x| x * x).sum::<f64>();
        let floor = 1e-12 * scale * scale * scale;
        let column = (0..4).find_map(|k| {
            let col: [f64; 4] = std::array::from_fn(|i| sign(i, k) * minor(i, k));
            let norm = col.iter().map(|x| x * x).sum::<f64>();
            (norm > floor).then_some(col)
        });
        let rotation =
            column.map(|best| DQuat::from_xyzw(best[1], best[2], best[3], best[0]).normalize());
        ((2.0 * (g - lambda)).max(0.0), rotation)
    }
}

impl Add for RigidSums {
    type Output = RigidSums;
    fn add(mut self, o: RigidSums) -> RigidSums {
        self += o;
        self
    }
}

impl AddAssign for RigidSums {
    fn add_assign(&mut self, o: RigidSums) {
        self.weight += o.weight;
        self.sum_p += o.sum_p;
        self.sum_q += o.sum_q;
        self.sum_pp += o.sum_pp;
        self.sum_qq += o.sum_qq;
        self.sum_pq += o.sum_pq;
    }
}

/// Horn's symmetric 4×4 matrix of a cross-covariance S = Σ (p − p̄)(q − q̄)ᵀ; its largest
/// eigenvalue is max over rotations of Σ (q − q̄)·R(p − p̄), its eigenvector the quaternion (w, x, y, z).
// Always inlined: `rigid_lanes` calls it per lane inside AVX2 code (a call there costs 3×).
#[inline(always)]
pub(crate) fn horn_matrix(s: &DMat3) -> [[f64; 4]; 4] {
    // s.col(j)[i] = S_ij = Σ p_i q_j.
    let e = |i: usize, j: usize| s.col(j)[i];
    let (sxx, sxy, sxz) = (e(0, 0), e(0, 1), e(0, 2));
    let (syx, syy, syz) = (e(1, 0), e(1, 1), e(1, 2));
    let (szx, szy, szz) = (e(2, 0), e(2, 1), e(2, 2));
    [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ]
}

/// Largest eigenvalue of a symmetric 4×4 matrix and a unit eigenvector, by cyclic Jacobi sweeps:
/// a fixed, deterministic sequence of operations (same bits on every platform that has IEEE f64).
fn largest_eigen(m: &[[f64; 4]; 4]) -> (f64, [f64; 4]) {
    let mut a = *m;
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    for _sweep in 0..32 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off <= (1e-30 * scale * scale).max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut().chain(v.iter_mut()) {
                    rotate(&mut row[p..=q], c, s);
                }
                let (head, tail) = a.split_at_mut(q);
                for k in 0..4 {
                    let (apk, aqk) = (head[p][k], tail[0][k]);
                    head[p][k] = c * apk - s * aqk;
                    tail[0][k] = s * apk + c * aqk;
                }
            }
        }
    }
    let best = (0..4).fold(0, |b, i| if a[i][i] > a[b][b] { i } else { b });
    (
        a[best][best],
        [v[0][best], v[1][best], v[2][best], v[3][best]],
    )
}

/// Columns p and q (the ends of `pair`) of one row, rotated by (c, s).
fn rotate(pair: &mut [f64], c: f64, s: f64) {
    let last = pair.len() - 1;
    let (xp, xq) = (pair[0], pair[last]);
    pair[0] = c * xp - s * xq;
    pair[last] = s * xp + c * xq;
}

/// The rigid fit of point pairs with unit weights (tests, small sets).
pub fn fit_points(p: &[DVec3], q: &[DVec3]) -> RigidFit {
    let mut sums = RigidSums::default();
    for (&a, &b) in p.iter().zip(q) {
        sums.add_point(1.0, a, b);
    }
    sums.fit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<DVec3> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        (0..n).map(|_| DVec3::new(next(), next(), next())).collect()
    }

    #[test]
    fn the_fast_rotation_is_the_fit_s() {
        // Noisy, non-rigid and degenerate sets: QCP's adjugate and Horn's eigensolve agree.
        let p = cloud(40, 7);
        let noise = cloud(40, 8);
        for (k, (axis, angle)) in [
            (DVec3::Z, 0.2),
            (DVec3::new(1.0, -1.0, 2.0), 2.5),
            (DVec3::X, 3.1),
        ]
        .into_iter()
        .enumerate()
        {
            let r = DQuat::from_axis_angle(axis.normalize(), angle);
            let mut sums = RigidSums::default();
            for (i, (&a, &e)) in p.iter().zip(&noise).enumerate() {
                let stretch = 1.0 + 0.3 * (k as f64) * (i % 3) as f64;
                sums.add_point(1.0 + i as f64 * 0.01, a, r * (a * stretch) + 0.1 * e);
            }
            let (fast, fit) = (sums.rotation(), sums.fit_by_eigensolve().rotation);
            assert!(fast.dot(fit).abs() > 1.0 - 1e-10, "{fast} {fit}");
            assert_eq!(sums.fit().rotation, fast);
        }
        // One point, or all on a line: no unique rotation; the fallback is the eigensolve's.
        let mut one = RigidSums::default();
        one.add_point(1.0, DVec3::X, DVec3::Y);
        assert_eq!(one.rotation(), one.fit_by_eigensolve().rotation);
        assert_eq!(one.fit().rotation, one.fit_by_eigensolve().rotation);
        let mut line = RigidSums::default();
        for t in 0..5 {
            line.add_point(1.0, DVec3::X * t as f64, DVec3::Y * t as f64);
        }
        let turned = line.rotation() * DVec3::X;
        assert!((turned - DVec3::Y).length() < 1e-9, "{turned}");
        assert_eq!(RigidSums::default().rotation(), DQuat::IDENTITY);
    }

    #[test]
    fn recovers_a_rigid_motion_exactly() {
        let p = cloud(50, 1);
        for (axis, angle) in [
            (DVec3::Z, 0.3),
            (DVec3::new(1.0, 2.0, -1.0), 3.0),
            (DVec3::X, std::f64::consts::PI - 1e-3),
        ] {
            let r = DQuat::from_axis_angle(axis.normalize(), angle);
            let t = DVec3::new(5.0, -2.0, 0.5);
            let q: Vec<DVec3> = p.iter().map(|&v| r * v + t).collect();
            let fit = fit_points(&p, &q);
            // Exact up to the rounding of uncentred sums (|q|² ≈ 30 here).
            assert!(fit.residual < 1e-15 * 50.0 * 30.0, "{}", fit.residual);
            assert!(fit.rotation.dot(r).abs() > 1.0 - 1e-12);
            assert!((fit.translation - t).length() < 1e-12);
        }
    }

    #[test]
    fn residual_is_the_sum_of_squared_distances_at_the_fit() {
        let p = cloud(40, 2);
        let noise = cloud(40, 3);
        let r = DQuat::from_axis_angle(DVec3::Y, 1.0);
        let q: Vec<DVec3> = p
            .iter()
            .zip(&noise)
            .map(|(&v, &n)| r * v + 0.05 * n)
            .collect();
        let fit = fit_points(&p, &q);
        let direct: f64 = p
            .iter()
            .zip(&q)
            .map(|(&a, &b)| (fit.apply(a) - b).length_squared())
            .sum();
        assert!(
            (fit.residual - direct).abs() < 1e-12,
            "{} vs {direct}",
            fit.residual
        );
        // No other rotation does better.
        for d in [0.01, -0.01] {
            let other = DQuat::from_axis_angle(DVec3::X, d) * fit.rotation;
            let cost: f64 = p
                .iter()
                .zip(&q)
                .map(|(&a, &b)| (other * a + fit.translation - b).length_squared())
                .sum();
            assert!(cost >= direct);
        }
    }

    #[test]
    fn never_reflects_a_mirrored_set() {
        let p = cloud(30, 4);
        let q: Vec<DVec3> = p.iter().map(|v| DVec3::new(-v.x, v.y, v.z)).collect();
        let fit = fit_points(&p, &q);
        assert!((fit.rotation.length() - 1.0).abs() < 1e-12);
        assert!(fit.residual > 0.1);
    }

    #[test]
    fn sums_add_and_triangles_integrate_exactly() {
        let p = cloud(3, 5);
        let q = cloud(3, 6);
        let mut tri = RigidSums::default();
        tri.add_triangle(2.0, [p[0], p[1], p[2]], [q[0], q[1], q[2]]);
        // The same triangle split into four by its edge midpoints has the same integrals.
        let mid = |a: DVec3, b: DVec3| (a + b) / 2.0;
        let (pa, pb, pc) = (mid(p[0], p[1]), mid(p[1], p[2]), mid(p[2], p[0]));
        let (qa, qb, qc) = (mid(q[0], q[1]), mid(q[1], q[2]), mid(q[2], q[0]));
        let mut split = RigidSums::default();
        for (pp, qq) in [
            ([p[0], pa, pc], [q[0], qa, qc]),
            ([pa, p[1], pb], [qa, q[1], qb]),
            ([pc, pb, p[2]], [qc, qb, q[2]]),
            ([pa, pb, pc], [qa, qb, qc]),
        ] {
            let mut one = RigidSums::default();
            one.add_triangle(0.5, pp, qq);
            split += one;
        }
        assert!((tri.sum_pp - split.sum_pp).abs() < 1e-12);
        assert!((tri.sum_pq - split.sum_pq).abs_diff_eq(DMat3::ZERO, 1e-12));
        assert!((tri.fit().residual - split.fit().residual).abs() < 1e-12);
        assert_eq!(RigidSums::default().fit().residual, 0.0);
    }

    #[test]
    fn qcp_residual_matches_the_eigensolve_and_the_fit_reports_it() {
        for seed in 0..20u64 {
            let p = cloud(30, 100 + seed);
            let noise = cloud(30, 200 + seed);
            let r = DQuat::from_axis_angle(DVec3::new(1.0, -0.5, 0.3).normalize(), seed as f64);
            let amount = [0.0, 1e-4, 0.05, 2.0][seed as usize % 4];
            let q: Vec<DVec3> = p
                .iter()
                .zip(&noise)
                .map(|(&v, &n)| r * v + amount * n)
                .collect();
            let mut sums = RigidSums::default();
            for (&a, &b) in p.iter().zip(&q) {
                sums.add_point(1.0, a, b);
            }
            let (fast, slow) = (sums.residual(), sums.fit_by_eigensolve().residual);
            assert!(
                (fast - slow).abs() <= 1e-9 * (1.0 + slow),
                "{fast} vs {slow}"
            );
            // The fit reports QCP's residual, bit for bit.
            assert_eq!(sums.fit().residual.to_bits(), fast.to_bits());
        }
    }
}
