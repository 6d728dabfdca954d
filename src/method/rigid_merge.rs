//! Ward agglomeration on rigidity: starting from pieces of the mesh, repeatedly merge the two
//! adjacent segments whose union increases the total rigid-fit residual least,
//! ΔE = E(A ∪ B) − E(A) − E(B) over the sampled frames. Every merge is recorded, so the merge
//! order is a join order for the whole hierarchy (the first F − D joins give D segments).
//!
//! A heap of candidate pairs with lazy invalidation (a version per segment); ties broken by the
//! pair's ids, so the order is deterministic.

use crate::method::piece_sums::{residual, PieceSums};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// One merge of the agglomeration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Join {
    /// A dual-graph arc between the two segments (the lowest such arc index).
    pub arc: u32,
    /// ΔE: the increase of the total residual (dimensionless: area share × diagonal²).
    pub cost: f64,
    /// Area shares of the two segments joined (the one with the lower id first).
    pub weights: [f64; 2],
    /// Residual of the union.
    pub residual: f64,
}

/// Adjacent pieces: (piece, piece, arc) for every dual arc between different pieces. With
/// `groups` (a group per piece), merges inside groups come first, cheapest first, and merges
/// across groups only once none is left; returns the joins and how many stayed inside groups.
pub fn agglomerate(
    sums: &mut PieceSums,
    links: &[(u32, u32, u32)],
    groups: Option<&[u32]>,
) -> (Vec<Join>, usize) {
    let n = sums.count;
    let frames = sums.frames;
    let mut adj: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
    for &(a, b, arc) in links {
        if a != b {
            adj[a as usize].push((b, arc));
            adj[b as usize].push((a, arc));
        }
    }
    for list in &mut adj {
        list.sort_unstable();
        list.dedup_by_key(|e| e.0);
    }
    let mut group: Vec<u32> = match groups {
        Some(g) => g.to_vec(),
        None => vec![0; n],
    };
    let mut inside = 0;
    let mut energy: Vec<f64> = (0..n)
        .map(|i| residual(sums.row(i), None, frames))
        .collect();
    let mut version = vec![0u32; n];
    let mut alive = vec![true; n];
    let mut heap = BinaryHeap::new();
    let cost = |sums: &PieceSums, energy: &[f64], a: usize, b: usize| {
        let union = residual(sums.row(a), Some(sums.row(b)), frames);
        (union - energy[a] - energy[b]).max(0.0)
    };
    for a in 0..n {
        for &(b, _) in &adj[a] {
            let b = b as usize;
            if a < b {
                let c = cost(sums, &energy, a, b);
                let across = group[a] != group[b];
                heap.push(Reverse((
                    across,
                    c.to_bits(),
                    a as u32,
                    b as u32,
                    0u32,
                    0u32,
                )));
            }
        }
    }
    let mut joins = Vec::with_capacity(n);
    while let Some(Reverse((across, bits, a, b, va, vb))) = heap.pop() {
        let (a, b) = (a as usize, b as usize);
        if !alive[a] || !alive[b] || version[a] != va || version[b] != vb {
            continue;
        }
        let arc = adj[a].iter().find(|e| e.0 as usize == b).map_or(0, |e| e.1);
        let weights = [sums.row(a)[0], sums.row(b)[0]];
        sums.absorb(a, b);
        energy[a] = residual(sums.row(a), None, frames);
        alive[b] = false;
        version[a] += 1;
        if across {
            // Groups are done: from here on every pair is "across".
            group[a] = u32::MAX;
        } else {
            inside += 1;
        }
        joins.push(Join {
            arc,
            cost: f64::from_bits(bits),
            weights,
            residual: energy[a],
        });
        // The union's neighbours: both lists without the pair, lowest arc per neighbour.
        let mut merged: Vec<(u32, u32)> = adj[a]
            .iter()
            .chain(&adj[b])
            .copied()
            .filter(|e| e.0 as usize != a && e.0 as usize != b)
            .collect();
        merged.sort_unstable();
        merged.dedup_by_key(|e| e.0);
        adj[b] = Vec::new();
        for &(m, arc) in &merged {
            let list = &mut adj[m as usize];
            list.retain(|e| e.0 as usize != a && e.0 as usize != b);
            list.push((a as u32, arc));
        }
        for &(m, _) in &merged {
            let m = m as usize;
            let c = cost(sums, &energy, a, m);
            let (lo, hi) = (a.min(m), a.max(m));
            heap.push(Reverse((
                group[a] != group[m] || group[a] == u32::MAX,
                c.to_bits(),
                lo as u32,
                hi as u32,
                version[lo],
                version[hi],
            )));
        }
        adj[a] = merged;
    }
    (joins, inside)
}

/// Strictly increasing f32 heights for the joins (the running maximum of the costs, nudged up
/// one ulp where it would repeat), the first one above 0: stored as the join tree's weights, so
/// the hierarchy's threshold logic (arcs at or below t1 are joined) applies unchanged.
pub fn heights(costs: impl Iterator<Item = f64>) -> Vec<f32> {
    let mut prev = 0.0f32;
    costs
        .map(|c| {
            let next = f32::from_bits(prev.to_bits() + 1);
            prev = (c as f32).max(next);
            prev
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heights_increase_strictly() {
        let h = heights([0.0, 0.0, 3.0, 1.0, 5.0].into_iter());
        assert!(h.windows(2).all(|w| w[0] < w[1]));
        assert!(h[0] > 0.0 && h[2] == 3.0 && h[3] > 3.0 && h[4] == 5.0);
    }
}
