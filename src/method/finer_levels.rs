//! The levels finer than the base: which of the joins inside the base segments to undo first.
//! Relabel undoes joins from the last, so the order of the inside joins decides what a user gets
//! from `relabel --segments N` above the automatic count, and which splits the automatic count
//! itself keeps (the rigid ones).
//!
//! The order is top down, splitting first every base segment whose split explains at
//! least [`RIGID_SPLIT`] of its misfit (the share ΔE / E(A ∪ B); those splits are rigid and
//! stay split at the automatic count), then, at each step, the segment whose split scores
//! highest on share × θ² × √ΔE, θ² being how far the two halves turn relative to each other
//! (the mean squared angle between their fitted rotations). The angle is what makes a joint a
//! joint at any size: a finger turns as far against the hand as a knee does against the thigh,
//! while neighbouring slices of a skin blend each turn a fraction of it. The share discounts
//! halves that are not rigid themselves (a sheared sliver's rotation means little), and √ΔE
//! how much surface the split actually moves. A split whose softer side strays more, relative
//! to its size, than the whole scores less by the square of the ratio (a slice of soft tissue
//! or a blend ring, not a link). Merges below the noise floor explain nothing.
//!
//! A split also stays split at the base when the segment is not rigid ([`RIGID_MISFIT`]), the
//! sides turn apart by [`JOINT_TURN`], and one side is rigid while the split explains at least
//! [`JOINT_SPLIT`] of the misfit, or one side is nearly rigid ([`NEAR_RIGID_MISFIT`]) while
//! the split explains at least [`NEAR_RIGID_SPLIT`]: a foot inside its shin, a finger on its
//! hand, a thigh above a bending knee (on a game mesh its skin blend is a large share of it).
//! When both sides are rigid, half the turn will do ([`RIGID_PAIR_TURN`]), and so it will when the
//! rigid side turns far more than it strays ([`TURN_OVER_STRAY`]). A side that is itself a joint
//! with a rigid side counts as rigid (a thumb of two links beside its hand). Where a split explains
//! less than [`JOINT_SPLIT`] but both sides are firmer than the whole (relative misfits below the
//! union's, as two links are and slices of soft tissue are not), a rigid side turning far beyond
//! its stray needs no share at all (an ear on a soft head), and a jointed side adds what its own
//! split explains (a head with two ears, a hand of several links).
//! Ward's costs are areas times misfits, so such small parts merge before the automatic count
//! is read; their misfit relative to their own size, and their turn, do not depend on their
//! size. A soft body (the Sumner cat: its parts stray 11–35 % of their radius from one rigid
//! motion) keeps the count the merge costs give, but for its tail tip (8 %, turning 1 rad²).
//!
//! A split that leaves a rigid link's skin blend as a segment of its own is undone
//! ([`InsideTree::undo_blend_splits`]). Then the base follows the finer order down while its next
//! split is a clean joint ([`InsideTree::split_clean_joints`]): on a game mesh a spine, tail or
//! neck is skin blend from end to end, so no side is rigid, yet its links turn apart. Where the
//! next split is not one but its segment sheds a side one level down cleanly (an ear Ward joined
//! to half of the head), the tree is re-rooted there and that split taken.
//!
//! Below the base, the base segments merge afresh, any two neighbours: followers first, then
//! Ward's ([`crate::method::coarser_levels`]). Above it, a split that
//! would leave a rigid link's skin blend as a segment of its own (the base's rule again) goes
//! to the end of the order, so the levels a user asks for are parts, not rings.
//!
//! [`inside_tree`] moves the slivers and finds the rigid and joint splits, all the base needs;
//! [`InsideTree::order`] ranks the rest, so it can run while the base's vertices are labelled.

use crate::method::ownership::{pieces_of, VertexPieces};
use crate::method::piece_sums::{parallel_map, residual, PieceSums};
use crate::method::refine::{blend_zones, frame_sums};
use crate::method::rigid_merge::{piece_key, Join, MemberKey};
use crate::method::stopping::NOISE_PER_FRAME;
use crate::method::unionfind::UnionFind;
use glam::DQuat;
use std::collections::BinaryHeap;

/// A base segment whose best split removes at least this share of its misfit is two rigid
/// bodies, not one part with a skin blend across it: it is split (see the module's notes).
pub const RIGID_SPLIT: f64 = 0.95;

/// A set whose relative misfit ([`relative_misfit`]) is at most this moves as one rigid body:
/// its vertices stray from one rigid motion by about 5 % of its radius (RMS), what a skin
/// blend at one end leaves. Soft tissue strays further (the Sumner cat's parts 11–35 %).
pub const RIGID_MISFIT: f64 = 3e-3;

/// A segment that is not rigid ([`RIGID_MISFIT`]) is split where one side is rigid, the split
/// removes at least this share of its misfit and the sides turn against each other by at least
/// [`JOINT_TURN`]: a part hidden inside another, such as a finger on its hand or a foot on its
/// shin, which Ward's area-weighted costs merge before the count is read.
pub const JOINT_SPLIT: f64 = 0.5;

/// A side at most this relative misfit (about 9.5 % of its radius, RMS) marks a joint when the
/// split removes at least [`NEAR_RIGID_SPLIT`] of the segment's misfit: the more of it a split
/// explains, the less rigid a side has to be. On the Sumner cat the tail tip (5.9e-3–7.6e-3 at
/// ×1, ×4 and ×16) passes and the next candidate (1.05e-2 at ×16) does not: its count is the
/// same at every resolution from 7.6e-3 to 1.05e-2, and this is the middle.
pub const NEAR_RIGID_MISFIT: f64 = 9e-3;

/// See [`NEAR_RIGID_MISFIT`].
pub const NEAR_RIGID_SPLIT: f64 = 0.75;

/// The mean squared angle (rad²) between the sides' rotations a joint split needs: about 18°
/// RMS over the sampled frames.
pub const JOINT_TURN: f64 = 0.1;

/// The turn a joint split needs when both sides are rigid: half of [`JOINT_TURN`], about 13°
/// RMS. A blend ring beside its rigid core is not rigid itself, so two rigid sides are two
/// bodies and the angle need only say that they move apart (a game quadruped's ankles and
/// wrists bend 15–17° RMS in some pose sets). Anything from 0.03 to 0.07 rad² gives the same
/// counts on every set here.
pub const RIGID_PAIR_TURN: f64 = JOINT_TURN / 2.0;

/// A rigid side turning against the other by at least this many times its own relative misfit
/// also needs only [`RIGID_PAIR_TURN`]: the turn moves it 9 times as far (RMS) as it strays from
/// one rigid motion, so the turn is the joint's and not the blend's. A game quadruped's hind feet
/// bend 0.058–0.075 rad² against shins whose blend rings keep them above [`RIGID_MISFIT`], with
/// ratios of 103–110; the Sumner cat's inner tail split, the nearest refusal, has 30–67. Anything
/// from 75 to 100 gives the same counts on every set here (60 splits the cat ×4 once more).
/// Such a side needs no share of the misfit either where both sides are firmer than the whole
/// (an ear on a soft head explains a third of the head's misfit).
pub const TURN_OVER_STRAY: f64 = 81.0;

/// Below [`JOINT_SPLIT`], a rigid side turning beyond its stray counts only where the whole's
/// relative misfit is at least this many times the side's. A low-poly spider's leg link has a
/// 16-vertex strip at one end, rigid (2.4e-3 and 2.9e-3 for the sides) and turning 0.39 rad²
/// against the rest by its ill-determined rotation, inside a whole that is nearly rigid itself
/// (3.3e-3: 1.4 times); the ears that need the rule sit on heads 3.2–9.7 times softer than they
/// are. Anything from 1.5 to 7 gives the same counts on every set here.
pub const SOFTER_WHOLE: f64 = 3.0;

/// The joins inside the base segments, slivers moved ([`absorb_slivers`]) and the rigid splits
/// found: all the base needs. The order of the finer levels comes after ([`InsideTree::order`]),
/// so it can be computed while the base's vertices are labelled.
pub struct InsideTree {
    joins: Vec<Join>,
    children: Vec<[usize; 2]>,
    owns: Vec<bool>,
    /// The inside nodes' moments (their pieces' rows added), a row per join.
    unions: Vec<f64>,
    /// The splits the base keeps (rigid bodies, joints, clean joints), top down, then the
    /// frontier they leave.
    splits: Vec<usize>,
    frontier: Vec<usize>,
    noise: f64,
}

