//! How far apart the two segments each join of a rigid run's hierarchy merges turn: the RMS over
//! the sampled frames of the angle between their fitted rotations. A rigger reading `levels`
//! sees which splits above the automatic count are joints the clip bends (a clavicle off the
//! chest, 15–20°) and which are skin rings (a few degrees).

use crate::io::state::State;
use crate::method::finer_levels::{mean_squared_angle, node_turn, turn_frames};
use crate::method::piece_sums::{PieceSums, PER_FRAME, STATIC};
use crate::method::segmentation::Segmentation;
use crate::method::unionfind::UnionFind;
use std::ops::RangeInclusive;

/// The two segments a join merges: their face counts and how far apart they turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoinTurn {
    /// Faces in each side, the smaller first.
    pub faces: [u32; 2],
    /// RMS over the sampled frames of the angle between the sides' fitted rotations, in
    /// degrees (a side of a triangle or two turns with its own shear: its angle says little).
    pub degrees: f64,
}

/// For each count of `counts`, the split that reaches it (the join from that count to one
/// fewer) on a state that keeps the rigid method's pieces; None per count where it is not known
/// (the fewest count, a split inside a piece), and None in all without pieces.
pub fn split_turns(state: &State, counts: RangeInclusive<usize>) -> Option<Vec<Option<JoinTurn>>> {
    let pieces = state.pieces.as_ref()?;
    let frames = state.sample.len();
    // Only the frames the turns are measured on are summed (16 at most), read from the state's
    // rows in place.
    let rows = frames_kept(
        &pieces.rows,
        state.piece_count(),
        frames,
        &turn_frames(frames),
    );
    let n = state.segmentation.face_count;
    // The split reaching count c undoes join n − c.
    let turns = join_turns(&state.segmentation, &pieces.of_face, rows, |k| {
        counts.contains(&(n - k))
    });
    Some(
        counts
            .map(|c| {
                n.checked_sub(c)
                    .and_then(|k| turns.get(k).copied().flatten())
            })
            .collect(),
    )
}

/// For every join of `seg`'s order (join k reaches the level of F − k − 1 segments), its two
/// sides, from the pieces' moments (`of_face`: each face's piece; `sums`: the pieces' moments,
/// summed into as the pieces join);
/// `wanted(k)` says which joins to measure (each costs a rotation per sampled frame and side).
/// None for a join not wanted, a join inside a piece (its sides' moments are not kept) and a
/// sample without frames.
fn join_turns(
    seg: &Segmentation,
    of_face: &[u32],
    mut sums: PieceSums,
    wanted: impl Fn(usize) -> bool,
) -> Vec<Option<JoinTurn>> {
    let kept: Vec<usize> = (0..sums.frames).collect();
    let count = sums.count;
    // Each union's moments and face count sit in its root piece's row.
    let mut uf = UnionFind::new(count);
    let mut faces_of = vec![0u32; count];
    for &p in of_face.iter().filter(|&&p| (p as usize) < count) {
        faces_of[p as usize] += 1;
    }
    let piece = |f: u32| {
        of_face
            .get(f as usize)
            .copied()
            .filter(|&p| (p as usize) < count)
    };
    seg.join_order()
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            let faces = seg.tree[j as usize].faces;
            let (pa, pb) = (piece(faces[0])?, piece(faces[1])?);
            let (ra, rb) = (uf.find(pa), uf.find(pb));
            if ra == rb {
                return None;
            }
            let (a, b) = (ra as usize, rb as usize);
            let turn = (wanted(k) && !kept.is_empty()).then(|| {
                let angle = mean_squared_angle(
                    &node_turn(sums.row(a), &kept),
                    &node_turn(sums.row(b), &kept),
                );
                let (fa, fb) = (faces_of[a], faces_of[b]);
                JoinTurn {
                    faces: [fa.min(fb), fa.max(fb)],
                    degrees: angle.sqrt().to_degrees(),
                }
            });
            uf.union(ra, rb);
            let root = uf.find(ra) as usize;
            let other = a + b - root;
            sums.absorb(root, other);
            faces_of[root] += faces_of[other];
            turn
        })
        .collect()
}

/// The moments of `count` pieces (`rows`, over `frames` frames) with only the frames `kept`, in
/// that order.
fn frames_kept(rows: &[f64], count: usize, frames: usize, kept: &[usize]) -> PieceSums {
    let n = STATIC + frames * PER_FRAME;
    let mut data = Vec::with_capacity(count * (STATIC + kept.len() * PER_FRAME));
    for row in rows.chunks_exact(n).take(count) {
        data.extend_from_slice(&row[..STATIC]);
        for &f in kept {
            let at = STATIC + f * PER_FRAME;
            data.extend_from_slice(&row[at..at + PER_FRAME]);
        }
    }
    PieceSums {
        count,
        frames: kept.len(),
        data,
    }
}
