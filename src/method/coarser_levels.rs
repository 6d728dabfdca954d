//! The levels coarser than the base: adjacent base segments merged afresh. First, a segment
//! that a neighbour's motion explains to within [`FOLLOWS`] times its own residual merges into
//! it, the closest follower first (a knuckle's skin ring with the link it moves with, parts
//! that move as one); then Ward's merge (the least ΔE first). The base's own thin skin rings
//! merge into their links before all of that ([`ring_followers`]).
//!
//! Why not the tree's own joins: the first merge may put a part's skin blend with the wrong
//! neighbour (a knuckle's ring with the finger's next link) and the base splits it off again;
//! undoing that split going coarser would give the ring back to the link it does not move with,
//! and spend a level on it while two fingers' links merge. Why not Ward alone: its costs are
//! areas times misfits, so a small fingertip merges with its link before a ring that barely
//! moves against its own. Why not the finer levels' rank (share × θ² × √ΔE × firmness²) for
//! every merge: far below the base it merges the first links of four fingers that curl
//! together into one band before each finger's links, where Ward keeps the fingers.

use crate::method::finer_levels::{relative_misfit, RIGID_MISFIT};
use crate::method::piece_sums::{residual, PieceSums};
use crate::method::refine::{frame_sums, total_misfit};
use crate::method::rigid::RigidFit;
use crate::method::rigid_merge::Join;
use crate::method::stopping::NOISE_PER_FRAME;
use crate::method::unionfind::UnionFind;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// A segment whose misfit under a neighbour's motion is at most this many times its own
/// residual follows that neighbour: a skin ring (a blend from 0 to 1 keeps a quarter of its
/// relative motion as its own residual, and following the nearer side costs four times that)
/// or parts moving as one. A rigid part strays from its neighbour's motion by its joint's whole
/// turn, far beyond its own near-zero residual. Over the 83 sets here anything from 7 to 15
/// gives the same labels at the true counts and gains on the levels below the base; 4 loses
/// two hands at their bone count, 30 loses the deeper levels.
pub const FOLLOWS: f64 = 10.0;

/// A segment of the agglomeration: its moments, residual and fitted motion per frame.
struct Segment {
    row: Vec<f64>,
    residual: f64,
    fits: Vec<RigidFit>,
    /// Neighbouring segments and the lowest arc to each.
    neighbours: BTreeMap<u32, u32>,
    version: u32,
}

impl Segment {
    fn new(row: Vec<f64>, frames: usize, neighbours: BTreeMap<u32, u32>) -> Segment {
        Segment {
            residual: residual(&row, None, frames),
            fits: (0..frames).map(|f| frame_sums(&row, f).fit()).collect(),
            row,
            neighbours,
            version: 0,
        }
    }
}

/// The merges of the segments of `rows` (a row per base segment) over `links` (segment,
/// segment, arc), followers first, then Ward's, until no two linked segments are left. Every
/// join names the lowest arc between the two segments it merges.
pub fn coarser_joins(rows: &PieceSums, links: &[(u32, u32, u32)]) -> Vec<Join> {
    let frames = rows.frames;
    let noise = NOISE_PER_FRAME * frames.max(1) as f64;
    let mut segments = linked_segments(rows, links);
    // Candidates keyed by (rank, lower segment, higher segment) with both versions, so a stale
    // pair (a side has merged since) is skipped when it comes up.
    let mut heap = BinaryHeap::new();
    let push = |heap: &mut BinaryHeap<_>, segments: &[Option<Segment>], a: u32, b: u32| {
        let (a, b) = (a.min(b), a.max(b));
        let (Some(sa), Some(sb)) = (&segments[a as usize], &segments[b as usize]) else {
            return;
        };
        heap.push(Reverse((
            rank(sa, sb, frames, noise),
            a,
            b,
            sa.version,
            sb.version,
        )));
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
        let (Some(sa), Some(sb)) = (segments[a as usize].take(), segments[b as usize].take())
        else {
            continue;
        };
        let Some(&arc) = sa.neighbours.get(&b) else {
            // Not reached: neighbours are kept on both sides.
            segments[a as usize] = Some(sa);
            segments[b as usize] = Some(sb);
            continue;
        };
        let row: Vec<f64> = sa.row.iter().zip(&sb.row).map(|(x, y)| x + y).collect();
        let mut neighbours = sa.neighbours;
        neighbours.remove(&b);
        for (&n, &arc) in &sb.neighbours {
            if n == a {
                continue;
            }
            let lowest = neighbours.entry(n).or_insert(arc);
            *lowest = (*lowest).min(arc);
            if let Some(other) = segments[n as usize].as_mut() {
                other.neighbours.remove(&b);
                let lowest = other.neighbours.entry(a).or_insert(arc);
                *lowest = (*lowest).min(arc);
            }
        }
        let mut union = Segment::new(row, frames, neighbours);
        union.version = sa.version + 1;
        joins.push(Join {
            arc,
            cost: (union.residual - sa.residual - sb.residual).max(0.0),
            weights: [sa.row[0], sb.row[0]],
            residual: union.residual,
        });
        let around: Vec<u32> = union.neighbours.keys().copied().collect();
        segments[a as usize] = Some(union);
        for n in around {
            push(&mut heap, &segments, a, n);
        }
    }
    joins
}

