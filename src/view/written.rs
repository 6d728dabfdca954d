//! The levels the viewer shows as `relabel --segments` writes them. A rigid run's written faces
//! follow its fitted vertices, so they are not the hierarchy's cut; at face_labels.npy's count
//! and near it (where a rigger looks, up to the bone count) the page carries each level's
//! written labels as corrections of its cut: most faces keep their cut segment, renamed.

use crate::error::Result;
use crate::hierarchy::labels_at;
use crate::hierarchy::relabel::LevelFit;
use crate::io::state::State;
use crate::progress::{Progress, ProgressMode};
use crate::view::palette::adjacent_pairs;

/// One level's written labels as a correction of its cut.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenLevel {
    /// The level's segment count (of the cut).
    pub count: usize,
    /// How many segments it is written with (one fewer per sliver without vertices).
    pub segments: usize,
    /// Per cut label, the written label most of its faces take.
    pub remap: Vec<u32>,
    /// The faces whose written label is not their cut label's, and those labels.
    pub faces: Vec<u32>,
    pub labels: Vec<u32>,
    /// The written segments that share an edge (for the colours), pairs flattened.
    pub pairs: Vec<u32>,
}

/// The written labels of the levels in `counts` (those whose cut is not what `relabel` writes),
/// `threads` levels at a time, with progress on stderr; None for the paper's method or a run
/// without a frame sample (its levels are written as their cuts). `arcs`: the faces of every
/// dual arc.
pub fn written_levels(
    state: &State,
    counts: impl Iterator<Item = usize>,
    arcs: &[[u32; 2]],
    threads: usize,
    progress: ProgressMode,
) -> Result<Option<Vec<WrittenLevel>>> {
    let Some(fit) = LevelFit::new(state) else {
        return Ok(None);
    };
    let setup = fit.setup();
    let counts: Vec<usize> = counts.collect();
    let mut bar = Progress::of(progress, "fitting levels", counts.len(), "levels");
    let mut levels = Vec::with_capacity(counts.len());
    for (done, batch) in counts.chunks(threads.max(1)).enumerate() {
        let fitted = crate::method::piece_sums::parallel_map(batch.len(), threads, |i| {
            let cut = labels_at(&state.segmentation, &state.t1_labels, batch[i])?;
            let (written, _) = fit.labels(&setup, cut.clone());
            Ok(correction(batch[i], &cut, &written, arcs))
        });
        for level in fitted {
            levels.extend(level?);
        }
        bar.update((done * threads.max(1) + batch.len()).min(counts.len()), 0);
    }
    Ok(Some(levels))
}

/// `written` as a correction of `cut` (labels 0..count each), or None when they are the same.
/// `arcs`: the faces of every dual arc.
pub fn correction(
    count: usize,
    cut: &[u32],
    written: &[u32],
    arcs: &[[u32; 2]],
) -> Option<WrittenLevel> {
    if cut == written {
        return None;
    }
    let segments = written.iter().max().map_or(0, |&m| m as usize + 1);
    // Votes (cut label, written label), sorted: each cut label's runs, most faces first.
    let mut pairs: Vec<(u32, u32)> = cut.iter().copied().zip(written.iter().copied()).collect();
    pairs.sort_unstable();
    let mut remap = vec![0u32; count];
    for run in pairs.chunk_by(|a, b| a.0 == b.0) {
        let best = run
            .chunk_by(|a, b| a.1 == b.1)
            .max_by_key(|votes| (votes.len(), std::cmp::Reverse(votes[0].1)))
            .map_or(0, |votes| votes[0].1);
        if let Some(slot) = remap.get_mut(run[0].0 as usize) {
            *slot = best;
        }
    }
    let (faces, labels) = cut
        .iter()
        .zip(written)
        .enumerate()
        .filter(|&(_, (&c, &w))| remap.get(c as usize) != Some(&w))
        .map(|(f, (_, &w))| (f as u32, w))
        .unzip();
    let pairs = adjacent_pairs(arcs.iter().copied(), written)
        .into_iter()
        .flatten()
        .collect();
    Some(WrittenLevel {
        count,
        segments,
        remap,
        faces,
        labels,
        pairs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The labels a correction gives (what the page computes).
    fn apply(level: &WrittenLevel, cut: &[u32]) -> Vec<u32> {
        let mut out: Vec<u32> = cut.iter().map(|&c| level.remap[c as usize]).collect();
        for (&f, &l) in level.faces.iter().zip(&level.labels) {
            out[f as usize] = l;
        }
        out
    }

    #[test]
    fn a_correction_renames_the_cut_and_lists_the_faces_that_moved() {
        let cut = [0, 0, 0, 1, 1, 1, 2, 2];
        // Segment 1 written as 2 and 2 as 1 (numbered by lowest face after a border moved);
        // face 2 moved to the second segment, face 5 to the third.
        let written = [0, 0, 1, 1, 1, 2, 2, 2];
        // A strip: face i next to face i + 1.
        let arcs: Vec<[u32; 2]> = (0..7).map(|i| [i, i + 1]).collect();
        let level = correction(3, &cut, &written, &arcs).expect("they differ");
        assert_eq!(level.remap, [0, 1, 2]);
        assert_eq!(
            (level.faces.clone(), level.labels.clone()),
            (vec![2, 5], vec![1, 2])
        );
        assert_eq!(apply(&level, &cut), written);
        assert_eq!(level.segments, 3);
        assert_eq!(level.pairs, [0, 1, 1, 2]);
        assert_eq!(correction(3, &cut, &cut, &arcs), None);
    }

    #[test]
    fn a_sliver_without_vertices_is_written_one_segment_fewer() {
        // Cut segment 1 (face 3) is a sliver whose face joins segment 0 in the written labels;
        // segment 2 becomes 1.
        let cut = [0, 0, 0, 1, 2, 2];
        let written = [0, 0, 0, 0, 1, 1];
        let arcs: Vec<[u32; 2]> = (0..5).map(|i| [i, i + 1]).collect();
        let level = correction(3, &cut, &written, &arcs).expect("they differ");
        assert_eq!(level.segments, 2);
        assert_eq!(level.remap, [0, 0, 1]);
        assert!(level.faces.is_empty());
        assert_eq!(level.pairs, [0, 1]);
        assert_eq!(apply(&level, &cut), written);
    }
}
