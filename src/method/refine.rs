//! Blend zones out of the parts. Where skinning blends two bones, the surface follows neither
//! bone's motion, and Ward makes it a small segment of its own (its own fit explains it best).
//! Such a segment is told apart from a small real part by how much of its motion its own rigid
//! fit leaves unexplained compared with its neighbours' motions: a rigid part's own residual is
//! near zero while following a neighbour costs its whole relative motion; a blend ring whose
//! weight runs from 0 to 1 keeps a quarter of it (variance 1/12 against 1/3 for the nearer
//! side). Pieces of a blend segment go to the neighbour whose motion fits them best: the argmax
//! of the blend, as a rigger would split the zone.

use crate::method::piece_sums::{PieceSums, PER_FRAME, STATIC};
use crate::method::rigid::{RigidFit, RigidSums};
use glam::{DMat3, DVec3};

/// A segment whose own residual is at least this share of its cheapest neighbour's misfit is
/// a blend zone (1/4 for a full blend ring, 0 for a rigid part).
const BLEND_SHARE: f64 = 0.1;
/// ... and it lies between two larger neighbours: following the second costs at most this many
/// times following the first (1 for a ring blending evenly; a part hanging off one neighbour
/// is far from the other).
const BETWEEN: f64 = 4.0;

pub(crate) fn frame_sums(row: &[f64], f: usize) -> RigidSums {
    let o = STATIC + f * PER_FRAME;
    let m = &row[o + 4..o + 13];
    RigidSums {
        weight: row[0],
        sum_p: DVec3::new(row[1], row[2], row[3]),
        sum_pp: row[4],
        sum_q: DVec3::new(row[o], row[o + 1], row[o + 2]),
        sum_qq: row[o + 3],
        sum_pq: DMat3::from_cols_array(&[m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]]),
    }
}

/// Σ w |R p + t − q|² of a row's frame `f` under a given motion.
fn misfit(row: &[f64], f: usize, fit: &RigidFit) -> f64 {
    let s = frame_sums(row, f);
    let r = DMat3::from_quat(fit.rotation);
    let t = fit.translation;
    let cross = (r * s.sum_pq).to_cols_array();
    let trace = cross[0] + cross[4] + cross[8];
    (s.sum_pp + s.sum_qq + s.weight * t.length_squared() + 2.0 * t.dot(r * s.sum_p)
        - 2.0 * t.dot(s.sum_q)
        - 2.0 * trace)
        .max(0.0)
}

pub(crate) fn total_misfit(row: &[f64], frames: usize, fits: &[RigidFit]) -> f64 {
    (0..frames).map(|f| misfit(row, f, &fits[f])).sum()
}

/// Rounds of [`dissolve_round`]: a blend zone split into several segments loses one layer a round.
const ROUNDS: usize = 8;

/// Relabels pieces (`label`, 0..count) so that blend-zone segments are split among their
/// neighbours. `adj` lists each piece's neighbouring pieces. Returns the new segment count.
pub fn dissolve_blends(sums: &PieceSums, adj: &[Vec<u32>], label: &mut [u32]) -> usize {
    let mut count = label.iter().max().map_or(0, |&m| m as usize + 1);
    for _ in 0..ROUNDS {
        let next = dissolve_round(sums, adj, label);
        if next == count {
            break;
        }
        count = next;
    }
    count
}

/// Every segment's fitted motion per frame, its neighbours, and whether it is a blend zone.
pub(crate) struct BlendZones {
    fits: Vec<Vec<RigidFit>>,
    neighbours: Vec<Vec<u32>>,
    pub blend: Vec<bool>,
}

