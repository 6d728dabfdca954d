//! The hierarchy's hot paths at the granularity of t1 components rather than faces. Every count
//! at or below d1 and every re-merge at a new t2 starts from the same t1 components, so working
//! on their ids (tens of thousands, cache-resident) instead of faces (hundreds of thousands,
//! visited in weight order, i.e. all over memory) makes relabelling a few milliseconds.

use crate::method::segmentation::Segmentation;
use crate::method::tree;

/// Disjoint sets over component ids whose sizes start at the components' face counts.
struct WeightedSets {
    parent: Vec<u32>,
    size: Vec<u32>,
    sets: usize,
}

impl WeightedSets {
    fn new(sizes: Vec<u32>) -> WeightedSets {
        WeightedSets {
            parent: (0..sizes.len() as u32).collect(),
            sets: sizes.len(),
            size: sizes,
        }
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        self.sets -= 1;
    }

    /// Face labels numbered by each segment's lowest face, as `UnionFind::labels` numbers them.
    fn face_labels(&mut self, t1_labels: &[u32]) -> Vec<u32> {
        let mut label_of_root = vec![u32::MAX; self.parent.len()];
        let mut next = 0;
        t1_labels
            .iter()
            .map(|&c| {
                let r = self.find(c) as usize;
                if label_of_root[r] == u32::MAX {
                    label_of_root[r] = next;
                    next += 1;
                }
                label_of_root[r]
            })
            .collect()
    }
}

/// Faces per t1 component, by component id.
fn component_sizes(t1_labels: &[u32], d1: usize) -> Vec<u32> {
    let mut sizes = vec![0u32; d1];
    for &c in t1_labels {
        sizes[c as usize] += 1;
    }
    sizes
}

/// Labels after every uncut arc plus `joins` (indices into the tree, all cut arcs).
pub(super) fn labels_after_cut_joins(
    seg: &Segmentation,
    t1_labels: &[u32],
    joins: &[u32],
) -> Vec<u32> {
    let mut sets = WeightedSets::new(vec![1; seg.d1]);
    for &j in joins {
        let [a, b] = seg.tree[j as usize].faces;
        sets.union(t1_labels[a as usize], t1_labels[b as usize]);
    }
    sets.face_labels(t1_labels)
}

/// `Segmentation::from_tree` at the stored t1 with a new t2, merging components instead of
/// faces: the same ascending pass over the cut arcs, the same size test, the same result.
/// `t1` must cut exactly the arcs `seg.t1` cuts.
pub(super) fn remerge(
    seg: &Segmentation,
    t1_labels: &[u32],
    t1: f64,
    t2: Option<f64>,
) -> Segmentation {
    let sizes = component_sizes(t1_labels, seg.d1);
    // The fit sees the sizes in label order, as `tree::segment_sizes` gives them.
    let t2 = t2.unwrap_or_else(|| tree::gaussian_t2(&sizes));
    let mut sets = WeightedSets::new(sizes);
    let mut merges = Vec::new();
    for (i, a) in seg.tree.iter().enumerate().skip(seg.uncut) {
        let (ca, cb) = (
            sets.find(t1_labels[a.faces[0] as usize]),
            sets.find(t1_labels[a.faces[1] as usize]),
        );
        let small = |s: u32| (s as f64) < t2;
        if small(sets.size[ca as usize]) || small(sets.size[cb as usize]) {
            sets.union(ca, cb);
            merges.push(i as u32);
        }
    }
    let d2 = sets.sets;
    let face_labels = sets.face_labels(t1_labels);
    let mut sizes = vec![0u32; d2];
    for &l in &face_labels {
        sizes[l as usize] += 1;
    }
    Segmentation {
        face_count: seg.face_count,
        components: seg.components,
        tree: seg.tree.clone(),
        t1,
        t2,
        uncut: seg.uncut,
        merges,
        d1: seg.d1,
        d2,
        face_labels,
        sizes,
    }
}