/// Every segment of `rows` with a neighbour over `links` (segment, segment, arc), with its fit;
/// None for one without (it never merges, so it needs no fit).
fn linked_segments(rows: &PieceSums, links: &[(u32, u32, u32)]) -> Vec<Option<Segment>> {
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
    neighbours
        .into_iter()
        .enumerate()
        .map(|(s, neighbours)| {
            (!neighbours.is_empty())
                .then(|| Segment::new(rows.row(s).to_vec(), rows.frames, neighbours))
        })
        .collect()
}

/// The base's skin rings, merged into the link each follows (the base then takes the finer
/// order's next splits in their place, so the count stays): a segment of `rows` that is soft
/// itself (relative misfit above [`RIGID_MISFIT`]; a rigid link that moves with its neighbour
/// is a part), `thin` (a band a face or two wide, its vertices mostly its neighbours'), and
/// that exactly one neighbour explains to within [`FOLLOWS`] times its own residual (where
/// several do, the motion does not say where it belongs: the Fox's neck in a clip where
/// little moves). The closest follower merges first; a segment another ring has merged into
/// is no longer a ring. On a coarse biped the ring between hip and thigh otherwise stands in
/// for the hip at the base, and the level above spends its split on the hip again.
pub fn ring_followers(rows: &PieceSums, links: &[(u32, u32, u32)], thin: &[bool]) -> Vec<Join> {
    let frames = rows.frames;
    let noise = NOISE_PER_FRAME * frames.max(1) as f64;
    let segments = linked_segments(rows, links);
    let mut rings: Vec<(u64, u32, u32)> = Vec::new();
    for (s, x) in segments.iter().enumerate() {
        let Some(x) = x.as_ref().filter(|_| thin.get(s).copied().unwrap_or(false)) else {
            continue;
        };
        if relative_misfit(&x.row, x.residual, frames) <= RIGID_MISFIT {
            continue;
        }
        let mut close = x.neighbours.keys().filter_map(|&n| {
            let y = segments[n as usize].as_ref()?;
            let ratio = follows(x, y, frames, noise);
            (ratio <= FOLLOWS).then_some((ratio, n))
        });
        if let (Some((ratio, n)), None) = (close.next(), close.next()) {
            rings.push((ratio.to_bits(), s as u32, n));
        }
    }
    rings.sort_unstable();
    let mut uf = UnionFind::new(rows.count);
    // Segments a ring has merged into (or that merged): neither can be a ring after.
    let mut merged = vec![false; rows.count];
    let mut sums: Vec<Option<Vec<f64>>> = vec![None; rows.count];
    let mut joins = Vec::new();
    for (_, ring, link) in rings {
        if merged[ring as usize] {
            continue;
        }
        let Some(x) = &segments[ring as usize] else {
            continue;
        };
        let Some(&arc) = x.neighbours.get(&link) else {
            continue;
        };
        let root = uf.find(link);
        let side = sums[root as usize]
            .take()
            .unwrap_or_else(|| rows.row(root as usize).to_vec());
        let side_residual = residual(&side, None, frames);
        let union: Vec<f64> = side.iter().zip(&x.row).map(|(a, b)| a + b).collect();
        let union_residual = residual(&union, None, frames);
        joins.push(Join {
            arc,
            cost: (union_residual - side_residual - x.residual).max(0.0),
            weights: [x.row[0], side[0]],
            residual: union_residual,
        });
        uf.union(ring, root);
        merged[ring as usize] = true;
        merged[link as usize] = true;
        sums[uf.find(ring) as usize] = Some(union);
    }
    joins
}

