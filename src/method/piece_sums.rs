//! Rigid-fit moments of pieces of the mesh over the sampled frames, from exact triangle
//! integrals (so they do not depend on how finely the surface is triangulated).
//!
//! Coordinates are made dimensionless first: rest positions centred on the rest bounding box and
//! divided by its diagonal, each frame centred on its own bounding box (a fit is translation
//! invariant) with the same scale; weights are rest areas over the total. A union's moments are
//! the sum of its parts', so a merge's residual needs no vertex data.

use crate::mesh::Mesh;
use crate::method::frame_sample::FrameSample;
use crate::method::rigid_lanes::{residuals, NARROW, WIDE};
use glam::DVec3;

/// Frame-independent moments: weight, Σp (3), Σ|p|².
pub const STATIC: usize = 5;
/// Per-frame moments: Σq (3), Σ|q|², Σ p qᵀ (9, column-major).
pub const PER_FRAME: usize = 13;

/// Moments of `count` pieces over `frames` frames, one row of STATIC + frames × PER_FRAME each.
#[derive(Debug, Clone)]
pub struct PieceSums {
    pub count: usize,
    pub frames: usize,
    pub data: Vec<f64>,
}

impl PieceSums {
    pub fn row_len(&self) -> usize {
        STATIC + self.frames * PER_FRAME
    }

    pub fn row(&self, i: usize) -> &[f64] {
        let n = self.row_len();
        &self.data[i * n..(i + 1) * n]
    }

    /// Adds row `b` into row `a`.
    pub fn absorb(&mut self, a: usize, b: usize) {
        let n = self.row_len();
        let (lo, hi) = (a.min(b), a.max(b));
        let (head, tail) = self.data.split_at_mut(hi * n);
        let (x, y) = (&mut head[lo * n..(lo + 1) * n], &mut tail[..n]);
        let (dst, src) = if a < b { (x, &*y) } else { (y, &*x) };
        for (d, s) in dst.iter_mut().zip(src) {
            *d += s;
        }
    }
}

/// The residual summed over frames of the union of rows (`b` may be None: one row alone).
pub fn residual(a: &[f64], b: Option<&[f64]>, frames: usize) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { residual_avx2(a, b, frames) };
    }
    residual_lanes(a, b, frames)
}

/// [`residual_lanes`] compiled for AVX2: the same operations, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn residual_avx2(a: &[f64], b: Option<&[f64]>, frames: usize) -> f64 {
    residual_lanes(a, b, frames)
}

/// Batches of [`WIDE`] frames, then of [`NARROW`] (the last one padded with copies of its last
/// frame, not counted), summed in frame order.
#[inline(always)]
fn residual_lanes(a: &[f64], b: Option<&[f64]>, frames: usize) -> f64 {
    let [w, px, py, pz, pp] = union::<STATIC>(a, b, 0);
    if w <= 0.0 {
        return 0.0;
    }
    let sp = [px, py, pz];
    let spread_p = (pp - (px * px + py * py + pz * pz) / w).max(0.0);
    let mut total = 0.0;
    let mut first = 0;
    while first < frames {
        let at = (first, frames);
        first += if frames - first >= WIDE {
            add_frames::<WIDE>(a, b, at, (w, sp, spread_p), &mut total)
        } else {
            add_frames::<NARROW>(a, b, at, (w, sp, spread_p), &mut total)
        };
    }
    total
}

/// The union's moments at `at`, `N` of them.
#[inline(always)]
fn union<const N: usize>(a: &[f64], b: Option<&[f64]>, at: usize) -> [f64; N] {
    // One bounds check per row, not one per moment (`from_fn` over indices was not inlined).
    let row = |r: &[f64]| -> [f64; N] {
        match r.get(at..at + N).and_then(|s| <[f64; N]>::try_from(s).ok()) {
            Some(x) => x,
            None => panic!("moment row shorter than {} at {at}", at + N),
        }
    };
    let mut m = row(a);
    if let Some(b) = b {
        for (x, y) in m.iter_mut().zip(row(b)) {
            *x += y;
        }
    }
    m
}