/// The blend zones among the segments of `label` (a segment per piece, 0..count): segments
/// compare their own residual with the motion of neighbours at least as large as themselves
/// (a blend zone is smaller than the parts it blends).
pub(crate) fn blend_zones(sums: &PieceSums, adj: &[Vec<u32>], label: &[u32]) -> BlendZones {
    let frames = sums.frames;
    let count = label.iter().max().map_or(0, |&m| m as usize + 1);
    let n = sums.row_len();
    let mut rows = vec![0.0; count * n];
    for (p, &l) in label.iter().enumerate() {
        for (d, s) in rows[l as usize * n..][..n].iter_mut().zip(sums.row(p)) {
            *d += s;
        }
    }
    let row = |s: usize| &rows[s * n..(s + 1) * n];
    let fits: Vec<Vec<RigidFit>> = (0..count)
        .map(|s| (0..frames).map(|f| frame_sums(row(s), f).fit()).collect())
        .collect();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (p, list) in adj.iter().enumerate() {
        for &q in list {
            let (a, b) = (label[p], label[q as usize]);
            if a != b {
                neighbours[a as usize].push(b);
            }
        }
    }
    for list in &mut neighbours {
        list.sort_unstable();
        list.dedup();
    }
    let blend = (0..count)
        .map(|s| {
            let own = total_misfit(row(s), frames, &fits[s]);
            let mut costs: Vec<f64> = neighbours[s]
                .iter()
                .filter(|&&x| row(x as usize)[0] >= row(s)[0])
                .map(|&x| total_misfit(row(s), frames, &fits[x as usize]))
                .collect();
            costs.sort_by(f64::total_cmp);
            // Between two larger neighbours that both nearly explain it, and poorly rigid itself.
            costs.len() >= 2
                && costs[0] > 0.0
                && costs[1] <= BETWEEN * costs[0]
                && own >= BLEND_SHARE * costs[0]
        })
        .collect();
    BlendZones {
        fits,
        neighbours,
        blend,
    }
}

/// One round: the pieces of every blend zone ([`blend_zones`]) go to the neighbour whose
/// motion fits them best.
fn dissolve_round(sums: &PieceSums, adj: &[Vec<u32>], label: &mut [u32]) -> usize {
    let frames = sums.frames;
    let count = label.iter().max().map_or(0, |&m| m as usize + 1);
    let BlendZones {
        fits,
        neighbours,
        blend,
    } = blend_zones(sums, adj, label);
    let old = label.to_vec();
    for (p, l) in label.iter_mut().enumerate() {
        let s = old[p] as usize;
        if !blend[s] {
            continue;
        }
        let best = neighbours[s]
            .iter()
            .filter(|&&x| !blend[x as usize])
            .map(|&x| (total_misfit(sums.row(p), frames, &fits[x as usize]), x))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some((_, x)) = best {
            *l = x;
        }
    }
    // Compact numbering by lowest piece.
    let mut map = vec![u32::MAX; count];
    let mut next = 0u32;
    for l in label.iter_mut() {
        if map[*l as usize] == u32::MAX {
            map[*l as usize] = next;
            next += 1;
        }
        *l = map[*l as usize];
    }
    next as usize
}

/// Makes every segment connected. Moving pieces one at a time (blend pieces to the best segment
/// around the blend, boundary pieces to a neighbour's motion) can leave a piece or two cut off
/// from the rest of their segment, and such an island would be a segment of its own, a part a
/// few triangles wide. Each island (all but the largest, by area, of a segment's connected
/// pieces) joins the adjacent segment whose motion fits it best.
pub fn connect_segments(sums: &PieceSums, adj: &[Vec<u32>], label: &mut [u32]) {
    let frames = sums.frames;
    let n = sums.row_len();
    let pieces = label.len();
    // An island's neighbour may itself be an island: a few rounds settle chains of them.
    for _ in 0..4 {
        let mut component = vec![u32::MAX; pieces];
        let mut areas: Vec<f64> = Vec::new();
        let mut first: Vec<usize> = Vec::new();
        let mut stack = Vec::new();
        for start in 0..pieces {
            if component[start] != u32::MAX {
                continue;
            }
            let c = areas.len() as u32;
            let (mut area, l) = (0.0, label[start]);
            component[start] = c;
            stack.push(start);
            while let Some(p) = stack.pop() {
                area += sums.row(p)[0];
                for &q in &adj[p] {
                    let q = q as usize;
                    if label[q] == l && component[q] == u32::MAX {
                        component[q] = c;
                        stack.push(q);
                    }
                }
            }
            areas.push(area);
            first.push(start);
        }
        let count = label.iter().max().map_or(0, |&m| m as usize + 1);
        // The component each segment keeps: its largest, the lowest first piece on ties.
        let mut kept = vec![u32::MAX; count];
        for (c, &start) in first.iter().enumerate() {
            let k = &mut kept[label[start] as usize];
            if *k == u32::MAX || areas[c] > areas[*k as usize] {
                *k = c as u32;
            }
        }
        let islands: Vec<usize> = (0..first.len())
            .filter(|&c| kept[label[first[c]] as usize] != c as u32)
            .collect();
        if islands.is_empty() {
            return;
        }
        let mut rows = vec![0.0; count * n];
        let mut island_rows = vec![0.0; first.len() * n];
        for p in 0..pieces {
            let (l, c) = (label[p] as usize, component[p] as usize);
            for (d, s) in rows[l * n..][..n].iter_mut().zip(sums.row(p)) {
                *d += s;
            }
            for (d, s) in island_rows[c * n..][..n].iter_mut().zip(sums.row(p)) {
                *d += s;
            }
        }
        let fit_of = |s: usize| -> Vec<RigidFit> {
            (0..frames)
                .map(|f| frame_sums(&rows[s * n..(s + 1) * n], f).fit())
                .collect()
        };
        let mut target = vec![u32::MAX; first.len()];
        for &c in &islands {
            // Segments touching the island through their kept component.
            let mut around: Vec<u32> = (0..pieces)
                .filter(|&p| component[p] == c as u32)
                .flat_map(|p| adj[p].iter().map(|&q| q as usize))
                .filter(|&q| kept[label[q] as usize] == component[q])
                .map(|q| label[q])
                .collect();
            around.sort_unstable();
            around.dedup();
            let row = &island_rows[c * n..(c + 1) * n];
            target[c] = around
                .into_iter()
                .map(|x| (total_misfit(row, frames, &fit_of(x as usize)), x))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map_or(u32::MAX, |(_, x)| x);
        }
        for p in 0..pieces {
            let t = target[component[p] as usize];
            if t != u32::MAX {
                label[p] = t;
            }
        }
    }
}

