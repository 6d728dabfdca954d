//! Pieces of a mesh that share no edge: eyes in their sockets, spikes along a tail, buttons on
//! a coat, a cracked export's triangles. The dual graph cannot join them, so each would be a
//! part of its own; the rigidity method links each to the pieces that lie near it, and the
//! merge decides by motion, as for any other pair of neighbours.

use crate::mesh::Mesh;
use crate::method::float_scale::{frame_scale, measured_vertices, scaled};
use crate::method::topology::DualGraph;
use crate::method::unionfind::UnionFind;
use std::collections::HashMap;

/// A query reads at most this many corners, or faces besides the large ones (a pile of copies
/// in one spot), so the time stays linear in the corners.
const SCAN_LIMIT: usize = 4096;

/// The corner grid's cells per `near`, along each axis.
const FINE_CELLS: f32 = 32.0;

/// Pieces this close (a share of the rest pose's bounding-box diagonal) are neighbours: they
/// touch or sit in one another (an eye in its socket), at any resolution.
pub const NEAR_SHARE: f32 = 1.0 / 128.0;

/// Face pairs that link the dual graph's components: every vertex of a component to the nearest
/// face of each other component (up to [`PIECES_PER_CORNER`]) within [`NEAR_SHARE`] of the rest
/// pose's diagonal, or within eight times its nearest crack partner when it has one, as (a face
/// at the vertex, that face), shortest first and once each. Empty on a connected mesh.
/// Deterministic (one thread).
pub fn bridge_arcs(mesh: &Mesh, graph: &DualGraph) -> Vec<[u32; 2]> {
    if graph.components <= 1 {
        return Vec::new();
    }
    let scale = frame_scale(&mesh.positions, &mesh.face_vertices);
    if scale != 1.0 {
        // Distances are compared squared in f32: on an exactly scaled copy.
        let copy = Mesh {
            positions: scaled(&mesh.positions, scale),
            ..mesh.clone()
        };
        return bridges_of(&copy, graph);
    }
    bridges_of(mesh, graph)
}

/// [`bridge_arcs`] of a mesh of usual size.
fn bridges_of(mesh: &Mesh, graph: &DualGraph) -> Vec<[u32; 2]> {
    let faces = mesh.face_count();
    let mut uf = UnionFind::new(faces);
    for a in &graph.arcs {
        uf.union(a.faces[0], a.faces[1]);
    }
    let component = uf.labels();
    // (vertex, component) once each, with the lowest face of that component at the vertex.
    let mut corners: Vec<(u32, u32, u32)> = (0..faces)
        .flat_map(|f| {
            let c = component[f];
            mesh.face(f).iter().map(move |&v| (v, c, f as u32))
        })
        .collect();
    corners.sort_unstable();
    corners.dedup_by_key(|&mut (v, c, _)| (v, c));
    let point = |v: u32| vertex(mesh, v).to_array();
    // The box without pieces parked far away: they would stretch `near` over the whole
    // character, and every corner would link to eight others.
    let (measured, _) = measured_vertices(&mesh.positions, &mesh.face_vertices);
    let (lo, hi) = corners
        .iter()
        .filter(|c| measured.binary_search(&c.0).is_ok())
        .fold(
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
            |(mut lo, mut hi), &(v, _, _)| {
                let p = point(v);
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
                (lo, hi)
            },
        );
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt();
    let near = diagonal * NEAR_SHARE;
    if !(near > 0.0 && near.is_finite()) {
        return Vec::new();
    }
    let position = |i: u32| point(corners[i as usize].0);
    let component_of = |i: u32| corners[i as usize].1;
    // A grid of corners finds a crack's partners at once (copies within 1/32 of `near`); a grid
    // of faces the rest, since a plate on a large face is near that face but far from its
    // corners.
    let fine = near / FINE_CELLS;
    let touching = Grid::new(lo, fine, corners.len(), position);
    let budget = ENTRIES_PER_FACE * faces as f64 + BASE_ENTRIES;
    let surfaces = FaceGrid::new(mesh, &component, lo, near / FACE_CELLS, budget);
    let tight = (fine / 4.0).powi(2);
    // Every corner's nearest face in each of the (at most PIECES_PER_CORNER) other components
    // this near, so the merge sees every pair of parts that meet (a cracked export's faces
    // around a vertex, a seam between two meshes, a sleeve over an arm): (squared distance,
    // the corner's face and that face, in order). A few per corner, so memory stays linear.
    let mut links: Vec<(u32, [u32; 2])> = (0..corners.len() as u32)
        .flat_map(|i| {
            let c = component_of(i);
            let mut found = touching.within(i, position, |j| component_of(j) != c);
            for hit in &mut found {
                hit.1 = corners[hit.1 as usize].2;
            }
            // Copies well inside the fine radius are a crack's, and every piece meeting at the
            // vertex is as close. Otherwise (a copy near the radius, or none) faces of larger
            // neighbours may lie further: look out to eight times the nearest copy, or to
            // `near` without one.
            if found.is_empty() || found.iter().any(|&(d, _)| f32::from_bits(d) > tight) {
                let radius = found
                    .iter()
                    .map(|&(d, _)| 8.0 * f32::from_bits(d).sqrt())
                    .fold(near, f32::min)
                    .max(fine);
                found.extend(surfaces.within(mesh, &component, position(i), c, radius));
            }
            let own = corners[i as usize].2;
            closest_per_piece(found, |f| component[f as usize])
                .into_iter()
                .map(move |(d, f)| (d, [own.min(f), own.max(f)]))
        })
        .collect();
    links.sort_unstable();
    let mut seen = std::collections::HashSet::new();
    links
        .into_iter()
        .filter_map(|(_, faces)| seen.insert(faces).then_some(faces))
        .collect()
}

