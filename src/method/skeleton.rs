//! The segments as a joint tree: root = the largest segment; the rest hang off the maximum
//! spanning tree of the segment adjacency weighted by shared border length (rest pose), grown
//! from the root, so each segment's parent is a neighbour it shares a long border with (where
//! the adjacency is itself a tree, the tree is that adjacency).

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

/// Where each segment's joint sits in the rest pose: the middle of the border it shares with
/// its parent (the mean of those edges' midpoints, weighted by length: a knee between thigh
/// and shin); the root, and a segment sharing no edge with its parent, at the mean of its faces'
/// corners. A rigger's bones then start at the joints instead of all at the origin.
pub fn joint_pivots(mesh: &Mesh, face_labels: &[u32], parents: &[i32]) -> Vec<glam::DVec3> {
    let n = parents.len();
    let at = |v: u32| rest_point(mesh, v);
    let (mut corner_sum, mut corners) = (vec![glam::DVec3::ZERO; n], vec![0usize; n]);
    for (f, &label) in face_labels.iter().enumerate().take(mesh.face_count()) {
        if (label as usize) < n {
            for &v in mesh.face(f) {
                corner_sum[label as usize] += at(v);
                corners[label as usize] += 1;
            }
        }
    }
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
    (0..n)
        .map(|s| {
            if border_length[s] > 0.0 {
                border_sum[s] / border_length[s]
            } else if corners[s] > 0 {
                corner_sum[s] / corners[s] as f64
            } else {
                glam::DVec3::ZERO
            }
        })
        .collect()
}

/// The joint tree: `(parent, order)` with `parent[s]` = the parent segment (−1 for the root) and
/// `order` every segment once, parents before children (the order USD joints need). Segments
/// not connected to the root's part hang off the root directly.
pub fn joint_tree(face_counts: &[usize], borders: &[((u32, u32), f64)]) -> (Vec<i32>, Vec<u32>) {
    let n = face_counts.len();
    let mut parent = vec![-1i32; n];
    let mut order = Vec::with_capacity(n);
    if n == 0 {
        return (parent, order);
    }
    let mut neighbours: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    for &((a, b), len) in borders {
        if (a as usize) < n && (b as usize) < n {
            neighbours[a as usize].push((b, len));
            neighbours[b as usize].push((a, len));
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
        for &(t, len) in &neighbours[s] {
            if !joined[t as usize] {
                heap.push(Candidate {
                    length: len,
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

/// A border from the tree to a segment outside it; the longest first, ties to lower labels.
#[derive(Debug, PartialEq)]
struct Candidate {
    length: f64,
    child: u32,
    parent: u32,
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        self.length
            .total_cmp(&o.length)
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
        let borders = vec![((0, 1), 1.0), ((0, 2), 3.0), ((1, 2), 5.0)];
        let (parent, order) = joint_tree(&[10, 4, 6, 2], &borders);
        assert_eq!(parent, vec![-1, 2, 0, 0]);
        assert_eq!(order, vec![0, 2, 1, 3]);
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
        let pivots = joint_pivots(&mesh, &[0, 0, 1, 1], &[-1, 0]);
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
