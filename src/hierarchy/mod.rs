//! The segment-count hierarchy over a base segmentation: every count from one segment per
//! connected component to one per face, nested, plus re-thresholding at a new t1 or t2.
//!
//! Counts come from one sequence of joins ([`crate::method::tree::join_order`]): uncut tree arcs lightest
//! first, then the t2 merges in order, then the other cut arcs lightest first. The first F − D
//! joins give D segments, so between d2 and d1 this undoes the last merges (the method's first
//! interaction), above d1 it splits the heaviest uncut arcs and below d2 it keeps merging along
//! the lightest cut arcs; each level is a union of segments of the level above.

mod components;
pub mod relabel;
pub mod turns;

use crate::error::{Error, Result};
use crate::method::segmentation::Segmentation;
use crate::method::tree;

/// Which part of the join order the join that reaches a level belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// A tree arc at or below t1 (levels above d1).
    Uncut,
    /// One of the t2 merges (levels from d2 to d1).
    Merge,
    /// A cut arc the merge left alone (levels below d2).
    Cut,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Uncut => "uncut",
            Phase::Merge => "merge",
            Phase::Cut => "cut",
        }
    }
}

/// One count the hierarchy offers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    pub segments: usize,
    /// The join that merges the D + 1 segments of the level above into these D: its tree arc's
    /// weight (radians) and phase. None at one segment per face.
    pub join: Option<(f32, Phase)>,
    /// Faces in the smallest and largest segment.
    pub smallest: u32,
    pub largest: u32,
}

/// The fewest and most segments the hierarchy offers.
pub fn count_range(seg: &Segmentation) -> (usize, usize) {
    (seg.min_segments(), seg.face_count)
}

/// Checks a requested count against the hierarchy; the error names the range.
pub fn check_count(seg: &Segmentation, segments: usize) -> Result<()> {
    let (lo, hi) = count_range(seg);
    if segments < lo || segments > hi {
        return Err(Error::msg(format!(
            "--segments {segments}: the hierarchy offers {lo} to {hi} segments (t1 cut d1 = {}, base d2 = {})",
            seg.d1, seg.d2
        )));
    }
    Ok(())
}

/// The t1 component of every face (numbered by lowest face), which the fast paths start from;
/// the state file stores it.
pub fn t1_labels(seg: &Segmentation) -> Vec<u32> {
    tree::t1_components(seg.face_count, &seg.tree, seg.uncut).labels()
}

/// Face labels at `segments` segments, numbered by each segment's lowest face (as the base is).
/// `t1_labels` is [`t1_labels`]`(seg)`.
pub fn labels_at(seg: &Segmentation, t1_labels: &[u32], segments: usize) -> Result<Vec<u32>> {
    check_count(seg, segments)?;
    let order = seg.join_order();
    let joins = seg.face_count - segments;
    Ok(if segments <= seg.d1 {
        components::labels_after_cut_joins(seg, t1_labels, &order[seg.uncut..joins])
    } else {
        tree::labels_after_joins(seg.face_count, &seg.tree, &order[..joins])
    })
}

/// The phase of join number `k` of the join order.
fn phase_of(seg: &Segmentation, k: usize) -> Phase {
    if k < seg.uncut {
        Phase::Uncut
    } else if k < seg.uncut + seg.merges.len() {
        Phase::Merge
    } else {
        Phase::Cut
    }
}

/// Every level, from the fewest segments up to one per face (index i holds min_segments + i).
/// One pass over the joins; segment sizes are tracked in a histogram, whose smallest and largest
/// entries only grow as segments join.
pub fn levels(seg: &Segmentation) -> Vec<Level> {
    let n = seg.face_count;
    let mut uf = crate::method::unionfind::UnionFind::new(n);
    let mut count_of_size = vec![0u32; n + 1];
    count_of_size[1] = n as u32;
    let (mut smallest, mut largest) = (1u32, 1u32);
    let mut out = Vec::with_capacity(n);
    out.push(Level {
        segments: n,
        join: None,
        smallest,
        largest,
    });
    for (k, &j) in seg.join_order().iter().enumerate() {
        let arc = seg.tree[j as usize];
        let (a, b) = (uf.size_of(arc.faces[0]), uf.size_of(arc.faces[1]));
        uf.union(arc.faces[0], arc.faces[1]);
        count_of_size[a as usize] -= 1;
        count_of_size[b as usize] -= 1;
        count_of_size[(a + b) as usize] += 1;
        largest = largest.max(a + b);
        while count_of_size[smallest as usize] == 0 {
            smallest += 1;
        }
        out.push(Level {
            segments: n - k - 1,
            join: Some((arc.weight, phase_of(seg, k))),
            smallest,
            largest,
        });
    }
    out.reverse();
    out
}

