//! The dual graph: a node per face, an arc per pair of faces sharing an edge.

use crate::mesh::Mesh;
use crate::method::unionfind::UnionFind;

/// One arc of the dual graph: two faces and the edge they share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DualArc {
    pub faces: [u32; 2],
    /// The shared edge, directed as it runs in `faces[0]`; the dihedral angle is signed about it.
    pub edge: [u32; 2],
    /// The faces wind the edge the same way (inconsistent orientation): the second normal is
    /// negated so the angle stays near zero on flat regions instead of wrapping at ±π.
    pub flip: bool,
}

/// The dual graph and what building it counted.
#[derive(Debug, Clone)]
pub struct DualGraph {
    pub arcs: Vec<DualArc>,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    /// Connected components of the dual graph (an isolated face is one).
    pub components: usize,
}

/// Builds the dual graph. An edge shared by two faces gives one arc; a non-manifold edge (three
/// or more faces) joins every pair of its faces; a boundary edge joins nothing. Arcs come in a
/// deterministic order: by edge (lower vertex, higher vertex), then by face.
pub fn dual_graph(mesh: &Mesh) -> DualGraph {
    // (edge key, face, forward) for every polygon side; forward = runs from lower to higher vertex.
    let mut sides: Vec<(u64, u32, bool)> = Vec::with_capacity(mesh.face_vertices.len());
    for f in 0..mesh.face_count() {
        let face = mesh.face(f);
        for i in 0..face.len() {
            let (a, b) = (face[i], face[(i + 1) % face.len()]);
            if a == b {
                continue;
            }
            let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
            sides.push((key, f as u32, a < b));
        }
    }
    sides.sort_unstable();

    let mut arcs = Vec::with_capacity(sides.len() / 2 + 1);
    let (mut boundary_edges, mut nonmanifold_edges) = (0, 0);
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
        let (lo, hi) = ((key >> 32) as u32, key as u32);
        for i in 0..group.len() {
            for j in i + 1..group.len() {
                let (s0, s1) = (group[i], group[j]);
                if s0.1 == s1.1 {
                    continue; // a face that runs over the same edge twice
                }
                let edge = if s0.2 { [lo, hi] } else { [hi, lo] };
                arcs.push(DualArc {
                    faces: [s0.1, s1.1],
                    edge,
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
    DualGraph {
        arcs,
        boundary_edges,
        nonmanifold_edges,
        components: uf.set_count(),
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
    fn quads_and_triangles_mix() {
        // A quad beside a triangle, sharing edge 1-2.
        let g = dual_graph(&mesh(&[&[0, 1, 2, 3], &[1, 4, 2]], 5));
        assert_eq!(g.arcs.len(), 1);
        assert_eq!(g.boundary_edges, 5);
    }
}