/// Links kept per corner: its nearest face in each of this many other pieces, nearest first.
const PIECES_PER_CORNER: usize = 8;

/// Of `hits` (squared distance bits, face), the nearest of each piece, at most
/// [`PIECES_PER_CORNER`] pieces, nearest first (ties by face).
fn closest_per_piece(mut hits: Vec<(u32, u32)>, piece: impl Fn(u32) -> u32) -> Vec<(u32, u32)> {
    hits.sort_unstable();
    let mut kept: Vec<(u32, u32)> = Vec::new();
    for (d, f) in hits {
        if kept.len() == PIECES_PER_CORNER {
            break;
        }
        if kept.iter().all(|&(_, g)| piece(g) != piece(f)) {
            kept.push((d, f));
        }
    }
    kept
}

/// Corners bucketed by cubic cell.
struct Grid {
    lo: [f32; 3],
    cell: f32,
    buckets: HashMap<(i64, i64, i64), Vec<u32>>,
}

impl Grid {
    fn new(lo: [f32; 3], cell: f32, count: usize, position: impl Fn(u32) -> [f32; 3]) -> Grid {
        let mut grid = Grid {
            lo,
            cell,
            buckets: HashMap::new(),
        };
        for i in 0..count as u32 {
            let key = grid.key(position(i));
            grid.buckets.entry(key).or_default().push(i);
        }
        grid
    }

    fn key(&self, p: [f32; 3]) -> (i64, i64, i64) {
        let c = |k: usize| ((p[k] - self.lo[k]) / self.cell).floor() as i64;
        (c(0), c(1), c(2))
    }

    /// The corners that `accept` within one cell of corner `i` (the 27 cells around cover that
    /// radius): (squared distance bits, corner).
    fn within(
        &self,
        i: u32,
        position: impl Fn(u32) -> [f32; 3],
        accept: impl Fn(u32) -> bool,
    ) -> Vec<(u32, u32)> {
        let p = position(i);
        let (x, y, z) = self.key(p);
        let mut hits = Vec::new();
        let mut left = SCAN_LIMIT;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(bucket) = self.buckets.get(&(x + dx, y + dy, z + dz)) else {
                        continue;
                    };
                    let bucket = &bucket[..bucket.len().min(left)];
                    left -= bucket.len();
                    for &j in bucket {
                        if !accept(j) {
                            continue;
                        }
                        let q = position(j);
                        let dist = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>();
                        if dist <= self.cell * self.cell {
                            hits.push((dist.to_bits(), j));
                        }
                    }
                }
            }
        }
        hits
    }
}

/// The face grid's cells per `near`, along each axis: a query out to `near` reads 7³ cells.
const FACE_CELLS: f32 = 2.0;

/// The grid holds at most this many face entries per face on average (and [`BASE_ENTRIES`]
/// more), and every query checks at most [`LARGE_FACES`] faces besides, so a file of huge
/// overlapping triangles costs bounded memory and time: the faces past both (largest first)
/// are found only through their corners.
const ENTRIES_PER_FACE: f64 = 64.0;
const BASE_ENTRIES: f64 = (1 << 22) as f64;
const LARGE_FACES: usize = 256;

