//! QCP residuals of several frames of one set at once (the agglomeration's inner loop: every
//! candidate merge is a union's residual over up to 32 sampled frames).
//!
//! Each quantity is an array over `L` lanes, one frame per lane, and every lane goes through
//! exactly the operations of a lone solve in the same order (no fused multiply-adds), so the
//! results are the same bits for any `L` and with or without vector units. The compiler turns
//! the lane loops into vector instructions; the Newton steps of all lanes run side by side, where
//! one solve alone is a chain of dependent divisions.

use crate::method::rigid::horn_matrix;
use glam::DMat3;

/// Lanes per batch: eight f64 (two AVX2 registers, so two chains per unit); four for what is
/// left of a set's frames.
pub const WIDE: usize = 8;
pub const NARROW: usize = 4;

/// λmax of Horn's matrix N(cov) per lane, from the upper bounds `g` = (spread_p + spread_q) / 2.
/// `cov[k][l]` is element k (column-major: k = 3 j + i is S_ij = Σ p_i q_j) of lane l.
#[inline(always)]
pub fn largest_roots<const L: usize>(cov: &[[f64; L]; 9], g: [f64; L]) -> [f64; L] {
    let (mut c2, mut c1, mut c0) = ([0.0; L], [0.0; L], [0.0; L]);
    for l in 0..L {
        // The characteristic quartic λ⁴ + c2 λ² + c1 λ + c0 of N (Theobald 2005).
        let s = DMat3::from_cols_array(&std::array::from_fn(|k| cov[k][l]));
        c2[l] = -2.0 * s.to_cols_array().iter().map(|x| x * x).sum::<f64>();
        c1[l] = -8.0 * s.determinant();
        c0[l] = det4(&horn_matrix(&s));
    }
    // Newton from above; a lane stops where a lone solve would (a vanishing derivative, or a
    // step within 1e-13 of λ) while the others go on.
    let mut lambda = g;
    let mut live = [true; L];
    for _ in 0..60 {
        for l in 0..L {
            let x = lambda[l];
            let l2 = x * x;
            let p = (l2 + c2[l]) * l2 + c1[l] * x + c0[l];
            let dp = 4.0 * l2 * x + 2.0 * c2[l] * x + c1[l];
            let step = p / dp;
            let next = x - step;
            let moves = live[l] & (dp != 0.0);
            lambda[l] = if moves { next } else { x };
            // (A NaN step is not convergence, as in a lone solve.)
            let converged = step.abs() <= 1e-13 * next.abs();
            live[l] = moves & !converged;
        }
        if !live.contains(&true) {
            break;
        }
    }
    lambda
}

/// The least-squares residual spread_p + spread_q − 2 λmax per lane (never negative).
#[inline(always)]
pub fn residuals<const L: usize>(
    spread_p: f64,
    spread_q: [f64; L],
    cov: &[[f64; L]; 9],
) -> [f64; L] {
    let g: [f64; L] = std::array::from_fn(|l| 0.5 * (spread_p + spread_q[l]));
    let lambda = largest_roots(cov, g);
    std::array::from_fn(|l| (2.0 * (g[l] - lambda[l])).max(0.0))
}

/// Determinant of a 4×4 matrix by complementary 2×2 minors.
#[inline(always)]
fn det4(m: &[[f64; 4]; 4]) -> f64 {
    let s = |i: usize, j: usize| m[0][i] * m[1][j] - m[0][j] * m[1][i];
    let c = |i: usize, j: usize| m[2][i] * m[3][j] - m[2][j] * m[3][i];
    s(0, 1) * c(2, 3) - s(0, 2) * c(1, 3) + s(0, 3) * c(1, 2) + s(1, 2) * c(0, 3)
        - s(1, 3) * c(0, 2)
        + s(2, 3) * c(0, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::piece_sums::{residual, rows_from_sums};
    use crate::method::rigid::{residual_from_moments, RigidSums};
    use glam::{DQuat, DVec3};

    /// Rigid sets moved by `frames` rotations and a little noise each, some exactly rigid (the
    /// residual's rounding-sized end), one without extent (a vanishing derivative).
    fn sets(frames: usize) -> Vec<Vec<RigidSums>> {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % 2_000_001) as f64 / 1e6 - 1.0
        };
        (0..6)
            .map(|set| {
                let points: Vec<DVec3> = (0..5)
                    .map(|_| DVec3::new(rnd(), rnd(), rnd()) * if set == 5 { 0.0 } else { 1.0 })
                    .collect();
                (0..frames)
                    .map(|_| {
                        let turn = DQuat::from_scaled_axis(DVec3::new(rnd(), rnd(), rnd()));
                        let mut s = RigidSums::default();
                        for &p in &points {
                            let noise = if set < 2 { 0.0 } else { 0.05 * set as f64 };
                            let q = turn * p + noise * DVec3::new(rnd(), rnd(), rnd());
                            s.add_point(0.2, p, q);
                        }
                        s
                    })
                    .collect()
            })
            .collect()
    }

    fn moments(s: &RigidSums) -> (f64, f64, DMat3) {
        let mean_q = s.sum_q / s.weight;
        let spread_p = (s.sum_pp - s.sum_p.dot(s.sum_p) / s.weight).max(0.0);
        let spread_q = (s.sum_qq - s.sum_q.dot(mean_q)).max(0.0);
        (
            spread_p,
            spread_q,
            s.sum_pq - DMat3::from_cols(s.sum_p * mean_q.x, s.sum_p * mean_q.y, s.sum_p * mean_q.z),
        )
    }

    #[test]
    fn every_lane_gets_the_bits_of_a_lone_solve() {
        for set in sets(WIDE) {
            let (spread_p, _, _) = moments(&set[0]);
            let spread_q: [f64; WIDE] = std::array::from_fn(|l| moments(&set[l]).1);
            let cov: [[f64; WIDE]; 9] = std::array::from_fn(|k| {
                std::array::from_fn(|l| moments(&set[l]).2.to_cols_array()[k])
            });
            let wide = residuals(spread_p, spread_q, &cov);
            for l in 0..WIDE {
                let (_, q, c) = moments(&set[l]);
                let lone = residual_from_moments(spread_p, q, &c);
                assert_eq!(wide[l].to_bits(), lone.to_bits(), "lane {l}");
            }
        }
    }

    #[test]
    fn a_rows_residual_is_its_frames_lone_solves_summed_in_order() {
        // Every batch shape: wide batches, then a narrow one padded or not.
        for frames in [1, 3, 4, 5, 8, 10, 13, 16, 32] {
            let all = sets(frames);
            let rows = rows_from_sums(&all);
            for (i, set) in all.iter().enumerate() {
                let mut lone = 0.0;
                for s in set {
                    let (spread_p, spread_q, cov) = moments(s);
                    lone += residual_from_moments(spread_p, spread_q, &cov);
                }
                let batched = residual(rows.row(i), None, frames);
                assert_eq!(
                    batched.to_bits(),
                    lone.to_bits(),
                    "set {i}, {frames} frames"
                );
                assert!(i >= 2 || batched <= 1e-12, "a rigid set fits: {batched}");
            }
        }
    }
}
