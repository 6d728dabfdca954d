//! The levels coarser than the base: adjacent base segments merged weakest joint first, by the
//! rank the finer levels split by ([`crate::method::finer_levels`]: share × θ² × √ΔE × firmness²,
//! here for any two neighbours, not only the two halves of one of the tree's joins).
//!
//! Why not the tree's own joins: the first merge may put a part's skin blend with the wrong
//! neighbour (a knuckle's ring with the finger's next link) and the base splits it off again;
//! undoing that split going coarser would give the ring back to the link it does not move with,
//! and spend a level on it while two fingers' links merge. Why not Ward (ΔE alone): its costs
//! are areas times misfits, so a small fingertip merges with its link before a ring that barely
//! moves against its own; the turn tells the joint from the blend at any size.

use crate::method::finer_levels::{mean_squared_angle, node_turn, relative_misfit, turn_frames};
use crate::method::piece_sums::{residual, PieceSums};
use crate::method::rigid_merge::Join;
use crate::method::stopping::NOISE_PER_FRAME;
use glam::DQuat;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// A segment of the agglomeration: its moments, residual, relative misfit and turns.
struct Segment {
    row: Vec<f64>,
    residual: f64,
    misfit: f64,
    turn: Vec<DQuat>,
    /// Neighbouring segments and the lowest arc to each.
    neighbours: BTreeMap<u32, u32>,
    version: u32,
}

/// The merges of the segments of `rows` (a row per base segment) over `links` (segment,
/// segment, arc), weakest joint first, until no two linked segments are left. Every join names
/// the lowest arc between the two segments it merges.
pub fn coarser_joins(rows: &PieceSums, links: &[(u32, u32, u32)]) -> Vec<Join> {
    let frames = rows.frames;
    let kept = turn_frames(frames);
    let noise = NOISE_PER_FRAME * frames.max(1) as f64;
    let mut neighbours: Vec<BTreeMap<u32, u32>> = vec![BTreeMap::new(); rows.count];
    for &(a, b, arc) in links {
        if a == b || a as usize >= rows.count || b as usize >= rows.count {
            continue;
        }
        for (x, y) in [(a, b), (b, a)] {
            let lowest = neighbours[x as usize].entry(y).or_insert(arc);
            *lowest = (*lowest).min(arc);
        }
    }
    // A segment without neighbours never merges: it needs no fit.
    let mut segments: Vec<Option<Segment>> = neighbours
        .into_iter()
        .enumerate()
        .map(|(s, neighbours)| {
            if neighbours.is_empty() {
                return None;
            }
            let row = rows.row(s).to_vec();
            let residual = residual(&row, None, frames);
            Some(Segment {
                misfit: relative_misfit(&row, residual, frames),
                turn: node_turn(&row, &kept),
                residual,
                row,
                neighbours,
                version: 0,
            })
        })
        .collect();
    // Candidates keyed by (score, lower segment, higher segment) with both versions, so a
    // stale pair (a side has merged since) is skipped when it comes up.
    let mut heap = BinaryHeap::new();
    let push = |heap: &mut BinaryHeap<_>, segments: &[Option<Segment>], a: u32, b: u32| {
        let (a, b) = (a.min(b), a.max(b));
        let (Some(sa), Some(sb)) = (&segments[a as usize], &segments[b as usize]) else {
            return;
        };
        let (score, _) = pair(sa, sb, frames, noise);
        heap.push(Reverse((score.to_bits(), a, b, sa.version, sb.version)));
    };
    for a in 0..segments.len() as u32 {
        let others: Vec<u32> = segments[a as usize]
            .as_ref()
            .map(|s| s.neighbours.range(a + 1..).map(|(&b, _)| b).collect())
            .unwrap_or_default();
        for b in others {
            push(&mut heap, &segments, a, b);
        }
    }
    let mut joins = Vec::new();
    while let Some(Reverse((_, a, b, va, vb))) = heap.pop() {
        let current = |s: u32, v: u32| {
            segments[s as usize]
                .as_ref()
                .is_some_and(|x| x.version == v)
        };
        if !current(a, va) || !current(b, vb) {
            continue;
        }
        let (Some(mut sa), Some(sb)) = (segments[a as usize].take(), segments[b as usize].take())
        else {
            continue;
        };
        let Some(&arc) = sa.neighbours.get(&b) else {
            // Not reached: neighbours are kept on both sides.
            segments[a as usize] = Some(sa);
            segments[b as usize] = Some(sb);
            continue;
        };
        let (_, union) = pair(&sa, &sb, frames, noise);
        joins.push(Join {
            arc,
            cost: union.cost,
            weights: [sa.row[0], sb.row[0]],
            residual: union.residual,
        });
        sa.row = union.row;
        sa.residual = union.residual;
        sa.misfit = union.misfit;
        sa.turn = node_turn(&sa.row, &kept);
        sa.version += 1;
        sa.neighbours.remove(&b);
        for (&n, &arc) in &sb.neighbours {
            if n == a {
                continue;
            }
            let lowest = sa.neighbours.entry(n).or_insert(arc);
            *lowest = (*lowest).min(arc);
            if let Some(other) = segments[n as usize].as_mut() {
                other.neighbours.remove(&b);
                let lowest = other.neighbours.entry(a).or_insert(arc);
                *lowest = (*lowest).min(arc);
            }
        }
        let around: Vec<u32> = sa.neighbours.keys().copied().collect();
        segments[a as usize] = Some(sa);
        for n in around {
            push(&mut heap, &segments, a, n);
        }
    }
    joins
}

