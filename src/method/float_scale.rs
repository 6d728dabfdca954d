//! A power of two that keeps f32 geometry in range. Dihedral terms are fifth powers of edge
//! lengths and distances are compared squared, so in f32 they vanish or overflow for meshes far
//! from unit size (edges below about 1e-8 or above 1e7 units). Steps that compute in f32 work on
//! a copy scaled by [`frame_scale`]: a power of two scales every product exactly, so the result
//! is that of a well-scaled copy of the same mesh, and meshes of usual size are not touched.
//! Scales and boxes leave out vertices far from the rest ([`far_from_the_rest`]: a prop or
//! hidden piece parked far away), so the rest is measured as it would be alone.

use glam::DVec3;

/// The bounding-box diagonal of xyz triples (0 for none), in f64.
pub fn box_diagonal<'a>(points: impl IntoIterator<Item = &'a [f32]>) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
            hi[k] = hi[k].max(p[k] as f64);
        }
    }
    if lo[0] > hi[0] {
        return 0.0;
    }
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
}

/// The bounding-box diagonal of the vertices faces use (0 for none), less those far from the
/// rest ([`far_from_the_rest`]): loose vertices (locators, unused points) and pieces parked far
/// away are not part of the surface whose scale the steps follow (scaled by the whole box, a
/// character 10⁷ units from a prop would have edges whose fifth powers vanish in f32).
pub fn used_diagonal(positions: &[f32], face_vertices: &[u32]) -> f64 {
    let n = positions.len() / 3;
    let mut used = vec![false; n];
    for &v in face_vertices {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    let list: Vec<u32> = (0..n as u32).filter(|&v| used[v as usize]).collect();
    for v in far_from_the_rest(positions, &list) {
        used[v as usize] = false;
    }
    box_diagonal(
        (0..n)
            .filter(|&v| used[v])
            .map(|v| &positions[3 * v..3 * v + 3]),
    )
}

/// A power of two that brings the [`used_diagonal`] near 1 when it lies outside [2⁻¹⁰, 2²⁰],
/// else 1.
pub fn frame_scale(positions: &[f32], face_vertices: &[u32]) -> f32 {
    let d = used_diagonal(positions, face_vertices);
    if d <= 0.0 || (2f64.powi(-10)..=2f64.powi(20)).contains(&d) {
        return 1.0;
    }
    let k = (-d.log2().round()).clamp(-126.0, 126.0) as i32;
    2f32.powi(k)
}

/// `points` times `scale` (exact for a power of two).
pub fn scaled(points: &[f32], scale: f32) -> Vec<f32> {
    points.iter().map(|x| x * scale).collect()
}

/// How many of the vertices `face_vertices` use lie far from the rest ([`far_from_the_rest`]):
/// the boxes of [`crate::method::piece_sums::used_vertices`] leave them out.
pub fn far_vertex_count(positions: &[f32], face_vertices: &[u32]) -> usize {
    let mut used = vec![false; positions.len() / 3];
    for &v in face_vertices {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    let list: Vec<u32> = (0..used.len() as u32)
        .filter(|&v| used[v as usize])
        .collect();
    far_from_the_rest(positions, &list).len()
}

/// Vertices are far from the rest beyond this many times the median distance of `vertices` from
/// their median point. A body's box diagonal is a few such distances and its farthest vertex
/// fewer (the Sumner cat 4.6 and 3.2, the lion 7.1 and 5.2; a sphere's box 3.5, a snake's 4),
/// so only geometry parked far away is left out.
pub const FAR_FROM_THE_REST: f64 = 64.0;

/// Of `vertices` (ascending) of the xyz-interleaved `positions`, those farther from their
/// coordinate-wise median point than [`FAR_FROM_THE_REST`] times the median distance to it,
/// ascending; none while fewer than half the vertices would remain. A sample of at most 1,024
/// vertices first rules out most meshes for the cost of their box.
pub fn far_from_the_rest(positions: &[f32], vertices: &[u32]) -> Vec<u32> {
    let at = |v: u32| {
        let i = 3 * v as usize;
        DVec3::new(
            positions[i] as f64,
            positions[i + 1] as f64,
            positions[i + 2] as f64,
        )
    };
    let centre_and_radius = |set: &[u32]| -> Option<(DVec3, f64)> {
        let median = |mut x: Vec<f64>| {
            let mid = x.len() / 2;
            *x.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let axis = |k: usize| median(set.iter().map(|&v| at(v)[k]).collect());
        let centre = DVec3::new(axis(0), axis(1), axis(2));
        let radius = median(set.iter().map(|&v| (at(v) - centre).length()).collect());
        (radius > 0.0).then_some((centre, radius))
    };
    if vertices.len() < 2 {
        return Vec::new();
    }
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for &v in vertices {
        lo = lo.min(at(v));
        hi = hi.max(at(v));
    }
    let stride = vertices.len().div_ceil(1024);
    let sample: Vec<u32> = vertices.iter().step_by(stride).copied().collect();
    // The sample's radius is within a small factor of the whole's: a box under a quarter of
    // the limit has nothing far.
    match centre_and_radius(&sample) {
        Some((_, r)) if (hi - lo).length() <= 0.25 * FAR_FROM_THE_REST * r => return Vec::new(),
        _ => {}
    }
    let Some((centre, radius)) = centre_and_radius(vertices) else {
        return Vec::new();
    };
    let limit = FAR_FROM_THE_REST * radius;
    let far: Vec<u32> = vertices
        .iter()
        .copied()
        .filter(|&v| (at(v) - centre).length() > limit)
        .collect();
    if 2 * far.len() > vertices.len() {
        return Vec::new();
    }
    far
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usual_sizes_are_left_alone_and_others_come_near_one() {
        let segment = |len: f32| [0.0, 0.0, 0.0, len, 0.0, 0.0, 0.0, 0.0, 0.0];
        let tri = [0u32, 1, 2];
        for len in [1e-3f32, 1.0, 1e6] {
            assert_eq!(frame_scale(&segment(len), &tri), 1.0);
        }
        for len in [1e-30f32, 1e-9, 1e9, 1e30] {
            let s = frame_scale(&segment(len), &tri);
            assert_eq!(s.to_bits() & 0x007f_ffff, 0, "a power of two");
            assert!((0.5..=2.0).contains(&(len * s)), "{len} × {s}");
        }
        // A loose vertex far away does not count; no face at all leaves 1.
        let mut p = segment(1.0).to_vec();
        p.extend([1e30, 0.0, 0.0]);
        assert_eq!(frame_scale(&p, &tri), 1.0);
        assert_eq!(frame_scale(&p, &[]), 1.0);
    }

    /// A 20 × 20 grid on the unit square plus `extra` points.
    fn grid_and(extra: &[[f32; 3]]) -> (Vec<f32>, Vec<u32>) {
        let mut p: Vec<f32> = (0..400)
            .flat_map(|i| [(i % 20) as f32 / 19.0, (i / 20) as f32 / 19.0, 0.0])
            .collect();
        p.extend(extra.iter().flatten());
        let all = (0..p.len() as u32 / 3).collect();
        (p, all)
    }

    #[test]
    fn only_points_parked_far_away_are_far_from_the_rest() {
        let far = [[1e4, 0.0, 0.0], [1e4, 1.0, 0.0], [1e4, 0.0, 1.0]];
        let (p, all) = grid_and(&far);
        assert_eq!(far_from_the_rest(&p, &all), vec![400, 401, 402]);
        // Ten sizes away is part of the scene (a prop beside the character), not parked.
        let (p, all) = grid_and(&[[10.0, 0.0, 0.0]]);
        assert!(far_from_the_rest(&p, &all).is_empty());
        // Two equal halves far apart: neither is "the rest".
        let (mut p, _) = grid_and(&[]);
        let copy: Vec<f32> = p.chunks(3).flat_map(|q| [q[0] + 1e4, q[1], q[2]]).collect();
        p.extend(copy);
        let all: Vec<u32> = (0..800).collect();
        assert!(far_from_the_rest(&p, &all).is_empty());
    }
}
