//! A power of two that keeps f32 geometry in range. Dihedral terms are fifth powers of edge
//! lengths and distances are compared squared, so in f32 they vanish or overflow for meshes far
//! from unit size (edges below about 1e-8 or above 1e7 units). Steps that compute in f32 work on
//! a copy scaled by [`frame_scale`]: a power of two scales every product exactly, so the result
//! is that of a well-scaled copy of the same mesh, and meshes of usual size are not touched.
//! Scales and boxes leave out vertices far from the rest ([`far_from_the_rest`]: a prop or
//! hidden piece parked far away), so the rest is measured as it would be alone.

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
    let (kept, _) = measured_vertices(positions, face_vertices);
    diagonal_of(positions, &kept)
}

/// The bounding-box diagonal of the vertices `set` of xyz-interleaved `positions`.
pub fn diagonal_of(positions: &[f32], set: &[u32]) -> f64 {
    box_diagonal(
        set.iter()
            .map(|&v| &positions[3 * v as usize..3 * v as usize + 3]),
    )
}

/// The vertices some face uses, ascending, less those far from the rest
/// ([`far_from_the_rest`]): the ones whose box measures the mesh; and how many were far.
pub fn measured_vertices(positions: &[f32], face_vertices: &[u32]) -> (Vec<u32>, usize) {
    let mut used = vec![false; positions.len() / 3];
    for &v in face_vertices {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    let list: Vec<u32> = (0..used.len() as u32)
        .filter(|&v| used[v as usize])
        .collect();
    let far = far_from_the_rest(positions, &list);
    if far.is_empty() {
        return (list, 0);
    }
    let kept = list
        .into_iter()
        .filter(|v| far.binary_search(v).is_err())
        .collect();
    (kept, far.len())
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

/// A piece is far from the rest when an empty slab this many times wider than the rest's box
/// diagonal separates them. Bodies are contiguous, however dense their eyes or sparse their
/// tails, and a prop beside a character is a few of its sizes away; a piece parked far away
/// (hidden geometry, a prop left at the origin while the character walked off) is thousands.
pub const FAR_FROM_THE_REST: f64 = 64.0;

/// Of `vertices` (ascending) of the xyz-interleaved `positions`, those of pieces parked far
/// from the rest, ascending: along some axis, the widest gap between consecutive coordinates
/// is over [`FAR_FROM_THE_REST`] times the box diagonal of the side with more vertices, and the
/// other side holds at most a quarter of them (two characters far apart are two halves, and
/// neither is left out). Repeated for further far pieces. An even sample of 1,024 vertices
/// rules out most meshes: where its box is over half the whole's and it shows no such gap
/// (a sample's gaps are wider and its sides smaller than the whole's), there is none.
pub fn far_from_the_rest(positions: &[f32], vertices: &[u32]) -> Vec<u32> {
    if vertices.len() < 16 {
        return Vec::new();
    }
    let stride = vertices.len().div_ceil(1024);
    let sample: Vec<u32> = vertices.iter().step_by(stride).copied().collect();
    if diagonal_of(positions, vertices) <= 2.0 * diagonal_of(positions, &sample)
        && parked_piece(positions, &sample, 2).is_none()
    {
        return Vec::new();
    }
    let mut rest: Vec<u32> = vertices.to_vec();
    let mut far: Vec<u32> = Vec::new();
    for _round in 0..4 {
        let Some(mut piece) = parked_piece(positions, &rest, 4) else {
            break;
        };
        piece.sort_unstable();
        rest.retain(|v| piece.binary_search(v).is_err());
        far.extend(piece);
    }
    far.sort_unstable();
    far
}

/// The vertices of `set` beyond its widest gap along an axis, when that gap is over
/// [`FAR_FROM_THE_REST`] box diagonals of the side with more vertices and they are at most
/// 1 / `share` of `set`.
fn parked_piece(positions: &[f32], set: &[u32], share: usize) -> Option<Vec<u32>> {
    for k in 0..3 {
        let values: Vec<f64> = set
            .iter()
            .map(|&v| positions[3 * v as usize + k] as f64)
            .collect();
        let Some((below, above)) = widest_gap(&values) else {
            continue;
        };
        let (mut low, mut high) = (Vec::new(), Vec::new());
        for (&v, &x) in set.iter().zip(&values) {
            if x <= below {
                low.push(v);
            } else {
                high.push(v);
            }
        }
        let (body, piece) = if low.len() >= high.len() {
            (low, high)
        } else {
            (high, low)
        };
        if share * piece.len() <= set.len()
            && above - below > FAR_FROM_THE_REST * diagonal_of(positions, &body)
        {
            return Some(piece);
        }
    }
    None
}

/// The widest gap between consecutive values of `values` (finite), as (the value below it,
/// the value above it), the lowest of equal gaps; None for fewer than two distinct values.
/// In linear time: with one bucket per value over the range, the widest gap is at least a
/// bucket wide, so it lies between the buckets' extremes.
fn widest_gap(values: &[f64]) -> Option<(f64, f64)> {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        return None;
    }
    let n = values.len();
    let width = (hi - lo) / n as f64;
    let mut buckets = vec![(f64::INFINITY, f64::NEG_INFINITY); n + 1];
    for &x in values {
        let b = (((x - lo) / width) as usize).min(n);
        let e = &mut buckets[b];
        *e = (e.0.min(x), e.1.max(x));
    }
    let mut best: Option<(f64, f64)> = None;
    let mut previous = f64::NAN;
    for &(min, max) in buckets.iter().filter(|b| b.0 <= b.1) {
        if previous.is_finite() && best.is_none_or(|(a, b)| min - previous > b - a) {
            best = Some((previous, min));
        }
        previous = max;
    }
    best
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
        // Dense eyes (3,000 points in a 0.01 square) on a sparse body: nothing is far (from
        // a median point, the body's corners are 150 median distances out); three points
        // parked far away beside them are found.
        let eyes: Vec<[f32; 3]> = (0..3000)
            .map(|i| {
                [
                    0.5 + (i % 50) as f32 * 2e-4,
                    0.5 + (i / 50) as f32 * 2e-4,
                    0.0,
                ]
            })
            .collect();
        let (p, all) = grid_and(&eyes);
        assert!(far_from_the_rest(&p, &all).is_empty());
        let (p, all) = grid_and(&[eyes.as_slice(), &far].concat());
        assert_eq!(far_from_the_rest(&p, &all), vec![3400, 3401, 3402]);
        // Two equal halves far apart: neither is "the rest".
        let (mut p, _) = grid_and(&[]);
        let copy: Vec<f32> = p.chunks(3).flat_map(|q| [q[0] + 1e4, q[1], q[2]]).collect();
        p.extend(copy);
        let all: Vec<u32> = (0..800).collect();
        assert!(far_from_the_rest(&p, &all).is_empty());
    }
}