/// Two segments' union: its moments, residual, relative misfit and ΔE.
struct Union {
    row: Vec<f64>,
    residual: f64,
    misfit: f64,
    cost: f64,
}

/// The rank of merging `a` and `b` (lower merges first) and their union.
fn pair(a: &Segment, b: &Segment, frames: usize, noise: f64) -> (f64, Union) {
    let row: Vec<f64> = a.row.iter().zip(&b.row).map(|(x, y)| x + y).collect();
    let residual = residual(&row, None, frames);
    let misfit = relative_misfit(&row, residual, frames);
    let cost = (residual - a.residual - b.residual).max(0.0);
    let explained = if cost <= noise || residual <= 0.0 {
        0.0
    } else {
        (cost / residual).min(1.0)
    };
    let turned = mean_squared_angle(&a.turn, &b.turn);
    let firmness = (misfit / a.misfit.max(b.misfit).max(f64::MIN_POSITIVE)).min(1.0);
    let score = explained * turned * cost.sqrt() * firmness * firmness;
    (
        score,
        Union {
            row,
            residual,
            misfit,
            cost,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::piece_sums::rows_from_sums;
    use crate::method::rigid::RigidSums;
    use glam::DVec3;

    /// Unit squares in a row along x, one segment each, of points weighing `weight[i]`,
    /// square i turning about z through the middle of its left edge by `turn[i][f]` in frame f;
    /// linked to the next by arc i.
    fn squares(weight: &[f64], turn: &[[f64; 2]]) -> (PieceSums, Vec<(u32, u32, u32)>) {
        let sums: Vec<Vec<RigidSums>> = (0..turn.len())
            .map(|i| {
                turn[i]
                    .iter()
                    .map(|&a| {
                        let mut s = RigidSums::default();
                        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)] {
                            let p = DVec3::new(i as f64 + x, y, 0.0);
                            let hinge = DVec3::new(i as f64, 0.5, 0.0);
                            s.add_point(
                                weight[i],
                                p,
                                DQuat::from_rotation_z(a) * (p - hinge) + hinge,
                            );
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        let links = (1..turn.len() as u32).map(|i| (i - 1, i, i - 1)).collect();
        (rows_from_sums(&sums), links)
    }

    fn arcs(joins: &[Join]) -> Vec<u32> {
        joins.iter().map(|j| j.arc).collect()
    }

    #[test]
    fn two_links_merge_inside_before_the_joint_between_them() {
        // Two links (0+1 and 2+3) turning 1.5 rad apart; the squares of the left link 0.3 rad
        // apart, of the right 1.0: the left link merges first, the joint last.
        let rows = |left: f64, right: f64| {
            squares(
                &[1.0; 4],
                &[
                    [0.0, 0.0],
                    [0.0, left],
                    [0.0, left + 1.5],
                    [0.0, left + 1.5 + right],
                ],
            )
        };
        let (r, links) = rows(0.3, 1.0);
        assert_eq!(arcs(&coarser_joins(&r, &links)), vec![0, 2, 1]);
        let (r, links) = rows(1.0, 0.3);
        assert_eq!(arcs(&coarser_joins(&r, &links)), vec![2, 0, 1]);
    }

    #[test]
    fn a_ring_that_moves_with_its_link_merges_before_a_small_jointed_tip() {
        // A link (0), a ring beside it turning 0.1 rad against it (1), a finger link (2)
        // turning 1.0 rad and its small tip (3) another 0.8. Ward's ΔE is cheaper for the tip,
        // an area times its misfit; the turn says the tip is a joint and the ring a blend.
        let (rows, links) = squares(
            &[1.0, 0.5, 0.0005, 0.0005],
            &[[0.0, 0.0], [0.0, 0.1], [0.0, 1.0], [0.0, 1.8]],
        );
        let frames = rows.frames;
        let delta = |a: usize, b: usize| {
            let e = |r: &[f64]| residual(r, None, frames);
            let union: Vec<f64> = rows
                .row(a)
                .iter()
                .zip(rows.row(b))
                .map(|(x, y)| x + y)
                .collect();
            e(&union) - e(rows.row(a)) - e(rows.row(b))
        };
        assert!(delta(2, 3) < delta(0, 1), "Ward would take the tip first");
        let joins = coarser_joins(&rows, &links);
        assert_eq!(arcs(&joins)[0], 0);
        assert_eq!(joins.len(), 3);
        assert!((joins[0].cost - delta(0, 1)).abs() < 1e-12);
        assert_eq!(joins[0].weights, [rows.row(0)[0], rows.row(1)[0]]);
    }

    #[test]
    fn unlinked_segments_stay_apart_and_the_lowest_arc_names_a_join() {
        // Squares 0-1 linked by arcs 5 and 3, square 2 alone.
        let (rows, _) = squares(&[1.0; 3], &[[0.0, 0.0], [0.0, 0.5], [0.0, 1.0]]);
        let joins = coarser_joins(&rows, &[(0, 1, 5), (1, 0, 3), (2, 2, 7)]);
        assert_eq!(arcs(&joins), vec![3]);
    }
}
