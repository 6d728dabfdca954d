//! Which sets of faces own a vertex: one whose faces all lie in the set (welded copies count
//! as one vertex). Vertex labels give a set without one nothing, so no level should spend a
//! segment on it; on a game mesh whose pieces are single triangles, that is every piece.

use crate::mesh::Mesh;
use crate::method::rigid_merge::Join;

/// Whether each node (pieces, then the inside joins' unions) owns a vertex of its own: one whose
/// faces all lie in it (welded copies, `vertex_groups`, count as one vertex). A side without one
/// is a sliver between segments; its vertices go to its neighbours, so as a split it would
/// spend a segment on nothing a user sees.
pub fn owns_a_vertex(
    mesh: &Mesh,
    vertex_groups: Option<&[u32]>,
    (arc_faces, of_face): (&[[u32; 2]], &[u32]),
    joins: &[Join],
    children: &[[usize; 2]],
) -> Vec<bool> {
    let pieces = pieces_of(of_face);
    let forest = JoinForest::new(joins, (arc_faces, of_face), pieces);
    let vertex = |v: u32| vertex_groups.map_or(v, |g| g[v as usize]) as usize;
    // Per vertex: the first piece seen around it, and the join that brought all of its pieces
    // together (NONE while only one piece is seen, NEVER when they never meet inside a part).
    const NONE: u32 = u32::MAX;
    const NEVER: u32 = u32::MAX - 1;
    let mut first = vec![NONE; mesh.vertex_count()];
    let mut whole = vec![NONE; mesh.vertex_count()];
    for (f, &p) in of_face.iter().enumerate() {
        let (s, e) = (
            mesh.face_starts[f] as usize,
            mesh.face_starts[f + 1] as usize,
        );
        for &v in &mesh.face_vertices[s..e] {
            let v = vertex(v);
            if first[v] == NONE {
                first[v] = p;
            } else if first[v] != p && whole[v] != NEVER {
                whole[v] = match forest.meet(first[v], p) {
                    None => NEVER,
                    Some(j) if whole[v] == NONE => j,
                    Some(j) => whole[v].max(j),
                };
            }
        }
    }
    let mut owns = vec![false; pieces + children.len()];
    for (&p, &j) in first.iter().zip(&whole) {
        match j {
            NONE if p != NONE => owns[p as usize] = true,
            NONE | NEVER => {}
            j => owns[pieces + j as usize] = true,
        }
    }
    for (j, &[a, b]) in children.iter().enumerate() {
        owns[pieces + j] |= owns[a] || owns[b];
    }
    owns
}

fn pieces_of(of_face: &[u32]) -> usize {
    of_face.iter().max().map_or(0, |&m| m as usize + 1)
}

/// The joins as a union-by-rank forest of pieces, each link stamped with its join: two pieces
/// meet at the largest stamp on the path between them, found in O(log pieces).
struct JoinForest {
    parent: Vec<u32>,
    stamp: Vec<u32>,
}

impl JoinForest {
    fn new(joins: &[Join], (arc_faces, of_face): (&[[u32; 2]], &[u32]), pieces: usize) -> Self {
        let mut parent: Vec<u32> = (0..pieces as u32).collect();
        let mut stamp = vec![u32::MAX; pieces];
        let mut rank = vec![0u8; pieces];
        let root = |parent: &[u32], mut x: u32| {
            while parent[x as usize] != x {
                x = parent[x as usize];
            }
            x
        };
        for (j, join) in joins.iter().enumerate() {
            let [fa, fb] = arc_faces[join.arc as usize];
            let (a, b) = (
                root(&parent, of_face[fa as usize]),
                root(&parent, of_face[fb as usize]),
            );
            let (low, high) = if rank[a as usize] < rank[b as usize] {
                (a, b)
            } else {
                (b, a)
            };
            parent[low as usize] = high;
            stamp[low as usize] = j as u32;
            if rank[a as usize] == rank[b as usize] {
                rank[high as usize] += 1;
            }
        }
        JoinForest { parent, stamp }
    }

    /// The join at which pieces `x` and `y` came together, if they did.
    fn meet(&self, mut x: u32, mut y: u32) -> Option<u32> {
        let mut at = 0;
        while x != y {
            let (sx, sy) = (self.stamp[x as usize], self.stamp[y as usize]);
            if sx == u32::MAX && sy == u32::MAX {
                return None;
            }
            // Stamps grow towards the roots: step up from the earlier link.
            if sx < sy {
                at = at.max(sx);
                x = self.parent[x as usize];
            } else {
                at = at.max(sy);
                y = self.parent[y as usize];
            }
        }
        Some(at)
    }
}
