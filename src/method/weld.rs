//! Welding for topology: vertices split along seams (UV seams, hard edges, every glTF imported
//! with default options) share no edges, so the dual graph has no arcs across the seam. Vertices
//! that coincide in the rest pose are one vertex for the dual graph; each frame then checks that
//! the copies an arc relies on still coincide, and an arc whose copies moved apart is cut.
//!
//! Tolerance: [`WELD_TOLERANCE`] × the rest pose's bounding-box diagonal (of the vertices faces
//! use: a loose point is no part of the surface). Caches store f32, whose spacing at the
//! bounding box's scale is 2⁻²³ ≈ 1.2e-7 of it; split copies of one vertex that were skinned or
//! baked separately differ by a few ulps, so 1e-6 (about 8 ulps at the diagonal) joins them,
//! while true features of a mesh are orders of magnitude larger. It is never more than
//! [`EDGE_SHARE`] of the median polygon side, so a prop far away (which stretches the box)
//! cannot weld a character's distinct vertices together.

pub use crate::method::float_scale::used_diagonal;
use crate::method::float_scale::{box_diagonal, frame_scale, scaled};
use crate::method::unionfind::UnionFind;

/// Coincidence tolerance relative to the rest pose's bounding-box diagonal.
pub const WELD_TOLERANCE: f64 = 1e-6;

/// The tolerance is at most this share of the median length of the polygon sides (zero-length
/// sides left out): far below any feature, and above [`WELD_TOLERANCE`] × diagonal on any mesh
/// whose median side is over 1e-4 of its diagonal (a hundred million faces and more).
pub const EDGE_SHARE: f64 = 1e-2;

/// Coincident groups of the rest pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Weld {
    /// Per original vertex: the lowest original index of its coincident group.
    pub rep: Vec<u32>,
    /// Absolute tolerance (in the mesh's units).
    pub tolerance: f32,
    /// Vertices mapped onto another one.
    pub welded: usize,
}

impl Weld {
    /// No welding: every vertex is its own group.
    pub fn identity(vertex_count: usize) -> Weld {
        Weld {
            rep: (0..vertex_count as u32).collect(),
            tolerance: 0.0,
            welded: 0,
        }
    }
}

/// Rest-pose diagonal of the bounding box (0 for no vertices).
pub fn bbox_diagonal(positions: &[f32]) -> f64 {
    box_diagonal(positions.chunks_exact(3))
}

/// Groups vertices within `WELD_TOLERANCE` × diagonal of each other (transitively), never two
/// corners of one face. Deterministic: a sorted grid of cells; exact copies join in linear time.
pub fn find_coincident(positions: &[f32], face_starts: &[u32], face_vertices: &[u32]) -> Weld {
    let median = median_side(positions, face_starts, face_vertices);
    find_coincident_with(positions, face_starts, face_vertices, median)
}

/// [`find_coincident`] given the [`median_side`].
pub fn find_coincident_with(
    positions: &[f32],
    face_starts: &[u32],
    face_vertices: &[u32],
    median_side: Option<f32>,
) -> Weld {
    let scale = frame_scale(positions, face_vertices);
    if scale != 1.0 {
        // Distances are compared squared in f32: on an exactly scaled copy, as it would weld.
        let copy = scaled(positions, scale);
        let mut w = coincident(
            &copy,
            face_starts,
            face_vertices,
            median_side.map(|m| m * scale),
        );
        w.tolerance /= scale;
        return w;
    }
    coincident(positions, face_starts, face_vertices, median_side)
}