/// Adds the residuals of frames first.. (`L` of them, fewer at the end: `(first, frames)`) to
/// `total` in frame order; returns how many. `rest`: the union's weight, Σp and rest spread.
#[inline(always)]
fn add_frames<const L: usize>(
    a: &[f64],
    b: Option<&[f64]>,
    (first, frames): (usize, usize),
    (w, sp, spread_p): (f64, [f64; 3], f64),
    total: &mut f64,
) -> usize {
    let count = L.min(frames - first);
    let mut spread_q = [0.0; L];
    let mut cov = [[0.0; L]; 9];
    for l in 0..L {
        let f = first + l.min(count - 1);
        let m = union::<PER_FRAME>(a, b, STATIC + f * PER_FRAME);
        let mean_q = [m[0] / w, m[1] / w, m[2] / w];
        spread_q[l] = (m[3] - (m[0] * mean_q[0] + m[1] * mean_q[1] + m[2] * mean_q[2])).max(0.0);
        // About the union's centroid: S_ij − Σp_i · mean q_j.
        for j in 0..3 {
            for i in 0..3 {
                cov[3 * j + i][l] = m[4 + 3 * j + i] - sp[i] * mean_q[j];
            }
        }
    }
    for &x in &residuals(spread_p, spread_q, &cov)[..count] {
        *total += x;
    }
    count
}

/// The vertices the boxes that centre and scale the coordinates are taken over, ascending, or
/// None when every vertex is ([`crate::method::float_scale::measured_vertices`]: those some
/// face uses, less those far from the rest). A loose vertex (a locator, an unused point) or a
/// piece parked far away (a prop, hidden geometry) would otherwise stretch the boxes: the rest
/// would shrink to a point in their units, its merge costs fall to float noise, and fits far
/// from the centre lose precision.
pub(crate) fn used_vertices(mesh: &Mesh) -> Option<Vec<u32>> {
    let (kept, _) =
        crate::method::float_scale::measured_vertices(&mesh.positions, &mesh.face_vertices);
    (kept.len() < mesh.vertex_count()).then_some(kept)
}

/// Centre and scale: (bounding-box centre, 1 / diagonal) of xyz-interleaved points, of the
/// `used` ones only when given ([`used_vertices`]).
pub(crate) fn frame_box(points: &[f32], used: Option<&[u32]>) -> (DVec3, f64) {
    // In f32 (exact: widening keeps the order), so the loop vectorises; positions are finite.
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut add = |p: &[f32]| {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    match used {
        Some(list) if !list.is_empty() => {
            for &v in list {
                let i = 3 * v as usize;
                add(&points[i..i + 3]);
            }
        }
        _ => points.chunks_exact(3).for_each(add),
    }
    let widen = |v: [f32; 3]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
    let (lo, hi) = (widen(lo), widen(hi));
    let diag = (hi - lo).length();
    ((lo + hi) / 2.0, if diag > 0.0 { 1.0 / diag } else { 1.0 })
}

pub(crate) fn point(points: &[f32], v: u32, centre: DVec3, scale: f64) -> DVec3 {
    let i = 3 * v as usize;
    (DVec3::new(points[i] as f64, points[i + 1] as f64, points[i + 2] as f64) - centre) * scale
}

/// The triangles of face `f`, as corner vertex triples. A triangle is itself. A polygon is a
/// fan from its lowest-numbered vertex, walking towards the lower-numbered of that corner's two
/// neighbours: the same triangles, corners in the same order, whichever corner the face starts
/// at and whichever way it is wound (Alembic winds faces the other way round from USD and OBJ,
/// and a fan from the first corner would cut a quad along the other diagonal).
pub(crate) fn fan(mesh: &Mesh, f: usize) -> impl Iterator<Item = [u32; 3]> + '_ {
    let c = mesh.face(f);
    let n = c.len();
    let (start, step) = if n > 3 {
        let start = (0..n).min_by_key(|&i| c[i]).unwrap_or(0);
        let (next, prev) = (c[(start + 1) % n], c[(start + n - 1) % n]);
        (start, if next < prev { 1 } else { n - 1 })
    } else {
        (0, 1)
    };
    let corner = move |k: usize| c[(start + k * step) % n];
    (1..n.saturating_sub(1)).map(move |k| [corner(0), corner(k), corner(k + 1)])
}