/// The inside joins `joins` of pieces with moments `rows` as an [`InsideTree`].
pub fn inside_tree(
    joins: &[Join],
    rows: &PieceSums,
    tree: (&[[u32; 2]], &[u32]),
    around: &VertexPieces,
    threads: usize,
) -> InsideTree {
    let mut joins = joins.to_vec();
    let inside = joins.len();
    let pieces = rows.count;
    let (children, owns, changed) = absorb_slivers(&mut joins, tree, around);
    let unions = node_rows(rows, &children);
    if let Some(changed) = &changed {
        // The residuals of the nodes of every join the moves changed, and those joins' numbers.
        let mut need = vec![false; pieces + inside];
        for (j, &[a, b]) in children.iter().enumerate() {
            if changed[j] {
                for n in [a, b, pieces + j] {
                    need[n] = true;
                }
            }
        }
        let energy = parallel_map(pieces + inside, threads, |n| {
            if need[n] {
                residual(node_row(rows, &unions, n), None, rows.frames)
            } else {
                0.0
            }
        });
        let mut weight: Vec<f64> = (0..pieces).map(|p| rows.row(p)[0]).collect();
        for j in 0..inside {
            let [a, b] = children[j];
            weight.push(weight[a] + weight[b]);
            if changed[j] {
                let union = energy[pieces + j];
                joins[j].weights = [weight[a], weight[b]];
                joins[j].cost = (union - energy[a] - energy[b]).max(0.0);
                joins[j].residual = union;
            }
        }
    }
    let mut t = InsideTree {
        joins,
        children,
        owns,
        unions,
        splits: Vec::with_capacity(inside),
        frontier: Vec::new(),
        noise: NOISE_PER_FRAME * rows.frames.max(1) as f64,
    };
    // Top down from the base segments (ties by the later join first), the rigid splits.
    let mut is_child = vec![false; inside];
    for j in 0..inside {
        t.below(j).for_each(|c| is_child[c] = true);
    }
    let keyed = |j: usize, t: &InsideTree| (t.explained(j).to_bits(), j);
    let mut frontier: BinaryHeap<(u64, usize)> = (0..inside)
        .filter(|&j| !is_child[j])
        .map(|j| keyed(j, &t))
        .collect();
    let mut kept = Vec::new();
    while let Some((_, j)) = frontier.pop() {
        if t.splits_at_base(j, rows) {
            t.splits.push(j);
            let below: Vec<usize> = t.below(j).collect();
            frontier.extend(below.into_iter().map(|c| keyed(c, &t)));
        } else {
            kept.push(j);
        }
    }
    t.frontier = kept;
    t
}

impl InsideTree {
    /// Undoes every split of a rigid link ([`RIGID_MISFIT`]) from a side that is left a blend
    /// zone ([`blend_zones`]) as a base segment of its own: the skin blend between the link and
    /// its parent (a hip's ring beside the thigh, a knuckle's ring), turning half the joint's
    /// turn and fitting well enough to pass a joint's tests. The ring goes back with the link,
    /// as [`crate::method::refine`] treats the blend zones of the first merge. (A soft part
    /// beside a soft one, such as a game head between its neck and an ear, is not such a ring.)
    /// `adjacency` lists every piece's neighbouring pieces.
    pub fn undo_blend_splits(&mut self, rows: &PieceSums, adjacency: &[Vec<u32>]) {
        // A split undone can make its other side's neighbour a blend zone in turn.
        for _ in 0..UNDO_ROUNDS {
            let mut split = vec![false; self.joins.len()];
            for &j in &self.splits {
                split[j] = true;
            }
            let zones = self.blend_zones_at(&split, rows, adjacency);
            let undo: Vec<usize> = (self.splits.iter().copied())
                .filter(|&j| self.leaves_blend_ring(j, &split, &zones, rows))
                .collect();
            if undo.is_empty() {
                return;
            }
            // An undone split's kept children come back through it in the finer order.
            let mut below = vec![false; self.joins.len()];
            for &j in &undo {
                split[j] = false;
                self.below(j).for_each(|c| below[c] = true);
            }
            self.splits.retain(|&j| split[j]);
            self.frontier.retain(|&j| !below[j]);
            self.frontier.extend(undo);
        }
    }

    /// The pieces' labels with the joins marked in `split` undone (the base's segments, or a
    /// finer level's), and which of those segments are blend zones ([`blend_zones`]).
    fn blend_zones_at(
        &self,
        split: &[bool],
        rows: &PieceSums,
        adjacency: &[Vec<u32>],
    ) -> (Vec<u32>, Vec<bool>) {
        let pieces = rows.count;
        let mut uf = UnionFind::new(pieces);
        for (j, &[a, b]) in self.children.iter().enumerate() {
            if !split[j] {
                uf.union(self.first_piece(a, pieces), self.first_piece(b, pieces));
            }
        }
        let label = uf.labels();
        let blend = blend_zones(rows, adjacency, &label).blend;
        (label, blend)
    }

    /// Whether join `j`'s split leaves a blend zone split off a rigid link ([`RIGID_MISFIT`]):
    /// a side that is a whole segment (a piece, or a join not in `split`) and a blend zone by
    /// `zones` ([`InsideTree::blend_zones_at`] for the same `split`).
    fn leaves_blend_ring(
        &self,
        j: usize,
        split: &[bool],
        (label, blend): &(Vec<u32>, Vec<bool>),
        rows: &PieceSums,
    ) -> bool {
        let pieces = rows.count;
        let blend_side = |n: usize| {
            let mut piece = n;
            while piece >= pieces {
                if split[piece - pieces] {
                    return false;
                }
                piece = self.children[piece - pieces][0];
            }
            blend[label[piece] as usize]
        };
        let [a, b] = self.children[j];
        let beside = |ring: usize, link: usize| {
            blend_side(ring) && self.node_misfit(link, rows) <= RIGID_MISFIT
        };
        beside(a, b) || beside(b, a)
    }

    /// A piece inside node `n` (a piece, or the union of an inside join).
    fn first_piece(&self, mut n: usize, pieces: usize) -> u32 {
        while n >= pieces {
            n = self.children[n - pieces][0];
        }
        n as u32
    }

    /// Takes the finer levels' first splits into the base for as long as each is a clean joint
    /// ([`InsideTree::is_clean_joint`]), stopping at the first that is not. The order is
    /// [`InsideTree::order`]'s own (the same ranks from the same numbers), so the levels stay
    /// nested and the count the same at any resolution: the Sumner cat's next split is the same
    /// at ×1, ×4 and ×16 (explaining 82–86 % and turning 0.90–0.96 rad²), and the one after
    /// it fails at every resolution. Only the few nodes looked at get their turns.
    ///
    /// Where the next split is not a clean joint but the segment sheds one side of it one
    /// level down as one ([`InsideTree::best_reroot`]), that becomes the segment's split (and
    /// takes its place in the order by its own rank; at most [`MAX_REROOTS`]): Ward's
    /// area-weighted costs join a small rigid part to the nearest piece of its neighbour
    /// before that neighbour is whole (a low-poly quadruped's ear to half of its head), so the
    /// tree offers "ear and half the head | the other half" where the rig has "ear | head".
    /// The same arcs, so the levels stay nested; the cat's count does not move (none of its
    /// refused splits sheds a clean side).
    pub fn split_clean_joints(&mut self, rows: &PieceSums, tree: (&[[u32; 2]], &[u32])) {
        let kept = turn_frames(rows.frames);
        let mut clean = vec![false; self.joins.len()];
        let mut frontier: BinaryHeap<(u64, usize)> = std::mem::take(&mut self.frontier)
            .into_iter()
            .map(|j| self.rank_split(j, rows, &kept, &mut clean))
            .collect();
        let mut rerooted = 0;
        while let Some(&(_, j)) = frontier.peek() {
            if !clean[j] {
                // The segment may still shed a side one level down (an ear its Ward tree
                // joined to half of the head first): that split becomes its own.
                let Some(r) = (rerooted < MAX_REROOTS)
                    .then(|| self.best_reroot(j, rows, &kept, tree))
                    .flatten()
                else {
                    break;
                };
                rerooted += 1;
                self.reroot(r, rows);
                frontier.pop();
                frontier.push(self.rank_split(j, rows, &kept, &mut clean));
                // The same numbers `best_reroot` passed: it now ranks with the others.
                debug_assert!(clean[j], "a re-rooted split is a clean joint");
                continue;
            }
            frontier.pop();
            self.splits.push(j);
            let below: Vec<usize> = self.below(j).collect();
            frontier.extend(
                below
                    .into_iter()
                    .map(|c| self.rank_split(c, rows, &kept, &mut clean)),
            );
        }
        self.frontier = frontier.into_iter().map(|(_, j)| j).collect();
    }

    /// Join `j`'s finer-order rank and whether it is a clean joint (into `clean[j]`).
    fn rank_split(
        &self,
        j: usize,
        rows: &PieceSums,
        kept: &[usize],
        clean: &mut [bool],
    ) -> (u64, usize) {
        let [a, b] = self.children[j];
        let (score, is_clean) = if self.explained(j) > 0.0 {
            let misfit = [a, b, rows.count + j].map(|n| self.node_misfit(n, rows));
            let turn = |n: usize| node_turn(node_row(rows, &self.unions, n), kept);
            let turned = mean_squared_angle(&turn(a), &turn(b));
            (
                self.split_score(j, misfit, turned),
                self.is_clean_joint(j, misfit, turned),
            )
        } else {
            (0.0, false)
        };
        clean[j] = is_clean;
        (score.to_bits(), j)
    }

