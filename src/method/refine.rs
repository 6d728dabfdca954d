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

fn total_misfit(row: &[f64], frames: usize, fits: &[RigidFit]) -> f64 {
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

/// One round: segments compare their own residual with the motion of neighbours at least
/// as large as themselves (a blend zone is smaller than the parts it blends).
fn dissolve_round(sums: &PieceSums, adj: &[Vec<u32>], label: &mut [u32]) -> usize {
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
    let own: Vec<f64> = (0..count)
        .map(|s| total_misfit(row(s), frames, &fits[s]))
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
    let blend: Vec<bool> = (0..count)
        .map(|s| {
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
                && own[s] >= BLEND_SHARE * costs[0]
        })
        .collect();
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