/// Every triangle of the mesh (polygons as fans) with its piece and its share of the rest area,
/// measured in the rest coordinates `(c, s)` ([`frame_box`]).
fn weighted_triangles(
    mesh: &Mesh,
    piece_of_face: &[u32],
    (c, s): (DVec3, f64),
) -> Vec<(u32, [u32; 3], f64)> {
    let mut tris: Vec<(u32, [u32; 3], f64)> = (0..mesh.face_count())
        .flat_map(|f| fan(mesh, f).map(move |t| (piece_of_face[f], t, 0.0)))
        .collect();
    let mut total = 0.0;
    for t in &mut tris {
        t.2 = tri_area(t.1.map(|v| point(&mesh.positions, v, c, s)));
        total += t.2;
    }
    if total > 0.0 {
        tris.iter_mut().for_each(|t| t.2 /= total);
    }
    tris
}

/// The rest pose to fit against and its face shares: `mesh` itself, or, when its rest has no
/// area (a USD dump: zeros), the first sampled frame, as the state later keeps its first frame
/// as the rest pose.
pub fn rest_for_fit<'a>(
    mesh: &'a Mesh,
    sample: &FrameSample,
) -> (std::borrow::Cow<'a, Mesh>, Vec<f64>) {
    let shares = face_shares(mesh);
    match sample.positions.first() {
        Some(first) if shares.iter().all(|&w| w == 0.0) => {
            let from_frame = Mesh {
                positions: first.clone(),
                ..mesh.clone()
            };
            let shares = face_shares(&from_frame);
            (std::borrow::Cow::Owned(from_frame), shares)
        }
        _ => (std::borrow::Cow::Borrowed(mesh), shares),
    }
}

/// Each face's share of the rest area.
pub fn face_shares(mesh: &Mesh) -> Vec<f64> {
    let mut shares = vec![0.0; mesh.face_count()];
    let faces: Vec<u32> = (0..mesh.face_count() as u32).collect();
    let rest_box = frame_box(&mesh.positions, used_vertices(mesh).as_deref());
    for (f, _, w) in weighted_triangles(mesh, &faces, rest_box) {
        shares[f as usize] += w;
    }
    shares
}

/// The moments of the pieces `piece_of_face` (ids 0..count) over the sample, frames spread over
/// `threads` threads (each frame's columns are independent: the bits do not depend on it).
pub fn piece_sums(
    mesh: &Mesh,
    piece_of_face: &[u32],
    count: usize,
    sample: &FrameSample,
    threads: usize,
) -> PieceSums {
    let frames = sample.len();
    let used = used_vertices(mesh);
    let (rc, rs) = frame_box(&mesh.positions, used.as_deref());
    let rest = |v: u32| point(&mesh.positions, v, rc, rs);
    // Triangles by piece (in mesh order inside a piece), so that every row is summed in
    // registers and written once: adding into fresh zeroed pages costs a copy-on-write fault
    // per page, with a TLB flush on every other thread.
    let unsorted = weighted_triangles(mesh, piece_of_face, (rc, rs));
    // A counting sort, stable: each piece's triangles keep the mesh order; piece i's are
    // tris[starts[i]..starts[i + 1]].
    let mut starts = vec![0usize; count + 1];
    for t in &unsorted {
        starts[t.0 as usize + 1] += 1;
    }
    for i in 0..count {
        starts[i + 1] += starts[i];
    }
    let mut next = starts.clone();
    let mut tris = vec![(0, [0; 3], 0.0); unsorted.len()];
    for t in unsorted {
        let slot = &mut next[t.0 as usize];
        tris[*slot] = t;
        *slot += 1;
    }
    let of_piece = |i: usize| starts[i]..starts[i + 1];
    let PieceCorners {
        statics,
        corners,
        corner_starts,
        local_tris,
    } = piece_corners(&tris, &starts, &rest, mesh.vertex_count(), threads);
    let of_corners = |i: usize| corner_starts[i]..corner_starts[i + 1];
    let most_corners = (0..count).map(|i| of_corners(i).len()).max().unwrap_or(0);
    let columns: Vec<Vec<[f64; PER_FRAME]>> = parallel_map(frames, threads, |k| {
        let points = &sample.positions[k];
        // Centred on its own box, scaled like the rest pose (a frame's own scale would read
        // a stretched pose as a deformation).
        let (qc, _) = frame_box(points, used.as_deref());
        // The piece's corners' positions, gathered once per corner (the triangles then read
        // them from here, not from all over the frame).
        let mut local = vec![DVec3::ZERO; most_corners];
        (0..count)
            .map(|i| {
                let mut out = [0.0; PER_FRAME];
                for (c, slot) in corners[of_corners(i)].iter().zip(&mut local) {
                    let q = point(points, c.v, qc, rs);
                    *slot = q;
                    out[0] += c.b * q.x;
                    out[1] += c.b * q.y;
                    out[2] += c.b * q.z;
                    out[3] += c.c * q.length_squared();
                    for j in 0..3 {
                        for r in 0..3 {
                            out[4 + 3 * j + r] += c.a[r] * q[j];
                        }
                    }
                }
                for (&(_, _, w), t) in tris[of_piece(i)].iter().zip(&local_tris[of_piece(i)]) {
                    let sq = local[t[0] as usize] + local[t[1] as usize] + local[t[2] as usize];
                    out[3] += w / 12.0 * sq.length_squared();
                }
                out
            })
            .collect()
    });
    let mut data = Vec::with_capacity(count * (STATIC + frames * PER_FRAME));
    for (i, row) in statics.iter().enumerate() {
        data.extend_from_slice(row);
        for col in &columns {
            data.extend_from_slice(&col[i]);
        }
    }
    PieceSums {
        count,
        frames,
        data,
    }
}