/// Faces bucketed by the cells their surface passes through (a long oblique face covers few
/// cells of its bounding box).
struct FaceGrid {
    lo: [f32; 3],
    cell: f32,
    buckets: HashMap<(i64, i64, i64), Vec<u32>>,
    large: Vec<u32>,
    /// Per region of [`REGION_CELLS`]³ cells, the one component its listed faces belong to,
    /// or [`MIXED`]: a query inside one connected body reads a few regions, not 7³ buckets.
    regions: HashMap<(i64, i64, i64), u32>,
    /// The one component of the large faces, [`MIXED`], or None without any.
    large_component: Option<u32>,
}

/// Cells per region of [`FaceGrid::regions`] along each axis.
const REGION_CELLS: i64 = 4;
/// A region whose faces belong to more than one component.
const MIXED: u32 = u32::MAX;

impl FaceGrid {
    /// At most `budget` entries (see [`ENTRIES_PER_FACE`]).
    fn new(mesh: &Mesh, component: &[u32], lo: [f32; 3], cell: f32, budget: f64) -> FaceGrid {
        let mut grid = FaceGrid {
            lo,
            cell,
            buckets: HashMap::new(),
            large: Vec::new(),
            regions: HashMap::new(),
            large_component: None,
        };
        let faces = mesh.face_count();
        let mut by_samples: Vec<(u64, u32)> = (0..faces)
            .map(|f| (grid.sample_count(mesh, f).to_bits(), f as u32))
            .collect();
        // Non-negative floats order as their bits do.
        by_samples.sort_unstable();
        let mut budget = budget;
        let mut cells = Vec::new();
        for (samples, f) in by_samples {
            let samples = f64::from_bits(samples);
            if samples > budget {
                if grid.large.len() < LARGE_FACES {
                    grid.large.push(f);
                }
                continue;
            }
            budget -= samples;
            cells.clear();
            grid.surface_cells(mesh, f as usize, &mut cells);
            cells.sort_unstable();
            cells.dedup();
            for &key in &cells {
                grid.buckets.entry(key).or_default().push(f);
                let region = (
                    key.0.div_euclid(REGION_CELLS),
                    key.1.div_euclid(REGION_CELLS),
                    key.2.div_euclid(REGION_CELLS),
                );
                let c = component[f as usize];
                let entry = grid.regions.entry(region).or_insert(c);
                if *entry != c {
                    *entry = MIXED;
                }
            }
        }
        grid.large_component = grid
            .large
            .iter()
            .map(|&f| component[f as usize])
            .reduce(|a, b| if a == b { a } else { MIXED });
        grid
    }

    /// Whether every face the cells `lo..=hi` list, and every large face, is of component
    /// `own` (then a query there finds nothing). False when the range spans many regions.
    fn only(&self, own: u32, lo: [i64; 3], hi: [i64; 3]) -> bool {
        let (rlo, rhi) = (
            lo.map(|c| c.div_euclid(REGION_CELLS)),
            hi.map(|c| c.div_euclid(REGION_CELLS)),
        );
        if (0..3).any(|k| rhi[k].saturating_sub(rlo[k]) > 3) {
            return false;
        }
        if self.large_component.is_some_and(|c| c != own) {
            return false;
        }
        (rlo[0]..=rhi[0]).all(|x| {
            (rlo[1]..=rhi[1]).all(|y| {
                (rlo[2]..=rhi[2]).all(|z| self.regions.get(&(x, y, z)).is_none_or(|&c| c == own))
            })
        })
    }

    /// Points [`FaceGrid::surface_cells`] samples on face `f`: a lattice per fan triangle with
    /// steps of at most half a cell.
    fn sample_count(&self, mesh: &Mesh, f: usize) -> f64 {
        fan(mesh, f)
            .map(|[a, b, c]| {
                let n = self.steps(a, b, c) as f64;
                (n + 1.0) * (n + 2.0) / 2.0
            })
            .sum()
    }

    fn steps(&self, a: glam::Vec3, b: glam::Vec3, c: glam::Vec3) -> u32 {
        let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
        let n = (longest / (0.5 * self.cell)).ceil();
        // `sample_count` bounds it before any lattice is walked.
        if n.is_finite() {
            (n as u32).max(1)
        } else {
            1
        }
    }

