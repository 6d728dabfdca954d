//! Vertex labels with robust motions (the finish of SSDR-style labelling): every segment's
//! rigid motion is refitted with its blend vertices down-weighted, then vertices on segment
//! borders move to the neighbouring segment whose motion explains them best. A least-squares
//! fit to all of a part's vertices is pulled towards the bones it blends with; the robust fit
//! follows the part's own bone, so the border lands where the skin follows one bone more.
//! Where three parts meet, border vertices take the label of their largest blend weight
//! ([`crate::method::blend_weights`]) rather than of the least error. Last, the motions are
//! fitted to each part's share of the blend vertices ([`crate::method::blend_motions`]) and
//! the borders move once more.

use crate::mesh::Mesh;
use crate::method::blend_motions::blend_aware_motions;
use crate::method::blend_weights::{convex_weights, largest, MAX_CANDIDATES};
use crate::method::frame_sample::{FrameSample, FRAME_BUDGET};
use crate::method::piece_sums::{frame_box, point, tri_area, used_vertices};
use crate::method::rigid::{RigidFit, RigidSums};
use glam::DVec3;

/// Reweighting rounds of [`robust_motions`] (Cauchy weights with the part's own median error
/// as the scale; three settle it).
const ROBUST_ROUNDS: usize = 3;
/// At most this many vertices of a part (evenly by index) are used to fit its robust motion.
const ROBUST_VERTICES: usize = 256;
/// At most this many relabelling rounds of [`robust_vertex_labels`], which stops when no vertex
/// moves: a border moves one ring a round, and a wide blend needs many (the held-out hand's
/// finger bases, inside its palm's blob, 33; the cat ×16 settles in 6). The cap only guards
/// against a vertex cycling between two labels.
const RELABEL_ROUNDS: usize = 256;
/// A relabelling round over fewer vertices than this runs on one thread.
const PARALLEL_VERTICES: usize = 256;
/// How many times [`robust_vertex_labels`] fits the motions to the labels and relabels. Each
/// fit follows its part's own bone more closely once the vertices of the bones it blends with
/// have left it (the game biped's clavicles, whose blend with the chest covers half their
/// vertices; the Fox at 21 segments 0.816/0.958/0.917 → 0.836/0.974/0.932). Three and four
/// meet the most targets against Dem Bones here (docs/quality.md, method step 9); from four on the
/// cube drifts to Dem Bones' level (0.995 → 0.987), and the labels need not settle (8 and 16
/// fits differ).
const REFITS: usize = 3;

/// Each vertex's share of the rest area (a third of every incident triangle), summing to 1.
fn vertex_shares(mesh: &Mesh) -> Vec<f64> {
    let (c, s) = frame_box(&mesh.positions, used_vertices(mesh).as_deref());
    let mut share = vec![0.0; mesh.vertex_count()];
    for f in 0..mesh.face_count() {
        for t in crate::method::piece_sums::fan(mesh, f) {
            let a = tri_area(t.map(|v| point(&mesh.positions, v, c, s))) / 3.0;
            for v in t {
                share[v as usize] += a;
            }
        }
    }
    let total: f64 = share.iter().sum();
    if total > 0.0 {
        share.iter_mut().for_each(|x| *x /= total);
    }
    share
}

/// Rest and frame coordinates as the moments use them (centred on their boxes, rest scale),
/// converted when read: only a few vertices of a dense mesh are ever looked at.
pub(super) struct Trajectories<'a> {
    rest: &'a [f32],
    frames: &'a [Vec<f32>],
    rest_centre: DVec3,
    frame_centres: Vec<DVec3>,
    scale: f64,
}

impl<'a> Trajectories<'a> {
    /// A sample holds at most [`FRAME_BUDGET`] frames (`FrameSample::merge`, the state's
    /// check); were one to hold more, the first that many are the trajectories.
    fn new(mesh: &'a Mesh, sample: &'a FrameSample, threads: usize) -> Trajectories<'a> {
        let used = used_vertices(mesh);
        let (rest_centre, scale) = frame_box(&mesh.positions, used.as_deref());
        let frames = &sample.positions[..sample.positions.len().min(FRAME_BUDGET)];
        Trajectories {
            rest: &mesh.positions,
            frames,
            rest_centre,
            frame_centres: crate::method::piece_sums::parallel_map(frames.len(), threads, |k| {
                frame_box(&frames[k], used.as_deref()).0
            }),
            scale,
        }
    }

    /// How many frames every track has.
    pub(super) fn frame_count(&self) -> usize {
        self.frames.len()
    }

    fn rest(&self, v: usize) -> DVec3 {
        point(self.rest, v as u32, self.rest_centre, self.scale)
    }

    fn at(&self, f: usize, v: usize) -> DVec3 {
        point(&self.frames[f], v as u32, self.frame_centres[f], self.scale)
    }

    /// Vertex `v`'s rest position and positions over the frames, converted once for the
    /// several motions it is tried against.
    pub(super) fn track(&self, v: usize) -> Track {
        let mut frames = [DVec3::ZERO; FRAME_BUDGET];
        let count = self.frames.len();
        for (f, q) in frames[..count].iter_mut().enumerate() {
            *q = self.at(f, v);
        }
        Track {
            rest: self.rest(v),
            frames,
            count,
        }
    }
}

