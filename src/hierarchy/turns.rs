//! How far apart the two segments each join of a rigid run's hierarchy merges turn: the RMS over
//! the sampled frames of the angle between their fitted rotations. A rigger reading `levels`
//! sees which splits above the automatic count are joints the clip bends (a clavicle off the
//! chest, 15–20°) and which are skin rings (a few degrees).

use crate::method::finer_levels::{mean_squared_angle, node_turn, turn_frames};
use crate::method::piece_sums::{PieceSums, PER_FRAME, STATIC};
use crate::method::segmentation::Segmentation;
use crate::method::unionfind::UnionFind;

/// The two segments a join merges: their face counts and how far apart they turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoinTurn {
    /// Faces in each side, the smaller first.
    pub faces: [u32; 2],
    /// RMS over the sampled frames of the angle between the sides' fitted rotations, in
    /// degrees (a side of a triangle or two turns with its own shear: its angle says little).
    pub degrees: f64,
}

/// For every join of `seg`'s order (join k reaches the level of F − k − 1 segments), its two
/// sides, from the pieces' moments (`of_face`: each face's piece; `rows`: the pieces' moments);
/// `wanted(k)` says which joins to measure (each costs a rotation per sampled frame and side).
/// None for a join not wanted, a join inside a piece (its sides' moments are not kept) and a
/// sample without frames.
pub fn join_turns(
    seg: &Segmentation,
    of_face: &[u32],
    rows: &PieceSums,
    wanted: impl Fn(usize) -> bool,
) -> Vec<Option<JoinTurn>> {
    let order = seg.join_order();
    // Only the frames the turns are measured on are summed (16 at most).
    let mut sums = frames_kept(rows, &turn_frames(rows.frames));
    let kept: Vec<usize> = (0..sums.frames).collect();
    let mut uf = UnionFind::new(rows.count);
    let mut faces_of = vec![0u32; rows.count];
    for &p in of_face.iter().filter(|&&p| (p as usize) < rows.count) {
        faces_of[p as usize] += 1;
    }
    // Each union's moments sit in the row of the piece they were first added to.
    let mut row_of: Vec<u32> = (0..rows.count as u32).collect();
    order
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            let faces = seg.tree[j as usize].faces;
            let piece = |f: u32| of_face.get(f as usize).map(|&p| p as usize);
            let (Some(pa), Some(pb)) = (piece(faces[0]), piece(faces[1])) else {
                return None;
            };
            if pa >= rows.count || pb >= rows.count {
                return None;
            }
            let (ra, rb) = (uf.find(pa as u32), uf.find(pb as u32));
            if ra == rb {
                return None;
            }
            let (a, b) = (row_of[ra as usize] as usize, row_of[rb as usize] as usize);
            let (fa, fb) = (faces_of[a], faces_of[b]);
            let turn = (wanted(k) && !kept.is_empty()).then(|| {
                let angle = mean_squared_angle(
                    &node_turn(sums.row(a), &kept),
                    &node_turn(sums.row(b), &kept),
                );
                JoinTurn {
                    faces: [fa.min(fb), fa.max(fb)],
                    degrees: angle.sqrt().to_degrees(),
                }
            });
            sums.absorb(a, b);
            faces_of[a] = fa + fb;
            uf.union(ra, rb);
            row_of[uf.find(ra) as usize] = a as u32;
            turn
        })
        .collect()
}

/// `rows` with only the frames `kept`, in that order.
fn frames_kept(rows: &PieceSums, kept: &[usize]) -> PieceSums {
    let mut data = Vec::with_capacity(rows.count * (STATIC + kept.len() * PER_FRAME));
    for i in 0..rows.count {
        let row = rows.row(i);
        data.extend_from_slice(&row[..STATIC]);
        for &f in kept {
            let at = STATIC + f * PER_FRAME;
            data.extend_from_slice(&row[at..at + PER_FRAME]);
        }
    }
    PieceSums {
        count: rows.count,
        frames: kept.len(),
        data,
    }
}
