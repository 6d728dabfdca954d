//! The per-arc running min/max of the signed dihedral angle: the only state kept across frames.
//!
//! Finding which angle is the extreme does not need the angle itself: any function that grows
//! with it will do. Per arc and frame the kernel forms (x, y) = (cos θ, sin θ) up to one positive
//! factor and keeps the extremes of the "diamond angle" of (x, y), a branch-free, scale-free,
//! monotone stand-in for atan2. The two extremes are turned into radians once, at the end.

use crate::mesh::Mesh;
use crate::method::float_scale::{self, scaled};
use crate::method::kernel::TriArcs;
use crate::method::topology::DualGraph;
use glam::Vec3;

/// What the hot loop reads for each arc: on all-triangle meshes the four corners (see
/// [`crate::method::kernel`]), else faces, directed edge and orientation packed in 16 bytes.
#[derive(Debug, Clone)]
pub struct ArcTable {
    /// [face0, face1 | flip << 31, edge from, edge to]
    records: Vec<[u32; 4]>,
    face_starts: Vec<u32>,
    face_vertices: Vec<u32>,
    all_triangles: bool,
    vertex_count: usize,
    arc_count: usize,
    /// The faster path for all-triangle meshes (then `records` stays empty).
    tri: Option<TriArcs>,
    /// Welded vertex pairs (indices × 3) that must stay within `tolerance2` (squared) in every
    /// frame; see [`crate::method::weld`].
    pairs: Vec<[u32; 2]>,
    tolerance2: f32,
    /// Frames are multiplied by this power of two before they are folded
    /// ([`float_scale::frame_scale`]).
    frame_scale: f32,
}

impl ArcTable {
    pub fn new(mesh: &Mesh, graph: &DualGraph) -> ArcTable {
        let tri = TriArcs::new(
            &mesh.face_vertices,
            &mesh.face_starts,
            mesh.vertex_count(),
            graph,
        );
        let records = if tri.is_some() {
            Vec::new()
        } else {
            records(graph)
        };
        let all_triangles = mesh.face_starts.windows(2).all(|w| w[1] - w[0] == 3);
        let frame_scale = float_scale::frame_scale(&mesh.positions, &mesh.face_vertices);
        ArcTable {
            records,
            face_starts: mesh.face_starts.clone(),
            face_vertices: mesh.face_vertices.clone(),
            all_triangles,
            vertex_count: mesh.vertex_count(),
            arc_count: graph.arcs.len(),
            tri,
            pairs: graph
                .seams
                .pairs
                .iter()
                .map(|&[a, b]| [3 * a, 3 * b])
                .collect(),
            tolerance2: {
                let t = graph.seams.tolerance * frame_scale;
                t * t
            },
            frame_scale,
        }
    }

    /// Welded pairs checked every frame.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// The same table without the triangle fast path: the general per-face path (for tests).
    pub fn without_triangle_path(mesh: &Mesh, graph: &DualGraph) -> ArcTable {
        let mut table = ArcTable::new(mesh, graph);
        if table.tri.take().is_some() {
            table.records = records(graph);
        }
        table
    }

    /// The triangle fast path, if this mesh has one.
    pub fn triangle_path_mut(&mut self) -> Option<&mut TriArcs> {
        self.tri.as_mut()
    }

    pub fn arc_count(&self) -> usize {
        self.arc_count
    }

    pub fn face_count(&self) -> usize {
        self.face_starts.len() - 1
    }

    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// The power of two frames are scaled by before the angles are measured (1 for most meshes).
    pub fn frame_scale(&self) -> f32 {
        self.frame_scale
    }
}

fn records(graph: &DualGraph) -> Vec<[u32; 4]> {
    let record = |a: &crate::method::topology::DualArc| {
        [
            a.faces[0],
            a.faces[1] | ((a.flip as u32) << 31),
            a.edge[0],
            a.edge[1],
        ]
    };
    graph.arcs.iter().map(record).collect()
}

/// Running extremes of the diamond angle per arc, plus faces seen with zero area.
#[derive(Debug, Clone, PartialEq)]
pub struct Accumulator {
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    /// Faces that had zero area in at least one frame.
    pub degenerate: Vec<bool>,
    pub frames: u64,
    /// Per welded pair of the table: the copies were farther apart than the tolerance in some
    /// frame (a real cut: arcs relying on them are dropped).
    pub apart: Vec<bool>,
    normals: Vec<Vec3>,
}

impl Accumulator {
    pub fn new(table: &ArcTable) -> Accumulator {
        Accumulator {
            min: vec![f32::INFINITY; table.arc_count()],
            max: vec![f32::NEG_INFINITY; table.arc_count()],
            degenerate: vec![false; table.face_count()],
            frames: 0,
            apart: vec![false; table.pair_count()],
            // Scratch for the per-face path only.
            normals: match table.tri {
                Some(_) => Vec::new(),
                None => vec![Vec3::ZERO; table.face_count()],
            },
        }
    }

