//! From arc weights to segments: tree, t1 cut, t2 merge, labels.

use crate::method::tree::{self, TreeArc};

/// Which weights the exponential fit for t1 sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum T1Fit {
    /// The minimum spanning tree's arcs (the default).
    #[default]
    Tree,
    /// Every arc of the dual graph.
    Dual,
}

/// The base segmentation and everything the hierarchy needs to move from it.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    pub face_count: usize,
    /// Connected components of the dual graph.
    pub components: usize,
    /// Tree arcs in ascending (weight, arc index) order.
    pub tree: Vec<TreeArc>,
    pub t1: f64,
    pub t2: f64,
    /// The first `uncut` tree arcs have weight ≤ t1; the rest are cut.
    pub uncut: usize,
    /// Merged cut arcs (indices into `tree`), in merge order.
    pub merges: Vec<u32>,
    /// Segments after the t1 cut.
    pub d1: usize,
    /// Segments after the merge: the base segmentation.
    pub d2: usize,
    /// Base labels per face, 0..d2, numbered by each segment's lowest face.
    pub face_labels: Vec<u32>,
    /// Faces per base segment, by label.
    pub sizes: Vec<u32>,
}

/// The automatic t1 for a tree (and, for [`T1Fit::Dual`], all arc weights).
pub fn auto_t1(fit: T1Fit, tree: &[TreeArc], all_weights: &[f32]) -> f64 {
    match fit {
        T1Fit::Tree => tree::exponential_t1(tree.iter().map(|a| a.weight)),
        T1Fit::Dual => tree::exponential_t1(all_weights.iter().copied()),
    }
}

impl Segmentation {
    /// Cuts the tree at `t1`, fits t2 to the t1 segment sizes (unless given) and merges.
    pub fn from_tree(
        face_count: usize,
        components: usize,
        tree: Vec<TreeArc>,
        t1: f64,
        t2: Option<f64>,
    ) -> Segmentation {
        let uncut = tree::uncut_count(&tree, t1);
        let mut uf = tree::t1_components(face_count, &tree, uncut);
        let d1 = uf.set_count();
        let t2 = t2.unwrap_or_else(|| tree::gaussian_t2(&tree::segment_sizes(&mut uf)));
        let merges = tree::merge_small(&mut uf, &tree, uncut, t2);
        let d2 = uf.set_count();
        let face_labels = uf.labels();
        let mut sizes = vec![0u32; d2];
        for &l in &face_labels {
            sizes[l as usize] += 1;
        }
        Segmentation {
            face_count,
            components,
            tree,
            t1,
            t2,
            uncut,
            merges,
            d1,
            d2,
            face_labels,
            sizes,
        }
    }

    /// The hierarchy's joins in order; the first `face_count − D` give D segments.
    pub fn join_order(&self) -> Vec<u32> {
        tree::join_order(&self.tree, self.uncut, &self.merges)
    }

    /// The fewest segments the hierarchy reaches (one per connected component).
    pub fn min_segments(&self) -> usize {
        self.face_count - self.tree.len()
    }
}
