//! The starting pieces of the rigidity merge. On a coarse mesh every face is its own piece (a
//! game character's limb may be a handful of faces). On a fine one, faces are first joined along
//! the dual arcs whose dihedral angle varies least (Kruskal), but only while the union stays
//! below a fixed share of the surface area: pieces end at the same size in area at any
//! resolution, the merge's cost stays bounded, and boundaries fall on arcs that bend (joints).

/// Pieces stay below 1 / PIECE_SHARE of the rest area: at most a few times this many pieces.
pub const PIECE_SHARE: f64 = 1024.0;

/// Pieces of the mesh: the piece of every face (0..count, numbered by lowest face), the count,
/// and the dual arcs (indices) joined inside pieces, in join order.
pub struct Pieces {
    pub of_face: Vec<u32>,
    pub count: usize,
    pub joins: Vec<u32>,
}

/// `area` is each face's share of the rest area, `weights` the dual arcs' dihedral ranges.
pub fn capped_pieces(area: &[f64], arc_faces: &[[u32; 2]], weights: &[f32]) -> Pieces {
    let n = area.len();
    let cap = 1.0 / PIECE_SHARE;
    let mut order: Vec<u64> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| ((w.max(0.0).to_bits() as u64) << 32) | i as u64)
        .collect();
    order.sort_unstable();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut size = area.to_vec();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let g = parent[parent[x as usize] as usize];
            parent[x as usize] = g;
            x = g;
        }
        x
    }
    let mut joins = Vec::new();
    for k in order {
        let arc = k as u32;
        let [a, b] = arc_faces[arc as usize];
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra == rb || size[ra as usize] + size[rb as usize] > cap {
            continue;
        }
        let (keep, gone) = (ra.min(rb), ra.max(rb));
        parent[gone as usize] = keep;
        size[keep as usize] += size[gone as usize];
        joins.push(arc);
    }
    let mut label = vec![u32::MAX; n];
    let mut count = 0u32;
    let mut of_face = Vec::with_capacity(n);
    for f in 0..n as u32 {
        let r = find(&mut parent, f) as usize;
        if label[r] == u32::MAX {
            label[r] = count;
            count += 1;
        }
        of_face.push(label[r]);
    }
    Pieces {
        of_face,
        count: count as usize,
        joins,
    }
}