    /// Folds several frames at once: on the triangle path each arc's extremes are loaded and
    /// stored once per batch. The same result as adding the frames one by one, in any order.
    pub fn add_frames(&mut self, table: &ArcTable, frames: &[&[f32]]) {
        if table.frame_scale != 1.0 {
            let scaled: Vec<Vec<f32>> = frames
                .iter()
                .map(|f| scaled(f, table.frame_scale))
                .collect();
            let refs: Vec<&[f32]> = scaled.iter().map(Vec::as_slice).collect();
            return self.add_scaled_frames(table, &refs);
        }
        self.add_scaled_frames(table, frames)
    }

    /// [`Accumulator::add_frames`] of frames already multiplied by the table's frame scale.
    fn add_scaled_frames(&mut self, table: &ArcTable, frames: &[&[f32]]) {
        let Some(tri) = &table.tri else {
            return frames.iter().for_each(|f| self.add_scaled_frame(table, f));
        };
        for f in frames {
            assert_eq!(
                f.len(),
                3 * table.vertex_count,
                "frame size must match the mesh"
            );
        }
        // Copies identical to the bit in every frame of the batch give seam arcs exactly what
        // the kernel computed from the first face's copies: nothing to redo (the usual case).
        let mut exact = true;
        for f in frames {
            exact &= self.check_pairs(table, f);
        }
        tri.update(
            frames,
            &mut self.min,
            &mut self.max,
            &mut self.degenerate,
            !exact,
        );
        self.frames += frames.len() as u64;
    }

    /// Marks the welded pairs farther apart than the tolerance in this frame; true when every
    /// pair's copies are bitwise identical.
    fn check_pairs(&mut self, table: &ArcTable, points: &[f32]) -> bool {
        // Branch-free: the bit differences of all pairs OR-ed together.
        let mut differ = 0u32;
        for (apart, &[a, b]) in self.apart.iter_mut().zip(&table.pairs) {
            let (a, b) = (a as usize, b as usize);
            let (p, q) = (&points[a..a + 3], &points[b..b + 3]);
            let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            *apart |= d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > table.tolerance2;
            differ |= (p[0].to_bits() ^ q[0].to_bits())
                | (p[1].to_bits() ^ q[1].to_bits())
                | (p[2].to_bits() ^ q[2].to_bits());
        }
        differ == 0
    }

    /// Folds one frame (xyz interleaved, one triple per vertex) into the extremes.
    pub fn add_frame(&mut self, table: &ArcTable, points: &[f32]) {
        if table.frame_scale != 1.0 {
            return self.add_scaled_frame(table, &scaled(points, table.frame_scale));
        }
        self.add_scaled_frame(table, points)
    }

    /// [`Accumulator::add_frame`] of a frame already multiplied by the table's frame scale.
    fn add_scaled_frame(&mut self, table: &ArcTable, points: &[f32]) {
        assert_eq!(
            points.len(),
            3 * table.vertex_count,
            "frame size must match the mesh"
        );
        if table.tri.is_some() {
            return self.add_scaled_frames(table, &[points]);
        }
        let p = |v: u32| -> Vec3 {
            let i = 3 * v as usize;
            Vec3::new(points[i], points[i + 1], points[i + 2])
        };
        face_normals(table, &p, &mut self.normals, &mut self.degenerate);
        let normals = &self.normals;
        for ((rec, lo), hi) in table
            .records
            .iter()
            .zip(self.min.iter_mut())
            .zip(self.max.iter_mut())
        {
            let n0 = normals[rec[0] as usize];
            let flip = f32::from_bits(0x3f80_0000 | (rec[1] & 0x8000_0000));
            let n1 = normals[(rec[1] & 0x7fff_ffff) as usize] * flip;
            let e = p(rec[3]) - p(rec[2]);
            // + 0.0 makes −0 into +0: min/max then never choose between zeros of either sign.
            let q = diamond_angle(n0.dot(n1) * e.length(), n0.cross(n1).dot(e)) + 0.0;
            // A zero normal gives q = NaN, which min/max pass over: the frame is not counted.
            *lo = lo.min(q);
            *hi = hi.max(q);
        }
        let _ = self.check_pairs(table, points);
        self.frames += 1;
    }

    /// Folds another accumulator over the same arcs into this one (exact, order-free).
    pub fn merge(&mut self, other: &Accumulator) {
        for (a, b) in self.min.iter_mut().zip(&other.min) {
            *a = a.min(*b);
        }
        for (a, b) in self.max.iter_mut().zip(&other.max) {
            *a = a.max(*b);
        }
        for (a, b) in self.degenerate.iter_mut().zip(&other.degenerate) {
            *a |= *b;
        }
        for (a, b) in self.apart.iter_mut().zip(&other.apart) {
            *a |= *b;
        }
        self.frames += other.frames;
    }