    /// The clean joint ([`InsideTree::is_clean_joint`]) that splits join `j` = (c, y) one
    /// level down, shedding a side `e` of c = (e, h) from the whole (the arc of `j` joining h,
    /// not e, to y, so that h and y stay one set): the [`Reroot`] that makes it `j`'s split,
    /// the best by [`InsideTree::split_score`] if several are.
    fn best_reroot(
        &self,
        j: usize,
        rows: &PieceSums,
        kept: &[usize],
        (arc_faces, of_face): (&[[u32; 2]], &[u32]),
    ) -> Option<Reroot> {
        let pieces = rows.count;
        let frames = rows.frames;
        let whole = self.node_misfit(pieces + j, rows);
        let union_energy = self.joins[j].residual;
        let arc_pieces = arc_faces[self.joins[j].arc as usize].map(|f| of_face[f as usize]);
        let mut best: Option<(f64, Reroot)> = None;
        for (side, c) in self.children[j].into_iter().enumerate() {
            let Some(ci) = c.checked_sub(pieces) else {
                continue;
            };
            let y = self.children[j][1 - side];
            for (pick, e) in self.children[ci].into_iter().enumerate() {
                let h = self.children[ci][1 - pick];
                if !self.owns[e] || !(self.owns[h] || self.owns[y]) {
                    continue;
                }
                if self
                    .pieces_under(e, pieces)
                    .iter()
                    .any(|p| arc_pieces.contains(p))
                {
                    continue;
                }
                let rest: Vec<f64> = node_row(rows, &self.unions, h)
                    .iter()
                    .zip(node_row(rows, &self.unions, y))
                    .map(|(p, q)| p + q)
                    .collect();
                let rest_energy = residual(&rest, None, frames);
                let e_row = node_row(rows, &self.unions, e);
                let e_energy = self.node_energy(e, rows);
                let cost = (union_energy - e_energy - rest_energy).max(0.0);
                if cost <= self.noise || union_energy <= 0.0 {
                    continue;
                }
                let share = (cost / union_energy).min(1.0);
                let misfit = [
                    relative_misfit(e_row, e_energy, frames),
                    relative_misfit(&rest, rest_energy, frames),
                    whole,
                ];
                let turned = mean_squared_angle(&node_turn(e_row, kept), &node_turn(&rest, kept));
                if !clean_joint(share, misfit, turned) {
                    continue;
                }
                let score = score_of(share, misfit, turned, cost);
                if best.as_ref().is_none_or(|b| score > b.0) {
                    let reroot = Reroot {
                        outer: j,
                        inner: ci,
                        shed: e,
                        kept: [h, y],
                        rest,
                        rest_energy,
                    };
                    best = Some((score, reroot));
                }
            }
        }
        best.map(|(_, r)| r)
    }

    /// Makes `r.shed` the side of `r.outer`'s split: the inner join becomes the rest of the
    /// whole (by the outer join's arc), the outer one sheds the side (by the inner's arc). In
    /// place: the inner join's number now names the rest, so the joins are no longer in
    /// merge order, which nothing after [`inside_tree`] needs.
    fn reroot(&mut self, r: Reroot, rows: &PieceSums) {
        let pieces = rows.count;
        let [h, y] = r.kept;
        let weight = |t: &Self, n: usize| node_row(rows, &t.unions, n)[0];
        let (inner, outer) = (self.joins[r.inner], self.joins[r.outer]);
        let shed_energy = self.node_energy(r.shed, rows);
        self.joins[r.inner] = Join {
            arc: outer.arc,
            cost: (r.rest_energy - self.node_energy(h, rows) - self.node_energy(y, rows)).max(0.0),
            weights: [weight(self, h), weight(self, y)],
            residual: r.rest_energy,
        };
        self.joins[r.outer] = Join {
            arc: inner.arc,
            cost: (outer.residual - shed_energy - r.rest_energy).max(0.0),
            weights: [weight(self, r.shed), r.rest[0]],
            residual: outer.residual,
        };
        self.children[r.inner] = [h, y];
        self.children[r.outer] = [r.shed, pieces + r.inner];
        self.owns[pieces + r.inner] = self.owns[h] || self.owns[y];
        let width = rows.row_len();
        self.unions[r.inner * width..(r.inner + 1) * width].copy_from_slice(&r.rest);
    }

    /// A node's residual: a piece's own, a join's union's.
    fn node_energy(&self, n: usize, rows: &PieceSums) -> f64 {
        match n.checked_sub(rows.count) {
            Some(k) => self.joins[k].residual,
            None => residual(rows.row(n), None, rows.frames),
        }
    }

    /// The pieces inside node `n`.
    fn pieces_under(&self, n: usize, pieces: usize) -> Vec<u32> {
        let mut out = Vec::new();
        let mut stack = vec![n];
        while let Some(m) = stack.pop() {
            match m.checked_sub(pieces) {
                None => out.push(m as u32),
                Some(k) => stack.extend(self.children[k]),
            }
        }
        out
    }

    /// A joint by the turn alone: the sides of join `j` turn apart by [`JOINT_TURN`] and are
    /// both firmer than a whole that is not rigid (relative to their own sizes, as links are and
    /// slices of soft tissue or blend rings are not), and either the split explains at least
    /// [`JOINT_SPLIT`] of the whole's misfit or one side is rigid inside a whole
    /// [`SOFTER_WHOLE`] times softer (an ear on a soft head explains little of the head's
    /// misfit). `misfit` holds the relative misfits of the two sides and the whole.
    fn is_clean_joint(&self, j: usize, misfit: [f64; 3], turned: f64) -> bool {
        clean_joint(self.explained(j), misfit, turned)
    }

    /// The finer levels' rank of join `j`'s split (see the module's notes) from the relative
    /// misfits of its sides and whole and their turn apart.
    fn split_score(&self, j: usize, misfit: [f64; 3], turned: f64) -> f64 {
        // A side softer than the whole (relative to its own size) is a slice of soft tissue
        // or a blend ring rather than a link: such a split ranks lower by the square of how
        // much softer its softer side is.
        score_of(self.explained(j), misfit, turned, self.joins[j].cost)
    }
}

/// [`InsideTree::is_clean_joint`] for a split explaining `share` of its whole's misfit.
fn clean_joint(share: f64, misfit: [f64; 3], turned: f64) -> bool {
    let [a, b, whole] = misfit;
    let (cleanest, softest) = (a.min(b), a.max(b));
    let explains =
        share >= JOINT_SPLIT || (cleanest <= RIGID_MISFIT && whole >= SOFTER_WHOLE * cleanest);
    explains && whole > RIGID_MISFIT && softest <= whole && turned >= JOINT_TURN
}

/// A join's split moved one level down ([`InsideTree::best_reroot`]): `outer` sheds `shed`,
/// `inner` becomes the rest (`kept`, with moments `rest`).
struct Reroot {
    outer: usize,
    inner: usize,
    shed: usize,
    kept: [usize; 2],
    rest: Vec<f64>,
    rest_energy: f64,
}

/// [`InsideTree::split_score`] from a split's share, misfits, turn and cost.
fn score_of(share: f64, misfit: [f64; 3], turned: f64, cost: f64) -> f64 {
    let [a, b, whole] = misfit;
    let firmness = (whole / a.max(b).max(f64::MIN_POSITIVE)).min(1.0);
    share * turned * cost.max(0.0).sqrt() * firmness * firmness
}

/// At most this many re-rooted splits ([`InsideTree::split_clean_joints`]) per run.
const MAX_REROOTS: usize = 8;

/// The finer levels checked for a blend ring ([`InsideTree::order`]; only splits with a rigid
/// side can leave one). Each check labels every piece and fits every segment, so the cap keeps
/// the order's cost linear; 8, 24 and 64 give the same answers at the true counts on every set
/// here.
const BLEND_LEVELS: usize = 32;

/// At most this many rounds of [`InsideTree::undo_blend_splits`].
const UNDO_ROUNDS: usize = 8;

/// Residual over spread: the misfit of one rigid motion per frame relative to the set's own
/// size (Σ w |p − p̄|² at rest), per frame. Dimensionless, and the same at any resolution.
pub fn relative_misfit(row: &[f64], residual: f64, frames: usize) -> f64 {
    let (w, p, pp) = (row[0], [row[1], row[2], row[3]], row[4]);
    let spread = pp - (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) / w.max(f64::MIN_POSITIVE);
    if spread <= 0.0 {
        0.0
    } else {
        residual / (frames.max(1) as f64 * spread)
    }
}

impl InsideTree {
    /// The joins below join `j` (its children that are not pieces).
    fn below(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        let pieces = self.owns.len() - self.joins.len();
        self.children[j]
            .into_iter()
            .filter_map(move |n| n.checked_sub(pieces))
    }

    /// The share of its union's misfit join `j`'s split removes (0 for noise and slivers).
    fn explained(&self, j: usize) -> f64 {
        let Join { cost, residual, .. } = self.joins[j];
        let [a, b] = self.children[j];
        if cost <= self.noise || residual <= 0.0 || !(self.owns[a] && self.owns[b]) {
            0.0
        } else {
            (cost / residual).min(1.0)
        }
    }

    /// Whether join `j`'s split stays split at the base: two rigid bodies ([`RIGID_SPLIT`]), or
    /// a joint ([`InsideTree::is_joint`]).
    fn splits_at_base(&self, j: usize, rows: &PieceSums) -> bool {
        self.explained(j) >= RIGID_SPLIT || self.is_joint(j, rows, true)
    }

