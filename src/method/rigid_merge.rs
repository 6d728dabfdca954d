//! Ward agglomeration on rigidity: starting from pieces of the mesh, repeatedly merge the two
//! adjacent segments whose union increases the total rigid-fit residual least,
//! ΔE = E(A ∪ B) − E(A) − E(B) over the sampled frames. Every merge is recorded, so the merge
//! order is a join order for the whole hierarchy (the first F − D joins give D segments).
//!
//! A heap of candidate pairs with lazy invalidation (a version per segment); ties broken by the
//! pair's ids, so the order is deterministic. A union's pairs enter the heap by a lower bound
//! of their cost ([`union_bound`]) and are costed only when the bound comes up: the big
//! segments of a merge keep merging, and two thirds of their pairs are never costed (the cat:
//! 16,409 pair costs after merges → 5,407), while the merge order stays Ward's, bit for bit.

use crate::method::piece_sums::{parallel_map, residual, PieceSums};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, VecDeque};

/// One merge of the agglomeration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Join {
    /// A dual-graph arc between the two segments (the lowest such arc index).
    pub arc: u32,
    /// ΔE: the increase of the total residual (dimensionless: area share × diagonal²).
    pub cost: f64,
    /// Area shares of the two segments joined (the one with the lower id first).
    pub weights: [f64; 2],
    /// Residual of the union.
    pub residual: f64,
}

/// Adjacent pieces: (piece, piece, arc) for every dual arc between different pieces. Costs and
/// residuals already in `memo` (by the segments' pieces) are reused and new ones are recorded,
/// so a second pass over the same pieces re-costs only the pairs the first did not see. With
/// `groups` (a group per piece), merges inside groups come first, cheapest first, and merges
/// across groups only once none is left; returns the joins and how many stayed inside groups.
/// Each group's own merges are found on its own (Ward inside a group sees only the group), on
/// `threads` threads, and then interleaved as one heap would order them: the joins do not
/// depend on the thread count.
pub fn agglomerate(
    sums: &mut PieceSums,
    links: &[(u32, u32, u32)],
    groups: Option<&[u32]>,
    memo: &mut CostMemo,
    threads: usize,
) -> (Vec<Join>, usize) {
    let keys: Vec<MemberKey> = (0..sums.count).map(piece_key).collect();
    let replay = groups.map(|group| {
        (
            group,
            group_merges(sums, links, group, &keys, memo, threads),
        )
    });
    let memo = match replay {
        None => {
            // About what the first pass records: every pair once, then a few per merge.
            memo.costs.reserve(8 * sums.count);
            memo.residuals.reserve(2 * sums.count);
            Memo::Record(memo)
        }
        Some(_) => Memo::Read(memo),
    };
    let (steps, inside) = ward(sums, links, replay, keys, memo, threads);
    (steps.into_iter().map(|s| s.join).collect(), inside)
}

/// A segment's identity by membership: the wrapping sum of its pieces' random keys (128 bits, so
/// two different sets of pieces share a key with odds of about 2⁻¹²⁸ per comparison).
pub(crate) type MemberKey = u128;

pub(crate) fn piece_key(piece: usize) -> MemberKey {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    let x = (piece as u64)
        .wrapping_add(1)
        .wrapping_mul(0x9e37_79b9_7f4a_7c15);
    ((mix(x) as u128) << 64) | mix(x ^ 0x5851_f42d_4c95_7f2d) as u128
}

/// Merge costs and residuals by the segments' membership. A segment's moments are the sum of its
/// pieces' whichever order they were added in, so a pair met again (the second merge replays
/// most of the first inside the parts) costs a lookup instead of a rigid fit per frame.
#[derive(Default)]
pub struct CostMemo {
    costs: HashMap<(MemberKey, MemberKey), f64, KeyHasher>,
    residuals: HashMap<MemberKey, f64, KeyHasher>,
}

/// How a pass uses the memo: the first pass records, later ones (and the groups' passes, which
/// run on threads) only read.
enum Memo<'a> {
    Record(&'a mut CostMemo),
    Read(&'a CostMemo),
}

impl Memo<'_> {
    fn get(&self) -> &CostMemo {
        match self {
            Memo::Record(m) => m,
            Memo::Read(m) => m,
        }
    }

    /// The pair costs to look up: none while recording (the first pass meets every pair of
    /// memberships once, so a lookup would only miss).
    fn known_costs(&self) -> Option<&CostMemo> {
        match self {
            Memo::Record(_) => None,
            Memo::Read(m) => Some(m),
        }
    }

    /// The residual of the segment `key`, computed by `fit` unless known (and then recorded).
    fn residual(&mut self, key: MemberKey, fit: impl FnOnce() -> f64) -> f64 {
        if let Some(&e) = self.get().residuals.get(&key) {
            return e;
        }
        let e = fit();
        if let Memo::Record(m) = self {
            m.residuals.insert(key, e);
        }
        e
    }

    fn note_cost(&mut self, pair: (MemberKey, MemberKey), cost: f64) {
        if let Memo::Record(m) = self {
            m.costs.insert(pair, cost);
        }
    }
}

