//! The segments as a joint tree: root = the largest segment; the rest hang off the maximum
//! spanning tree of the segment adjacency weighted by shared border length (rest pose), grown
//! from the root, so each segment's parent is a neighbour it shares a long border with (where
//! the adjacency is itself a tree, the tree is that adjacency). Segments on pieces that share no
//! edge (a robot's rigid meshes, eyes) hang off the segment whose motion keeps a joint with
//! theirs best ([`joint_between`]; the candidates: [`crate::method::joint_links`]).

use crate::mesh::Mesh;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Every face edge as (lower vertex, higher vertex, the face's label), sorted: the faces
/// around one edge are neighbours.
fn labelled_edges(mesh: &Mesh, face_labels: &[u32]) -> Vec<(u32, u32, u32)> {
    let mut edges: Vec<(u32, u32, u32)> = Vec::with_capacity(mesh.face_vertices.len());
    for (f, &label) in face_labels.iter().enumerate().take(mesh.face_count()) {
        let face = mesh.face(f);
        for (i, &a) in face.iter().enumerate() {
            let b = face[(i + 1) % face.len()];
            edges.push((a.min(b), a.max(b), label));
        }
    }
    edges.sort_unstable();
    edges
}

/// Vertex `v`'s rest position.
fn rest_point(mesh: &Mesh, v: u32) -> glam::DVec3 {
    let i = 3 * v as usize;
    glam::DVec3::new(
        mesh.positions[i] as f64,
        mesh.positions[i + 1] as f64,
        mesh.positions[i + 2] as f64,
    )
}

/// Per pair of segments (a < b), the summed rest length of the edges between their faces, sorted.
pub fn border_lengths(mesh: &Mesh, face_labels: &[u32]) -> Vec<((u32, u32), f64)> {
    let edges = labelled_edges(mesh, face_labels);
    let at = |v: u32| rest_point(mesh, v);
    let mut pairs: Vec<((u32, u32), f64)> = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        let length = (at(edges[i].0) - at(edges[i].1)).length();
        // A non-manifold edge joins every pair of labels around it.
        for x in i..j {
            for y in x + 1..j {
                let (a, b) = (edges[x].2, edges[y].2);
                if a != b {
                    pairs.push(((a.min(b), a.max(b)), length));
                }
            }
        }
        i = j;
    }
    pairs.sort_by_key(|x| x.0);
    let mut merged: Vec<((u32, u32), f64)> = Vec::new();
    for (key, len) in pairs {
        match merged.last_mut() {
            Some((k, total)) if *k == key => *total += len,
            _ => merged.push((key, len)),
        }
    }
    merged
}

/// Contacts between segments that share no edge: per pair (a < b), sorted, the number of
/// `bridges` (face pairs of separate pieces lying near each other) between their faces and the
/// sum of the bridges' midpoints (each halfway between the two faces' centroids).
pub fn bridge_contacts(
    mesh: &Mesh,
    face_labels: &[u32],
    bridges: &[[u32; 2]],
) -> Vec<((u32, u32), usize, glam::DVec3)> {
    let centroid = |f: u32| {
        let face = mesh.face(f as usize);
        face.iter()
            .map(|&v| rest_point(mesh, v))
            .sum::<glam::DVec3>()
            / face.len().max(1) as f64
    };
    let mut pairs: Vec<((u32, u32), glam::DVec3)> = bridges
        .iter()
        .filter_map(|&[f, g]| {
            let (a, b) = (*face_labels.get(f as usize)?, *face_labels.get(g as usize)?);
            (a != b).then(|| ((a.min(b), a.max(b)), (centroid(f) + centroid(g)) / 2.0))
        })
        .collect();
    pairs.sort_by_key(|x| x.0);
    let mut merged: Vec<((u32, u32), usize, glam::DVec3)> = Vec::new();
    for (key, middle) in pairs {
        match merged.last_mut() {
            Some((k, count, sum)) if *k == key => {
                *count += 1;
                *sum += middle;
            }
            _ => merged.push((key, 1, middle)),
        }
    }
    merged
}

