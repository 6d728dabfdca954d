//! Ward agglomeration on rigidity: starting from pieces of the mesh, repeatedly merge the two
//! adjacent segments whose union increases the total rigid-fit residual least,
//! ΔE = E(A ∪ B) − E(A) − E(B) over the sampled frames. Every merge is recorded, so the merge
//! order is a join order for the whole hierarchy (the first F − D joins give D segments).
//!
//! A heap of candidate pairs with lazy invalidation (a version per segment); ties broken by the
//! pair's ids, so the order is deterministic.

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
    let mut adj: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
    for &(a, b, arc) in links {
        if a != b {
            adj[a as usize].push((b, arc));
            adj[b as usize].push((a, arc));
        }
    }
    for list in &mut adj {
        list.sort_unstable();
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
                known: &CostMemo,
                a: usize,
                b: usize| {
        if let Some(&c) = known.costs.get(&(keys[a], keys[b])) {
            return c;
        }
        let union = residual(sums.row(a), Some(sums.row(b)), frames);
        (union - energy[a] - energy[b]).max(0.0)
    };
    let push_pairs = |heap: &mut BinaryHeap<_>,
                      pairs: Vec<(usize, usize)>,
                      sums: &PieceSums,
                      energy: &[f64],
                      version: &[u32],
                      keys: &[MemberKey],
                      memo: &mut Memo,
                      across: bool| {
        let known = memo.get();
        let costs = parallel_map(pairs.len(), threads, |i| {
            cost(sums, energy, keys, known, pairs[i].0, pairs[i].1)
        });
        for (&(a, b), c) in pairs.iter().zip(costs) {
            memo.note_cost((keys[a], keys[b]), c);
            heap.push(entry(across, c.to_bits(), a, b, version));
        }
    };
    let pairs_of = |adj: &[Vec<(u32, u32)>], alive: &[bool]| -> Vec<(usize, usize)> {
        (0..n)
            .filter(|&a| alive[a])
            .flat_map(|a| {
                adj[a]
                    .iter()
                    .map(move |&(b, _)| (a, b as usize))
                    .filter(|&(a, b)| a < b)
            })
            .collect()
    };
    // Replaying, every pair is costed only in the across phase.
    let mut across = group.is_none();
    if group.is_none() {
        push_pairs(
            &mut heap,
            pairs_of(&adj, &alive),
            sums,
            &energy,
            &version,
            &keys,
            &mut memo,
            false,
        );
    }
    for q in &queues {
        if let Some(&(bits, a, b)) = q.front() {
            heap.push(entry(false, bits, a as usize, b as usize, &version));
        }
    }
    let mut inside = 0;
    let mut steps = Vec::with_capacity(n);
    loop {
        let Some(Reverse((ranked, a, b, va, vb))) = heap.pop() else {
            if across {
                break;
            }
            // Every group is whole: from here on every pair is "across".
            across = true;
            push_pairs(
                &mut heap,
                pairs_of(&adj, &alive),
                sums,
                &energy,
                &version,
                &keys,
                &mut memo,
                true,
            );
            continue;
        };
        let (is_across, bits) = (ranked >> 63 == 1, ranked & !(1 << 63));
        let (a, b) = (a as usize, b as usize);
        if !alive[a] || !alive[b] || version[a] != va || version[b] != vb {
            continue;
        }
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
        // The union's neighbours: both lists without the pair, lowest arc per neighbour.
        let mut merged: Vec<(u32, u32)> = adj[a]
            .iter()
            .chain(&adj[b])
            .copied()
            .filter(|e| e.0 as usize != a && e.0 as usize != b)
            .collect();
        merged.sort_unstable();
        merged.dedup_by_key(|e| e.0);
        adj[b] = Vec::new();
        for &(m, arc) in &merged {
            let list = &mut adj[m as usize];
            list.retain(|e| e.0 as usize != a && e.0 as usize != b);
            list.push((a as u32, arc));
        }
        adj[a] = merged;
        if let (Some(g), false) = (group, across) {
            let q = &mut queues[g[a] as usize];
            q.pop_front();
            if let Some(&(bits, x, y)) = q.front() {
                heap.push(entry(false, bits, x as usize, y as usize, &version));
            }
            continue;
        }
        let flag = group.is_some();
        for &(m, _) in &adj[a] {
            let m = m as usize;
            let c = cost(sums, &energy, &keys, memo.get(), a, m);
            memo.note_cost((keys[a], keys[m]), c);
            heap.push(entry(flag, c.to_bits(), a, m, &version));
        }
    }
    (steps, inside)
}

/// A heap entry for the pair (a, b): its rank (merges across groups after every merge inside,
/// then by cost: the bits of a non-negative f64 order as the values do, and leave the top bit
/// free), the lower id, the higher, and their versions.
fn entry(
    across: bool,
    cost_bits: u64,
    a: usize,
    b: usize,
    version: &[u32],
) -> Reverse<(u64, u32, u32, u32, u32)> {
    let (lo, hi) = (a.min(b), a.max(b));
    Reverse((
        ((across as u64) << 63) | cost_bits,
        lo as u32,
        hi as u32,
        version[lo],
        version[hi],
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

    #[test]
    fn heights_increase_strictly() {
        let h = heights([0.0, 0.0, 3.0, 1.0, 5.0].into_iter());
        assert!(h.windows(2).all(|w| w[0] < w[1]));
        assert!(h[0] > 0.0 && h[2] == 3.0 && h[3] > 3.0 && h[4] == 5.0);
    }
}