pub(crate) fn tri_area(p: [DVec3; 3]) -> f64 {
    0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
}

/// A vertex of a piece with the frame-independent factors of its share of the piece's moments.
/// A uniform triangle of weight w moving from p to q has ∫q = w/3 Σ q_c,
/// ∫|q|² = w/12 (Σ |q_c|² + |Σ q_c|²) and ∫p qᵀ = w/12 Σ_c (p_c + Σ p) q_cᵀ, so every term but
/// |Σ q_c|² is a frame-independent factor times one corner's position, and the corners a piece's
/// triangles share are summed once instead of per triangle and frame.
#[derive(Clone, Copy)]
struct Corner {
    v: u32,
    /// Σ w/12 (p_c + Σ p) over the piece's triangles at this vertex.
    a: DVec3,
    /// Σ w/3.
    b: f64,
    /// Σ w/12.
    c: f64,
}

/// What the frames' moments need of each piece, found once.
struct PieceCorners {
    /// The frame-independent moments (weight, Σp, Σ|p|²).
    statics: Vec<[f64; STATIC]>,
    /// Every piece's corners, in the order its triangles first meet them.
    corners: Vec<Corner>,
    /// Piece i's corners are corners[corner_starts[i]..corner_starts[i + 1]].
    corner_starts: Vec<usize>,
    /// Every triangle's corners as indices among its piece's.
    local_tris: Vec<[u32; 3]>,
}

/// [`PieceCorners`] of `tris` (by piece; piece i's are tris[starts[i]..starts[i + 1]]), `rest` giving
/// a vertex's rest position. Pieces are split into contiguous runs, one per thread, and the
/// runs' results joined in order, so the result is the same on any thread count.
fn piece_corners(
    tris: &[(u32, [u32; 3], f64)],
    starts: &[usize],
    rest: &(impl Fn(u32) -> DVec3 + Sync),
    vertex_count: usize,
    threads: usize,
) -> PieceCorners {
    let count = starts.len() - 1;
    let runs = threads.clamp(1, count.max(1));
    // Run r holds the pieces whose triangles start in the r-th share of all triangles.
    let first_piece = |r: usize| {
        let from = tris.len() * r / runs;
        if r == 0 {
            0
        } else {
            starts[1..].partition_point(|&e| e <= from).min(count)
        }
    };
    let parts = parallel_map(runs, threads, |r| {
        let pieces = first_piece(r)..if r + 1 == runs {
            count
        } else {
            first_piece(r + 1)
        };
        let mut slot = vec![u32::MAX; vertex_count];
        let mut out = PieceCorners {
            statics: Vec::with_capacity(pieces.len()),
            corners: Vec::new(),
            corner_starts: Vec::with_capacity(pieces.len()),
            local_tris: Vec::new(),
        };
        for i in pieces {
            let first = out.corners.len();
            let mut row = [0.0; STATIC];
            for &(_, t, w) in &tris[starts[i]..starts[i + 1]] {
                let p = t.map(rest);
                let sp = p[0] + p[1] + p[2];
                row[0] += w;
                row[1] += w / 3.0 * sp.x;
                row[2] += w / 3.0 * sp.y;
                row[3] += w / 3.0 * sp.z;
                row[4] += w / 12.0
                    * (p.iter().map(|v| v.length_squared()).sum::<f64>() + sp.length_squared());
                let mut local = [0; 3];
                for ((&v, &pc), l) in t.iter().zip(&p).zip(&mut local) {
                    let s = &mut slot[v as usize];
                    if *s == u32::MAX {
                        *s = out.corners.len() as u32;
                        out.corners.push(Corner {
                            v,
                            a: DVec3::ZERO,
                            b: 0.0,
                            c: 0.0,
                        });
                    }
                    *l = *s - first as u32;
                    let c = &mut out.corners[*s as usize];
                    c.a += w / 12.0 * (pc + sp);
                    c.b += w / 3.0;
                    c.c += w / 12.0;
                }
                out.local_tris.push(local);
            }
            for c in &out.corners[first..] {
                slot[c.v as usize] = u32::MAX;
            }
            out.statics.push(row);
            // A run's own ends; the join below turns them into starts.
            out.corner_starts.push(out.corners.len());
        }
        out
    });
    let mut all = PieceCorners {
        statics: Vec::with_capacity(count),
        corners: Vec::new(),
        corner_starts: vec![0],
        local_tris: Vec::with_capacity(tris.len()),
    };
    for part in parts {
        let offset = all.corners.len();
        all.statics.extend(part.statics);
        all.corner_starts
            .extend(part.corner_starts.iter().map(|e| e + offset));
        all.corners.extend(part.corners);
        all.local_tris.extend(part.local_tris);
    }
    all
}