/// [`find_coincident_with`] of a mesh of usual size.
fn coincident(
    positions: &[f32],
    face_starts: &[u32],
    face_vertices: &[u32],
    median_side: Option<f32>,
) -> Weld {
    let n = positions.len() / 3;
    let tol = weld_tolerance(positions, face_vertices, median_side);
    // Cells of 16 tolerances: most vertices lie farther than a tolerance from every side of
    // their cell and need no neighbour cell.
    let cell = if tol > 0.0 { 16.0 * tol as f64 } else { 1.0 };
    let mut lo = [f64::INFINITY; 3];
    for p in positions.chunks_exact(3) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
        }
    }
    // Cell coordinates of the measured mesh are below 1e11 per axis (its diagonal over 16
    // tolerances, each at least 1e-12 of it). A piece parked far away can lie beyond: its
    // cells are clamped to 2⁶², so neighbour keys never overflow, and the vertices there are
    // still compared by distance.
    let scaled = |v: usize, k: usize| (positions[3 * v + k] as f64 - lo[k]) / cell;
    const CELL_LIMIT: f64 = (1u64 << 62) as f64;
    let bits = |v: usize| std::array::from_fn::<u32, 3, _>(|k| positions[3 * v + k].to_bits());
    // By cell, then by exact position: identical copies are consecutive.
    let mut order: Vec<([i64; 3], [u32; 3], u32)> = (0..n)
        .map(|v| {
            let c = std::array::from_fn(|k| scaled(v, k).floor().min(CELL_LIMIT) as i64);
            (c, bits(v), v as u32)
        })
        .collect();
    order.sort_unstable();
    let same_face = same_face_pairs(face_starts, face_vertices);
    let tol2 = tol * tol;
    let mut uf = UnionFind::new(n);
    // Exact copies join the first of their run (linear, however many there are); the runs'
    // first vertices are the distinct points compared by distance.
    let mut distinct: Vec<([i64; 3], u32)> = Vec::new();
    let mut i = 0;
    while i < order.len() {
        let (c, b, first) = order[i];
        let mut j = i + 1;
        while j < order.len() && order[j].0 == c && order[j].1 == b {
            if !same_face(first, order[j].2) {
                uf.union(first, order[j].2);
            }
            j += 1;
        }
        distinct.push((c, first));
        i = j;
    }
    let rel_tol = tol as f64 / cell;
    for (at, &(c, v)) in distinct.iter().enumerate() {
        // Neighbour cells only on the sides this point is within a tolerance of, and only
        // those after its own cell in sort order, so each pair is seen once.
        let near = |k: usize| {
            let f = scaled(v as usize, k) - c[k] as f64;
            (
                if f < rel_tol { -1 } else { 0 },
                if 1.0 - f < rel_tol { 1 } else { 0 },
            )
        };
        let (nx, ny, nz) = (near(0), near(1), near(2));
        for dx in nx.0..=nx.1 {
            for dy in ny.0..=ny.1 {
                for dz in nz.0..=nz.1 {
                    let key = [c[0] + dx, c[1] + dy, c[2] + dz];
                    let start = if key == c {
                        at + 1
                    } else if key < c {
                        continue;
                    } else {
                        distinct.partition_point(|e| e.0 < key)
                    };
                    for &(_, w) in distinct[start..].iter().take_while(|e| e.0 == key) {
                        if distance2(positions, v, w) <= tol2 && !same_face(v, w) {
                            uf.union(v, w);
                        }
                    }
                }
            }
        }
    }
    let mut rep = vec![u32::MAX; n];
    let mut root_rep = vec![u32::MAX; n];
    for v in 0..n as u32 {
        let r = uf.find(v) as usize;
        if root_rep[r] == u32::MAX {
            root_rep[r] = v; // the lowest index, as v ascends
        }
        rep[v as usize] = root_rep[r];
    }
    let welded = rep
        .iter()
        .enumerate()
        .filter(|&(v, &r)| r != v as u32)
        .count();
    Weld {
        rep,
        tolerance: tol,
        welded,
    }
}

/// [`WELD_TOLERANCE`] × the [`used_diagonal`], at most [`EDGE_SHARE`] of `median_side`, and at
/// least 1e-12 × the used diagonal, which keeps cell coordinates small integers (pieces parked
/// far away, which it leaves out, are clamped in [`coincident`]).
fn weld_tolerance(positions: &[f32], face_vertices: &[u32], median_side: Option<f32>) -> f32 {
    let diagonal = used_diagonal(positions, face_vertices);
    let by_box = WELD_TOLERANCE * diagonal;
    let floor = 1e-12 * diagonal;
    match median_side {
        Some(m) => by_box.min(EDGE_SHARE * m as f64).max(floor) as f32,
        None => by_box.max(floor) as f32,
    }
}

/// The median length of the polygon sides, zero-length ones left out (None without any).
pub fn median_side(positions: &[f32], face_starts: &[u32], face_vertices: &[u32]) -> Option<f32> {
    let n = positions.len() / 3;
    let mut sides: Vec<f64> = face_starts
        .windows(2)
        .flat_map(|w| {
            let face = &face_vertices[w[0] as usize..w[1] as usize];
            (0..face.len()).map(move |i| (face[i], face[(i + 1) % face.len()]))
        })
        .filter(|&(a, b)| (a as usize) < n && (b as usize) < n)
        .map(|(a, b)| distance2_f64(positions, a, b))
        .filter(|&d| d > 0.0)
        .collect();
    if sides.is_empty() {
        return None;
    }
    let middle = sides.len() / 2;
    let (_, &mut median, _) = sides.select_nth_unstable_by(middle, f64::total_cmp);
    Some(median.sqrt() as f32)
}