    /// Whether join `j`'s split is a joint inside a segment that is not rigid
    /// ([`RIGID_MISFIT`]): it explains at least [`JOINT_SPLIT`] of the misfit, the sides turn
    /// apart by [`JOINT_TURN`] ([`RIGID_PAIR_TURN`] for two rigid sides, or for a rigid side
    /// turning [`TURN_OVER_STRAY`] times its misfit) and one side is rigid. Below that share,
    /// where both sides are firmer than the whole, such a far-turning rigid side is enough.
    /// At the segment's own split (`outer`) a side also counts when it is nearly rigid and the
    /// split explains [`NEAR_RIGID_SPLIT`], or when it is itself such a joint with a rigid side:
    /// a two-link thumb beside its hand and finger, neither half of which is rigid; such a side
    /// also adds its own split's share where the split alone explains too little (both sides
    /// firmer than the whole again). One level
    /// only: deeper, the Sumner cat's soft body starts to cascade (at ×1 a split explaining
    /// 50.2 % of its segment's misfit passes through two levels).
    fn is_joint(&self, j: usize, rows: &PieceSums, outer: bool) -> bool {
        let share = self.explained(j);
        let pieces = rows.count;
        let misfit = |n: usize| self.node_misfit(n, rows);
        if share <= 0.0 {
            return false;
        }
        let union = misfit(pieces + j);
        if union <= RIGID_MISFIT {
            return false;
        }
        let [a, b] = self.children[j];
        let (misfit_a, misfit_b) = (misfit(a), misfit(b));
        let (cleanest, softest) = (misfit_a.min(misfit_b), misfit_a.max(misfit_b));
        let jointed = |n: usize| {
            outer
                && n.checked_sub(pieces)
                    .is_some_and(|k| self.is_joint(k, rows, false))
        };
        let turned = || {
            let kept = turn_frames(rows.frames);
            let turn = |n: usize| node_turn(node_row(rows, &self.unions, n), &kept);
            mean_squared_angle(&turn(a), &turn(b))
        };
        // A rigid side whose turn moves it far beyond its own stray.
        let far_turning = |turned: f64| {
            cleanest <= RIGID_MISFIT && turned >= RIGID_PAIR_TURN.max(TURN_OVER_STRAY * cleanest)
        };
        let mut known = None;
        if share < JOINT_SPLIT {
            // Below half, only where both sides are firmer than the whole (relative to their
            // own sizes), as two links are and slices of soft tissue or a blend ring are not.
            if softest >= union {
                return false;
            }
            // An ear on a soft head explains little of the head's misfit, yet it is rigid and
            // turns far beyond its stray: no share is needed then, if the whole is clearly
            // softer than the rigid side (a sliver's ill-determined turn inside a nearly rigid
            // whole is no joint).
            if union >= SOFTER_WHOLE * cleanest && far_turning(turned()) {
                return true;
            }
            // A head with two ears: its top split takes off one ear and explains too little,
            // but the side left is itself a joint; count what that side's split explains too.
            if !outer {
                return false;
            }
            let (jointed_a, jointed_b) = (jointed(a), jointed(b));
            let inner = |n: usize, on: bool| {
                if on {
                    self.joins[n - pieces].cost.max(0.0)
                } else {
                    0.0
                }
            };
            let Join { cost, residual, .. } = self.joins[j];
            let through = (cost + inner(a, jointed_a) + inner(b, jointed_b)) / residual;
            if through < JOINT_SPLIT {
                return false;
            }
            known = Some(jointed_a || jointed_b);
        }
        let side = if outer && share >= NEAR_RIGID_SPLIT {
            NEAR_RIGID_MISFIT
        } else {
            RIGID_MISFIT
        };
        if cleanest > side && !known.unwrap_or_else(|| jointed(a) || jointed(b)) {
            return false;
        }
        // A rigid core leaves a skin blend beside it that also fits well; the blend turns a
        // fraction of the joint, a part hidden inside another the whole of it.
        let turned = turned();
        let needed = if softest <= RIGID_MISFIT || far_turning(turned) {
            RIGID_PAIR_TURN
        } else {
            JOINT_TURN
        };
        turned >= needed
    }

    /// The relative misfit of node `n` (a piece, or the union of an inside join).
    fn node_misfit(&self, n: usize, rows: &PieceSums) -> f64 {
        let row = node_row(rows, &self.unions, n);
        relative_misfit(row, self.node_energy(n, rows), rows.frames)
    }

    /// The inside joins the base keeps (all but the rigid splits).
    pub fn base_joins(&self) -> impl Iterator<Item = &Join> + '_ {
        let mut split = vec![false; self.joins.len()];
        for &j in &self.splits {
            split[j] = true;
        }
        self.joins
            .iter()
            .zip(split)
            .filter_map(|(join, split)| (!split).then_some(join))
    }

    /// The base's own inside joins in the order the levels undo them from the last (finest
    /// split first), and how many splits the base keeps (the levels below the base merge its
    /// segments afresh: [`crate::method::coarser_levels`]).
    pub fn order(
        self,
        rows: &PieceSums,
        adjacency: &[Vec<u32>],
        threads: usize,
    ) -> (Vec<Join>, usize) {
        let pieces = rows.count;
        let mut need = vec![false; pieces + self.joins.len()];
        for &[a, b] in &self.children {
            if self.owns[a] && self.owns[b] {
                need[a] = true;
                need[b] = true;
            }
        }
        let turns = node_turns(rows, &self.unions, &need, threads);
        let frames = turn_frames(rows.frames).len();
        let turn = |n: usize| &turns[n * frames..(n + 1) * frames];
        let misfits = parallel_map(need.len(), threads, |n| {
            if need[n] || n >= pieces {
                self.node_misfit(n, rows)
            } else {
                0.0
            }
        });
        let finer = |j: usize| {
            let [a, b] = self.children[j];
            let misfit = [misfits[a], misfits[b], misfits[pieces + j]];
            let score = self.split_score(j, misfit, mean_squared_angle(turn(a), turn(b)));
            (score.to_bits(), j)
        };
        let mut frontier: BinaryHeap<(u64, usize)> =
            self.frontier.iter().map(|&j| finer(j)).collect();
        let mut done = vec![false; self.joins.len()];
        for &j in &self.splits {
            done[j] = true;
        }
        let rigid = self.splits.len();
        let mut splits = Vec::with_capacity(self.joins.len() - rigid);
        // The first finer levels do not leave a rigid link's skin blend as a segment of its own
        // (the base's rule, `undo_blend_splits`): such a split goes to the end of the order.
        let mut deferred = vec![false; self.joins.len()];
        while let Some((_, j)) = frontier.pop() {
            let [a, b] = self.children[j];
            let rigid_side = misfits[a].min(misfits[b]) <= RIGID_MISFIT;
            if rigid_side && !deferred[j] && splits.len() < BLEND_LEVELS {
                done[j] = true;
                let zones = self.blend_zones_at(&done, rows, adjacency);
                if self.leaves_blend_ring(j, &done, &zones, rows) {
                    done[j] = false;
                    deferred[j] = true;
                    frontier.push((0, j));
                    continue;
                }
            }
            done[j] = true;
            splits.push(j);
            frontier.extend(self.below(j).filter(|&c| !done[c]).map(finer));
        }
        (splits.iter().rev().map(|&j| self.joins[j]).collect(), rigid)
    }
}

/// The two segments every join merged, as nodes: pieces, then joins by index.
fn join_children(
    joins: &[Join],
    (arc_faces, of_face): (&[[u32; 2]], &[u32]),
    pieces: usize,
) -> Vec<[usize; 2]> {
    let mut uf = UnionFind::new(pieces);
    let mut node_of_root: Vec<usize> = (0..pieces).collect();
    let mut children = Vec::with_capacity(joins.len());
    for (j, join) in joins.iter().enumerate() {
        let [fa, fb] = arc_faces[join.arc as usize];
        let (pa, pb) = (of_face[fa as usize], of_face[fb as usize]);
        let (ra, rb) = (uf.find(pa), uf.find(pb));
        children.push([node_of_root[ra as usize], node_of_root[rb as usize]]);
        uf.union(pa, pb);
        node_of_root[uf.find(pa) as usize] = pieces + j;
    }
    children
}

