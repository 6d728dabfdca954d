//! Minimum spanning forest of the dual graph, the t1 cut and the small-segment merge.

use crate::method::unionfind::UnionFind;

/// A tree arc: the dual-graph arc it came from, its two faces and its weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeArc {
    pub arc: u32,
    pub faces: [u32; 2],
    pub weight: f32,
}

/// Sort key: weight, then arc index. Weights are ≥ 0, so their bit patterns order like them.
fn key(weight: f32, arc: u32) -> u64 {
    ((weight.to_bits() as u64) << 32) | arc as u64
}

/// Kruskal's minimum spanning forest; ties broken by arc index. The arcs come back in
/// ascending (weight, arc index) order.
pub fn minimum_spanning_forest(
    face_count: usize,
    arc_faces: &[[u32; 2]],
    weights: &[f32],
) -> Vec<TreeArc> {
    let mut order: Vec<u64> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| key(w, i as u32))
        .collect();
    order.sort_unstable();
    let mut uf = UnionFind::new(face_count);
    let mut tree = Vec::with_capacity(face_count.saturating_sub(1));
    for k in order {
        let arc = k as u32;
        let faces = arc_faces[arc as usize];
        if uf.union(faces[0], faces[1]) {
            tree.push(TreeArc {
                arc,
                faces,
                weight: weights[arc as usize],
            });
            if tree.len() + 1 == face_count {
                break;
            }
        }
    }
    tree
}

/// t1: the third quartile of the maximum-likelihood exponential fit, ln 4 · mean.
pub fn exponential_t1(weights: impl Iterator<Item = f32>) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for w in weights {
        sum += w as f64;
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        4f64.ln() * sum / n as f64
    }
}

/// t2: sizes mirrored about 1 and fitted by a Gaussian (μ = 1, σ² = mean((s − 1)²)); 1 + 3σ.
pub fn gaussian_t2(sizes: &[u32]) -> f64 {
    if sizes.is_empty() {
        return 1.0;
    }
    let var = sizes.iter().map(|&s| (s as f64 - 1.0).powi(2)).sum::<f64>() / sizes.len() as f64;
    1.0 + 3.0 * var.sqrt()
}

/// Number of leading tree arcs (ascending) that are not cut at `t1`: arcs heavier than t1 are cut.
pub fn uncut_count(tree: &[TreeArc], t1: f64) -> usize {
    tree.partition_point(|a| a.weight as f64 <= t1)
}

/// The t1 components: faces joined by the uncut tree arcs.
pub fn t1_components(face_count: usize, tree: &[TreeArc], uncut: usize) -> UnionFind {
    let mut uf = UnionFind::new(face_count);
    for a in &tree[..uncut] {
        uf.union(a.faces[0], a.faces[1]);
    }
    uf
}

/// Sizes (faces) of the sets of `uf`, in label order.
pub fn segment_sizes(uf: &mut UnionFind) -> Vec<u32> {
    let labels = uf.labels();
    let mut sizes = vec![0u32; uf.set_count()];
    for l in labels {
        sizes[l as usize] += 1;
    }
    sizes
}

/// The small-segment merge: repeatedly join along the lightest cut tree arc that touches a
/// segment with fewer than `t2` faces. Segments only grow, so an arc passed over once (both
/// sides large) never qualifies later, and one ascending pass does it. Returns the merged tree
/// arcs (indices into `tree`) in merge order; `uf` ends holding the merged segments.
pub fn merge_small(uf: &mut UnionFind, tree: &[TreeArc], uncut: usize, t2: f64) -> Vec<u32> {
    let mut merges = Vec::new();
    for (i, a) in tree.iter().enumerate().skip(uncut) {
        let small = |s: u32| (s as f64) < t2;
        if small(uf.size_of(a.faces[0])) || small(uf.size_of(a.faces[1])) {
            uf.union(a.faces[0], a.faces[1]);
            merges.push(i as u32);
        }
    }
    merges
}