/// The weighted least-squares rigid motion per frame of the vertices `tracks` (weights
/// alongside).
fn fit(tracks: &[Track], weights: &[f64], frames: usize) -> Vec<RigidFit> {
    // The rest side of the sums is every frame's: added once, in the same order.
    let mut rest = RigidSums::default();
    for (t, &w) in tracks.iter().zip(weights) {
        rest.add_rest_point(w, t.rest);
    }
    let weighted: Vec<DVec3> = tracks
        .iter()
        .zip(weights)
        .map(|(t, &w)| w * t.rest)
        .collect();
    (0..frames)
        .map(|f| {
            let mut s = rest;
            for ((t, &w), &wp) in tracks.iter().zip(weights).zip(&weighted) {
                s.add_moved_point(w, wp, t.frames()[f]);
            }
            s.fit()
        })
        .collect()
}

/// One vertex's rest position and its positions over the sampled frames (in place: a vertex
/// is tracked many times, and the sample holds at most [`FRAME_BUDGET`] frames).
pub(super) struct Track {
    pub(super) rest: DVec3,
    pub(super) frames: [DVec3; FRAME_BUDGET],
    pub(super) count: usize,
}

impl Track {
    pub(super) fn frames(&self) -> &[DVec3] {
        &self.frames[..self.count]
    }

    /// Mean over frames of |R p + t − q|² under `motion`.
    pub(super) fn error(&self, motion: &[RigidFit]) -> f64 {
        let sum: f64 = motion
            .iter()
            .zip(self.frames())
            .map(|(m, &q)| (m.apply(self.rest) - q).length_squared())
            .sum();
        sum / motion.len().max(1) as f64
    }
}

/// The 1-ring of vertex `v` in `ring` ([`one_ring`]).
pub(super) fn around(ring: &(Vec<u32>, Vec<u32>), v: usize) -> &[u32] {
    &ring.1[ring.0[v] as usize..ring.0[v + 1] as usize]
}

/// The 1-ring of every vertex along polygon edges, compressed: (starts, neighbours), each
/// vertex's neighbours ascending.
fn one_ring(mesh: &Mesh) -> (Vec<u32>, Vec<u32>) {
    let n = mesh.vertex_count();
    let edges = || {
        (0..mesh.face_count()).flat_map(move |f| {
            let c = mesh.face(f);
            (0..c.len())
                .map(move |i| (c[i], c[(i + 1) % c.len()]))
                .filter(|(a, b)| a != b)
        })
    };
    let mut starts = vec![0u32; n + 1];
    for (a, b) in edges() {
        starts[a as usize + 1] += 1;
        starts[b as usize + 1] += 1;
    }
    for i in 0..n {
        starts[i + 1] += starts[i];
    }
    let mut fill = starts.clone();
    let mut all = vec![0u32; starts[n] as usize];
    for (a, b) in edges() {
        all[fill[a as usize] as usize] = b;
        fill[a as usize] += 1;
        all[fill[b as usize] as usize] = a;
        fill[b as usize] += 1;
    }
    // Sort and deduplicate each list in place, packing them to the front.
    let mut out_starts = vec![0u32; n + 1];
    let mut len = 0usize;
    for v in 0..n {
        let (s, e) = (starts[v] as usize, starts[v + 1] as usize);
        all[s..e].sort_unstable();
        let mut last = u32::MAX;
        for i in s..e {
            if all[i] != last {
                last = all[i];
                all[len] = last;
                len += 1;
            }
        }
        out_starts[v + 1] = len as u32;
    }
    all.truncate(len);
    (out_starts, all)
}

/// The weighted median of `values` (weights alongside).
fn weighted_median(values: &[f64], weights: &[f64]) -> f64 {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let total: f64 = weights.iter().sum();
    let mut run = 0.0;
    for &i in &order {
        run += weights[i];
        if run >= total / 2.0 {
            return values[i];
        }
    }
    values
        .get(order.last().copied().unwrap_or(0))
        .copied()
        .unwrap_or(0.0)
}

/// Each segment's fitting vertices and the robust motion fitted to them, from the last call
/// of [`robust_motions`]: between refits most parts keep their vertices (the spider: 57 of 112
/// fits), and a motion depends only on them, so it is reused, bit for bit.
#[derive(Default)]
struct MotionCache(Vec<(Vec<u32>, Vec<RigidFit>)>);

/// Every segment's rigid motion per frame, fitted to its vertices with the blend vertices
/// down-weighted: area weights divided by 1 + e / s (e a vertex's error, s the segment's own
/// area-weighted median error), refitted [`ROBUST_ROUNDS`] times. A fit to all of a part's
/// vertices is pulled towards the bones it blends with; this recovers the part's own motion.
/// `cache` holds the last call's motions: those of segments whose fitting vertices are the
/// same are reused, and the new ones recorded.
fn robust_motions(
    traj: &Trajectories,
    labels: &[i32],
    share: &[f64],
    count: usize,
    threads: usize,
    cache: &mut MotionCache,
) -> Vec<Vec<RigidFit>> {
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (v, &l) in labels.iter().enumerate() {
        if l >= 0 {
            members[l as usize].push(v as u32);
        }
    }
    // A fixed share of a dense part's vertices fits its motion as well as all of them.
    let fitting: Vec<Vec<u32>> = members
        .iter()
        .map(|m| {
            let stride = m.len().div_ceil(ROBUST_VERTICES).max(1);
            m.iter().step_by(stride).copied().collect()
        })
        .collect();
    let known = &cache.0;
    let motions = crate::method::piece_sums::parallel_map(count, threads, |s| {
        let vs = &fitting[s];
        if let Some((_, motion)) = known.get(s).filter(|(was, _)| was == vs) {
            return motion.clone();
        }
        let area: Vec<f64> = vs.iter().map(|&v| share[v as usize]).collect();
        // Each vertex's positions converted once for the fits and errors of every round.
        let tracks: Vec<Track> = vs.iter().map(|&v| traj.track(v as usize)).collect();
        robust_fit(&tracks, &area, traj.frames.len())
    });
    cache.0 = fitting
        .into_iter()
        .zip(&motions)
        .map(|(vs, m)| (vs, m.clone()))
        .collect();
    motions
}