    /// The cells of a lattice on each fan triangle of face `f`, half a cell apart at most, so
    /// every point of the face lies within one cell of a listed one.
    fn surface_cells(&self, mesh: &Mesh, f: usize, out: &mut Vec<(i64, i64, i64)>) {
        for [a, b, c] in fan(mesh, f) {
            let n = self.steps(a, b, c);
            let (ab, ac) = ((b - a) / n as f32, (c - a) / n as f32);
            for i in 0..=n {
                for j in 0..=n - i {
                    let [x, y, z] = self.key((a + ab * i as f32 + ac * j as f32).to_array());
                    out.push((x, y, z));
                }
            }
        }
    }

    fn key(&self, p: [f32; 3]) -> [i64; 3] {
        std::array::from_fn(|k| ((p[k] - self.lo[k]) / self.cell).floor() as i64)
    }

    /// The faces of components other than `own` within `radius` of `p`: (squared distance
    /// bits, face), once each.
    fn within(
        &self,
        mesh: &Mesh,
        component: &[u32],
        p: [f32; 3],
        own: u32,
        radius: f32,
    ) -> Vec<(u32, u32)> {
        // A face's nearest point lies within one cell of a cell it is listed in.
        let lo = self
            .key(std::array::from_fn(|k| p[k] - radius))
            .map(|c| c.saturating_sub(1));
        let hi = self
            .key(std::array::from_fn(|k| p[k] + radius))
            .map(|c| c.saturating_add(1));
        if self.only(own, lo, hi) {
            return Vec::new();
        }
        let p = glam::Vec3::from_array(p);
        let mut candidates: Vec<u32> = Vec::new();
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    if let Some(bucket) = self.buckets.get(&(x, y, z)) {
                        let room = SCAN_LIMIT.saturating_sub(candidates.len());
                        candidates.extend(&bucket[..bucket.len().min(room)]);
                    }
                }
            }
        }
        candidates.extend(&self.large);
        // A face spanning several cells sits in several buckets.
        candidates.sort_unstable();
        candidates.dedup();
        candidates
            .into_iter()
            .filter(|&f| component[f as usize] != own)
            .filter_map(|f| {
                let dist = face_distance_squared(mesh, f as usize, p);
                (dist <= radius * radius).then_some((dist.to_bits(), f))
            })
            .collect()
    }
}

fn vertex(mesh: &Mesh, v: u32) -> glam::Vec3 {
    let i = 3 * v as usize;
    glam::Vec3::from_slice(&mesh.positions[i..i + 3])
}

/// Face `f` as the triangles the moments use ([`piece_sums::fan`](crate::method::piece_sums)),
/// by their corners' rest positions.
fn fan(mesh: &Mesh, f: usize) -> impl Iterator<Item = [glam::Vec3; 3]> + '_ {
    crate::method::piece_sums::fan(mesh, f).map(move |t| t.map(|v| vertex(mesh, v)))
}

/// Squared distance from `p` to face `f`.
fn face_distance_squared(mesh: &Mesh, f: usize, p: glam::Vec3) -> f32 {
    fan(mesh, f)
        .map(|[a, b, c]| p.distance_squared(closest_on_triangle(p, a, b, c)))
        .fold(f32::INFINITY, f32::min)
}