/// Boundary pieces move to the adjacent segment whose motion fits them best (`rounds` Lloyd
/// steps restricted to neighbours, so segments stay where they were).
pub fn settle_boundaries(sums: &PieceSums, adj: &[Vec<u32>], label: &mut [u32], rounds: usize) {
    let frames = sums.frames;
    let n = sums.row_len();
    for _ in 0..rounds {
        let count = label.iter().max().map_or(0, |&m| m as usize + 1);
        let mut rows = vec![0.0; count * n];
        for (p, &l) in label.iter().enumerate() {
            for (d, s) in rows[l as usize * n..][..n].iter_mut().zip(sums.row(p)) {
                *d += s;
            }
        }
        let fits: Vec<Vec<RigidFit>> = (0..count)
            .map(|s| {
                (0..frames)
                    .map(|f| frame_sums(&rows[s * n..(s + 1) * n], f).fit())
                    .collect()
            })
            .collect();
        let old = label.to_vec();
        let mut moved = false;
        for (p, l) in label.iter_mut().enumerate() {
            let own = old[p];
            // Inside its segment a piece has nowhere to go (most pieces: the misfits cost).
            if adj[p].iter().all(|&q| old[q as usize] == own) {
                continue;
            }
            let mut best = (total_misfit(sums.row(p), frames, &fits[own as usize]), own);
            for &q in &adj[p] {
                let x = old[q as usize];
                if x != best.1 && x != own {
                    let c = total_misfit(sums.row(p), frames, &fits[x as usize]);
                    if c < best.0 || (c == best.0 && x < best.1) {
                        best = (c, x);
                    }
                }
            }
            if best.1 != own {
                *l = best.1;
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::piece_sums::rows_from_sums;

    #[test]
    fn an_island_joins_the_neighbour_it_moves_with() {
        // Seven pieces in a chain, labels 0 0 1 1 0 2 2: piece 4 is cut off from segment 0.
        // Pieces 5 and 6 (segment 2) and piece 4 move 1 along x in frame 1; the rest stand.
        let sums: Vec<Vec<RigidSums>> = (0..7)
            .map(|i| {
                let shift = if i >= 4 { DVec3::X } else { DVec3::ZERO };
                [DVec3::ZERO, shift]
                    .iter()
                    .map(|&t| {
                        let mut s = RigidSums::default();
                        for k in 0..3 {
                            let p = DVec3::new(i as f64, k as f64, (k * k) as f64);
                            s.add_point(1.0, p, p + t);
                        }
                        s
                    })
                    .collect()
            })
            .collect();
        let rows = rows_from_sums(&sums);
        let adj: Vec<Vec<u32>> = (0..7u32)
            .map(|i| {
                [i.wrapping_sub(1), i + 1]
                    .into_iter()
                    .filter(|&j| j < 7)
                    .collect()
            })
            .collect();
        let mut label = vec![0, 0, 1, 1, 0, 2, 2];
        connect_segments(&rows, &adj, &mut label);
        assert_eq!(label, vec![0, 0, 1, 1, 2, 2, 2]);
        // Connected segments are left as they are.
        let mut label = vec![0, 0, 1, 1, 1, 2, 2];
        connect_segments(&rows, &adj, &mut label);
        assert_eq!(label, vec![0, 0, 1, 1, 1, 2, 2]);
    }
}