/// Frames [`joint_between`] fits at most.
pub const JOINT_FRAMES: usize = 256;

/// The point two segments' motions keep together best, and how well: `x` minimising
/// Σ_f |M_a,f x − M_b,f x|² over the frames (at most [`JOINT_FRAMES`] of them, evenly
/// spaced; `transforms`: per frame, `n` row-major 4 × 4 matrices taking the rest pose to the
/// frame), held towards `near` along any direction the motions leave free (a hinge's axis;
/// parts that hardly turn against each other), and the RMS of that distance over the frames. A ball joint keeps it near 0; two parts with no joint
/// between them (an upper arm and the head beside it) drift apart wherever the point is put.
/// Also how far they turn against each other (RMS angle over the frames, radians).
pub fn joint_between(
    transforms: &[f32],
    n: usize,
    (a, b): (u32, u32),
    near: glam::DVec3,
) -> (glam::DVec3, f64, f64) {
    use glam::{DMat3, DVec3};
    let parts = |m: &[f32]| {
        let at = |r: usize, c: usize| m[4 * r + c] as f64;
        let rotation = DMat3::from_cols(
            DVec3::new(at(0, 0), at(1, 0), at(2, 0)),
            DVec3::new(at(0, 1), at(1, 1), at(2, 1)),
            DVec3::new(at(0, 2), at(1, 2), at(2, 2)),
        );
        (rotation, DVec3::new(at(0, 3), at(1, 3), at(2, 3)))
    };
    // Evenly spaced frames, at most JOINT_FRAMES: every pair of pieces is fitted (up to 128
    // segments), and a 10,000-frame cache would make that the slowest step.
    let all = transforms.len() / (16 * n.max(1));
    let step = all.div_ceil(JOINT_FRAMES).max(1);
    let frames: Vec<(DMat3, DVec3)> = transforms
        .chunks_exact(16 * n.max(1))
        .step_by(step)
        .filter_map(|frame| {
            let ma = frame.get(16 * a as usize..16 * a as usize + 16)?;
            let mb = frame.get(16 * b as usize..16 * b as usize + 16)?;
            let ((ra, ta), (rb, tb)) = (parts(ma), parts(mb));
            Some((ra - rb, ta - tb))
        })
        .collect();
    if frames.is_empty() {
        return (near, 0.0, 0.0);
    }
    let (mut normal, mut rhs) = (DMat3::ZERO, DVec3::ZERO);
    for (d, t) in &frames {
        normal += d.transpose() * *d;
        rhs -= d.transpose() * *t;
    }
    // A prior on where the joint is, a thousandth of the motions' own weight: it fixes the
    // directions they leave free and, where two parts turn too little against each other to
    // place a joint, keeps it between them (so the drift of an unlikely pair, a thumb against
    // the upper arm, is not hidden by a joint put at the elbow). It moves a real joint by about
    // 1e-3 of its distance from `near`.
    let trace = normal.x_axis.x + normal.y_axis.y + normal.z_axis.z;
    let hold = 1e-3 * trace / 3.0;
    let x = if hold > 0.0 && hold.is_finite() {
        let held = normal + DMat3::from_diagonal(DVec3::splat(hold));
        let det = held.determinant();
        if det.is_finite() && det.abs() > 0.0 {
            held.inverse() * (rhs + hold * near)
        } else {
            near
        }
    } else {
        near
    };
    let sum: f64 = frames
        .iter()
        .map(|(d, t)| (*d * x + *t).length_squared())
        .sum();
    let count = frames.len() as f64;
    // |R_a − R_b|_F = 2√2 sin(θ/2) ≈ √2 θ for a relative turn by θ.
    let turn = (trace.max(0.0) / (2.0 * count)).sqrt();
    (x, (sum / count).sqrt(), turn)
}

