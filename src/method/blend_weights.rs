//! The convex blend of a few rigid motions that best explains one vertex's trajectory: SSDR's
//! weight step (Le & Deng 2012) for a single vertex, weights w ≥ 0 summing to 1 minimising
//! Σ_f |Σ_c w_c (R_cf p + t_cf) − q_f|². Under linear blend skinning with exact motions these
//! are the skin weights, so their argmax is the bone the vertex belongs to, where the motion
//! with the least error can be a third bone whose motion lies between two others (a spider's
//! thorax between two leg bases, a palm between two fingers).

use glam::DVec3;

/// At most this many candidate motions per vertex (every subset of them is tried: 7 for 3).
pub const MAX_CANDIDATES: usize = 3;

/// The convex weights of the candidate trajectories `predicted` (one per candidate, a
/// position per frame) that best explain `observed`, by trying every support set: exact for
/// so few candidates and the same on every platform. Empty for no candidate.
pub fn convex_weights(predicted: &[Vec<DVec3>], observed: &[DVec3]) -> Vec<f64> {
    let k = predicted.len().min(MAX_CANDIDATES);
    if k == 0 {
        return Vec::new();
    }
    // Relative to the first candidate (u_c the weight of candidate c ≥ 1, 1 − Σu the first's)
    // the error is uᵀ G u − 2 hᵀ u + const, over u ≥ 0, Σu ≤ 1.
    let base = &predicted[0];
    let offsets: Vec<Vec<DVec3>> = predicted[1..k]
        .iter()
        .map(|t| t.iter().zip(base).map(|(p, b)| *p - *b).collect())
        .collect();
    let target: Vec<DVec3> = observed.iter().zip(base).map(|(q, b)| *q - *b).collect();
    let dot = |x: &[DVec3], y: &[DVec3]| x.iter().zip(y).map(|(a, b)| a.dot(*b)).sum::<f64>();
    let mut gram = [[0.0f64; MAX_CANDIDATES]; MAX_CANDIDATES];
    let mut h = [0.0f64; MAX_CANDIDATES];
    for (c, x) in offsets.iter().enumerate() {
        h[c + 1] = dot(x, &target);
        for (d, y) in offsets.iter().enumerate() {
            gram[c + 1][d + 1] = dot(x, y);
        }
    }
    let scale = (1..k).map(|c| gram[c][c]).fold(0.0f64, f64::max);
    // Every support set: bit c (c ≥ 1) frees u_c; bit 0 puts the first candidate in the
    // support (Σu < 1 free) rather than on the face Σu = 1.
    let mut best: Option<(f64, [f64; MAX_CANDIDATES])> = None;
    for mask in 1u32..(1 << k) {
        let free: Vec<usize> = (1..k).filter(|&c| mask & (1 << c) != 0).collect();
        let Some(u) = solve_support(&gram, &h, &free, mask & 1 != 0, scale) else {
            continue;
        };
        let mut w = [0.0f64; MAX_CANDIDATES];
        for (&c, &x) in free.iter().zip(&u) {
            w[c] = x;
        }
        w[0] = 1.0 - u.iter().sum::<f64>();
        if w[..k].iter().any(|&x| x < -1e-12) {
            continue;
        }
        let error: f64 = (1..k)
            .map(|c| w[c] * ((1..k).map(|d| gram[c][d] * w[d]).sum::<f64>() - 2.0 * h[c]))
            .sum();
        if best.is_none_or(|b| error < b.0) {
            best = Some((error, w));
        }
    }
    best.map_or(Vec::new(), |(_, w)| w[..k].to_vec())
}

/// The free weights `free` minimising uᵀ G u − 2 hᵀ u, unconstrained (`with_base`) or with
/// Σu = 1; None where the system is singular.
fn solve_support(
    gram: &[[f64; MAX_CANDIDATES]; MAX_CANDIDATES],
    h: &[f64; MAX_CANDIDATES],
    free: &[usize],
    with_base: bool,
    scale: f64,
) -> Option<Vec<f64>> {
    let m = free.len();
    if m == 0 {
        return Some(Vec::new());
    }
    // [G 1; 1ᵀ 0] [u; λ] = [h; 1] on the simplex face, G u = h inside it.
    let n = if with_base { m } else { m + 1 };
    let mut a = [[0.0f64; MAX_CANDIDATES + 1]; MAX_CANDIDATES + 1];
    let mut b = [0.0f64; MAX_CANDIDATES + 1];
    for (i, &c) in free.iter().enumerate() {
        for (j, &d) in free.iter().enumerate() {
            a[i][j] = gram[c][d];
        }
        b[i] = h[c];
        if !with_base {
            a[i][m] = 1.0;
            a[m][i] = 1.0;
        }
    }
    if !with_base {
        b[m] = 1.0;
    }
    // Gaussian elimination with partial pivoting.
    let tiny = 1e-10 * scale;
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[pivot][col].abs() <= tiny || a[pivot][col] == 0.0 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let top = a[col];
        for row in col + 1..n {
            let f = a[row][col] / top[col];
            for (x, t) in a[row][col..n].iter_mut().zip(&top[col..n]) {
                *x -= f * t;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0f64; MAX_CANDIDATES + 1];
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    Some(x[..m].to_vec())
}

/// The index of the largest of `weights` (the first of equals).
pub fn largest(weights: &[f64]) -> Option<usize> {
    (0..weights.len()).reduce(|best, i| if weights[i] > weights[best] { i } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory(points: &[DVec3]) -> Vec<DVec3> {
        points.to_vec()
    }

    #[test]
    fn the_weights_of_an_exact_blend_are_recovered() {
        // Three motions over four frames; the vertex is 0.5 / 0.3 / 0.2 of them.
        let a = trajectory(&[DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0), DVec3::Y]);
        let b = trajectory(&[DVec3::ZERO, DVec3::Y, DVec3::new(0.0, 0.0, 1.0), DVec3::X]);
        let c = trajectory(&[DVec3::Z, DVec3::Z, DVec3::new(1.0, 1.0, 1.0), DVec3::ZERO]);
        let q: Vec<DVec3> = (0..4)
            .map(|f| 0.5 * a[f] + 0.3 * b[f] + 0.2 * c[f])
            .collect();
        let w = convex_weights(&[a.clone(), b.clone(), c.clone()], &q);
        for (x, y) in w.iter().zip([0.5, 0.3, 0.2]) {
            assert!((x - y).abs() < 1e-9, "{w:?}");
        }
        assert_eq!(largest(&w), Some(0));
    }

    #[test]
    fn weights_stay_on_the_simplex() {
        // A vertex beyond candidate 0, away from candidate 1: all weight on 0, none negative.
        let a = trajectory(&[DVec3::ZERO, DVec3::X]);
        let b = trajectory(&[DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0)]);
        let q = trajectory(&[DVec3::ZERO, DVec3::new(-1.0, 0.0, 0.0)]);
        assert_eq!(convex_weights(&[a.clone(), b.clone()], &q), vec![1.0, 0.0]);
        // Two identical motions are singular together; one of them takes the weight.
        let w = convex_weights(&[a.clone(), a.clone(), b], &q);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12 && w.iter().all(|&x| x >= 0.0));
        assert!(convex_weights(&[], &q).is_empty());
    }
}