/// The keys are already uniformly random: hashing passes their low bits through.
#[derive(Default, Clone, Copy)]
struct KeyHasher(u64);

impl std::hash::BuildHasher for KeyHasher {
    type Hasher = KeyHasher;
    fn build_hasher(&self) -> KeyHasher {
        KeyHasher(0)
    }
}

impl std::hash::Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = self.0.rotate_left(8) ^ *b as u64;
        }
    }
    fn write_u128(&mut self, k: u128) {
        self.0 = self.0.rotate_left(29) ^ (k as u64);
    }
}

/// A heap key of a merge: (cost bits, lower id, higher id).
type Key = (u64, u32, u32);

/// A join with the heap key it was taken at.
struct Step {
    join: Join,
    key: Key,
}

/// Every group's merges by Ward on that group alone, as heap keys in the order taken.
fn group_merges(
    sums: &PieceSums,
    links: &[(u32, u32, u32)],
    group: &[u32],
    keys: &[MemberKey],
    memo: &CostMemo,
    threads: usize,
) -> Vec<VecDeque<Key>> {
    let count = group.iter().max().map_or(0, |&m| m as usize + 1);
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    let mut local = vec![0u32; group.len()];
    for (p, &g) in group.iter().enumerate() {
        local[p] = members[g as usize].len() as u32;
        members[g as usize].push(p as u32);
    }
    let mut inner: Vec<Vec<(u32, u32, u32)>> = vec![Vec::new(); count];
    for &(a, b, arc) in links {
        let g = group[a as usize];
        if a != b && g == group[b as usize] {
            inner[g as usize].push((local[a as usize], local[b as usize], arc));
        }
    }
    // Largest groups first, so the threads share the work evenly.
    let mut order: Vec<usize> = (0..count).collect();
    order.sort_by_key(|&g| std::cmp::Reverse(members[g].len()));
    let n = sums.row_len();
    let found = parallel_map(count, threads, |i| {
        let g = order[i];
        let ids = &members[g];
        let mut rows = PieceSums {
            count: ids.len(),
            frames: sums.frames,
            data: Vec::with_capacity(ids.len() * n),
        };
        for &p in ids {
            rows.data.extend_from_slice(sums.row(p as usize));
        }
        let local_keys = ids.iter().map(|&p| keys[p as usize]).collect();
        let (steps, _) = ward(&mut rows, &inner[g], None, local_keys, Memo::Read(memo), 1);
        // Local ids follow the global ones in order, so lower stays lower.
        steps
            .iter()
            .map(|s| (s.key.0, ids[s.key.1 as usize], ids[s.key.2 as usize]))
            .collect::<VecDeque<_>>()
    });
    let mut queues = vec![VecDeque::new(); count];
    for (i, q) in found.into_iter().enumerate() {
        queues[order[i]] = q;
    }
    queues
}