/// Where each segment's joint sits in the rest pose: the middle of the border it shares with
/// its parent (the mean of those edges' midpoints, weighted by length: a knee between thigh
/// and shin); a segment sharing no edge with its parent, the point their motions keep together
/// (`joints`, per pair a < b, sorted: [`joint_between`]); the root, and a segment with
/// neither, at the mean of its faces' corners. A rigger's bones then start at the joints
/// instead of all at the origin.
pub fn joint_pivots(
    mesh: &Mesh,
    face_labels: &[u32],
    parents: &[i32],
    joints: &[((u32, u32), glam::DVec3)],
) -> Vec<glam::DVec3> {
    let n = parents.len();
    let at = |v: u32| rest_point(mesh, v);
    let centres = segment_centres(mesh, face_labels, n);
    let edges = labelled_edges(mesh, face_labels);
    let (mut border_sum, mut border_length) = (vec![glam::DVec3::ZERO; n], vec![0.0f64; n]);
    for same in edges.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
        let (a, b) = (same[0].0, same[0].1);
        let length = (at(a) - at(b)).length();
        let middle = (at(a) + at(b)) / 2.0;
        for x in same {
            for y in same {
                let (child, parent) = (x.2 as usize, y.2 as i32);
                if child < n && x.2 != y.2 && parents[child] == parent {
                    border_sum[child] += middle * length;
                    border_length[child] += length;
                }
            }
        }
    }
    let contact_with_parent = |s: usize| {
        let p = u32::try_from(parents[s]).ok()?;
        let key = ((s as u32).min(p), (s as u32).max(p));
        let i = joints.binary_search_by_key(&key, |j| j.0).ok()?;
        Some(joints[i].1)
    };
    (0..n)
        .map(|s| {
            if border_length[s] > 0.0 {
                border_sum[s] / border_length[s]
            } else if let Some(middle) = contact_with_parent(s) {
                middle
            } else {
                centres[s]
            }
        })
        .collect()
}

/// How two segments may be joined in the joint tree, in order of preference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LinkKind {
    /// On separate pieces that hardly turn against each other (two feet planted side by side
    /// keep every point between them together): no joint is seen; nearest centres first.
    Still,
    /// On separate pieces: by how well a joint fits their motions, touching or not (a shin
    /// piece may touch the hips it does not hang from).
    Pieces,
    /// Sharing a border of edges.
    Border,
}

/// A possible joint between segments `pair` (a < b); within a kind the larger `weight` wins
/// (border length; minus the joint residual of [`joint_between`] across pieces).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    pub pair: (u32, u32),
    pub kind: LinkKind,
    pub weight: f64,
}