/// How closely `x` follows `y`: its misfit under `y`'s motion over its own residual.
fn follows(x: &Segment, y: &Segment, frames: usize, noise: f64) -> f64 {
    total_misfit(&x.row, frames, &y.fits) / x.residual.max(noise)
}

/// The rank of merging `a` and `b` (lower merges first): followers ([`FOLLOWS`]) by how
/// closely one follows the other, before every other pair by ΔE.
fn rank(a: &Segment, b: &Segment, frames: usize, noise: f64) -> (u8, u64) {
    let closest = follows(a, b, frames, noise).min(follows(b, a, frames, noise));
    if closest <= FOLLOWS {
        return (0, closest.to_bits());
    }
    let row: Vec<f64> = a.row.iter().zip(&b.row).map(|(x, y)| x + y).collect();
    let cost = (residual(&row, None, frames) - a.residual - b.residual).max(0.0);
    (1, cost.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::piece_sums::rows_from_sums;
    use crate::method::rigid::RigidSums;
    use glam::{DQuat, DVec3};

    /// Unit squares in a row along x, one segment each, of points (a 5 × 5 grid) weighing
    /// `weight[i]`; square i's point p goes to `motion(i, a, p)` in the frames of angle a = 0
    /// and 1; square i is linked to the next by arc i.
    fn squares(
        weight: &[f64],
        motion: impl Fn(usize, f64, DVec3) -> DVec3,
    ) -> (PieceSums, Vec<(u32, u32, u32)>) {
        let sums: Vec<Vec<RigidSums>> = (0..weight.len())
            .map(|i| {
                [0.0, 1.0]
                    .iter()
                    .map(|&a| {
                        let mut s = RigidSums::default();
                        for k in 0..25 {
                            let p = DVec3::new(
                                i as f64 + (k % 5) as f64 / 4.0,
                                (k / 5) as f64 / 4.0,
                                0.0,
                            );
                            s.add_point(weight[i], p, motion(i, a, p));
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        let links = (1..weight.len() as u32)
            .map(|i| (i - 1, i, i - 1))
            .collect();
        (rows_from_sums(&sums), links)
    }

    /// `p` turned about z by `angle` through the point (x, 0.5).
    fn turned(p: DVec3, x: f64, angle: f64) -> DVec3 {
        let hinge = DVec3::new(x, 0.5, 0.0);
        DQuat::from_rotation_z(angle) * (p - hinge) + hinge
    }

    fn arcs(joins: &[Join]) -> Vec<u32> {
        joins.iter().map(|j| j.arc).collect()
    }

    fn delta(rows: &PieceSums, a: usize, b: usize) -> f64 {
        let e = |r: &[f64]| residual(r, None, rows.frames);
        let union: Vec<f64> = rows
            .row(a)
            .iter()
            .zip(rows.row(b))
            .map(|(x, y)| x + y)
            .collect();
        e(&union) - e(rows.row(a)) - e(rows.row(b))
    }

    #[test]
    fn rigid_links_merge_by_ward_inside_before_the_joint_between_them() {
        // Two links (0+1 and 2+3) of rigid squares turning 1.5 rad apart; the left link's
        // squares 0.3 rad apart, the right's 1.0 (a planar chain): nothing follows another, so Ward merges the
        // left link first, then the right, the joint last.
        let rows = |left: f64, right: f64| {
            // A chain: square i turns by `relative[i]` about its left edge, carried by the ones
            // before it.
            let relative = [0.0, left, 1.5, right];
            squares(&[1.0; 4], |i, a, p| {
                (0..=i)
                    .rev()
                    .fold(p, |q, k| turned(q, k as f64, a * relative[k]))
            })
        };
        let (r, links) = rows(0.3, 1.0);
        assert_eq!(arcs(&coarser_joins(&r, &links)), vec![0, 2, 1]);
        let (r, links) = rows(1.0, 0.3);
        assert_eq!(arcs(&coarser_joins(&r, &links)), vec![2, 0, 1]);
    }

    #[test]
    fn a_skin_ring_merges_with_a_neighbour_before_a_small_jointed_tip() {
        // A still link (0), a ring (1) whose skin blends from the link's motion to the finger's
        // across it, the finger (2) turning 1 rad and a small tip (3) turning further. Ward's
        // ΔE is cheaper for the tip, an area times its misfit; the ring follows a neighbour to
        // within a few times its own residual, the rigid tip does not.
        let (rows, links) = squares(&[1.0, 0.5, 0.5, 0.0005], |i, a, p| match i {
            0 => p,
            1 => turned(p, 2.0, a * (p.x - 1.0)),
            2 => turned(p, 2.0, a),
            _ => turned(p, 3.0, 1.8 * a),
        });
        assert!(delta(&rows, 2, 3) < delta(&rows, 0, 1).min(delta(&rows, 1, 2)));
        let joins = coarser_joins(&rows, &links);
        assert_eq!(joins.len(), 3);
        assert!(joins[0].arc <= 1, "{:?}", arcs(&joins));
        let [a, b] = [joins[0].arc as usize, joins[0].arc as usize + 1];
        assert!((joins[0].cost - delta(&rows, a, b)).abs() < 1e-12);
        assert_eq!(joins[0].weights, [rows.row(a)[0], rows.row(b)[0]]);
    }

    #[test]
    fn unlinked_segments_stay_apart_and_the_lowest_arc_names_a_join() {
        // Squares 0-1 linked by arcs 5 and 3, square 2 alone.
        let (rows, _) = squares(&[1.0; 3], |i, a, p| turned(p, i as f64, a * i as f64));
        let joins = coarser_joins(&rows, &[(0, 1, 5), (1, 0, 3), (2, 2, 7)]);
        assert_eq!(arcs(&joins), vec![3]);
    }

    /// A still link (0), a ring (1) whose skin turns from the link's motion at x = 1 to half
    /// the finger's at x = 2, and the finger (2) turning 1 rad about x = 2.
    fn ring_between(ring_turn: f64) -> (PieceSums, Vec<(u32, u32, u32)>) {
        squares(&[1.0, 0.5, 0.5], |i, a, p| match i {
            0 => p,
            1 => turned(p, 2.0, a * ring_turn * (p.x - 1.0)),
            _ => turned(p, 2.0, a),
        })
    }

    #[test]
    fn a_thin_skin_ring_merges_into_the_one_link_it_follows() {
        let (rows, links) = ring_between(0.5);
        let joins = ring_followers(&rows, &links, &[false, true, false]);
        assert_eq!(arcs(&joins), vec![0]);
        assert_eq!(joins[0].weights, [rows.row(1)[0], rows.row(0)[0]]);
        assert!((joins[0].cost - delta(&rows, 0, 1)).abs() < 1e-12);
        // The same band where it owns most of its vertices is a part: it stays.
        assert!(ring_followers(&rows, &links, &[false; 3]).is_empty());
    }

    #[test]
    fn a_ring_that_two_neighbours_explain_stays() {
        // A band stretching along x (soft) between two still links: either explains it as well,
        // so the motion does not say where it belongs. Alone beside one link, it follows it.
        let (rows, links) = squares(&[1.0, 0.5, 1.0], |i, a, p| match i {
            1 => DVec3::new(1.0 + (p.x - 1.0) * (1.0 + 0.3 * a), p.y, p.z),
            _ => p,
        });
        let rigid_misfit = |s: usize| {
            let r = rows.row(s);
            relative_misfit(r, residual(r, None, rows.frames), rows.frames)
        };
        assert!(rigid_misfit(1) > RIGID_MISFIT);
        assert!(ring_followers(&rows, &links, &[true; 3]).is_empty());
        assert_eq!(
            arcs(&ring_followers(&rows, &links[..1], &[true; 3])),
            vec![0]
        );
    }

    #[test]
    fn a_rigid_segment_moving_with_its_neighbour_is_not_a_ring() {
        // Square 1 moves rigidly with square 0 (a part that moves as one with it in this clip).
        let (rows, links) = squares(&[1.0, 0.5, 0.5], |i, a, p| match i {
            2 => turned(p, 2.0, a),
            _ => turned(p, 0.0, 0.2 * a),
        });
        assert!(ring_followers(&rows, &links, &[true; 3]).is_empty());
    }
}