/// Reorders `joins` (the inside ones) so that a sliver, a side without a vertex of its own
/// ([`VertexPieces::owners`]), joins the other side as soon as it is whole, merging with whatever part
/// of that side its arc then touches: the same arcs, so the same segments at the base, but a
/// coarse mesh's stray triangles sit deep in the tree instead of in front of the joints (the
/// Fox's neck otherwise sheds a triangle per level). Returns the join tree's children, which
/// nodes own a vertex, and, if any join moved, which joins now merge other sets than before
/// (their costs are stale).
fn absorb_slivers(
    joins: &mut [Join],
    tree: (&[[u32; 2]], &[u32]),
    around: &VertexPieces,
) -> (Vec<[usize; 2]>, Vec<bool>, Option<Vec<bool>>) {
    let pieces = pieces_of(tree.1);
    let children = join_children(joins, tree, pieces);
    let owns = around.owners(tree, joins, &children);
    // Join j stays at 2j + 2; a sliver's join goes right after the join that completed the
    // sliver (2c + 3), or first of all for a sliver that is one piece.
    let mut key: Vec<(usize, usize)> = (0..joins.len()).map(|j| (2 * j + 2, j)).collect();
    for (j, &[a, b]) in children.iter().enumerate() {
        if owns[a] != owns[b] {
            let sliver = if owns[a] { b } else { a };
            key[j].0 = sliver.checked_sub(pieces).map_or(1, |c| 2 * c + 3);
        }
    }
    key.sort_unstable();
    if key.iter().enumerate().all(|(i, k)| k.1 == i) {
        return (children, owns, None);
    }
    let order: Vec<Join> = key.iter().map(|k| joins[k.1]).collect();
    joins.copy_from_slice(&order);
    let moved_children = join_children(joins, tree, pieces);
    let owns = around.owners(tree, joins, &moved_children);
    // A join is unchanged when it merges the same two sets as before: compared by membership
    // sums of random piece keys.
    let members = |children: &[[usize; 2]]| {
        let mut sum: Vec<MemberKey> = (0..pieces).map(piece_key).collect();
        for &[a, b] in children {
            sum.push(sum[a].wrapping_add(sum[b]));
        }
        sum
    };
    let (old, new) = (members(&children), members(&moved_children));
    let sides = |sum: &[MemberKey], [a, b]: [usize; 2]| (sum[a].min(sum[b]), sum[a].max(sum[b]));
    let changed = key
        .iter()
        .enumerate()
        .map(|(k, &(_, j))| sides(&new, moved_children[k]) != sides(&old, children[j]))
        .collect();
    (moved_children, owns, Some(changed))
}

/// The inside nodes' moments, a row per join: its two children's rows added.
fn node_rows(rows: &PieceSums, children: &[[usize; 2]]) -> Vec<f64> {
    let (pieces, n) = (rows.count, rows.row_len());
    let mut unions = vec![0.0; children.len() * n];
    for (j, &[a, b]) in children.iter().enumerate() {
        let (done, rest) = unions.split_at_mut(j * n);
        let row = |x: usize| match x.checked_sub(pieces) {
            None => rows.row(x),
            Some(k) => &done[k * n..(k + 1) * n],
        };
        for ((u, x), y) in rest[..n].iter_mut().zip(row(a)).zip(row(b)) {
            *u = x + y;
        }
    }
    unions
}

/// Node `i`'s moments: a piece's row, or a join's union.
fn node_row<'a>(rows: &'a PieceSums, unions: &'a [f64], i: usize) -> &'a [f64] {
    let n = rows.row_len();
    match i.checked_sub(rows.count) {
        None => rows.row(i),
        Some(k) => &unions[k * n..(k + 1) * n],
    }
}

/// Every node's fitted rotation in the frames of [`turn_frames`] where `need` asks (identity
/// elsewhere), frames per node.
fn node_turns(rows: &PieceSums, unions: &[f64], need: &[bool], threads: usize) -> Vec<DQuat> {
    let kept = turn_frames(rows.frames);
    let per_node = parallel_map(need.len(), threads, |i| {
        if !need[i] {
            return vec![DQuat::IDENTITY; kept.len()];
        }
        node_turn(node_row(rows, unions, i), &kept)
    });
    per_node.concat()
}

/// A node's fitted rotation in each of the frames `kept` ([`turn_frames`]).
pub(crate) fn node_turn(row: &[f64], kept: &[usize]) -> Vec<DQuat> {
    kept.iter()
        .map(|&f| frame_sums(row, f).rotation())
        .collect()
}

/// The sampled frames the turns are measured on: all of them up to [`TURN_FRAMES`], else that
/// many spread evenly (a 32-frame sample costs half the rotations, and the ranking of splits
/// barely moves: cheburashka's 17 frames at 16 give 0.446/0.800/0.808 at 11 against
/// 0.442/0.738/0.807 with all, the other sets the same).
pub(crate) fn turn_frames(frames: usize) -> Vec<usize> {
    if frames <= TURN_FRAMES {
        (0..frames).collect()
    } else {
        (0..TURN_FRAMES).map(|i| i * frames / TURN_FRAMES).collect()
    }
}

/// At most this many frames for the turns ([`turn_frames`]).
const TURN_FRAMES: usize = 16;

