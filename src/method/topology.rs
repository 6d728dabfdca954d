//! The dual graph: a node per face, an arc per pair of faces sharing an edge. Edges are shared
//! by welded vertex ([`crate::method::weld`]): copies of a vertex split along a seam count as one.

use crate::mesh::Mesh;
use crate::method::unionfind::UnionFind;
use crate::method::weld::Weld;

/// One arc of the dual graph: two faces and the edge they share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DualArc {
    pub faces: [u32; 2],
    /// The shared edge, directed as it runs in `faces[0]`, as `faces[0]`'s own (original)
    /// vertices; the dihedral angle is signed about it.
    pub edge: [u32; 2],
    /// The same two corners as `faces[1]`'s own vertices: equal to `edge` except across a seam.
    pub edge1: [u32; 2],
    /// The faces wind the edge the same way (inconsistent orientation): the second normal is
    /// negated so the angle stays near zero on flat regions instead of wrapping at ±π.
    pub flip: bool,
}

/// Up to this many faces on one edge, every pair of them is an arc (the paper's dual graph).
/// Beyond it the edge is no surface (stacked copies of a face, a collapsed part) and every pair
/// would be an allocation quadratic in an untrusted count: each face is joined to the next one
/// on the edge instead, which keeps them one component with one arc fewer than faces.
pub const MAX_FACES_PER_EDGE: usize = 8;

/// The dual graph and what building it counted.
#[derive(Debug, Clone)]
pub struct DualGraph {
    pub arcs: Vec<DualArc>,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    /// Edges with more than [`MAX_FACES_PER_EDGE`] faces, whose faces are chained, not paired.
    pub crowded_edges: usize,
    /// Connected components of the dual graph (an isolated face is one).
    pub components: usize,
    /// What welding joined: the coincident pairs arcs rely on (checked every frame).
    pub seams: Seams,
}

/// The vertex copies that seam arcs rely on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Seams {
    /// Distinct (lower, higher) original vertex pairs that must stay together.
    pub pairs: Vec<[u32; 2]>,
    /// (arc, indices into `pairs` of its two edge corners; u32::MAX where both faces share it).
    pub arcs: Vec<(u32, [u32; 2])>,
    /// Vertices welded onto another one, and the absolute tolerance used.
    pub welded_vertices: usize,
    pub tolerance: f32,
}

/// Builds the dual graph. An edge shared by two faces gives one arc; a non-manifold edge (three
/// to [`MAX_FACES_PER_EDGE`] faces) joins every pair of its faces, a more crowded one each face
/// to the next (by face index); a boundary edge joins nothing. Arcs come in a
/// deterministic order: by edge (lower vertex, higher vertex), then by face. No welding.
pub fn dual_graph(mesh: &Mesh) -> DualGraph {
    dual_graph_welded(mesh, &Weld::identity(mesh.vertex_count()))
}