/// The merge loop. Without `replay`, Ward over every pair. With `(groups, queues)`, the merges
/// inside groups are the queues' (each group's in order, interleaved by key as one heap over
/// all pairs would take them); pairs across groups are costed once no merge inside is left
/// (the heap would only keep their latest costs, which are the costs at that moment).
fn ward(
    sums: &mut PieceSums,
    links: &[(u32, u32, u32)],
    replay: Option<(&[u32], Vec<VecDeque<Key>>)>,
    mut keys: Vec<MemberKey>,
    memo: Memo,
    threads: usize,
) -> (Vec<Step>, usize) {
    let n = sums.count;
    let frames = sums.frames;
    // Each node's neighbours: (neighbour, lowest arc, the pair's cost or a lower bound of it;
    // 0 until costed).
    let mut adj: Vec<Vec<(u32, u32, f64)>> = vec![Vec::new(); n];
    for &(a, b, arc) in links {
        if a != b {
            adj[a as usize].push((b, arc, 0.0));
            adj[b as usize].push((a, arc, 0.0));
        }
    }
    for list in &mut adj {
        list.sort_unstable_by_key(|e| (e.0, e.1));
        list.dedup_by_key(|e| e.0);
    }
    let (group, mut queues) = match replay {
        Some((g, q)) => (Some(g), q),
        None => (None, Vec::new()),
    };
    let mut memo = memo;
    let mut energy: Vec<f64> = {
        let (sums, known) = (&*sums, memo.get());
        parallel_map(n, threads, |i| match known.residuals.get(&keys[i]) {
            Some(&e) => e,
            None => residual(sums.row(i), None, frames),
        })
    };
    if let Memo::Record(m) = &mut memo {
        m.residuals
            .extend(keys.iter().copied().zip(energy.iter().copied()));
    }
    let mut version = vec![0u32; n];
    let mut alive = vec![true; n];
    let mut heap = BinaryHeap::new();
    // A pair's cost, from the memo when known.
    let cost = |sums: &PieceSums,
                energy: &[f64],
                keys: &[MemberKey],
                known: Option<&CostMemo>,
                a: usize,
                b: usize| {
        if let Some(&c) = known.and_then(|m| m.costs.get(&(keys[a], keys[b]))) {
            return c;
        }
        let union = residual(sums.row(a), Some(sums.row(b)), frames);
        (union - energy[a] - energy[b]).max(0.0)
    };
    let push_pairs = |heap: &mut BinaryHeap<_>,
                      adj: &mut [Vec<(u32, u32, f64)>],
                      pairs: Vec<(usize, usize)>,
                      sums: &PieceSums,
                      energy: &[f64],
                      version: &[u32],
                      keys: &[MemberKey],
                      memo: &mut Memo,
                      across: bool| {
        let known = memo.known_costs();
        let costs = parallel_map(pairs.len(), threads, |i| {
            cost(sums, energy, keys, known, pairs[i].0, pairs[i].1)
        });
        for (&(a, b), c) in pairs.iter().zip(costs) {
            memo.note_cost((keys[a], keys[b]), c);
            set_cost(adj, a, b, c);
            heap.push(entry(across, c.to_bits(), a, b, version, false));
        }
    };
    let pairs_of = |adj: &[Vec<(u32, u32, f64)>], alive: &[bool]| -> Vec<(usize, usize)> {
        (0..n)
            .filter(|&a| alive[a])
            .flat_map(|a| {
                adj[a]
                    .iter()
                    .map(move |&(b, _, _)| (a, b as usize))
                    .filter(|&(a, b)| a < b)
            })
            .collect()
    };
    // Replaying, every pair is costed only in the across phase.
    let mut across = group.is_none();
    if group.is_none() {
        let pairs = pairs_of(&adj, &alive);
        push_pairs(
            &mut heap, &mut adj, pairs, sums, &energy, &version, &keys, &mut memo, false,
        );
    }
    for q in &queues {
        if let Some(&(bits, a, b)) = q.front() {
            heap.push(entry(false, bits, a as usize, b as usize, &version, false));
        }
    }
    let mut inside = 0;
    let mut steps = Vec::with_capacity(n);
    loop {
        let Some(Reverse((ranked, a, b, va, vb, bound))) = heap.pop() else {
            if across {
                break;
            }
            // Every group is whole: from here on every pair is "across".
            across = true;
            let pairs = pairs_of(&adj, &alive);
            push_pairs(
                &mut heap, &mut adj, pairs, sums, &energy, &version, &keys, &mut memo, true,
            );
            continue;
        };
        let (is_across, bits) = (ranked >> 63 == 1, ranked & !(1 << 63));
        let (a, b) = (a as usize, b as usize);
        if !alive[a] || !alive[b] || version[a] != va || version[b] != vb {
            continue;
        }
        if bound {
            // A lower bound came up: cost the pair now; it merges when its cost comes up.
            let c = cost(sums, &energy, &keys, memo.known_costs(), a, b);
            memo.note_cost((keys[a], keys[b]), c);
            set_cost(&mut adj, a, b, c);
            heap.push(entry(is_across, c.to_bits(), a, b, &version, false));
            continue;
        }
        let merge_cost = f64::from_bits(bits);
        let arc = adj[a].iter().find(|e| e.0 as usize == b).map_or(0, |e| e.1);
        let weights = [sums.row(a)[0], sums.row(b)[0]];
        sums.absorb(a, b);
        keys[a] = keys[a].wrapping_add(keys[b]);
        energy[a] = memo.residual(keys[a], || residual(sums.row(a), None, frames));
        alive[b] = false;
        version[a] += 1;
        if !is_across {
            inside += 1;
        }
        steps.push(Step {
            join: Join {
                arc,
                cost: f64::from_bits(bits),
                weights,
                residual: energy[a],
            },
            key: (bits, a as u32, b as u32),
        });
        // The union's neighbours: both lists without the pair, lowest arc per neighbour, and a
        // lower bound of each one's cost (see `union_bound`).
        let mut merged: Vec<(u32, u32, f64)> = adj[a]
            .iter()
            .chain(&adj[b])
            .copied()
            .filter(|e| e.0 as usize != a && e.0 as usize != b)
            .collect();
        merged.sort_unstable_by_key(|e| (e.0, e.1));
        merged.dedup_by(|later, first| {
            let same = later.0 == first.0;
            if same {
                first.2 = first.2.max(later.2);
            }
            same
        });
        for e in &mut merged {
            e.2 = union_bound(e.2, merge_cost, frames);
        }
        adj[b] = Vec::new();
        for &(m, arc, c) in &merged {
            let list = &mut adj[m as usize];
            list.retain(|e| e.0 as usize != a && e.0 as usize != b);
            list.push((a as u32, arc, c));
        }
        adj[a] = merged;
        if let (Some(g), false) = (group, across) {
            let q = &mut queues[g[a] as usize];
            q.pop_front();
            if let Some(&(bits, x, y)) = q.front() {
                heap.push(entry(false, bits, x as usize, y as usize, &version, false));
            }
            continue;
        }
        // The union's pairs go in by their bounds (a known cost where the memo has one): most
        // are never costed, because one side merges again before its bound comes up.
        let flag = group.is_some();
        let known = memo.known_costs();
        for &(m, _, bound) in &adj[a] {
            let m = m as usize;
            let e = match known.and_then(|k| k.costs.get(&(keys[a], keys[m]))) {
                Some(&c) => entry(flag, c.to_bits(), a, m, &version, false),
                None => entry(flag, bound.to_bits(), a, m, &version, true),
            };
            heap.push(e);
        }
    }
    (steps, inside)
}