/// The rigid motion per frame of `tracks` with area weights `area`, the points it fits badly
/// down-weighted: weights divided by 1 + e / s (e a point's error, s the area-weighted median
/// error), refitted [`ROBUST_ROUNDS`] times.
pub(super) fn robust_fit(tracks: &[Track], area: &[f64], frames: usize) -> Vec<RigidFit> {
    robust_fit_from(tracks, area, frames, fit(tracks, area, frames))
}

/// [`robust_fit`] with its first errors measured against `motion`, not the plain fit.
pub(super) fn robust_fit_from(
    tracks: &[Track],
    area: &[f64],
    frames: usize,
    mut motion: Vec<RigidFit>,
) -> Vec<RigidFit> {
    for _ in 0..ROBUST_ROUNDS {
        let e: Vec<f64> = tracks.iter().map(|t| t.error(&motion)).collect();
        let scale = weighted_median(&e, area);
        if scale <= 0.0 {
            break;
        }
        let w: Vec<f64> = area
            .iter()
            .zip(&e)
            .map(|(a, e)| a / (1.0 + e / scale))
            .collect();
        motion = fit(tracks, &w, frames);
    }
    motion
}

/// Vertex labels refitted with robust motions: from `labels` (the border vertices by fit),
/// every vertex takes, among its own label and its neighbours', the segment whose robust
/// motion leaves it the least error, until no vertex moves ([`RELABEL_ROUNDS`] at most), and
/// where three labels meet, the one of its largest blend weight ([`relabel_by_blend`]); then
/// the motions are fitted again to the new labels and the vertices relabelled, [`REFITS`]
/// times in all; then each part's motion is fitted to its own share of every blend vertex
/// ([`blend_aware_motions`]) and the vertices relabelled once more. Under linear blend
/// skinning a vertex's error under bone b grows as (1 − w_b)², so this is the argmax of its
/// weights, the skinning's own idea of where it belongs.
pub fn robust_vertex_labels(
    mesh: &Mesh,
    sample: &FrameSample,
    labels: Vec<i32>,
    threads: usize,
) -> Vec<i32> {
    robust_vertex_labels_with(&LabelSetup::new(mesh, sample, threads), labels, threads)
}

/// [`robust_vertex_labels`] with the setup found beforehand.
pub fn robust_vertex_labels_with(setup: &LabelSetup, labels: Vec<i32>, threads: usize) -> Vec<i32> {
    refitted_labels(setup, labels, REFITS, threads)
}

/// What the robust labelling needs of the rest mesh and the sample alone: it does not depend
/// on the labels, so `segment` finds it beside the merge (which is mostly one thread).
pub struct LabelSetup<'a> {
    mesh: &'a Mesh,
    traj: Trajectories<'a>,
    share: Vec<f64>,
    ring: (Vec<u32>, Vec<u32>),
}

impl<'a> LabelSetup<'a> {
    pub fn new(mesh: &'a Mesh, sample: &'a FrameSample, threads: usize) -> LabelSetup<'a> {
        LabelSetup {
            mesh,
            traj: Trajectories::new(mesh, sample, threads),
            share: vertex_shares(mesh),
            ring: one_ring(mesh),
        }
    }

    /// The mesh the labels are fitted on.
    pub fn mesh(&self) -> &'a Mesh {
        self.mesh
    }
}

/// [`robust_vertex_labels`] with `refits` fits of the motions.
fn refitted_labels(
    setup: &LabelSetup,
    mut labels: Vec<i32>,
    refits: usize,
    threads: usize,
) -> Vec<i32> {
    if setup.traj.frames.is_empty() {
        return labels;
    }
    let count = labels.iter().max().map_or(0, |&m| m.max(-1) + 1) as usize;
    let (traj, share, ring) = (&setup.traj, &setup.share, &setup.ring);
    let mut cache = MotionCache::default();
    let mut settled = None;
    for _ in 0..refits {
        let motions = robust_motions(traj, &labels, share, count, threads, &mut cache);
        let moved = relabel(traj, &motions, ring, &mut labels, threads);
        let blended = relabel_by_blend(traj, &motions, ring, &mut labels, threads);
        if !moved && !blended {
            // Settled: the motions below would be these, and the blend weights would move
            // nothing again.
            settled = Some(motions);
            break;
        }
        if !moved {
            break;
        }
    }
    let motions = match settled {
        Some(motions) => motions,
        // The motions of the labels as they now are.
        None => robust_motions(traj, &labels, share, count, threads, &mut cache),
    };
    join_small_islands(traj, &motions, ring, &mut labels);
    // Then motions that know the blends (SSDR's transform step) from those of the labels as
    // the islands left them, and the borders once more.
    let motions = robust_motions(traj, &labels, share, count, threads, &mut cache);
    let motions = blend_aware_motions(traj, &labels, share, ring, &motions, threads);
    let before = labels.clone();
    relabel(traj, &motions, ring, &mut labels, threads);
    relabel_by_blend(traj, &motions, ring, &mut labels, threads);
    keep_segments(&before, &mut labels, count);
    join_small_islands(traj, &motions, ring, &mut labels);
    labels
}