/// The point of triangle abc closest to p (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: glam::Vec3, a: glam::Vec3, b: glam::Vec3, c: glam::Vec3) -> glam::Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom.abs() <= f32::MIN_POSITIVE {
        return a; // degenerate triangle
    }
    let (v, w) = (vb / denom, vc / denom);
    a + ab * v + ac * w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::topology::dual_graph;

    /// A unit square of two triangles at height `z`, offset by `x`.
    fn square(positions: &mut Vec<f32>, polygons: &mut Vec<Vec<u32>>, x: f32, z: f32) {
        let base = (positions.len() / 3) as u32;
        for (a, b) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            positions.extend([x + a, b, z]);
        }
        polygons.push(vec![base, base + 1, base + 2]);
        polygons.push(vec![base, base + 2, base + 3]);
    }

    fn mesh(squares: &[(f32, f32)]) -> Mesh {
        let (mut positions, mut polygons) = (Vec::new(), Vec::new());
        for &(x, z) in squares {
            square(&mut positions, &mut polygons, x, z);
        }
        Mesh::from_polygons(positions, &polygons).expect("valid squares")
    }

    #[test]
    fn a_connected_mesh_has_no_bridges() {
        let m = mesh(&[(0.0, 0.0)]);
        assert!(bridge_arcs(&m, &dual_graph(&m)).is_empty());
    }

    #[test]
    fn touching_pieces_are_linked_into_one_tree_and_far_ones_are_not() {
        // Three squares side by side with hairline gaps, and one far above (100 units: beyond
        // 1/128 of the diagonal).
        let m = mesh(&[(0.0, 0.0), (1.0005, 0.0), (2.001, 0.0), (0.0, 100.0)]);
        let graph = dual_graph(&m);
        assert_eq!(graph.components, 4);
        let bridges = bridge_arcs(&m, &graph);
        assert!(!bridges.is_empty());
        let mut uf = UnionFind::new(m.face_count());
        for a in &graph.arcs {
            uf.union(a.faces[0], a.faces[1]);
        }
        for b in &bridges {
            uf.union(b[0], b[1]);
        }
        assert_eq!(uf.find(0), uf.find(2));
        assert_eq!(uf.find(0), uf.find(4));
        assert_ne!(uf.find(0), uf.find(6), "the far square stays apart");
    }

    #[test]
    fn a_query_inside_one_body_finds_what_every_face_would() {
        // A 12 × 12 sheet of squares (component 0, its faces joined) and a small square just
        // above one corner of it (component 1). From points across the sheet, at radii from a
        // cell to several, the grid's answer (which skips regions holding only the body) is
        // the faces of the other component within the radius, as a check of every face finds.
        let (mut positions, mut polygons) = (Vec::new(), Vec::new());
        for i in 0..12 {
            for j in 0..12 {
                let base = (positions.len() / 3) as u32;
                for (a, b) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                    positions.extend([i as f32 + a, j as f32 + b, 0.0]);
                }
                polygons.push(vec![base, base + 1, base + 2]);
                polygons.push(vec![base, base + 2, base + 3]);
            }
        }
        let piece = polygons.len() as u32;
        let base = (positions.len() / 3) as u32;
        for (a, b) in [(0.0, 0.0), (0.3, 0.0), (0.3, 0.3), (0.0, 0.3)] {
            positions.extend([10.5 + a, 10.5 + b, 0.2]);
        }
        polygons.push(vec![base, base + 1, base + 2]);
        polygons.push(vec![base, base + 2, base + 3]);
        let m = Mesh::from_polygons(positions, &polygons).expect("valid squares");
        let component: Vec<u32> = (0..m.face_count() as u32)
            .map(|f| u32::from(f >= piece))
            .collect();
        let grid = FaceGrid::new(&m, &component, [0.0; 3], 0.25, 1e9);
        let mut skipped = 0;
        for x in 0..24 {
            for y in 0..24 {
                let p = [x as f32 * 0.5 + 0.1, y as f32 * 0.5 + 0.1, 0.0];
                for radius in [0.25f32, 0.6, 1.5] {
                    let mut got: Vec<u32> = grid
                        .within(&m, &component, p, 0, radius)
                        .iter()
                        .map(|h| h.1)
                        .collect();
                    got.sort_unstable();
                    let want: Vec<u32> = (0..m.face_count())
                        .filter(|&f| component[f] != 0)
                        .filter(|&f| {
                            face_distance_squared(&m, f, glam::Vec3::from_array(p))
                                <= radius * radius
                        })
                        .map(|f| f as u32)
                        .collect();
                    assert_eq!(got, want, "at {p:?}, radius {radius}");
                    let lo = grid
                        .key(std::array::from_fn(|k| p[k] - radius))
                        .map(|c| c - 1);
                    let hi = grid
                        .key(std::array::from_fn(|k| p[k] + radius))
                        .map(|c| c + 1);
                    skipped += usize::from(grid.only(0, lo, hi));
                }
            }
        }
        assert!(
            skipped > 1000,
            "most queries skip the buckets ({skipped} of 1,728)"
        );
    }

    #[test]
    fn huge_overlapping_faces_keep_the_face_grid_bounded() {
        // 600 separate triangles, each across the whole box on a slant: about 17,000 lattice
        // cells each, far over a budget of 20,000.
        let (mut positions, mut polygons) = (Vec::new(), Vec::new());
        for i in 0..600u32 {
            let t = i as f32 / 600.0;
            positions.extend([0.0, t, 0.0, 1.0, 1.0 - t, 0.5, 0.5, 0.0, 1.0]);
            polygons.push(vec![3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let m = Mesh::from_polygons(positions, &polygons).expect("valid triangles");
        let component: Vec<u32> = (0..600).collect();
        let grid = FaceGrid::new(&m, &component, [0.0; 3], 3f32.sqrt() / 128.0, 20_000.0);
        let entries: usize = grid.buckets.values().map(Vec::len).sum();
        assert!((1..=20_000).contains(&entries), "{entries} entries");
        assert_eq!(grid.large.len(), LARGE_FACES);
    }
}
