//! A power of two that keeps f32 geometry in range. Dihedral terms are fifth powers of edge
//! lengths and distances are compared squared, so in f32 they vanish or overflow for meshes far
//! from unit size (edges below about 1e-8 or above 1e7 units). Steps that compute in f32 work on
//! a copy scaled by [`frame_scale`]: a power of two scales every product exactly, so the result
//! is that of a well-scaled copy of the same mesh, and meshes of usual size are not touched.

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

/// The bounding-box diagonal of the vertices faces use (0 for none): loose vertices (locators,
/// unused points) are not part of the surface whose scale the steps follow.
pub fn used_diagonal(positions: &[f32], face_vertices: &[u32]) -> f64 {
    box_diagonal(
        face_vertices
            .iter()
            .filter_map(|&v| positions.get(3 * v as usize..3 * v as usize + 3)),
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
}