    /// Arc weights in radians: max − min of the signed dihedral angle; 0 for an arc never
    /// measured; weights below `noise_floor` are float noise on a rigid part and become 0.
    pub fn weights(&self, noise_floor: f32) -> Vec<f32> {
        weights_from_extremes(&self.min, &self.max, noise_floor)
    }

    pub fn degenerate_faces(&self) -> usize {
        self.degenerate.iter().filter(|d| **d).count()
    }
}

/// Weights from stored diamond-angle extremes (also used when reducing farm partials).
pub fn weights_from_extremes(min: &[f32], max: &[f32], noise_floor: f32) -> Vec<f32> {
    min.iter()
        .zip(max)
        .map(|(&lo, &hi)| {
            if lo > hi {
                return 0.0; // never measured
            }
            let w = (diamond_to_radians(hi) - diamond_to_radians(lo)) as f32;
            if w < noise_floor {
                0.0
            } else {
                w
            }
        })
        .collect()
}

fn face_normals(
    table: &ArcTable,
    p: &impl Fn(u32) -> Vec3,
    normals: &mut [Vec3],
    degenerate: &mut [bool],
) {
    if table.all_triangles {
        for ((n, d), tri) in normals
            .iter_mut()
            .zip(degenerate.iter_mut())
            .zip(table.face_vertices.chunks_exact(3))
        {
            let a = p(tri[0]);
            *n = (p(tri[1]) - a).cross(p(tri[2]) - a);
            *d |= *n == Vec3::ZERO;
        }
    } else {
        for (f, (n, d)) in normals.iter_mut().zip(degenerate.iter_mut()).enumerate() {
            let face = &table.face_vertices
                [table.face_starts[f] as usize..table.face_starts[f + 1] as usize];
            *n = newell_normal(face.iter().map(|&v| p(v)));
            *d |= *n == Vec3::ZERO;
        }
    }
}

/// Newell's normal of a polygon (twice its vector area), taken relative to its first corner so
/// that meshes far from the origin keep their precision.
pub fn newell_normal(mut corners: impl Iterator<Item = Vec3>) -> Vec3 {
    let Some(origin) = corners.next() else {
        return Vec3::ZERO;
    };
    let Some(mut prev) = corners.next().map(|c| c - origin) else {
        return Vec3::ZERO;
    };
    let mut n = Vec3::ZERO;
    for c in corners {
        let c = c - origin;
        n += prev.cross(c);
        prev = c;
    }
    n
}

/// Monotone in atan2(y, x) over (−π, π], independent of the scale of (x, y); in [−2, 2].
#[inline(always)]
pub fn diamond_angle(x: f32, y: f32) -> f32 {
    let r = y / (x.abs() + y.abs());
    let back = 2.0f32.copysign(y) - r;
    if x < 0.0 {
        back
    } else {
        r
    }
}

/// Inverse of [`diamond_angle`]: the angle in radians.
pub fn diamond_to_radians(q: f32) -> f64 {
    let q = q as f64;
    let (x, y) = if q.abs() <= 1.0 {
        (1.0 - q.abs(), q)
    } else {
        let r = 2.0f64.copysign(q) - q;
        (-(1.0 - r.abs()), r)
    };
    y.atan2(x)
}

/// The signed dihedral angle of two face normals about a directed edge (reference formula).
pub fn dihedral_angle(n0: Vec3, n1: Vec3, edge: Vec3) -> f64 {
    let (n0, n1, e) = (n0.as_dvec3(), n1.as_dvec3(), edge.as_dvec3().normalize());
    n0.cross(n1).dot(e).atan2(n0.dot(n1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diamond_angle_round_trips_and_is_monotone() {
        let mut last = f64::NEG_INFINITY;
        for i in 0..=2000 {
            let t = -std::f64::consts::PI
                + 1e-6
                + i as f64 * (2.0 * std::f64::consts::PI - 2e-6) / 2000.0;
            let (x, y) = (t.cos() as f32 * 3.7, t.sin() as f32 * 3.7);
            let q = diamond_angle(x, y);
            let back = diamond_to_radians(q);
            assert!((back - t).abs() < 1e-5, "{t} -> {q} -> {back}");
            assert!(back > last);
            last = back;
        }
    }

    #[test]
    fn zero_vectors_give_nan_which_min_max_ignore() {
        let q = diamond_angle(0.0, 0.0);
        assert!(q.is_nan());
        assert_eq!(1.0f32.min(q), 1.0);
    }

    #[test]
    fn newell_matches_cross_product_on_a_triangle() {
        let (a, b, c) = (
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(2.0, 2.5, 3.0),
            Vec3::new(1.0, 4.0, 5.0),
        );
        let n = newell_normal([a, b, c].into_iter());
        assert!((n - (b - a).cross(c - a)).length() < 1e-5);
    }
}