/// A lower bound of the cost of joining A ∪ B with M, from `pair` (the larger of what is known
/// of the costs of A with M and of B with M, or a bound of them) and `merge` (the cost of
/// A with B). A residual only grows when a set is joined: E(A ∪ B ∪ M) ≥ E(A ∪ M) + E(B), so
/// ΔE(A ∪ B, M) ≥ ΔE(A, M) − ΔE(A, B) (and likewise for B). Less a margin far above f64
/// rounding in the residuals (1e-15 of their spread per frame), so the bound never passes the
/// cost as computed and the merge order is Ward's, bit for bit.
fn union_bound(pair: f64, merge: f64, frames: usize) -> f64 {
    let margin = 1e-6 * pair.max(merge) + 1e-13 * frames as f64;
    (pair - merge - margin).max(0.0)
}

/// Records `c` as the cost of the pair (a, b) in both adjacency lists.
fn set_cost(adj: &mut [Vec<(u32, u32, f64)>], a: usize, b: usize, c: f64) {
    for (x, y) in [(a, b), (b, a)] {
        if let Some(e) = adj[x].iter_mut().find(|e| e.0 as usize == y) {
            e.2 = c;
        }
    }
}

/// A heap entry for the pair (a, b): its rank (merges across groups after every merge inside,
/// then by cost: the bits of a non-negative f64 order as the values do, and leave the top bit
/// free), the lower id, the higher, their versions, and whether the cost is a lower bound.
fn entry(
    across: bool,
    cost_bits: u64,
    a: usize,
    b: usize,
    version: &[u32],
    bound: bool,
) -> Reverse<(u64, u32, u32, u32, u32, bool)> {
    let (lo, hi) = (a.min(b), a.max(b));
    Reverse((
        ((across as u64) << 63) | cost_bits,
        lo as u32,
        hi as u32,
        version[lo],
        version[hi],
        bound,
    ))
}