/// The base segmentation re-cut at `t1` (default: the stored one) and re-merged at `t2`
/// (default: refitted to the new t1 segment sizes). Both are validated here.
pub fn rethreshold(
    seg: &Segmentation,
    t1_labels: &[u32],
    t1: Option<f64>,
    t2: Option<f64>,
) -> Result<Segmentation> {
    for (flag, v) in [("--t1", t1), ("--t2", t2)] {
        if let Some(v) = v {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::msg(format!(
                    "{flag} {v}: must be a finite number ≥ 0"
                )));
            }
        }
    }
    let t1 = t1.unwrap_or(seg.t1);
    if tree::uncut_count(&seg.tree, t1) == seg.uncut {
        // The same arcs are cut: the stored t1 components, merged at the new t2.
        return Ok(components::remerge(seg, t1_labels, t1, t2));
    }
    Ok(Segmentation::from_tree(
        seg.face_count,
        seg.components,
        seg.tree.clone(),
        t1,
        t2,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{segment, SegmentOptions};
    use crate::synth::{Articulated, SynthSource, TubeChain};
    use std::sync::Arc;

    /// Two chains (two components), small enough to check every level.
    fn base() -> Segmentation {
        let small = TubeChain {
            links: 3,
            rings_per_link: 8,
            sides: 8,
            ..Default::default()
        };
        let placement = glam::DAffine3::from_translation(glam::DVec3::new(0.0, 2.0, 0.0));
        let other = TubeChain {
            links: 2,
            rings_per_link: 8,
            sides: 8,
            placement,
            ..Default::default()
        };
        let anim = Arc::new(Articulated::new(vec![small, other], 12));
        let run = segment(
            &anim.mesh,
            Box::new(SynthSource::new(anim.clone(), 12)),
            &SegmentOptions::paper(),
        )
        .unwrap();
        run.segmentation
    }

    /// `coarse` is a union of `fine`'s segments: every fine segment maps to one coarse one.
    fn nested(fine: &[u32], coarse: &[u32]) -> bool {
        let mut map = vec![None; fine.len()];
        fine.iter()
            .zip(coarse)
            .all(|(&f, &c)| *map[f as usize].get_or_insert(c) == c)
    }

    fn at(seg: &Segmentation, d: usize) -> Result<Vec<u32>> {
        labels_at(seg, &t1_labels(seg), d)
    }

    fn re(seg: &Segmentation, t1: Option<f64>, t2: Option<f64>) -> Result<Segmentation> {
        rethreshold(seg, &t1_labels(seg), t1, t2)
    }

    #[test]
    fn fast_paths_agree_with_the_face_level_definitions() {
        let seg = base();
        let order = seg.join_order();
        for d in seg.min_segments()..=seg.face_count {
            let slow =
                tree::labels_after_joins(seg.face_count, &seg.tree, &order[..seg.face_count - d]);
            assert_eq!(at(&seg, d).unwrap(), slow, "level {d}");
        }
        for t2 in [
            None,
            Some(0.0),
            Some(1.0),
            Some(2.5),
            Some(seg.t2),
            Some(3.0 * seg.t2),
            Some(1e9),
        ] {
            let slow = Segmentation::from_tree(
                seg.face_count,
                seg.components,
                seg.tree.clone(),
                seg.t1,
                t2,
            );
            assert_eq!(re(&seg, None, t2).unwrap(), slow, "t2 {t2:?}");
        }
        // A t1 between the heaviest uncut and the lightest cut arc cuts the same arcs: fast path.
        let t1 = (seg.tree[seg.uncut - 1].weight as f64 + seg.tree[seg.uncut].weight as f64) / 2.0;
        let slow =
            Segmentation::from_tree(seg.face_count, seg.components, seg.tree.clone(), t1, None);
        assert_eq!(re(&seg, Some(t1), None).unwrap(), slow);
    }

    fn count(labels: &[u32]) -> usize {
        labels.iter().max().map_or(0, |m| *m as usize + 1)
    }

    #[test]
    fn every_level_nests_in_the_one_above() {
        let seg = base();
        let (lo, hi) = count_range(&seg);
        assert_eq!(lo, 2, "two chains: two components");
        assert!(
            seg.d2 < seg.d1 && seg.d1 < hi,
            "the shape exercises all three phases: d2 {} d1 {}",
            seg.d2,
            seg.d1
        );
        let mut above = at(&seg, hi).unwrap();
        assert_eq!(above, (0..hi as u32).collect::<Vec<_>>());
        for d in (lo..hi).rev() {
            let labels = at(&seg, d).unwrap();
            assert_eq!(count(&labels), d);
            assert!(
                nested(&above, &labels),
                "level {d} is not a union of level {}",
                d + 1
            );
            above = labels;
        }
    }

    #[test]
    fn d2_is_the_base_and_d1_the_t1_cut() {
        let seg = base();
        assert_eq!(at(&seg, seg.d2).unwrap(), seg.face_labels);
        let mut uf = tree::t1_components(seg.face_count, &seg.tree, seg.uncut);
        assert_eq!(at(&seg, seg.d1).unwrap(), uf.labels());
    }

    #[test]
    fn counts_outside_the_hierarchy_name_the_range() {
        let seg = base();
        for d in [0, 1, seg.face_count + 1] {
            let e = at(&seg, d).unwrap_err().to_string();
            assert!(
                e.contains(&format!("--segments {d}"))
                    && e.contains(&format!("2 to {}", seg.face_count)),
                "{e}"
            );
        }
    }

    #[test]
    fn levels_match_the_labels_they_describe() {
        let seg = base();
        let table = levels(&seg);
        assert_eq!(table.len(), seg.face_count - 1);
        for (i, level) in table.iter().enumerate() {
            assert_eq!(level.segments, 2 + i);
        }
        for d in [
            2,
            seg.d2,
            seg.d2 + 1,
            seg.d1,
            seg.d1 + 3,
            seg.face_count - 1,
            seg.face_count,
        ] {
            let labels = at(&seg, d).unwrap();
            let mut sizes = vec![0u32; d];
            labels.iter().for_each(|&l| sizes[l as usize] += 1);
            let level = table[d - 2];
            assert_eq!(
                (level.smallest, level.largest),
                (*sizes.iter().min().unwrap(), *sizes.iter().max().unwrap()),
                "level {d}"
            );
        }
        let phase = |d: usize| table[d - 2].join.unwrap().1;
        // d1 is reached by the last uncut arc, d2 by the last merge.
        assert_eq!(
            (phase(seg.d1), phase(seg.d1 - 1)),
            (Phase::Uncut, Phase::Merge)
        );
        assert_eq!(
            (phase(seg.d2), phase(seg.d2 - 1)),
            (Phase::Merge, Phase::Cut)
        );
        assert!(table[seg.face_count - 2].join.is_none());
        // Down to d1 the joins are the uncut arcs, heaviest at the lowest count.
        let w = |d: usize| table[d - 2].join.unwrap().0;
        assert!(w(seg.d1) >= w(seg.d1 + 1));
        assert!(w(seg.d1) as f64 <= seg.t1 && w(seg.d2 - 1) as f64 > seg.t1);
    }

    #[test]
    fn rethresholding_at_the_automatic_values_reproduces_the_base() {
        let seg = base();
        assert_eq!(re(&seg, None, Some(seg.t2)).unwrap(), seg);
        assert_eq!(re(&seg, Some(seg.t1), None).unwrap(), seg);
        // t2 = 0 merges nothing: the t1 cut itself.
        let unmerged = re(&seg, None, Some(0.0)).unwrap();
        assert_eq!(
            (unmerged.d2, unmerged.face_labels.clone()),
            (seg.d1, at(&seg, seg.d1).unwrap())
        );
        // A huge t2 merges each component into one segment.
        assert_eq!(re(&seg, None, Some(1e9)).unwrap().d2, 2);
        // A higher t1 cuts fewer arcs.
        let recut = re(&seg, Some(seg.t1 * 2.0), Some(0.0)).unwrap();
        assert!(recut.d1 < seg.d1);
        assert_eq!(
            recut.d1,
            seg.face_count - tree::uncut_count(&seg.tree, seg.t1 * 2.0)
        );
        assert!(re(&seg, Some(f64::NAN), None)
            .unwrap_err()
            .to_string()
            .contains("--t1"));
        assert!(re(&seg, None, Some(-1.0))
            .unwrap_err()
            .to_string()
            .contains("--t2 -1"));
    }
}