/// Each of the `n` segments' mean face corner in the rest pose (the origin for an empty one).
pub fn segment_centres(mesh: &Mesh, face_labels: &[u32], n: usize) -> Vec<glam::DVec3> {
    let (mut sum, mut count) = (vec![glam::DVec3::ZERO; n], vec![0usize; n]);
    for (f, &label) in face_labels.iter().enumerate().take(mesh.face_count()) {
        if let Some(total) = sum.get_mut(label as usize) {
            for &v in mesh.face(f) {
                *total += rest_point(mesh, v);
                count[label as usize] += 1;
            }
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(&s, &c)| if c > 0 { s / c as f64 } else { s })
        .collect()
}

/// The joint tree: `(parent, order)` with `parent[s]` = the parent segment (−1 for the root) and
/// `order` every segment once, parents before children (the order USD joints need). Grown from
/// the largest segment by the best link from the tree to a segment outside it: shared borders
/// first (longest), then links across pieces (the joint their motions keep best); segments no
/// link reaches hang off the root directly.
pub fn joint_tree(face_counts: &[usize], links: &[Link]) -> (Vec<i32>, Vec<u32>) {
    let n = face_counts.len();
    let mut parent = vec![-1i32; n];
    let mut order = Vec::with_capacity(n);
    if n == 0 {
        return (parent, order);
    }
    let mut neighbours: Vec<Vec<(u32, LinkKind, f64)>> = vec![Vec::new(); n];
    for link in links {
        let (a, b) = link.pair;
        if (a as usize) < n && (b as usize) < n && a != b {
            neighbours[a as usize].push((b, link.kind, link.weight));
            neighbours[b as usize].push((a, link.kind, link.weight));
        }
    }
    // Largest by faces; ties to the lower label.
    let root = (0..n).fold(0, |best, s| {
        if face_counts[s] > face_counts[best] {
            s
        } else {
            best
        }
    });
    let mut joined = vec![false; n];
    let mut heap = BinaryHeap::new();
    let mut visit = |s: usize, heap: &mut BinaryHeap<Candidate>, joined: &mut Vec<bool>| {
        joined[s] = true;
        order.push(s as u32);
        for &(t, kind, weight) in &neighbours[s] {
            if !joined[t as usize] {
                heap.push(Candidate {
                    kind,
                    weight,
                    child: t,
                    parent: s as u32,
                });
            }
        }
    };
    visit(root, &mut heap, &mut joined);
    loop {
        while let Some(c) = heap.pop() {
            if !joined[c.child as usize] {
                parent[c.child as usize] = c.parent as i32;
                visit(c.child as usize, &mut heap, &mut joined);
            }
        }
        // Another connected part: its largest segment hangs off the root.
        let rest = (0..n)
            .filter(|&s| !joined[s])
            .fold(None, |best: Option<usize>, s| match best {
                Some(b) if face_counts[b] >= face_counts[s] => Some(b),
                _ => Some(s),
            });
        match rest {
            Some(s) => {
                parent[s] = root as i32;
                visit(s, &mut heap, &mut joined);
            }
            None => break,
        }
    }
    (parent, order)
}

/// A link from the tree to a segment outside it: by kind, then weight, ties to lower labels.
#[derive(Debug, PartialEq)]
struct Candidate {
    kind: LinkKind,
    weight: f64,
    child: u32,
    parent: u32,
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        self.kind
            .cmp(&o.kind)
            .then(self.weight.total_cmp(&o.weight))
            .then(o.child.cmp(&self.child))
            .then(o.parent.cmp(&self.parent))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit squares side by side, as two triangles each (labelled left 0, right 1 below).
    fn two_squares() -> Mesh {
        let positions = vec![
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 2.0, 1.0,
            0.0,
        ];
        let polys = vec![vec![0, 1, 4], vec![0, 4, 3], vec![1, 2, 5], vec![1, 5, 4]];
        Mesh::from_polygons(positions, &polys).unwrap()
    }

    #[test]
    fn longest_borders_make_the_tree_from_the_largest_segment() {
        // 0 is largest; 1 touches 0 (border 1) and 2 (border 5); 2 touches 0 (border 3);
        // 3 touches nothing.
        let border = |a, b, weight| Link {
            pair: (a, b),
            kind: LinkKind::Border,
            weight,
        };
        let borders = vec![border(0, 1, 1.0), border(0, 2, 3.0), border(1, 2, 5.0)];
        let (parent, order) = joint_tree(&[10, 4, 6, 2], &borders);
        assert_eq!(parent, vec![-1, 2, 0, 0]);
        assert_eq!(order, vec![0, 2, 1, 3]);
        // 3 is a separate piece: it hangs off the segment whose joint with it fits best, once
        // no border is left.
        let mut links = borders.clone();
        for (pair, weight) in [((1, 3), -0.2), ((2, 3), -0.1), ((0, 3), -0.3)] {
            let kind = LinkKind::Pieces;
            links.push(Link { pair, kind, weight });
        }
        let (parent, order) = joint_tree(&[10, 4, 6, 2], &links);
        assert_eq!(parent, vec![-1, 2, 0, 2]);
        assert_eq!(order, vec![0, 2, 1, 3]);
        // A border wins over any link across pieces.
        links.push(Link {
            pair: (0, 1),
            kind: LinkKind::Pieces,
            weight: 50.0,
        });
        let (parent, _) = joint_tree(&[10, 4, 6, 2], &links);
        assert_eq!(parent[1], 2);
    }

    #[test]
    fn the_joint_between_two_parts_is_the_point_their_motions_keep_together() {
        // b turns about (1, 2, 0) against a still a: the joint is that point, residual 0; a
        // hinge about z leaves z free, held at `near`'s.
        let pivot = glam::DVec3::new(1.0, 2.0, 0.0);
        let mut transforms = Vec::new();
        for k in 0..6 {
            let turn = glam::DMat4::from_translation(pivot)
                * glam::DMat4::from_rotation_z(0.2 * k as f64)
                * glam::DMat4::from_translation(-pivot);
            for m in [glam::DMat4::IDENTITY, turn] {
                transforms.extend(m.transpose().to_cols_array().map(|x| x as f32));
            }
        }
        let near = glam::DVec3::new(1.5, 1.5, 0.25);
        let (x, rms, turn) = joint_between(&transforms, 2, (0, 1), near);
        assert!(turn > 0.3 && turn < 0.7, "{turn}");
        assert!(x.truncate().distance(pivot.truncate()) < 1e-3, "{x}");
        assert!((x.z - 0.25).abs() < 1e-4 && rms < 1e-3, "{x} {rms}");
        // Two parts that only slide apart have no joint: the residual is their drift.
        let mut sliding = Vec::new();
        for k in 0..4 {
            let m = glam::DMat4::from_translation(glam::DVec3::new(0.1 * k as f64, 0.0, 0.0));
            for m in [glam::DMat4::IDENTITY, m] {
                sliding.extend(m.transpose().to_cols_array().map(|x| x as f32));
            }
        }
        let (x, rms, turn) = joint_between(&sliding, 2, (0, 1), near);
        assert_eq!(turn, 0.0);
        assert!(
            x == near && (rms - (0.14f64 / 4.0).sqrt()).abs() < 1e-6,
            "{x} {rms}"
        );
    }

    #[test]
    fn bridges_between_segments_count_as_their_contacts() {
        // Faces 0, 1 (segment 0) and 2, 3 (segment 1); bridges 1–2 twice over and 0–3 link the
        // two, 0–1 lies inside segment 0 and is no contact.
        let mesh = two_squares();
        let labels = [0, 0, 1, 1];
        let contacts = bridge_contacts(&mesh, &labels, &[[1, 2], [0, 3], [0, 1]]);
        assert_eq!(contacts.len(), 1);
        let (pair, count, sum) = contacts[0];
        let centroid = |f: usize| {
            let face = mesh.face(f);
            face.iter()
                .map(|&v| rest_point(&mesh, v))
                .sum::<glam::DVec3>()
                / face.len() as f64
        };
        assert_eq!((pair, count), ((0, 1), 2));
        let want = (centroid(1) + centroid(2)) / 2.0 + (centroid(0) + centroid(3)) / 2.0;
        assert!(sum.distance(want) < 1e-12, "{sum} {want}");
    }

    #[test]
    fn borders_sum_rest_edge_lengths() {
        let mesh = two_squares();
        let b = border_lengths(&mesh, &[0, 0, 1, 1]);
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].0, (0, 1));
        assert!((b[0].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_joint_sits_in_the_middle_of_the_border_with_its_parent() {
        // The right square hangs off the left across the edge x = 1.
        let mesh = two_squares();
        let pivots = joint_pivots(&mesh, &[0, 0, 1, 1], &[-1, 0], &[]);
        assert!(pivots[1].distance(glam::DVec3::new(1.0, 0.5, 0.0)) < 1e-12);
        // The root sits at the mean of its faces' corners.
        let mean = (glam::DVec3::new(0.0, 0.0, 0.0) * 2.0
            + glam::DVec3::new(1.0, 0.0, 0.0)
            + glam::DVec3::new(1.0, 1.0, 0.0) * 2.0
            + glam::DVec3::new(0.0, 1.0, 0.0))
            / 6.0;
        assert!(pivots[0].distance(mean) < 1e-12, "{}", pivots[0]);
    }
}
