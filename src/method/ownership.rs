//! Which sets of faces own a vertex: one whose faces all lie in the set (welded copies count
//! as one vertex). Vertex labels give a set without one nothing, so no level should spend a
//! segment on it; on a game mesh whose pieces are single triangles, that is every piece.

use crate::mesh::Mesh;
use crate::method::rigid_merge::Join;

/// The pieces around every vertex (welded copies, `vertex_groups`, count as one vertex): which
/// pieces own a vertex inside them, and the distinct pieces around each vertex between pieces.
pub struct VertexPieces {
    inside: Vec<bool>,
    /// Per border vertex, its pieces: `around[starts[i]..starts[i + 1]]`.
    starts: Vec<u32>,
    around: Vec<u32>,
}

impl VertexPieces {
    pub fn new(mesh: &Mesh, vertex_groups: Option<&[u32]>, of_face: &[u32]) -> Self {
        let vertex = |v: u32| vertex_groups.map_or(v, |g| g[v as usize]) as usize;
        const NONE: u32 = u32::MAX;
        const SHARED: u32 = u32::MAX - 1;
        let corners = |f: usize| {
            let (s, e) = (
                mesh.face_starts[f] as usize,
                mesh.face_starts[f + 1] as usize,
            );
            mesh.face_vertices[s..e].iter().map(|&v| vertex(v))
        };
        let mut piece = vec![NONE; mesh.vertex_count()];
        for (f, &p) in of_face.iter().enumerate() {
            for v in corners(f) {
                if piece[v] == NONE {
                    piece[v] = p;
                } else if piece[v] != p {
                    piece[v] = SHARED;
                }
            }
        }
        let mut inside = vec![false; pieces_of(of_face)];
        // Border vertices numbered in vertex order; corners counted, then filled.
        let mut slot = vec![NONE; mesh.vertex_count()];
        let mut starts = vec![0u32];
        for (v, &p) in piece.iter().enumerate() {
            if p == SHARED {
                slot[v] = (starts.len() - 1) as u32;
                starts.push(0);
            } else if p != NONE {
                inside[p as usize] = true;
            }
        }
        for f in 0..of_face.len() {
            for v in corners(f) {
                if slot[v] != NONE {
                    starts[slot[v] as usize + 1] += 1;
                }
            }
        }
        for i in 1..starts.len() {
            starts[i] += starts[i - 1];
        }
        let mut fill = starts.clone();
        let mut around = vec![0u32; *starts.last().unwrap_or(&0) as usize];
        for (f, &p) in of_face.iter().enumerate() {
            for v in corners(f) {
                let i = slot[v] as usize;
                if slot[v] != NONE {
                    around[fill[i] as usize] = p;
                    fill[i] += 1;
                }
            }
        }
        // Distinct pieces per vertex, packed.
        let mut packed_starts = vec![0u32];
        let mut packed = Vec::with_capacity(around.len());
        for w in starts.windows(2) {
            let list = &mut around[w[0] as usize..w[1] as usize];
            list.sort_unstable();
            let from = packed.len();
            for &p in list.iter() {
                if packed.len() == from || packed.last() != Some(&p) {
                    packed.push(p);
                }
            }
            packed_starts.push(packed.len() as u32);
        }
        VertexPieces {
            inside,
            starts: packed_starts,
            around: packed,
        }
    }

    /// Whether each node (pieces, then the joins' unions; `children` from the joins) owns a
    /// vertex of its own: one whose faces all lie in it. A side without one is a sliver between
    /// segments; its vertices go to its neighbours, so as a split it would spend a segment on
    /// nothing a user sees.
    pub fn owners(
        &self,
        tree: (&[[u32; 2]], &[u32]),
        joins: &[Join],
        children: &[[usize; 2]],
    ) -> Vec<bool> {
        let pieces = self.inside.len();
        let forest = JoinForest::new(joins, tree, pieces);
        let mut owns = self.inside.clone();
        owns.resize(pieces + children.len(), false);
        for w in self.starts.windows(2) {
            let list = &self.around[w[0] as usize..w[1] as usize];
            // The join that brought all of the vertex's pieces together, if one did.
            let whole = list[1..]
                .iter()
                .try_fold(0, |at, &p| forest.meet(list[0], p).map(|j| at.max(j)));
            if let Some(j) = whole {
                owns[pieces + j as usize] = true;
            }
        }
        for (j, &[a, b]) in children.iter().enumerate() {
            owns[pieces + j] |= owns[a] || owns[b];
        }
        owns
    }
}

/// Per segment of `face_labels` (numbered 0..`count`): how many vertices it owns (all their
/// faces in it) and how many its faces touch. Welded copies (`vertex_groups`) count as one.
pub fn owned_and_touched(
    mesh: &Mesh,
    vertex_groups: Option<&[u32]>,
    face_labels: &[u32],
    count: usize,
) -> Vec<[u32; 2]> {
    let vertex = |v: u32| vertex_groups.map_or(v, |g| g[v as usize]) as usize;
    const NONE: u32 = u32::MAX;
    const SHARED: u32 = u32::MAX - 1;
    let mut label = vec![NONE; mesh.vertex_count()];
    for (f, &l) in face_labels.iter().enumerate() {
        for &v in mesh.face(f) {
            let x = &mut label[vertex(v)];
            if *x == NONE {
                *x = l;
            } else if *x != l {
                *x = SHARED;
            }
        }
    }
    let mut counts = vec![[0u32; 2]; count];
    for &l in &label {
        if let Some(c) = counts.get_mut(l as usize) {
            c[0] += 1;
            c[1] += 1;
        }
    }
    // A shared vertex touches each of its segments once.
    let mut shared: Vec<(usize, u32)> = Vec::new();
    for (f, &l) in face_labels.iter().enumerate() {
        for &v in mesh.face(f) {
            let v = vertex(v);
            if label[v] == SHARED {
                shared.push((v, l));
            }
        }
    }
    shared.sort_unstable();
    shared.dedup();
    for &(_, l) in &shared {
        if let Some(c) = counts.get_mut(l as usize) {
            c[1] += 1;
        }
    }
    counts
}

/// The piece count of a piece-of-face map (pieces are numbered 0..).
pub fn pieces_of(of_face: &[u32]) -> usize {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of three quads; bottom vertices 0..=3, top 4..=7.
    fn strip() -> Mesh {
        let faces = [vec![0, 1, 5, 4], vec![1, 2, 6, 5], vec![2, 3, 7, 6]];
        Mesh::from_polygons(vec![0.0; 24], &faces).unwrap()
    }

    #[test]
    fn a_band_one_face_wide_owns_none_of_the_vertices_it_touches() {
        let counts = owned_and_touched(&strip(), None, &[0, 1, 2], 3);
        assert_eq!(counts, vec![[2, 4], [0, 4], [2, 4]]);
        let counts = owned_and_touched(&strip(), None, &[0, 0, 1], 2);
        assert_eq!(counts, vec![[4, 6], [2, 4]]);
    }

    #[test]
    fn welded_copies_count_as_one_vertex() {
        // Vertex 4 is a copy of vertex 0 (group 0): one vertex, owned by segment 0.
        let groups: Vec<u32> = vec![0, 1, 2, 3, 0, 5, 6, 7];
        let counts = owned_and_touched(&strip(), Some(&groups), &[0, 1, 2], 3);
        assert_eq!(counts, vec![[1, 3], [0, 4], [2, 4]]);
    }
}