/// Strictly increasing f32 heights for the joins (the running maximum of the costs, nudged up
/// one ulp where it would repeat), the first one above 0: stored as the join tree's weights, so
/// the hierarchy's threshold logic (arcs at or below t1 are joined) applies unchanged.
pub fn heights(costs: impl Iterator<Item = f64>) -> Vec<f32> {
    let mut prev = 0.0f32;
    costs
        .map(|c| {
            let next = f32::from_bits(prev.to_bits() + 1);
            prev = (c as f32).max(next);
            prev
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::piece_sums::rows_from_sums;
    use crate::method::rigid::RigidSums;
    use glam::{DQuat, DVec3};

    /// A strip of `count` pieces of 12 points each, every piece turning by its own angle per
    /// frame (a few pieces share a motion, so some merges cost nothing), with jitter.
    fn strip(count: usize, frames: usize, seed: u64) -> PieceSums {
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let sums: Vec<Vec<RigidSums>> = (0..count)
            .map(|i| {
                let speed = if i % 5 == 0 { 0.0 } else { next() - 0.5 };
                let points: Vec<(f64, DVec3)> = (0..12)
                    .map(|_| {
                        (
                            0.5 + next(),
                            DVec3::new(i as f64 + next(), next(), 0.2 * next()),
                        )
                    })
                    .collect();
                (0..frames)
                    .map(|f| {
                        let turn = DQuat::from_rotation_z(speed * f as f64 * 0.3);
                        let mut s = RigidSums::default();
                        for &(w, p) in &points {
                            let jitter = DVec3::new(next(), next(), next()) * 1e-3;
                            s.add_point(w, p, turn * p + jitter);
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        rows_from_sums(&sums)
    }

    /// Ward's merges by brute force: every step costs every adjacent pair afresh and takes the
    /// cheapest (ties to the lowest pair), as the heap would with every cost known.
    fn eager_ward(mut sums: PieceSums, links: &[(u32, u32, u32)]) -> Vec<(u32, u64)> {
        let n = sums.count;
        let frames = sums.frames;
        let mut owner: Vec<usize> = (0..n).collect();
        let find = |owner: &[usize], mut x: usize| {
            while owner[x] != x {
                x = owner[x];
            }
            x
        };
        let mut energy: Vec<f64> = (0..n)
            .map(|i| residual(sums.row(i), None, frames))
            .collect();
        let mut out = Vec::new();
        loop {
            let mut best: Option<(u64, usize, usize, u32)> = None;
            for &(x, y, arc) in links {
                let (a, b) = (find(&owner, x as usize), find(&owner, y as usize));
                if a == b {
                    continue;
                }
                let (a, b) = (a.min(b), a.max(b));
                let union = residual(sums.row(a), Some(sums.row(b)), frames);
                let bits = (union - energy[a] - energy[b]).max(0.0).to_bits();
                let key = (bits, a, b, arc);
                if best.is_none_or(|k| key < k) {
                    best = Some(key);
                }
            }
            let Some((bits, a, b, arc)) = best else {
                return out;
            };
            sums.absorb(a, b);
            owner[b] = a;
            energy[a] = residual(sums.row(a), None, frames);
            out.push((arc, bits));
        }
    }

    #[test]
    fn a_union_costs_at_least_its_bound() {
        let frames = 6;
        let rows = strip(12, frames, 7);
        let cost = |x: &[f64], y: &[f64]| {
            let union: Vec<f64> = x.iter().zip(y).map(|(a, b)| a + b).collect();
            (residual(&union, None, frames) - residual(x, None, frames) - residual(y, None, frames))
                .max(0.0)
        };
        let mut checked = 0;
        for a in 0..12 {
            for b in 0..12 {
                for m in 0..12 {
                    if a == b || b == m || a == m {
                        continue;
                    }
                    let (ra, rb, rm) = (rows.row(a), rows.row(b), rows.row(m));
                    let ab: Vec<f64> = ra.iter().zip(rb).map(|(x, y)| x + y).collect();
                    let known = cost(ra, rm).max(cost(rb, rm));
                    let bound = union_bound(known, cost(ra, rb), frames);
                    assert!(cost(&ab, rm) >= bound, "pieces {a}, {b} with {m}");
                    checked += usize::from(bound > 0.0);
                }
            }
        }
        assert!(
            checked > 100,
            "the bound says something on most triples ({checked})"
        );
    }

    #[test]
    fn merges_by_bounds_are_the_merges_by_every_cost() {
        for seed in 1..4 {
            let rows = strip(40, 5, seed);
            // A chain and a few longer links, so unions have several neighbours.
            let links: Vec<(u32, u32, u32)> = (0..39)
                .map(|i| (i, i + 1))
                .chain((0..36).step_by(4).map(|i| (i, i + 3)))
                .enumerate()
                .map(|(arc, (a, b))| (a, b, arc as u32))
                .collect();
            let want = eager_ward(rows.clone(), &links);
            let mut sums = rows;
            let (got, _) = agglomerate(&mut sums, &links, None, &mut CostMemo::default(), 1);
            let got: Vec<(u32, u64)> = got.iter().map(|j| (j.arc, j.cost.to_bits())).collect();
            assert_eq!(got, want, "seed {seed}");
        }
    }

    #[test]
    fn heights_increase_strictly() {
        let h = heights([0.0, 0.0, 3.0, 1.0, 5.0].into_iter());
        assert!(h.windows(2).all(|w| w[0] < w[1]));
        assert!(h[0] > 0.0 && h[2] == 3.0 && h[3] > 3.0 && h[4] == 5.0);
    }
}