/// Rows from per-frame sums (`sums[piece][frame]`; the static moments from the first frame).
#[cfg(test)]
pub(crate) fn rows_from_sums(sums: &[Vec<crate::method::rigid::RigidSums>]) -> PieceSums {
    let frames = sums.first().map_or(0, |s| s.len());
    let mut data = Vec::with_capacity(sums.len() * (STATIC + frames * PER_FRAME));
    for piece in sums {
        let s = &piece[0];
        data.extend([s.weight, s.sum_p.x, s.sum_p.y, s.sum_p.z, s.sum_pp]);
        for s in piece {
            data.extend(s.sum_q.to_array());
            data.push(s.sum_qq);
            data.extend(s.sum_pq.to_cols_array());
        }
    }
    PieceSums {
        count: sums.len(),
        frames,
        data,
    }
}

/// `f(0..n)` on up to `threads` scoped threads, results in index order. A share whose thread
/// the system would not start is done on the calling thread: the same results, on fewer threads.
pub fn parallel_map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let f = &f;
    let share = move |t: usize| (t..n).step_by(threads).map(f).collect::<Vec<T>>();
    let share = &share;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| crate::threads::spawn_scoped(scope, move || share(t)).ok())
            .collect();
        let mut parts: Vec<std::vec::IntoIter<T>> = handles
            .into_iter()
            .enumerate()
            .map(|(t, h)| match h {
                Some(h) => h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
                None => share(t),
            })
            .map(Vec::into_iter)
            .collect();
        (0..n).filter_map(|i| parts[i % threads].next()).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_polygon_gives_the_same_triangles_from_any_corner_and_either_winding() {
        let positions = vec![0.0; 3 * 12];
        let polygon = [7u32, 3, 9, 11, 2];
        let mut faces: Vec<Vec<u32>> = Vec::new();
        for start in 0..polygon.len() {
            let rotated: Vec<u32> = (0..polygon.len())
                .map(|k| polygon[(start + k) % polygon.len()])
                .collect();
            let mut reversed = rotated.clone();
            reversed.reverse();
            faces.push(rotated);
            faces.push(reversed);
        }
        let mesh = Mesh::from_polygons(positions, &faces).unwrap();
        let first: Vec<[u32; 3]> = fan(&mesh, 0).collect();
        assert_eq!(first, vec![[2, 7, 3], [2, 3, 9], [2, 9, 11]]);
        for f in 1..faces.len() {
            assert_eq!(fan(&mesh, f).collect::<Vec<_>>(), first, "face {f}");
        }
        // A triangle keeps its corners as stored.
        let tri = Mesh::from_polygons(vec![0.0; 9], &[vec![2, 0, 1]]).unwrap();
        assert_eq!(fan(&tri, 0).collect::<Vec<_>>(), vec![[2, 0, 1]]);
    }
}