/// Gives back to every segment that `labels` no longer holds the vertices it held in `before`:
/// the blend-aware motions refine borders, and the two motions of a part split in two can be so
/// alike that a thin half is relabelled away (the demo creature at 17 segments wrote 14, 16
/// before them).
fn keep_segments(before: &[i32], labels: &mut [i32], count: usize) {
    let mut held = vec![false; count];
    for &l in labels.iter().filter(|&&l| l >= 0) {
        held[l as usize] = true;
    }
    for (l, &b) in labels.iter_mut().zip(before) {
        if b >= 0 && !held[b as usize] {
            *l = b;
        }
    }
}

/// Islands of a label at most this many vertices large (the corners of one triangle) join
/// their surroundings ([`join_small_islands`]).
const MAX_ISLAND: usize = 3;

/// Every island of a label (a part of its vertices connected along edges, other than its
/// largest) of at most [`MAX_ISLAND`] vertices takes the label around it whose motion leaves
/// its vertices the least error (ties to the lower label), island by island in order of their
/// lowest vertex. A part's skin does not stop at a vertex or two.
fn join_small_islands(
    traj: &Trajectories,
    motions: &[Vec<RigidFit>],
    ring: &(Vec<u32>, Vec<u32>),
    labels: &mut [i32],
) {
    let n = labels.len();
    let mut uf = crate::method::unionfind::UnionFind::new(n);
    for v in 0..n {
        for &u in around(ring, v) {
            if labels[v] >= 0 && labels[u as usize] == labels[v] {
                uf.union(v as u32, u);
            }
        }
    }
    let part = uf.labels();
    let parts = part.iter().max().map_or(0, |&p| p as usize + 1);
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); parts];
    for v in 0..n {
        if labels[v] >= 0 {
            members[part[v] as usize].push(v as u32);
        }
    }
    // Each label's largest part (the first, by lowest vertex, among equals) is its home.
    let mut home: Vec<Option<usize>> = vec![None; motions.len()];
    for (p, m) in members.iter().enumerate() {
        let Some(&v) = m.first() else { continue };
        let slot = &mut home[labels[v as usize] as usize];
        if slot.is_none_or(|h| members[h].len() < m.len()) {
            *slot = Some(p);
        }
    }
    for (p, m) in members.iter().enumerate() {
        let Some(&first) = m.first() else { continue };
        let own = labels[first as usize];
        if m.len() > MAX_ISLAND || home[own as usize] == Some(p) {
            continue;
        }
        let mut around_labels: Vec<i32> = m
            .iter()
            .flat_map(|&v| around(ring, v as usize).iter())
            .map(|&u| labels[u as usize])
            .filter(|&l| l >= 0 && l != own)
            .collect();
        around_labels.sort_unstable();
        around_labels.dedup();
        let tracks: Vec<Track> = m.iter().map(|&v| traj.track(v as usize)).collect();
        let mut best: Option<(f64, i32)> = None;
        for &l in &around_labels {
            let e: f64 = tracks.iter().map(|t| t.error(&motions[l as usize])).sum();
            if best.is_none_or(|b| e < b.0) {
                best = Some((e, l));
            }
        }
        if let Some((_, l)) = best {
            for &v in m {
                labels[v as usize] = l;
            }
        }
    }
}

/// Relabels the vertices with a neighbour of another label by `motions` until none moves
/// ([`RELABEL_ROUNDS`] at most); whether any did.
fn relabel(
    traj: &Trajectories,
    motions: &[Vec<RigidFit>],
    ring: &(Vec<u32>, Vec<u32>),
    labels: &mut [i32],
    threads: usize,
) -> bool {
    let no_context = |_: &[i32], _: &[u32], _: usize| ();
    relabel_rounds(
        ring,
        labels,
        threads,
        no_context,
        |_, old, v, neighbours| {
            let own = old[v];
            let track = traj.track(v);
            let mut best: Option<(f64, i32)> = None;
            let mut tried: Vec<i32> = Vec::with_capacity(4);
            for l in std::iter::once(own).chain(neighbours.iter().map(|&u| old[u as usize])) {
                if l < 0 || tried.contains(&l) {
                    continue;
                }
                tried.push(l);
                let e = track.error(&motions[l as usize]);
                if best.is_none_or(|b| e < b.0 || (e == b.0 && l == own)) {
                    best = Some((e, l));
                }
            }
            best.map_or(own, |b| b.1)
        },
    )
}

