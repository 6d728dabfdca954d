//! Segment motions that know the blends (SSDR's transform step, Le & Deng 2012): a vertex
//! near a border moves as a blend of its own part's motion and its neighbours'
//! ([`crate::method::blend_weights`]), so each part's motion is fitted to the share of every such
//! vertex that is its own, the neighbours' shares taken off. The robust fit alone
//! ([`crate::method::robust_labels`]) only down-weights blend vertices, and on a thin part (a
//! snake's link, an octopus' tentacle tip) most vertices are blend vertices: what is left is
//! pulled towards the neighbours, and the border with it.

use crate::method::rigid::RigidFit;
use crate::method::robust_labels::{
    around, candidate_weights, robust_fit_from, Track, Trajectories,
};
use glam::DVec3;

/// A border vertex counts in a part's fit only when its weight for the part is above this: the
/// others' shares are taken off and the rest divided by the weight, so a small weight would
/// magnify their errors (0.05 and 0.25 give the same targets met, docs/quality.md).
const MIN_WEIGHT: f64 = 0.1;

/// At most this many of a part's own vertices, and as many of its blend vertices, evenly by
/// index, fit its motion (256 of each meet the same targets, docs/quality.md, at twice the cost).
const FIT_VERTICES: usize = 128;

/// Every segment's motion per frame refitted to its own vertices away from borders and to the
/// vertices within two rings of a border that have weight `w` > [`MIN_WEIGHT`] on it (at most
/// [`FIT_VERTICES`] of each): such a vertex's frames less the other parts' share (Σ w_j M_j p),
/// divided by `w`, with its area times w² (the same least squares as fitting the blend itself,
/// for this motion with the others held). The weights are the convex blend of the vertex's own
/// label's and the two nearby labels' `motions` that fit it best; the fit is robust, its first
/// errors measured against the part's motion in `motions` ([`robust_fit_from`]). Labels < 0
/// are unused vertices. The same results on any number of threads.
pub(super) fn blend_aware_motions(
    traj: &Trajectories,
    labels: &[i32],
    share: &[f64],
    ring: &(Vec<u32>, Vec<u32>),
    motions: &[Vec<RigidFit>],
    threads: usize,
) -> Vec<Vec<RigidFit>> {
    let border = near_borders(labels, ring);
    let weights: Vec<Vec<(i32, f64)>> =
        crate::method::piece_sums::parallel_map(border.len(), threads, |i| {
            blend_of(traj, labels, ring, motions, border[i] as usize)
        });
    let mut is_border = vec![false; labels.len()];
    border.iter().for_each(|&v| is_border[v as usize] = true);
    let count = motions.len();
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (v, &l) in labels.iter().enumerate() {
        if l >= 0 && !is_border[v] {
            members[l as usize].push(v as u32);
        }
    }
    // (border index, weight) of the blends with weight on each part.
    let mut blended: Vec<Vec<(u32, f64)>> = vec![Vec::new(); count];
    for (i, w) in weights.iter().enumerate() {
        for &(l, x) in w {
            if x > MIN_WEIGHT {
                blended[l as usize].push((i as u32, x));
            }
        }
    }
    let frames = traj.frame_count();
    crate::method::piece_sums::parallel_map(count, threads, |s| {
        let mut tracks: Vec<Track> = Vec::new();
        let mut area: Vec<f64> = Vec::new();
        // Both kinds sampled evenly, each weighted by its stride so that they keep their shares.
        let own = &members[s];
        let stride = own.len().div_ceil(FIT_VERTICES).max(1);
        for &v in own.iter().step_by(stride) {
            tracks.push(traj.track(v as usize));
            area.push(share[v as usize] * stride as f64);
        }
        let blends = &blended[s];
        let stride = blends.len().div_ceil(FIT_VERTICES).max(1);
        for &(i, w) in blends.iter().step_by(stride) {
            let v = border[i as usize] as usize;
            let mut track = traj.track(v);
            let rest = track.rest;
            for (f, q) in track.frames[..track.count].iter_mut().enumerate() {
                let others: DVec3 = weights[i as usize]
                    .iter()
                    .filter(|&&(l, x)| l != s as i32 && x > 0.0)
                    .map(|&(l, x)| x * motions[l as usize][f].apply(rest))
                    .sum();
                *q = (*q - others) / w;
            }
            tracks.push(track);
            area.push(share[v] * w * w * stride as f64);
        }
        if tracks.is_empty() {
            return motions[s].clone();
        }
        robust_fit_from(&tracks, &area, frames, motions[s].clone())
    })
}

/// The labelled vertices within two rings of a vertex with a neighbour of another label,
/// ascending.
fn near_borders(labels: &[i32], ring: &(Vec<u32>, Vec<u32>)) -> Vec<u32> {
    let n = labels.len();
    let on_border = |v: usize| {
        labels[v] >= 0
            && around(ring, v)
                .iter()
                .any(|&u| labels[u as usize] != labels[v])
    };
    let mut near = vec![false; n];
    for v in (0..n).filter(|&v| on_border(v)) {
        near[v] = true;
        around(ring, v)
            .iter()
            .for_each(|&u| near[u as usize] = true);
    }
    (0..n as u32)
        .filter(|&v| near[v as usize] && labels[v as usize] >= 0)
        .collect()
}

/// Vertex `v`'s convex blend weights over its own label's motion and those of the labels
/// within two rings that fit it best alone ([`candidate_weights`]), as (label, weight).
fn blend_of(
    traj: &Trajectories,
    labels: &[i32],
    ring: &(Vec<u32>, Vec<u32>),
    motions: &[Vec<RigidFit>],
    v: usize,
) -> Vec<(i32, f64)> {
    let own = labels[v];
    let mut near: Vec<i32> = around(ring, v)
        .iter()
        .flat_map(|&u| std::iter::once(u).chain(around(ring, u as usize).iter().copied()))
        .map(|u| labels[u as usize])
        .filter(|&l| l >= 0 && l != own)
        .collect();
    near.sort_unstable();
    near.dedup();
    let (candidates, weights) = candidate_weights(&traj.track(v), own, near, motions);
    candidates.into_iter().zip(weights).collect()
}