/// Squared distance in f64: no overflow or underflow at any f32 scale.
fn distance2_f64(p: &[f32], a: u32, b: u32) -> f64 {
    let (a, b) = (3 * a as usize, 3 * b as usize);
    let d = [0, 1, 2].map(|k| p[a + k] as f64 - p[b + k] as f64);
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

fn distance2(p: &[f32], a: u32, b: u32) -> f32 {
    let (a, b) = (3 * a as usize, 3 * b as usize);
    let d = [p[a] - p[b], p[a + 1] - p[b + 1], p[a + 2] - p[b + 2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Whether two vertices are corners of one face: welding them would collapse it.
fn same_face_pairs<'a>(
    face_starts: &'a [u32],
    face_vertices: &'a [u32],
) -> impl Fn(u32, u32) -> bool + 'a {
    // Vertex → faces, as compressed rows (built once; only consulted for coincident pairs).
    let n = face_vertices
        .iter()
        .map(|&v| v as usize + 1)
        .max()
        .unwrap_or(0);
    let mut starts = vec![0u32; n + 1];
    for &v in face_vertices {
        starts[v as usize + 1] += 1;
    }
    for i in 0..n {
        starts[i + 1] += starts[i];
    }
    let mut fill = starts.clone();
    let mut faces = vec![0u32; face_vertices.len()];
    for f in 0..face_starts.len().saturating_sub(1) {
        for &v in &face_vertices[face_starts[f] as usize..face_starts[f + 1] as usize] {
            faces[fill[v as usize] as usize] = f as u32;
            fill[v as usize] += 1;
        }
    }
    move |a: u32, b: u32| {
        let row = |v: u32| -> &[u32] {
            let v = v as usize;
            if v >= n {
                return &[];
            }
            &faces[starts[v] as usize..starts[v + 1] as usize]
        };
        let rb = row(b);
        row(a).iter().any(|f| rb.contains(f))
    }
}

/// Which arcs are cut because their shared edge relies on copies that moved apart: `seam_arcs`
/// gives each seam arc's pair indices (u32::MAX: none), `apart` the pairs seen apart in some
/// frame.
pub fn cut_arcs(arc_count: usize, seam_arcs: &[(u32, [u32; 2])], apart: &[bool]) -> Vec<bool> {
    let mut cut = vec![false; arc_count];
    for &(arc, pairs) in seam_arcs {
        if pairs
            .iter()
            .any(|&p| p != u32::MAX && apart.get(p as usize).copied().unwrap_or(false))
        {
            cut[arc as usize] = true;
        }
    }
    cut
}

/// Vertex groups for labels: copies joined by the seam pairs that stayed together (lowest
/// index of each group, per vertex).
pub fn label_groups(vertex_count: usize, pairs: &[[u32; 2]], apart: &[bool]) -> Vec<u32> {
    let mut uf = UnionFind::new(vertex_count);
    for (i, &[a, b]) in pairs.iter().enumerate() {
        if !apart.get(i).copied().unwrap_or(false) {
            uf.union(a, b);
        }
    }
    let mut root_rep = vec![u32::MAX; vertex_count];
    (0..vertex_count as u32)
        .map(|v| {
            let r = uf.find(v) as usize;
            if root_rep[r] == u32::MAX {
                root_rep[r] = v;
            }
            root_rep[r]
        })
        .collect()
}

/// [`crate::method::labels::vertex_labels`] over welded groups: every copy takes the label
/// its group's faces give, so welded copies share a label.
pub fn vertex_labels_welded(
    face_starts: &[u32],
    face_vertices: &[u32],
    groups: &[u32],
    face_labels: &[u32],
) -> Vec<i32> {
    let welded: Vec<u32> = face_vertices
        .iter()
        .map(|&v| groups.get(v as usize).copied().unwrap_or(v))
        .collect();
    let by_group =
        crate::method::labels::vertex_labels(face_starts, &welded, groups.len(), face_labels);
    groups.iter().map(|&g| by_group[g as usize]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coincident_copies_join_and_face_corners_never_do() {
        // Two triangles side by side whose shared edge is split (vertices 1=3, 2=4), and a
        // sliver triangle 5-6-7 whose corners 5 and 6 coincide: they stay apart.
        let p = [
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, // 0 1 2
            1.0, 0.0, 0.0, 0.0, 1.0, 0.0, // 3 4
            5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 6.0, 5.0, 5.0, // 5 6 7
            1.0, 1.0, 0.0, // 8
        ];
        let starts = [0, 3, 6, 9];
        let fv = [0, 1, 2, 4, 3, 8, 5, 6, 7];
        let w = find_coincident(&p, &starts, &fv);
        assert_eq!(w.rep[3], 1);
        assert_eq!(w.rep[4], 2);
        assert_eq!(w.rep[5], 5);
        assert_eq!(w.rep[6], 6);
        assert_eq!(w.welded, 2);
        assert!(w.tolerance > 0.0 && w.tolerance < 1e-4);
    }

    #[test]
    fn points_just_beyond_the_tolerance_stay_apart() {
        let d = bbox_diagonal(&[0.0, 0.0, 0.0, 10.0, 0.0, 0.0]);
        assert_eq!(d, 10.0);
        let near = 10.0 * WELD_TOLERANCE as f32 * 0.5;
        let far = 10.0 * WELD_TOLERANCE as f32 * 3.0;
        let p = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0, near, 0.0, 0.0, 0.0, far, 0.0];
        let w = find_coincident(&p, &[0, 3], &[0, 1, 3]);
        assert_eq!(w.rep, vec![0, 1, 0, 3]);
    }

    #[test]
    fn a_stray_vertex_far_away_does_not_weld_the_mesh_together() {
        // A row of 100 unit squares (as triangle pairs; vertex 2·i at x = i, y = 0 and 2·i + 1
        // at y = 1), one split copy of vertex 0, and a triangle a million units away: by the
        // box alone the tolerance would be 1 and every vertex of the row one group. At 1e12 and
        // 1e30 units the whole box's 1e-12 floor would weld the row too (debug builds check
        // the clamped cells).
        for away in [1e6f32, 1e12, 1e30] {
            let mut p: Vec<f32> = (0..=100)
                .flat_map(|i| [i as f32, 0.0, 0.0, i as f32, 1.0, 0.0])
                .collect();
            let mut fv: Vec<u32> = (0..100u32)
                .flat_map(|i| [2 * i, 2 * i + 2, 2 * i + 1, 2 * i + 1, 2 * i + 2, 2 * i + 3])
                .collect();
            let copy = p.len() as u32 / 3;
            p.extend([1e-7, 0.0, 0.0]);
            let far = copy + 1;
            p.extend([
                away,
                0.0,
                0.0,
                away * 1.001,
                0.0,
                0.0,
                away,
                away * 1e-3,
                0.0,
            ]);
            fv[0] = copy;
            fv.extend([far, far + 1, far + 2]);
            let starts: Vec<u32> = (0..=fv.len() as u32 / 3).map(|f| 3 * f).collect();
            let w = find_coincident(&p, &starts, &fv);
            assert!(
                w.tolerance <= 0.01 && w.tolerance > 1e-6,
                "{away}: {}",
                w.tolerance
            );
            assert_eq!(w.welded, 1, "{away}");
            assert_eq!(w.rep[copy as usize], 0);
        }
    }

    #[test]
    fn sides_of_every_scale_keep_the_cells_countable() {
        // Triangles from 1e-30 to 1e30 units (found by the Alembic fuzzer): the median side is
        // tiny next to the box, and cell coordinates must still fit (debug builds check).
        let mut p = Vec::new();
        for e in -30..=30 {
            let s = 10f32.powi(e);
            p.extend([s, 0.0, 0.0, s * 1.5, 0.0, 0.0, s, s * 0.5, 0.0]);
        }
        let fv: Vec<u32> = (0..p.len() as u32 / 3).collect();
        let starts: Vec<u32> = (0..=fv.len() as u32 / 3).map(|f| 3 * f).collect();
        let w = find_coincident(&p, &starts, &fv);
        assert!(w.tolerance >= 1e-12 * bbox_diagonal(&p) as f32 * 0.999);
        assert!(w.tolerance <= (WELD_TOLERANCE * bbox_diagonal(&p)) as f32);
    }

    #[test]
    fn copies_join_across_cell_sides_and_many_exact_copies_are_linear() {
        // 2,000 scattered points, each with a copy half a tolerance away in a pseudo-random
        // direction (many straddle a cell side), and 100,000 unused points at one spot.
        let mut rng = crate::synth::Lcg(7);
        let mut p = vec![0.0f32, 0.0, 0.0, 1.0, 1.0, 1.0];
        let tol = (WELD_TOLERANCE * 3f64.sqrt()) as f32;
        let mut pairs = Vec::new();
        for _ in 0..2000 {
            let a: [f32; 3] = std::array::from_fn(|_| rng.next() as f32);
            let d: [f32; 3] = std::array::from_fn(|_| (rng.next() as f32 - 0.5) * 0.5 * tol);
            let v = p.len() as u32 / 3;
            p.extend(a);
            p.extend([a[0] + d[0], a[1] + d[1], a[2] + d[2]]);
            pairs.push((v, v + 1));
        }
        let spot = p.len() as u32 / 3;
        for _ in 0..100_000 {
            p.extend([0.5, 0.5, 0.5]);
        }
        let w = find_coincident(&p, &[0, 3], &[0, 1, 2]);
        for (a, b) in pairs {
            assert_eq!(w.rep[b as usize], w.rep[a as usize], "pair {a} {b}");
        }
        assert!(w.rep[spot as usize..].iter().all(|&r| r == spot));
    }
}