/// Synchronous rounds of `decide` (what `context` makes of the round's labels and vertices, the
/// labels of the round before, a labelled vertex and its 1-ring → its label) over the vertices
/// with a neighbour of another label, then over those next to a vertex that moved, until none
/// moves ([`RELABEL_ROUNDS`] at most); whether any did. Each round looks only at the round
/// before, so its vertices are decided on the threads.
fn relabel_rounds<C: Sync>(
    ring: &(Vec<u32>, Vec<u32>),
    labels: &mut [i32],
    threads: usize,
    context: impl Fn(&[i32], &[u32], usize) -> C,
    decide: impl Fn(&C, &[i32], usize, &[u32]) -> i32 + Sync,
) -> bool {
    let neighbours = |v: usize| around(ring, v);
    let mut todo: Vec<u32> = (0..labels.len() as u32)
        .filter(|&v| {
            let own = labels[v as usize];
            own >= 0
                && neighbours(v as usize)
                    .iter()
                    .any(|&u| labels[u as usize] != own)
        })
        .collect();
    let mut any = false;
    for _ in 0..RELABEL_ROUNDS {
        let old = &*labels;
        // A small round on one thread: a vertex is decided in a few µs, spawning a thread
        // costs about 55 (a border that keeps moving runs hundreds of rounds of a few vertices).
        let threads = if todo.len() < PARALLEL_VERTICES {
            1
        } else {
            threads
        };
        let round = context(old, &todo, threads);
        let decided = crate::method::piece_sums::parallel_map(todo.len(), threads, |i| {
            let v = todo[i] as usize;
            if old[v] < 0 {
                old[v]
            } else {
                decide(&round, old, v, neighbours(v))
            }
        });
        let mut moved = Vec::new();
        for (&v, l) in todo.iter().zip(decided) {
            if l != labels[v as usize] {
                labels[v as usize] = l;
                moved.push(v);
            }
        }
        if moved.is_empty() {
            break;
        }
        any = true;
        let mut next: Vec<u32> = moved
            .iter()
            .flat_map(|&v| neighbours(v as usize).iter().copied().chain([v]))
            .collect();
        next.sort_unstable();
        next.dedup();
        todo = next;
    }
    any
}

/// Relabels the vertices on a border that have two other labels within two rings by their
/// blend weights ([`convex_weights`] over the motions of their own label and the two others
/// that fit them best alone): each takes the label, its own or one of its 1-ring's, with the
/// largest weight, until none moves ([`RELABEL_ROUNDS`] at most). Where a
/// third part's motion lies between two others (a spider's thorax between two leg bases, a
/// palm between two fingers), the motion with the least error is the third part's, while the
/// skin weights put the vertex on one of the two. With one other label nearby the weights
/// agree with the least error, and [`relabel`] has decided. Whether any vertex moved.
fn relabel_by_blend(
    traj: &Trajectories,
    motions: &[Vec<RigidFit>],
    ring: &(Vec<u32>, Vec<u32>),
    labels: &mut [i32],
    threads: usize,
) -> bool {
    let neighbours = |v: usize| around(ring, v);
    let context =
        |old: &[i32], todo: &[u32], threads: usize| RingLabels::new(ring, old, todo, threads);
    relabel_rounds(ring, labels, threads, context, |near, old, v, _| {
        blend_label(traj, motions, old, v, neighbours, near)
    })
}

/// The labels of every vertex next to one of a round's vertices and of its own 1-ring
/// (distinct, ascending), found once a round: a pole's ring is read once, not once for every
/// vertex around it (a fan of n triangles would cost n² otherwise).
struct RingLabels {
    vertices: Vec<u32>,
    starts: Vec<u32>,
    labels: Vec<i32>,
}

impl RingLabels {
    fn new(ring: &(Vec<u32>, Vec<u32>), old: &[i32], todo: &[u32], threads: usize) -> RingLabels {
        let mut vertices: Vec<u32> = todo
            .iter()
            .flat_map(|&v| around(ring, v as usize).iter().copied())
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        let each = crate::method::piece_sums::parallel_map(vertices.len(), threads, |i| {
            let u = vertices[i];
            let mut l: Vec<i32> = std::iter::once(u)
                .chain(around(ring, u as usize).iter().copied())
                .map(|w| old[w as usize])
                .filter(|&l| l >= 0)
                .collect();
            l.sort_unstable();
            l.dedup();
            l
        });
        let mut starts = Vec::with_capacity(vertices.len() + 1);
        starts.push(0);
        let mut labels = Vec::new();
        for l in each {
            labels.extend(l);
            starts.push(labels.len() as u32);
        }
        RingLabels {
            vertices,
            starts,
            labels,
        }
    }

    /// The labels of `u` and its 1-ring (`u` next to one of the round's vertices).
    fn of(&self, u: u32) -> &[i32] {
        match self.vertices.binary_search(&u) {
            Ok(i) => &self.labels[self.starts[i] as usize..self.starts[i + 1] as usize],
            Err(_) => &[],
        }
    }
}

/// The convex blend weights of `track` over the motions of `own` and of the labels in `near`
/// (other labels, ascending, distinct) that fit it best alone, [`MAX_CANDIDATES`] in all:
/// (candidates, own first; their weights).
pub(super) fn candidate_weights(
    track: &Track,
    own: i32,
    near: Vec<i32>,
    motions: &[Vec<RigidFit>],
) -> (Vec<i32>, Vec<f64>) {
    let mut others: Vec<(f64, i32)> = near
        .into_iter()
        .map(|l| (track.error(&motions[l as usize]), l))
        .collect();
    others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let candidates: Vec<i32> = std::iter::once(own)
        .chain(others.iter().map(|&(_, l)| l))
        .take(MAX_CANDIDATES)
        .collect();
    let predicted: Vec<Vec<DVec3>> = candidates
        .iter()
        .map(|&l| {
            motions[l as usize]
                .iter()
                .map(|m| m.apply(track.rest))
                .collect()
        })
        .collect();
    let weights = convex_weights(&predicted, track.frames());
    (candidates, weights)
}