/// The whole hierarchy as one sequence of joins (indices into `tree`): uncut arcs lightest
/// first, then the merges in order, then the remaining cut arcs lightest first. Applying the
/// first `face_count − D` joins gives the segmentation with D segments: nested at every D.
pub fn join_order(tree: &[TreeArc], uncut: usize, merges: &[u32]) -> Vec<u32> {
    let mut merged = vec![false; tree.len()];
    for &m in merges {
        merged[m as usize] = true;
    }
    let mut order: Vec<u32> = (0..uncut as u32).collect();
    order.extend_from_slice(merges);
    order.extend((uncut as u32..tree.len() as u32).filter(|&i| !merged[i as usize]));
    order
}

/// Face labels after applying `joins` (indices into `tree`), numbered by lowest face.
pub fn labels_after_joins(face_count: usize, tree: &[TreeArc], joins: &[u32]) -> Vec<u32> {
    let mut uf = UnionFind::new(face_count);
    for &j in joins {
        let a = tree[j as usize];
        uf.union(a.faces[0], a.faces[1]);
    }
    uf.labels()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t1_is_ln4_times_mean() {
        let t1 = exponential_t1([1.0f32, 2.0, 3.0, 6.0].into_iter());
        assert!((t1 - 3.0 * 4f64.ln()).abs() < 1e-12);
        assert_eq!(exponential_t1(std::iter::empty()), 0.0);
    }

    #[test]
    fn t2_is_one_plus_three_sigma_of_mirrored_sizes() {
        // sizes 1, 3, 5: (s-1)^2 = 0, 4, 16 → σ² = 20/3.
        let t2 = gaussian_t2(&[1, 3, 5]);
        assert!((t2 - (1.0 + 3.0 * (20.0f64 / 3.0).sqrt())).abs() < 1e-12);
        assert_eq!(gaussian_t2(&[1, 1]), 1.0);
    }

    #[test]
    fn kruskal_breaks_ties_by_arc_index() {
        // A 4-cycle of faces with equal weights: arcs 0, 1, 2 win, arc 3 closes the cycle.
        let arcs = [[0, 1], [1, 2], [2, 3], [3, 0]];
        let tree = minimum_spanning_forest(4, &arcs, &[1.0; 4]);
        assert_eq!(
            tree.iter().map(|a| a.arc).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        let tree = minimum_spanning_forest(4, &arcs, &[1.0, 5.0, 1.0, 1.0]);
        assert_eq!(
            tree.iter().map(|a| a.arc).collect::<Vec<_>>(),
            vec![0, 2, 3]
        );
    }

    #[test]
    fn merge_joins_small_segments_along_lightest_arcs() {
        // A path of 8 faces; cut arcs at 2-3 (w 5), 3-4 (w 4), 5-6 (w 9): segments {0,1,2} {3} {4,5} {6,7}.
        let arcs: Vec<[u32; 2]> = (0..7).map(|i| [i, i + 1]).collect();
        let w = [0.1, 0.1, 5.0, 4.0, 0.1, 9.0, 0.1];
        let tree = minimum_spanning_forest(8, &arcs, &w);
        let uncut = uncut_count(&tree, 1.0);
        assert_eq!(uncut, 4);
        let mut uf = t1_components(8, &tree, uncut);
        assert_eq!(segment_sizes(&mut uf), vec![3, 1, 2, 2]);
        let merges = merge_small(&mut uf, &tree, uncut, 2.0);
        // Only {3} is small: its lighter arc (3-4, w 4) is taken; then nothing small remains.
        assert_eq!(
            merges
                .iter()
                .map(|&m| tree[m as usize].arc)
                .collect::<Vec<_>>(),
            vec![3]
        );
        assert_eq!(uf.labels(), vec![0, 0, 0, 1, 1, 1, 2, 2]);
        let order = join_order(&tree, uncut, &merges);
        assert_eq!(order.len(), 7);
        assert_eq!(labels_after_joins(8, &tree, &order[..5]), uf.labels());
    }
}