/// The dual graph with edges keyed by welded vertex (`weld.rep`); on a mesh without coincident
/// vertices it is exactly [`dual_graph`].
pub fn dual_graph_welded(mesh: &Mesh, weld: &Weld) -> DualGraph {
    let rep = |v: u32| weld.rep.get(v as usize).copied().unwrap_or(v);
    // (edge key, face, forward, from, to) for every polygon side, keyed by welded vertex;
    // forward = runs from lower to higher; from, to = the face's own vertices.
    let mut sides: Vec<(u64, u32, bool, u32, u32)> = Vec::with_capacity(mesh.face_vertices.len());
    for f in 0..mesh.face_count() {
        let face = mesh.face(f);
        for i in 0..face.len() {
            let (va, vb) = (face[i], face[(i + 1) % face.len()]);
            let (a, b) = (rep(va), rep(vb));
            if a == b {
                continue;
            }
            let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
            sides.push((key, f as u32, a < b, va, vb));
        }
    }
    sides.sort_unstable();

    let mut arcs = Vec::with_capacity(sides.len() / 2 + 1);
    let mut seam_corners: Vec<(u32, [Option<[u32; 2]>; 2])> = Vec::new();
    let (mut boundary_edges, mut nonmanifold_edges, mut crowded_edges) = (0, 0, 0);
    let mut start = 0;
    while start < sides.len() {
        let key = sides[start].0;
        let mut end = start + 1;
        while end < sides.len() && sides[end].0 == key {
            end += 1;
        }
        let group = &sides[start..end];
        match group.len() {
            1 => boundary_edges += 1,
            2 => {}
            _ => nonmanifold_edges += 1,
        }
        let crowded = group.len() > MAX_FACES_PER_EDGE;
        crowded_edges += crowded as usize;
        for i in 0..group.len() {
            let last = if crowded {
                (i + 2).min(group.len())
            } else {
                group.len()
            };
            for j in i + 1..last {
                let (s0, s1) = (group[i], group[j]);
                if s0.1 == s1.1 {
                    continue; // a face that runs over the same edge twice
                }
                let edge = [s0.3, s0.4];
                // s1 runs the same welded edge one way or the other.
                let edge1 = if rep(s1.3) == rep(s0.3) {
                    [s1.3, s1.4]
                } else {
                    [s1.4, s1.3]
                };
                if edge1 != edge {
                    let pair = |k: usize| {
                        (edge[k] != edge1[k])
                            .then(|| [edge[k].min(edge1[k]), edge[k].max(edge1[k])])
                    };
                    seam_corners.push((arcs.len() as u32, [pair(0), pair(1)]));
                }
                arcs.push(DualArc {
                    faces: [s0.1, s1.1],
                    edge,
                    edge1,
                    flip: s0.2 == s1.2,
                });
            }
        }
        start = end;
    }

    let mut uf = UnionFind::new(mesh.face_count());
    for arc in &arcs {
        uf.union(arc.faces[0], arc.faces[1]);
    }
    let mut pairs: Vec<[u32; 2]> = seam_corners
        .iter()
        .flat_map(|(_, p)| p.iter().flatten().copied())
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    let index = |p: Option<[u32; 2]>| {
        p.and_then(|p| pairs.binary_search(&p).ok())
            .map_or(u32::MAX, |i| i as u32)
    };
    let seam_arcs = seam_corners
        .iter()
        .map(|&(arc, [p0, p1])| (arc, [index(p0), index(p1)]))
        .collect();
    DualGraph {
        arcs,
        boundary_edges,
        nonmanifold_edges,
        crowded_edges,
        components: uf.set_count(),
        seams: Seams {
            pairs,
            arcs: seam_arcs,
            welded_vertices: weld.welded,
            tolerance: weld.tolerance,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh(polys: &[&[u32]], n: usize) -> Mesh {
        let polys: Vec<Vec<u32>> = polys.iter().map(|p| p.to_vec()).collect();
        Mesh::from_polygons(vec![0.0; 3 * n], &polys).unwrap()
    }

    #[test]
    fn two_triangles_share_one_edge() {
        let g = dual_graph(&mesh(&[&[0, 1, 2], &[2, 1, 3]], 4));
        assert_eq!(g.arcs.len(), 1);
        assert_eq!(g.arcs[0].faces, [0, 1]);
        assert_eq!(g.arcs[0].edge, [1, 2]);
        assert!(!g.arcs[0].flip);
        assert_eq!(g.boundary_edges, 4);
        assert_eq!(g.nonmanifold_edges, 0);
        assert_eq!(g.components, 1);
    }

    #[test]
    fn inconsistent_winding_is_flagged() {
        let g = dual_graph(&mesh(&[&[0, 1, 2], &[1, 2, 3]], 4));
        assert!(g.arcs[0].flip);
    }

    #[test]
    fn nonmanifold_edge_joins_every_pair_and_components_count() {
        let g = dual_graph(&mesh(&[&[0, 1, 2], &[1, 0, 3], &[0, 1, 4], &[5, 6, 7]], 8));
        assert_eq!(g.arcs.len(), 3);
        assert_eq!(g.nonmanifold_edges, 1);
        assert_eq!(g.components, 2);
    }

    #[test]
    fn a_crowded_edge_chains_its_faces_instead_of_pairing_them() {
        // 9 faces on edge 0-1 (one over the limit), then a face that runs 0-1 twice.
        let n = MAX_FACES_PER_EDGE + 1;
        let mut polys: Vec<Vec<u32>> = (0..n as u32).map(|i| vec![0, 1, 2 + i]).collect();
        polys.push(vec![0, 1, 0, 1]);
        let polys: Vec<&[u32]> = polys.iter().map(|p| p.as_slice()).collect();
        let g = dual_graph(&mesh(&polys, n + 2));
        assert_eq!(g.crowded_edges, 1);
        assert_eq!(g.nonmanifold_edges, 1);
        // n + 1 faces on the edge (the last one twice): a chain of n arcs, not (n+1)n/2 pairs.
        assert_eq!(g.arcs.len(), n);
        assert_eq!(g.components, 1);
        // At the limit every pair is still an arc.
        let polys: Vec<Vec<u32>> = (0..MAX_FACES_PER_EDGE as u32)
            .map(|i| vec![0, 1, 2 + i])
            .collect();
        let polys: Vec<&[u32]> = polys.iter().map(|p| p.as_slice()).collect();
        let g = dual_graph(&mesh(&polys, MAX_FACES_PER_EDGE + 2));
        assert_eq!(g.crowded_edges, 0);
        assert_eq!(
            g.arcs.len(),
            MAX_FACES_PER_EDGE * (MAX_FACES_PER_EDGE - 1) / 2
        );
    }

    #[test]
    fn quads_and_triangles_mix() {
        // A quad beside a triangle, sharing edge 1-2.
        let g = dual_graph(&mesh(&[&[0, 1, 2, 3], &[1, 4, 2]], 5));
        assert_eq!(g.arcs.len(), 1);
        assert_eq!(g.boundary_edges, 5);
    }
}