/// The label [`relabel_by_blend`] gives the labelled vertex `v` under the labels `old`.
fn blend_label<'r>(
    traj: &Trajectories,
    motions: &[Vec<RigidFit>],
    old: &[i32],
    v: usize,
    neighbours: impl Fn(usize) -> &'r [u32],
    rings: &RingLabels,
) -> i32 {
    let own = old[v];
    // The labels within two rings of v.
    let mut near: Vec<i32> = neighbours(v)
        .iter()
        .flat_map(|&u| rings.of(u).iter().copied())
        .filter(|&l| l != own)
        .collect();
    near.sort_unstable();
    near.dedup();
    if near.len() < 2 {
        return own;
    }
    let (candidates, mut weights) = candidate_weights(&traj.track(v), own, near, motions);
    // Only its own label or a 1-ring's: the border moves a ring at a time.
    for (w, &l) in weights.iter_mut().zip(&candidates).skip(1) {
        if !neighbours(v).iter().any(|&u| old[u as usize] == l) {
            *w = f64::NEG_INFINITY;
        }
    }
    largest(&weights).map_or(own, |i| candidates[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_one_ring_follows_polygon_edges_once_each() {
        // A quad 0-1-2-3 and a triangle 2-1-4 sharing edge 1-2.
        let p = vec![0.0f32; 15];
        let mesh = Mesh::from_polygons(p, &[vec![0, 1, 2, 3], vec![2, 1, 4]]).unwrap();
        let (starts, ring) = one_ring(&mesh);
        let of = |v: usize| ring[starts[v] as usize..starts[v + 1] as usize].to_vec();
        assert_eq!(of(0), [1, 3]);
        assert_eq!(of(1), [0, 2, 4]);
        assert_eq!(of(2), [1, 3, 4]);
        assert_eq!(of(4), [1, 2]);
    }

    #[test]
    fn ring_labels_give_the_labels_within_two_rings_as_the_direct_walk_does() {
        // A fan of 60 triangles around pole 0 (rim 1..=60, closed) plus a grid-like strip
        // beyond the rim; labels in stripes, some unlabelled (-1), every vertex one round's.
        let rim = 60u32;
        let mut faces: Vec<Vec<u32>> = (0..rim)
            .map(|i| vec![0, 1 + i, 1 + (i + 1) % rim])
            .collect();
        for i in 0..rim {
            let (a, b) = (1 + i, 1 + (i + 1) % rim);
            faces.push(vec![a, rim + 1 + i, rim + 1 + (i + 1) % rim, b]);
        }
        let n = 1 + 2 * rim as usize;
        let mesh = Mesh::from_polygons(vec![0.0; 3 * n], &faces).unwrap();
        let ring = one_ring(&mesh);
        let labels: Vec<i32> = (0..n as i32)
            .map(|v| if v % 7 == 3 { -1 } else { v % 5 })
            .collect();
        let todo: Vec<u32> = (0..n as u32).collect();
        for threads in [1, 3] {
            let rings = RingLabels::new(&ring, &labels, &todo, threads);
            for v in 0..n {
                let mut direct: Vec<i32> = around(&ring, v)
                    .iter()
                    .flat_map(|&u| {
                        std::iter::once(u).chain(around(&ring, u as usize).iter().copied())
                    })
                    .map(|u| labels[u as usize])
                    .filter(|&l| l >= 0)
                    .collect();
                direct.sort_unstable();
                direct.dedup();
                let mut via: Vec<i32> = around(&ring, v)
                    .iter()
                    .flat_map(|&u| rings.of(u).iter().copied())
                    .collect();
                via.sort_unstable();
                via.dedup();
                assert_eq!(via, direct, "vertex {v}, {threads} threads");
            }
        }
        // A vertex no round vertex is next to has no entry.
        let rings = RingLabels::new(&ring, &labels, &[0], 1);
        assert!(rings.of(rim + 1).is_empty());
        assert_eq!(rings.of(1), [0, 1, 2]);
    }

    /// A grid of quads, `columns` × `rows` vertices one apart (vertex i · rows + j at x = i,
    /// y = j, z alternating 0 and 0.1 so no fit is planar), and its rest positions.
    fn grid(columns: u32, rows: u32) -> (Mesh, Vec<f32>) {
        let at = |i: u32, j: u32| i * rows + j;
        let mut rest = Vec::new();
        for i in 0..columns {
            for j in 0..rows {
                rest.extend([i as f32, j as f32, 0.1 * ((i + j) % 2) as f32]);
            }
        }
        let quads: Vec<Vec<u32>> = (0..columns - 1)
            .flat_map(|i| {
                (0..rows - 1)
                    .map(move |j| vec![at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)])
            })
            .collect();
        (Mesh::from_polygons(rest.clone(), &quads).unwrap(), rest)
    }

    /// The sample of `rest` (xyz interleaved) moved by `pose` (angle, rest point → posed
    /// point) at each of `angles`, frames numbered from 0.
    fn posed(rest: &[f32], angles: &[f64], pose: impl Fn(f64, DVec3) -> DVec3) -> FrameSample {
        let positions: Vec<Vec<f32>> = angles
            .iter()
            .map(|&a| {
                rest.chunks(3)
                    .flat_map(|p| {
                        let q = pose(a, DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                        [q.x as f32, q.y as f32, q.z as f32]
                    })
                    .collect()
            })
            .collect();
        FrameSample {
            numbers: (0..positions.len()).map(|t| t as f64).collect(),
            positions,
        }
    }

    #[test]
    fn small_islands_join_their_surroundings_and_a_one_vertex_segment_stays() {
        // A 12 × 6 grid: still for x < 6, turning about z from x = 6 on. Labels: 0 still, 1
        // turning. Inside the still side, label 1 also holds a lone vertex (2, 2), a pair
        // (4, 0)–(4, 1) and a square of four at x = 1..2, y = 4..5; vertex (0, 0) is the only
        // vertex of label 2.
        let (columns, rows) = (12u32, 6u32);
        let at = |i: u32, j: u32| (i * rows + j) as usize;
        let (mesh, rest) = grid(columns, rows);
        let pivot = DVec3::new(6.0, 2.5, 0.0);
        let sample = posed(&rest, &[0.0, 0.4, -0.3, 0.6], |a, p| {
            if p.x >= 6.0 {
                glam::DQuat::from_rotation_z(a) * (p - pivot) + pivot
            } else {
                p
            }
        });
        let mut labels: Vec<i32> = (0..mesh.vertex_count())
            .map(|v| i32::from(v as u32 / rows >= 6))
            .collect();
        let square = [at(1, 4), at(2, 4), at(1, 5), at(2, 5)];
        for v in [at(2, 2), at(4, 0), at(4, 1)].into_iter().chain(square) {
            labels[v] = 1;
        }
        labels[at(0, 0)] = 2;
        let setup = LabelSetup::new(&mesh, &sample, 1);
        let motions = robust_motions(
            &setup.traj,
            &labels,
            &setup.share,
            3,
            1,
            &mut MotionCache::default(),
        );
        let before = labels.clone();
        join_small_islands(&setup.traj, &motions, &setup.ring, &mut labels);
        let moved: Vec<usize> = (0..labels.len())
            .filter(|&v| labels[v] != before[v])
            .collect();
        assert_eq!(
            moved,
            [at(2, 2), at(4, 0), at(4, 1)],
            "the lone vertex and the pair"
        );
        assert!(moved.iter().all(|&v| labels[v] == 0));
        assert!(
            square.iter().all(|&v| labels[v] == 1),
            "four vertices are a region"
        );
        assert_eq!(labels[at(0, 0)], 2, "a segment of one vertex stays");
    }

    /// A strip of 41 × 3 vertices along x, still before x = 14 and turning about z (and a
    /// little about x) at x = 20 from x = 26 on; between, with `blend`, the skin blends the two
    /// motions with a weight running linearly from 0 to 1 (linear blend skinning), so the
    /// argmax changes at x = 20 (without, the motion changes there). The labels start with the
    /// border at `start`; the first column labelled 1 after `refits` fits of the motions.
    fn strip_border(start: u32, blend: bool, refits: usize) -> u32 {
        let (columns, rows) = (41u32, 3u32);
        let (mesh, rest) = grid(columns, rows);
        let pivot = DVec3::new(20.0, 1.0, 0.0);
        let (from, to) = if blend { (14.0, 26.0) } else { (20.0, 20.0) };
        let sample = posed(&rest, &[0.0, 0.5, -0.4, 0.8, -0.7], |a, p| {
            let turn = glam::DQuat::from_rotation_z(a) * glam::DQuat::from_rotation_x(0.3 * a);
            let w = if to > from {
                ((p.x - from) / (to - from)).clamp(0.0, 1.0)
            } else {
                f64::from(u8::from(p.x >= from))
            };
            p.lerp(turn * (p - pivot) + pivot, w)
        });
        let column = |v: usize| v as u32 / rows;
        let labels: Vec<i32> = (0..mesh.vertex_count())
            .map(|v| i32::from(column(v) >= start))
            .collect();
        let labels = refitted_labels(&LabelSetup::new(&mesh, &sample, 2), labels, refits, 2);
        // The first column labelled 1 (the labels stay one border across the strip).
        (0..mesh.vertex_count())
            .filter(|&v| labels[v] == 1)
            .map(column)
            .min()
            .unwrap_or(columns)
    }

    #[test]
    fn a_segment_relabelled_away_gets_its_vertices_back_and_others_keep_their_moves() {
        let before = [0, 0, 1, 1, 2, 2, -1];
        // Segment 1 lost both vertices, segment 2 one of its two to 0.
        let mut labels = [0, 0, 0, 0, 0, 2, -1];
        keep_segments(&before, &mut labels, 3);
        assert_eq!(labels, [0, 0, 1, 1, 0, 2, -1]);
    }

    #[test]
    fn blend_aware_motions_follow_the_bone_where_most_of_a_part_is_blend() {
        // A strip of 29 columns turning about x = 20, its skin blended from x = 10 to 28: the
        // turning part (x ≥ 19, the argmax) is nine blend columns and one rigid one. Its
        // robust motion is pulled towards the still side; the blend-aware one, fitted to each
        // vertex's own share, misfits the rigid column a quarter less.
        let (columns, rows) = (29u32, 3u32);
        let (mesh, rest) = grid(columns, rows);
        let pivot = DVec3::new(20.0, 1.0, 0.0);
        let sample = posed(&rest, &[0.0, 0.5, -0.4, 0.8, -0.7], |a, p| {
            let turn = glam::DQuat::from_rotation_z(a) * glam::DQuat::from_rotation_x(0.3 * a);
            p.lerp(
                turn * (p - pivot) + pivot,
                ((p.x - 10.0) / 18.0).clamp(0.0, 1.0),
            )
        });
        let setup = LabelSetup::new(&mesh, &sample, 2);
        let column = |v: usize| v as u32 / rows;
        let labels: Vec<i32> = (0..mesh.vertex_count())
            .map(|v| i32::from(column(v) >= 19))
            .collect();
        let robust = robust_motions(
            &setup.traj,
            &labels,
            &setup.share,
            2,
            2,
            &mut MotionCache::default(),
        );
        let aware = crate::method::blend_motions::blend_aware_motions(
            &setup.traj,
            &labels,
            &setup.share,
            &setup.ring,
            &robust,
            2,
        );
        // The error of each motion on the vertices that follow the turn alone (x = 28).
        let rigid_error = |motions: &[Vec<RigidFit>]| -> f64 {
            (0..mesh.vertex_count())
                .filter(|&v| column(v) >= 28)
                .map(|v| setup.traj.track(v).error(&motions[1]))
                .sum()
        };
        let (before, after) = (rigid_error(&robust), rigid_error(&aware));
        assert!(after < 0.85 * before, "{before:e} -> {after:e}");
        for threads in [1, 3] {
            let again = crate::method::blend_motions::blend_aware_motions(
                &setup.traj,
                &labels,
                &setup.share,
                &setup.ring,
                &robust,
                threads,
            );
            assert_eq!(again, aware, "{threads} threads");
        }
    }

    #[test]
    fn a_border_far_from_where_the_motion_changes_moves_all_the_way() {
        // Without a blend the motion changes at x = 20; from x = 28, eight rings away, every
        // ring moves (one a round).
        assert_eq!(strip_border(28, false, REFITS), 20);
    }

    #[test]
    fn refitted_motions_move_a_blend_border_to_the_argmax() {
        // From x = 30 the robust fits alone stopped at 23 after one fit (the still side's
        // motion pulled by the blend vertices it holds) and at 21 after three; with the
        // blend-aware motions after them, both reach the tie at x = 20.
        for refits in [1, REFITS] {
            let border = strip_border(30, true, refits);
            assert!(border.abs_diff(20) <= 1, "{refits} fits: {border}");
        }
    }

    #[test]
    fn a_web_between_two_legs_goes_to_the_leg_its_skin_follows_most() {
        // A 13 × 9 grid: a still body (x ≥ 6) and two legs (x ≤ 5) turning opposite ways, leg
        // A below y = 4 and leg B above; the row y = 4 between them is skinned 0.55 A + 0.45 B
        // (the argmax is A). Its motion nearly cancels out, so the still body's motion leaves
        // it the least error, while the blend weights find the two legs.
        let (columns, rows) = (13u32, 9u32);
        let at = |i: u32, j: u32| i * rows + j;
        let (mesh, rest) = grid(columns, rows);
        let leg = |a: f64, pivot: DVec3, p: DVec3| {
            glam::DQuat::from_rotation_z(a) * glam::DQuat::from_rotation_x(0.2 * a) * (p - pivot)
                + pivot
        };
        let (pivot_a, pivot_b) = (DVec3::new(6.0, 2.0, 0.0), DVec3::new(6.0, 6.0, 0.0));
        let sample = posed(&rest, &[0.0, 0.5, -0.4, 0.8, -0.7, 0.3], |a, p| {
            match (p.x <= 5.0, p.y) {
                (false, _) => p,
                (true, y) if y < 4.0 => leg(a, pivot_a, p),
                (true, y) if y > 4.0 => leg(-a, pivot_b, p),
                _ => 0.55 * leg(a, pivot_a, p) + 0.45 * leg(-a, pivot_b, p),
            }
        });
        let web: Vec<usize> = (0..=4).map(|i| at(i, 4) as usize).collect();
        let mut labels: Vec<i32> = (0..mesh.vertex_count())
            .map(|v| {
                let (i, j) = (v as u32 / rows, v as u32 % rows);
                match (i <= 5, j) {
                    (true, j) if j < 4 => 0,
                    (true, j) if j > 4 => 1,
                    _ => 2,
                }
            })
            .collect();
        let traj = Trajectories::new(&mesh, &sample, 2);
        let share = vertex_shares(&mesh);
        let ring = one_ring(&mesh);
        let mut cache = MotionCache::default();
        let motions = robust_motions(&traj, &labels, &share, 3, 2, &mut cache);
        relabel(&traj, &motions, &ring, &mut labels, 2);
        let got: Vec<i32> = web.iter().map(|&v| labels[v]).collect();
        assert!(
            got.iter().all(|&l| l == 2),
            "the least error: the body {got:?}"
        );
        assert!(relabel_by_blend(&traj, &motions, &ring, &mut labels, 2));
        let got: Vec<i32> = web.iter().map(|&v| labels[v]).collect();
        assert!(got.iter().all(|&l| l == 0), "{got:?}");
        // The web moved from the body to leg A: their motions are fitted again, leg B's is
        // reused, and all three are what a fit from nothing gives.
        let cached = robust_motions(&traj, &labels, &share, 3, 2, &mut cache);
        let fresh = robust_motions(&traj, &labels, &share, 3, 2, &mut MotionCache::default());
        assert_eq!(cached, fresh);
        assert_ne!(cached[0], motions[0]);
        assert_eq!(cached[1], motions[1]);
    }

    #[test]
    fn the_weighted_median_splits_the_weight_in_half() {
        assert_eq!(weighted_median(&[5.0, 1.0, 3.0], &[1.0, 1.0, 1.0]), 3.0);
        // One heavy value holds more than half of the weight.
        assert_eq!(weighted_median(&[5.0, 1.0, 3.0], &[0.1, 0.1, 5.0]), 3.0);
        assert_eq!(weighted_median(&[5.0, 1.0, 3.0], &[4.0, 0.5, 0.5]), 5.0);
    }
}
