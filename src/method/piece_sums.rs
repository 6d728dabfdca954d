//! Rigid-fit moments of pieces of the mesh over the sampled frames, from exact triangle
//! integrals (so they do not depend on how finely the surface is triangulated).
//!
//! Coordinates are made dimensionless first: rest positions centred on the rest bounding box and
//! divided by its diagonal, each frame centred on its own bounding box (a fit is translation
//! invariant) with the same scale; weights are rest areas over the total. A union's moments are
//! the sum of its parts', so a merge's residual needs no vertex data.

use crate::mesh::Mesh;
use crate::method::frame_sample::FrameSample;
use crate::method::rigid::residual_from_moments;
use glam::{DMat3, DVec3};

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
    let get = |i: usize| a[i] + b.map_or(0.0, |b| b[i]);
    let w = get(0);
    if w <= 0.0 {
        return 0.0;
    }
    let sp = DVec3::new(get(1), get(2), get(3));
    let spread_p = (get(4) - sp.length_squared() / w).max(0.0);
    let mut total = 0.0;
    for f in 0..frames {
        let o = STATIC + f * PER_FRAME;
        let sq = DVec3::new(get(o), get(o + 1), get(o + 2));
        let mean_q = sq / w;
        let spread_q = (get(o + 3) - sq.dot(mean_q)).max(0.0);
        let m = |k: usize| get(o + 4 + k);
        let spq = DMat3::from_cols_array(&[m(0), m(1), m(2), m(3), m(4), m(5), m(6), m(7), m(8)]);
        let cov = spq - DMat3::from_cols(sp * mean_q.x, sp * mean_q.y, sp * mean_q.z);
        total += residual_from_moments(spread_p, spread_q, &cov);
    }
    total
}

/// Centre and scale: (bounding-box centre, 1 / diagonal) of xyz-interleaved points.
pub(crate) fn frame_box(points: &[f32]) -> (DVec3, f64) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in points.chunks_exact(3) {
        let v = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let diag = (hi - lo).length();
    ((lo + hi) / 2.0, if diag > 0.0 { 1.0 / diag } else { 1.0 })
}

pub(crate) fn point(points: &[f32], v: u32, centre: DVec3, scale: f64) -> DVec3 {
    let i = 3 * v as usize;
    (DVec3::new(points[i] as f64, points[i + 1] as f64, points[i + 2] as f64) - centre) * scale
}

/// The triangles of every face (a fan from its first corner), as corner vertex triples.
pub(crate) fn fan(mesh: &Mesh, f: usize) -> impl Iterator<Item = [u32; 3]> + '_ {
    let c = mesh.face(f);
    (1..c.len().saturating_sub(1)).map(move |i| [c[0], c[i], c[i + 1]])
}

/// Every triangle of the mesh (polygons as fans) with its piece and its share of the rest area.
fn weighted_triangles(mesh: &Mesh, piece_of_face: &[u32]) -> Vec<(u32, [u32; 3], f64)> {
    let (c, s) = frame_box(&mesh.positions);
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
    for (f, _, w) in weighted_triangles(mesh, &faces) {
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
    let (rc, rs) = frame_box(&mesh.positions);
    let rest = |v: u32| point(&mesh.positions, v, rc, rs);
    let tris = weighted_triangles(mesh, piece_of_face);
    let mut sums = PieceSums {
        count,
        frames,
        data: vec![0.0; count * (STATIC + frames * PER_FRAME)],
    };
    let n = sums.row_len();
    for &(piece, t, w) in &tris {
        let row = &mut sums.data[piece as usize * n..][..STATIC];
        let p = t.map(rest);
        let sp = p[0] + p[1] + p[2];
        row[0] += w;
        row[1] += w / 3.0 * sp.x;
        row[2] += w / 3.0 * sp.y;
        row[3] += w / 3.0 * sp.z;
        row[4] +=
            w / 12.0 * (p.iter().map(|v| v.length_squared()).sum::<f64>() + sp.length_squared());
    }
    // Per-frame columns, computed frame by frame into separate buffers, then interleaved.
    let rest_corners: Vec<[DVec3; 3]> = tris.iter().map(|t| t.1.map(rest)).collect();
    let columns: Vec<Vec<f64>> = parallel_map(frames, threads, |k| {
        let points = &sample.positions[k];
        // Centred on its own box, scaled like the rest pose (a frame's own scale would read
        // a stretched pose as a deformation).
        let (qc, _) = frame_box(points);
        let q: Vec<DVec3> = (0..points.len() as u32 / 3)
            .map(|v| point(points, v, qc, rs))
            .collect();
        let mut col = vec![0.0; count * PER_FRAME];
        for (&(piece, t, w), p) in tris.iter().zip(&rest_corners) {
            let out = &mut col[piece as usize * PER_FRAME..][..PER_FRAME];
            add_frame_moments(out, w, *p, t.map(|v| q[v as usize]));
        }
        col
    });
    for (k, col) in columns.iter().enumerate() {
        for i in 0..count {
            sums.data[i * n + STATIC + k * PER_FRAME..][..PER_FRAME]
                .copy_from_slice(&col[i * PER_FRAME..(i + 1) * PER_FRAME]);
        }
    }
    sums
}

pub(crate) fn tri_area(p: [DVec3; 3]) -> f64 {
    0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
}

/// The exact integrals of a uniform triangle of weight `w` moving from `p` to `q`.
fn add_frame_moments(out: &mut [f64], w: f64, p: [DVec3; 3], q: [DVec3; 3]) {
    let sp = p[0] + p[1] + p[2];
    let sq = q[0] + q[1] + q[2];
    let k = w / 12.0;
    out[0] += w / 3.0 * sq.x;
    out[1] += w / 3.0 * sq.y;
    out[2] += w / 3.0 * sq.z;
    out[3] += k * (q.iter().map(|v| v.length_squared()).sum::<f64>() + sq.length_squared());
    for j in 0..3 {
        for i in 0..3 {
            let mut s = sp[i] * sq[j];
            for c in 0..3 {
                s += p[c][i] * q[c][j];
            }
            out[4 + 3 * j + i] += k * s;
        }
    }
}

/// `f(0..n)` on up to `threads` scoped threads, results in index order.
pub fn parallel_map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| scope.spawn(move || (t..n).step_by(threads).map(f).collect::<Vec<T>>()))
            .collect();
        let mut parts: Vec<std::vec::IntoIter<T>> = handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|e| std::panic::resume_unwind(e))
                    .into_iter()
            })
            .collect();
        (0..n).filter_map(|i| parts[i % threads].next()).collect()
    })
}