/// Mean over frames of the squared angle (radians) between two rotation sequences.
pub(crate) fn mean_squared_angle(a: &[DQuat], b: &[DQuat]) -> f64 {
    let total: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            let theta = 2.0 * x.dot(*y).abs().min(1.0).acos();
            theta * theta
        })
        .sum();
    total / a.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use crate::method::piece_sums::rows_from_sums;

    /// The inside joins (the first `inside` of `joins`) in the levels' order, then the rest.
    fn split_order(
        joins: Vec<Join>,
        inside: usize,
        rows: &PieceSums,
        tree: (&[[u32; 2]], &[u32]),
        mesh: (&Mesh, Option<&[u32]>),
        threads: usize,
    ) -> (Vec<Join>, usize) {
        let around = VertexPieces::new(mesh.0, mesh.1, tree.1);
        let (mut out, rigid) = inside_tree(&joins[..inside], rows, tree, &around, threads).order(
            rows,
            &row_adjacency(rows.count),
            threads,
        );
        out.extend_from_slice(&joins[inside..]);
        (out, rigid)
    }
    use crate::method::rigid::RigidSums;
    use glam::DVec3;

    /// The neighbours of `count` pieces in a row (the squares of [`fans`]).
    fn row_adjacency(count: usize) -> Vec<Vec<u32>> {
        (0..count)
            .map(|i| {
                let beside = [i.checked_sub(1), Some(i + 1).filter(|&n| n < count)];
                beside.into_iter().flatten().map(|n| n as u32).collect()
            })
            .collect()
    }

    fn join(arc: u32, cost: f64, residual: f64) -> Join {
        Join {
            arc,
            cost,
            weights: [0.5, 0.5],
            residual,
        }
    }

    /// `squares` unit squares in a row, each a fan of 4 triangles (bottom, right, top, left)
    /// around its centre, so a piece that is a whole square owns its centre.
    fn fans(squares: usize) -> Mesh {
        let mut positions = Vec::new();
        for x in 0..=squares {
            for y in 0..2 {
                positions.extend([x as f32, y as f32, 0.0]);
            }
        }
        for i in 0..squares {
            positions.extend([i as f32 + 0.5, 0.5, 0.0]);
        }
        let corner = |x: usize, y: usize| (2 * x + y) as u32;
        let polygons: Vec<Vec<u32>> = (0..squares)
            .flat_map(|i| {
                let c = (2 * (squares + 1) + i) as u32;
                let (l, r) = (i, i + 1);
                [
                    vec![corner(l, 0), corner(r, 0), c],
                    vec![corner(r, 0), corner(r, 1), c],
                    vec![corner(r, 1), corner(l, 1), c],
                    vec![corner(l, 1), corner(l, 0), c],
                ]
            })
            .collect();
        Mesh::from_polygons(positions, &polygons).unwrap()
    }

    /// Moments of one piece per square of `mesh`, square i turning about z by `turn[i][f]` in
    /// frame f.
    fn turning_rows(mesh: &Mesh, turn: &[[f64; 2]]) -> PieceSums {
        let point = |v: usize| {
            let p = &mesh.positions[3 * v..3 * v + 3];
            DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
        };
        let sums: Vec<Vec<RigidSums>> = turn
            .iter()
            .enumerate()
            .map(|(i, angles)| {
                let inside = |p: &DVec3| p.x >= i as f64 && p.x <= i as f64 + 1.0;
                let points: Vec<DVec3> =
                    (0..mesh.vertex_count()).map(point).filter(inside).collect();
                angles
                    .iter()
                    .map(|&a| {
                        let mut s = RigidSums::default();
                        for &p in &points {
                            s.add_point(1.0, p, glam::DQuat::from_rotation_z(a) * p);
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        rows_from_sums(&sums)
    }

    /// Three pieces in a row along x (a pelvis 0..1, a ring 1..2 and a thigh 2..3, points on a
    /// grid), the pelvis still and the thigh turning about z at x = 1.5 by `angles` per frame;
    /// the ring's points blend the two motions (`blend`: a linear skin weight from 0 to 1
    /// along x) or turn rigidly by a third of the angle. The thigh and ring are one segment at
    /// the first merge, so the ring's split is a joint split: the rigid splits before and after
    /// [`InsideTree::undo_blend_splits`].
    fn ring_splits(blend: bool) -> (usize, usize) {
        let mesh = fans(3);
        let arc_faces = [[1, 7], [5, 11]];
        let of_face: Vec<u32> = (0..12).map(|f| f / 4).collect();
        let tree = (&arc_faces[..], &of_face[..]);
        let rows = square_rows(3, |i, a, p| ring_motion(blend, i, a, p));
        let joins = vec![union_join(&rows, 1, [1, 2])];
        let around = VertexPieces::new(&mesh, None, tree.1);
        let mut inside = inside_tree(&joins, &rows, tree, &around, 2);
        let before = inside.splits.len();
        let adjacency = row_adjacency(3);
        inside.undo_blend_splits(&rows, &adjacency);
        (before, inside.order(&rows, &adjacency, 2).1)
    }

    /// The frames' angles of the thigh in [`ring_splits`].
    const RING_ANGLES: [f64; 6] = [0.0, 0.9, -0.7, 1.2, -1.0, 0.5];

    /// Where point `p` of square `i` of [`ring_splits`] goes at the thigh's angle `a`.
    fn ring_motion(blend: bool, i: usize, a: f64, p: DVec3) -> DVec3 {
        let joint = DVec3::new(1.5, 0.5, 0.0);
        let turn = |a: f64, p: DVec3| glam::DQuat::from_rotation_z(a) * (p - joint) + joint;
        match i {
            0 => p,
            2 => turn(a, p),
            _ if blend => p.lerp(turn(a, p), p.x - 1.0),
            _ => turn(a / 3.0, p),
        }
    }

    /// Moments of `count` unit squares in a row along x, 25 points each on a grid, point p of
    /// square i going to `motion(i, a, p)` in the frame of angle a ([`RING_ANGLES`]).
    fn square_rows(count: usize, motion: impl Fn(usize, f64, DVec3) -> DVec3) -> PieceSums {
        let sums: Vec<Vec<RigidSums>> = (0..count)
            .map(|i| {
                let points: Vec<DVec3> = (0..25)
                    .map(|k| {
                        let (x, y) = ((k % 5) as f64 / 4.0, (k / 5) as f64 / 4.0);
                        DVec3::new(i as f64 + x, y, 0.1 * (k % 3) as f64)
                    })
                    .collect();
                (RING_ANGLES.iter())
                    .map(|&a| {
                        let mut s = RigidSums::default();
                        for &p in &points {
                            s.add_point(1.0, p, motion(i, a, p));
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        rows_from_sums(&sums)
    }

    /// The join of pieces `[a, b]` of `rows` across `arc`, with its true cost and residual.
    fn union_join(rows: &PieceSums, arc: u32, [a, b]: [usize; 2]) -> Join {
        let energy = |row: &[f64]| residual(row, None, rows.frames);
        let union: Vec<f64> = (rows.row(a).iter().zip(rows.row(b)))
            .map(|(x, y)| x + y)
            .collect();
        let whole = energy(&union);
        join(
            arc,
            whole - energy(rows.row(a)) - energy(rows.row(b)),
            whole,
        )
    }

    #[test]
    fn a_finer_level_that_leaves_a_blend_ring_as_a_part_comes_last() {
        // The pelvis, ring and thigh of `ring_splits` (squares 0-2), and beside them a segment
        // of two squares (3 and 4) bending `bend` times the thigh's angle. With both splits
        // finer levels, the ring's ranks first (it turns further) unless the ring is the blend
        // of its neighbours' motions: then the pair's split is the first level, and the
        // ring's split is the last join undone (the first in the order).
        let mesh = fans(5);
        let arc_faces: Vec<[u32; 2]> = (0..4).map(|k| [4 * k + 1, 4 * k + 7]).collect();
        let of_face: Vec<u32> = (0..20).map(|f| f / 4).collect();
        let tree = (&arc_faces[..], &of_face[..]);
        let first_in_order = |blend: bool| {
            let pair = DVec3::new(4.0, 0.5, 0.0);
            let rows = square_rows(5, |i, a, p| match i {
                0..=2 => ring_motion(blend, i, a, p),
                3 => p,
                _ => glam::DQuat::from_rotation_z(0.2 * a) * (p - pair) + pair,
            });
            let joins = vec![union_join(&rows, 1, [1, 2]), union_join(&rows, 3, [3, 4])];
            let around = VertexPieces::new(&mesh, None, tree.1);
            let mut inside = inside_tree(&joins, &rows, tree, &around, 2);
            // Both as finer levels, as a base that kept them whole would leave them.
            let kept: Vec<usize> = inside.splits.drain(..).collect();
            inside.frontier.extend(kept);
            let (order, rigid) = inside.order(&rows, &row_adjacency(5), 2);
            assert_eq!(rigid, 0);
            order[0].arc
        };
        assert_eq!(first_in_order(true), 1);
        assert_eq!(first_in_order(false), 3);
    }

    #[test]
    fn a_split_that_leaves_a_blend_ring_as_a_part_is_undone() {
        // The ring's split passes as a joint (a rigid thigh turning far against it), but the
        // ring's motion is the blend of its two neighbours': it goes back with the thigh.
        assert_eq!(ring_splits(true), (1, 0));
        // A ring that turns rigidly on its own is a link between them, and stays split.
        assert_eq!(ring_splits(false), (1, 1));
    }

    #[test]
    fn finer_levels_split_joints_before_blends_and_rigid_pairs_stay_split() {
        // Four squares in a row, a piece each (arcs 0: 0|1, 1: 2|3, 2: 1|2). The merge order
        // joined 2+3 first; their split explains 96% of their misfit and they turn 0.7 rad apart
        // (a joint), 0+1's only 10% and 0.05 rad (a blend), so finer levels undo 2+3 first.
        let mesh = fans(4);
        let rows = turning_rows(&mesh, &[[0.0, 0.0], [0.0, 0.05], [0.0, 0.1], [0.0, 0.8]]);
        let arc_faces = [[1, 7], [9, 15], [5, 11]];
        let of_face: Vec<u32> = (0..16).map(|f| f / 4).collect();
        let tree = (&arc_faces[..], &of_face[..]);
        let order = |joins: Vec<Join>, rows: &PieceSums| {
            let (order, rigid) = split_order(joins, 3, rows, tree, (&mesh, None), 2);
            (order.iter().map(|j| j.arc).collect::<Vec<u32>>(), rigid)
        };
        let joins = vec![join(1, 0.5, 0.52), join(0, 1.0, 10.0), join(2, 3.0, 13.52)];
        assert_eq!(order(joins, &rows), (vec![0, 1, 2], 0));
        // With the same shares and costs, the halves that turn further apart split first.
        // (Shares under JOINT_SPLIT, so that no split is a joint at the base.)
        let even = vec![join(1, 0.4, 1.0), join(0, 0.4, 1.0), join(2, 2.4, 6.0)];
        assert_eq!(order(even.clone(), &rows), (vec![0, 1, 2], 0));
        let swapped = turning_rows(&mesh, &[[0.0, 0.0], [0.0, 0.7], [0.0, 0.75], [0.0, 0.8]]);
        assert_eq!(order(even, &swapped), (vec![1, 0, 2], 0));
        // When the base segment itself is two rigid bodies, it stays split, and so does each
        // rigid pair below it; the blend does not (the only join left to the finer levels).
        let joins = vec![join(1, 0.5, 0.52), join(0, 1.0, 10.0), join(2, 13.0, 13.52)];
        assert_eq!(order(joins, &rows), (vec![0], 2));
        // Merges below the noise floor never count as splits of their own.
        let joins = vec![
            join(1, 1e-14, 1.01e-14),
            join(0, 1.0, 10.0),
            join(2, 13.0, 13.52),
        ];
        assert_eq!(order(joins, &rows).1, 1);
    }

    #[test]
    fn finer_levels_rank_a_split_with_a_side_softer_than_the_whole_lower() {
        // Five squares: L = 0+1+2 (0|1, then |2) and R = 3+4 under the top. Once the top is
        // split, L's split (0+1 | 2) and R's (3 | 4) compete with the same turn (too little for
        // a joint at the base); L's explains more and moves more, so it comes first unless its
        // side 0+1 strays more than L itself, relative to their sizes: a slice, not a link.
        let mesh = fans(5);
        let arc_faces = [[1, 7], [5, 11], [13, 19], [9, 15]];
        let of_face: Vec<u32> = (0..20).map(|f| f / 4).collect();
        let tree = (&arc_faces[..], &of_face[..]);
        let rows = turning_rows(
            &mesh,
            &[[0.0, 0.0], [0.0, 0.0], [0.0, 0.2], [0.0, 0.4], [0.0, 0.6]],
        );
        let second = |slice: f64| {
            let pair = residual_for(&rows, &[0, 1], slice);
            let left = residual_for(&rows, &[0, 1, 2], 0.02);
            let right = residual_for(&rows, &[3, 4], 0.02);
            let top = residual_for(&rows, &[0, 1, 2, 3, 4], 0.05);
            let joins = vec![
                join(0, 0.1 * pair, pair),
                join(1, 0.4 * left, left),
                join(2, 0.3 * right, right),
                join(3, 0.3 * top, top),
            ];
            let (order, rigid) = split_order(joins, 4, &rows, tree, (&mesh, None), 2);
            assert_eq!((order[3].arc, rigid), (3, 0));
            order[2].arc
        };
        assert_eq!(second(0.01), 1);
        assert_eq!(second(0.08), 2);
    }

    #[test]
    fn a_joint_between_two_soft_links_is_followed_down() {
        // Two links of two squares each (0+1 and 2+3) under one base segment, no joint at the
        // base: neither side is (nearly) rigid, or the split explains too little and the turn
        // is under 81 times the rigid side's stray. The base follows the split down when both
        // links are firmer than the whole and turn apart.
        let mesh = fans(4);
        let of_face: Vec<u32> = (0..16).map(|f| f / 4).collect();
        let tree = (&TWO_LINK_ARCS[..], &of_face[..]);
        // (rigid splits at the base, then with the clean joints) for the right link turning
        // `far` rad against the left in the second frame, the links' and whole's relative
        // misfits, and the top split's share.
        let splits = |far: f64, links: [f64; 2], whole: f64, share: f64| {
            let turns = [0.0, 0.1, far, far + 0.1];
            let (rows, joins) = two_links(&mesh, whole, turns, (share, [0.1, 0.1]), links);
            let around = VertexPieces::new(&mesh, None, tree.1);
            let mut inside = inside_tree(&joins, &rows, tree, &around, 2);
            let at_base = inside.splits.len();
            inside.split_clean_joints(&rows, tree);
            (
                at_base,
                inside.order(&rows, &row_adjacency(rows.count), 2).1,
            )
        };
        // The links turn 0.8 rad apart and the split explains 60 %: the base splits there,
        // and not inside the links (their squares turn 0.1 rad apart).
        assert_eq!(splits(0.9, [0.01, 0.01], 0.03, 0.6), (0, 1));
        // A link softer than the whole is a slice of soft tissue, not a link.
        assert_eq!(splits(0.9, [0.04, 0.01], 0.03, 0.6), (0, 0));
        // Links turning 0.1 rad apart (0.005 rad²) are one part.
        assert_eq!(splits(0.2, [0.01, 0.01], 0.03, 0.6), (0, 0));
        // A rigid link turning 0.15 rad² (under 81 × 2.5e-3) needs no share inside a whole
        // 12 times softer, as an ear on a soft head; not inside one 2.4 times softer.
        assert_eq!(splits(0.55, [0.0025, 0.01], 0.03, 0.3), (0, 1));
        assert_eq!(splits(0.55, [0.0025, 0.005], 0.006, 0.3), (0, 0));
    }

    #[test]
    fn a_rigid_part_that_turns_far_inside_a_soft_segment_stays_split() {
        // Four squares, merged 0+1, then +2, then +3. Squares 0-2 bend a little (a soft
        // segment); square 3, rigid, turns 0.8 rad against them: a foot inside its shin. The
        // top split explains 70% of the segment's misfit, so it is no rigid pair, but it is a
        // joint and stays split at the base; the split below it (share 30%) does not.
        let mesh = fans(4);
        let arc_faces = [[1, 7], [5, 11], [9, 15]];
        let of_face: Vec<u32> = (0..16).map(|f| f / 4).collect();
        let tree = (&arc_faces[..], &of_face[..]);
        let joins = vec![join(0, 0.3, 1.0), join(1, 0.3, 1.0), join(2, 0.7, 1.0)];
        let rigid =
            |rows: &PieceSums| split_order(joins.clone(), 3, rows, tree, (&mesh, None), 2).1;
        let foot = turning_rows(&mesh, &[[0.0, 0.0], [0.0, 0.05], [0.0, 0.1], [0.0, 0.8]]);
        assert_eq!(rigid(&foot), 1);
        // The same shares where square 3 turns as little as a skin blend: no joint.
        let blend = turning_rows(&mesh, &[[0.0, 0.0], [0.0, 0.05], [0.0, 0.1], [0.0, 0.3]]);
        assert_eq!(rigid(&blend), 0);
        // A segment that is rigid as a whole (its misfit tiny against its size) is not split.
        let still = vec![
            join(0, 3e-4, 1e-3),
            join(1, 3e-4, 1e-3),
            join(2, 7e-4, 1e-3),
        ];
        assert_eq!(split_order(still, 3, &foot, tree, (&mesh, None), 2).1, 0);
    }

    /// Four squares, merged 0+1 (a shin and foot), 2+3 (a thigh), then the two halves, which
    /// turn `angle` apart in one of two frames; the halves' relative misfits `sides` and the top
    /// split's share of the union's misfit (0.05) given. How many rigid splits the base keeps.
    fn kept_splits(angle: f64, share: f64, sides: [f64; 2]) -> usize {
        kept_splits_of([angle, angle, 0.0, 0.0], (share, [0.1, 0.1]), sides)
    }

    /// [`kept_splits`] with square i turning `turns[i]` in the second frame and the halves'
    /// own splits explaining `shares.1` of their misfits.
    fn kept_splits_of(turns: [f64; 4], shares: (f64, [f64; 2]), sides: [f64; 2]) -> usize {
        kept_splits_in(0.05, turns, shares, sides)
    }

    /// [`kept_splits_of`] with the union's relative misfit `union`.
    fn kept_splits_in(
        union: f64,
        turns: [f64; 4],
        shares: (f64, [f64; 2]),
        sides: [f64; 2],
    ) -> usize {
        let mesh = fans(4);
        let of_face: Vec<u32> = (0..16).map(|f| f / 4).collect();
        let (rows, joins) = two_links(&mesh, union, turns, shares, sides);
        let tree = (&TWO_LINK_ARCS[..], &of_face[..]);
        split_order(joins, 3, &rows, tree, (&mesh, None), 2).1
    }

    /// Arcs 0: 0|1, 1: 2|3, 2: 1|2 between the four squares of [`fans`]`(4)`.
    const TWO_LINK_ARCS: [[u32; 2]; 3] = [[1, 7], [9, 15], [5, 11]];

    /// Two links of two squares each (0+1 and 2+3 of `mesh`, [`fans`]`(4)`) joined at the top
    /// (arcs [`TWO_LINK_ARCS`]), square i turning `turns[i]` in the second frame: the rows,
    /// and the joins whose unions have the relative misfits `sides` and `union`, the top's
    /// split explaining `shares.0` and the links' `shares.1`.
    fn two_links(
        mesh: &Mesh,
        union: f64,
        turns: [f64; 4],
        shares: (f64, [f64; 2]),
        sides: [f64; 2],
    ) -> (PieceSums, Vec<Join>) {
        let rows = turning_rows(mesh, &turns.map(|t| [0.0, t]));
        let top = residual_for(&rows, &[0, 1, 2, 3], union);
        let shin = residual_for(&rows, &[0, 1], sides[0]);
        let thigh = residual_for(&rows, &[2, 3], sides[1]);
        let joins = vec![
            join(0, shares.1[0] * shin, shin),
            join(1, shares.1[1] * thigh, thigh),
            join(2, shares.0 * top, top),
        ];
        (rows, joins)
    }

    /// The residual that gives the union of `rows`' rows `of` the relative misfit `m`.
    fn residual_for(rows: &PieceSums, of: &[usize], m: f64) -> f64 {
        let mut row = vec![0.0; rows.row_len()];
        for &i in of {
            row.iter_mut().zip(rows.row(i)).for_each(|(x, y)| *x += y);
        }
        m / relative_misfit(&row, 1.0, rows.frames)
    }

    #[test]
    fn an_ear_joined_to_half_of_the_head_comes_off_the_whole_head() {
        // Squares 0 (an ear, turning rigidly about the head's edge) and 1, 2 (the head's
        // halves, both sheared alike: soft, one body). Ward joined the ear to half 1 first,
        // then the head's other half: the top split (ear + half | half) is no clean joint,
        // but shedding the ear from the whole head is.
        let mesh = fans(3);
        let of_face: Vec<u32> = (0..12).map(|f| f / 4).collect();
        let arcs = [[1, 7], [5, 11]];
        let tree = (&arcs[..], &of_face[..]);
        let (ear, shear) = ([0.0, 1.0, -0.8], [0.0, 0.6, -0.5]);
        let hinge = DVec3::new(1.0, 0.5, 0.0);
        let sums: Vec<Vec<RigidSums>> = (0..3)
            .map(|square| {
                let points: Vec<DVec3> = (0..mesh.vertex_count())
                    .map(|v| {
                        let p = &mesh.positions[3 * v..3 * v + 3];
                        DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
                    })
                    .filter(|p| p.x >= square as f64 && p.x <= square as f64 + 1.0)
                    .collect();
                (0..3)
                    .map(|f| {
                        let mut s = RigidSums::default();
                        for &p in &points {
                            let q = if square == 0 {
                                hinge + glam::DQuat::from_rotation_z(ear[f]) * (p - hinge)
                            } else {
                                p + DVec3::X * shear[f] * (p.y - 0.5)
                            };
                            s.add_point(1.0, p, q);
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        let rows = rows_from_sums(&sums);
        let energy = |of: &[usize]| {
            let mut row = vec![0.0; rows.row_len()];
            for &i in of {
                row.iter_mut().zip(rows.row(i)).for_each(|(x, y)| *x += y);
            }
            residual(&row, None, rows.frames)
        };
        let union = |of: &[usize], a: &[usize], b: &[usize]| {
            let e = energy(of);
            join(0, e - energy(a) - energy(b), e)
        };
        let joins = vec![
            Join {
                arc: 0,
                ..union(&[0, 1], &[0], &[1])
            },
            Join {
                arc: 1,
                ..union(&[0, 1, 2], &[0, 1], &[2])
            },
        ];
        let around = VertexPieces::new(&mesh, None, tree.1);
        let mut inside = inside_tree(&joins, &rows, tree, &around, 1);
        assert!(inside.splits.is_empty(), "no rigid split at the base");
        inside.split_clean_joints(&rows, tree);
        // The top join now sheds the ear (piece 0) from the head (join 0, now halves 1 + 2,
        // by the arc between them), and the base keeps that split alone.
        assert_eq!(inside.splits, vec![1]);
        assert_eq!(inside.children, vec![[1, 2], [0, 3]]);
        let arcs_joined: Vec<u32> = inside.base_joins().map(|j| j.arc).collect();
        assert_eq!(arcs_joined, vec![1]);
        // Its cost is the ear's split from the whole head.
        let shed = energy(&[0, 1, 2]) - energy(&[0]) - energy(&[1, 2]);
        assert!((inside.joins[1].cost - shed).abs() <= 1e-12 * energy(&[0, 1, 2]));
    }

    #[test]
    fn a_side_that_is_itself_a_joint_counts_as_rigid() {
        // A thumb of two links (squares 0 and 1, rigid each, bending 0.8 rad) beside the hand
        // and finger (2 and 3, bending a little): neither half rigid (0.05), so the segment's
        // split stands only because the thumb's own split is a joint.
        let turns = [0.0, 0.8, 1.6, 1.7];
        assert_eq!(kept_splits_of(turns, (0.6, [0.9, 0.1]), [0.05, 0.05]), 2);
        // Its links are exact rigid bodies turning far beyond their stray, so the thumb's split
        // is a joint even where it explains only 0.3 of the thumb's misfit.
        assert_eq!(kept_splits_of(turns, (0.6, [0.3, 0.1]), [0.05, 0.05]), 2);
        // Links that turn together: no joint in the thumb, nor then the segment's.
        let stiff = [0.0, 0.05, 1.6, 1.7];
        assert_eq!(kept_splits_of(stiff, (0.6, [0.9, 0.1]), [0.05, 0.05]), 0);
    }

    #[test]
    fn a_jointed_side_adds_what_its_own_split_explains() {
        // A head with an ear (squares 0 and 1, turning 0.8 rad apart) beside a second ear: the
        // top split explains 0.45 alone, and with the first ear's split more than half.
        let turns = [0.0, 0.8, 1.6, 1.7];
        assert_eq!(kept_splits_of(turns, (0.45, [0.9, 0.1]), [0.045, 0.045]), 2);
        // Without the jointed side (the first ear turning with the head) nothing is added.
        let stiff = [0.0, 0.05, 1.6, 1.7];
        assert_eq!(kept_splits_of(stiff, (0.45, [0.9, 0.1]), [0.045, 0.045]), 0);
        // Sides softer than the whole (relative to their own sizes) are slices of soft tissue.
        assert_eq!(kept_splits_of(turns, (0.45, [0.9, 0.1]), [0.045, 0.055]), 0);
        // Too little even with the inner split.
        assert_eq!(kept_splits_of(turns, (0.3, [0.9, 0.1]), [0.045, 0.045]), 0);
    }

    #[test]
    fn a_nearly_rigid_side_marks_a_joint_only_where_the_split_explains_most() {
        // A soft shin and foot (0.05) below a thigh whose wide skin blend leaves it nearly
        // rigid (5e-3), turning 0.8 rad apart: a joint when the split explains at least 3/4.
        const { assert!(RIGID_MISFIT < 5e-3 && 5e-3 < NEAR_RIGID_MISFIT) };
        assert_eq!(kept_splits(0.8, 0.8, [0.05, 5e-3]), 1);
        assert_eq!(kept_splits(0.8, 0.6, [0.05, 5e-3]), 0);
        // A rigid side needs only half; a side softer than nearly rigid never counts.
        assert_eq!(kept_splits(0.8, 0.6, [0.05, 2e-3]), 1);
        assert_eq!(kept_splits(0.8, 0.9, [0.05, 2.0 * NEAR_RIGID_MISFIT]), 0);
    }

    #[test]
    fn two_rigid_sides_need_half_the_turn() {
        // 0.4 rad in one of two frames: θ² = 0.08, between the two limits.
        const { assert!(RIGID_PAIR_TURN < 0.08 && 0.08 < JOINT_TURN) };
        assert_eq!(kept_splits(0.4, 0.8, [1e-3, 2e-3]), 1);
        // One side not rigid: the full turn is needed.
        assert_eq!(kept_splits(0.4, 0.8, [2e-3, 5e-3]), 0);
        assert_eq!(kept_splits(0.8, 0.8, [2e-3, 5e-3]), 1);
        // Too little turn even for two rigid bodies (θ² = 0.02).
        assert_eq!(kept_splits(0.2, 0.8, [1e-3, 2e-3]), 0);
    }

    #[test]
    fn a_rigid_side_turning_far_beyond_its_stray_needs_half_the_turn() {
        // θ² = 0.08 against a soft side (5e-3): enough when the rigid side strays little
        // (0.08 / 5e-4 = 160 times its misfit), not when it strays more (0.08 / 2e-3 = 40).
        const { assert!(0.08 / 2e-3 < TURN_OVER_STRAY && TURN_OVER_STRAY < 0.08 / 5e-4) };
        assert_eq!(kept_splits(0.4, 0.8, [5e-4, 5e-3]), 1);
        assert_eq!(kept_splits(0.4, 0.8, [2e-3, 5e-3]), 0);
        // However clean the side, less than the rigid pair's turn is no joint (θ² = 0.02).
        assert_eq!(kept_splits(0.2, 0.8, [1e-5, 5e-3]), 0);
    }

    #[test]
    fn a_clean_rigid_side_needs_no_share_where_both_sides_are_firmer() {
        // An ear on a soft head: the split explains 0.3 of the misfit (0.05), the ear strays
        // 5e-4 and turns θ² = 0.32 apart, the head 0.02: firmer than the whole, so a joint.
        assert_eq!(kept_splits(0.8, 0.3, [5e-4, 0.02]), 1);
        // A side softer than the whole is a slice or a blend ring.
        assert_eq!(kept_splits(0.8, 0.3, [5e-4, 0.06]), 0);
        // The turn must be far beyond the stray (0.08 < 81 × 2e-3).
        assert_eq!(kept_splits(0.4, 0.3, [2e-3, 0.02]), 0);
        // A whole hardly softer than its rigid side (4e-3 against 2e-3 and 3e-3): no joint.
        let turns = [0.8, 0.8, 0.0, 0.0];
        assert_eq!(
            kept_splits_in(4e-3, turns, (0.3, [0.1, 0.1]), [2e-3, 3e-3]),
            0
        );
        assert_eq!(
            kept_splits_in(7e-3, turns, (0.3, [0.1, 0.1]), [2e-3, 3e-3]),
            1
        );
    }

    #[test]
    fn relative_misfit_is_residual_over_spread_per_frame() {
        // Two unit points at x = ±1: spread 2; a residual of 0.4 over 2 frames is 0.1.
        let mut s = RigidSums::default();
        s.add_point(1.0, DVec3::X, DVec3::X);
        s.add_point(1.0, -DVec3::X, -DVec3::X);
        let rows = rows_from_sums(&[vec![s, s]]);
        assert!((relative_misfit(rows.row(0), 0.4, 2) - 0.1).abs() < 1e-12);
        // A set with no extent (one point) has no relative misfit.
        let mut one = RigidSums::default();
        one.add_point(1.0, DVec3::Y, DVec3::Y);
        assert_eq!(
            relative_misfit(rows_from_sums(&[vec![one]]).row(0), 1.0, 1),
            0.0
        );
    }

    #[test]
    fn a_sliver_joins_its_neighbour_as_soon_as_it_is_whole() {
        // Three fans; pieces: square 0, square 1, the left triangle of square 2 (a sliver: its
        // corners all touch other pieces), and the rest of square 2 (owns its right corners).
        let mesh = fans(3);
        let of_face: Vec<u32> = (0..12)
            .map(|f| [0, 0, 0, 0, 1, 1, 1, 1, 3, 3, 3, 2][f])
            .collect();
        // Arcs: 0: square 0 | square 1; 1: square 1 | the sliver; 2: the sliver | the rest.
        let arc_faces = [[1, 7], [5, 11], [11, 8]];
        let tree = (&arc_faces[..], &of_face[..]);
        let given = vec![join(0, 1.0, 1.0), join(1, 1.0, 1.0), join(2, 1.0, 1.0)];
        let mut joins = given.clone();
        let children = join_children(&joins, tree, 4);
        let around = VertexPieces::new(&mesh, None, tree.1);
        let owns = around.owners(tree, &joins, &children);
        assert_eq!(owns, vec![true, true, false, true, true, true, true]);
        // The sliver's join moves first, onto square 1.
        let (children, owns, changed) = absorb_slivers(&mut joins, tree, &around);
        // Both joins under the last now merge other sets; the last merges the same two.
        assert_eq!(changed, Some(vec![true, true, false]));
        assert_eq!(
            joins.iter().map(|j| j.arc).collect::<Vec<_>>(),
            vec![1, 0, 2]
        );
        assert_eq!(children[0], [1, 2]);
        // Square 0 now splits from square 1 with the sliver: the split a level above it sees.
        assert_eq!(children[1], [0, 4]);
        assert!(owns[0] && owns[4]);
        // The split order refits the changed joins from the moments (all rigid here: 0); the
        // last keeps its numbers, which make it two rigid bodies: the base keeps it split.
        let rows = turning_rows(&mesh, &[[0.0, 0.0]; 4]);
        let (order, rigid) = split_order(given, 3, &rows, tree, (&mesh, None), 2);
        let costs: Vec<f64> = order.iter().map(|j| j.cost).collect();
        assert!(
            rigid == 1 && costs.len() == 2 && costs.iter().all(|c| c.abs() < 1e-12),
            "{order:?}"
        );
    }
}
