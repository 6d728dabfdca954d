//! The levels finer than the base: which of the joins inside the base segments to undo first.
//! Relabel undoes joins from the last, so the order of the inside joins decides what a user gets
//! from `relabel --segments N` above the automatic count, and which splits the automatic count
//! itself keeps (the rigid ones).

use crate::mesh::Mesh;
use crate::method::ownership::owns_a_vertex;
use crate::method::piece_sums::{parallel_map, residual, PieceSums};
use crate::method::refine::frame_sums;
use crate::method::rigid_merge::{piece_key, Join, MemberKey};
use crate::method::stopping::NOISE_PER_FRAME;
use crate::method::unionfind::UnionFind;
use glam::DQuat;
use std::collections::{BinaryHeap, HashMap};

/// A base segment whose best split removes at least this share of its misfit is two rigid
/// bodies, not one part with a skin blend across it: it is split (see [`split_order`]).
pub const RIGID_SPLIT: f64 = 0.95;

/// The joins inside the base segments reordered for the levels finer than the base, which undo
/// them from the last: top down, splitting first every base segment whose split explains at
/// least [`RIGID_SPLIT`] of its misfit (the share ΔE / E(A ∪ B); those splits are rigid and
/// stay split at the automatic count), then, at each step, the segment whose split scores
/// highest on share × θ² × √ΔE, θ² being how far the two halves turn relative to each other
/// (the mean squared angle between their fitted rotations). The angle is what makes a joint a
/// joint at any size: a finger turns as far against the hand as a knee does against the thigh,
/// while neighbouring slices of a skin blend each turn a fraction of it. The share discounts
/// halves that are not rigid themselves (a sheared sliver's rotation means little), and √ΔE
/// how much surface the split actually moves. Merges below the noise floor explain nothing.
/// Returns the joins and how many of the leading splits are rigid.
pub fn split_order(
    joins: Vec<Join>,
    inside: usize,
    rows: &PieceSums,
    (arc_faces, of_face): (&[[u32; 2]], &[u32]),
    (mesh, vertex_groups): (&Mesh, Option<&[u32]>),
    threads: usize,
) -> (Vec<Join>, usize) {
    let mut joins = joins;
    let pieces = rows.count;
    let tree = (arc_faces, of_face);
    let (children, owns) = absorb_slivers(&mut joins[..inside], rows, tree, (mesh, vertex_groups));
    let noise = NOISE_PER_FRAME * rows.frames.max(1) as f64;
    let explained = |j: usize| -> f64 {
        let Join { cost, residual, .. } = joins[j];
        let [a, b] = children[j];
        if cost <= noise || residual <= 0.0 || !(owns[a] && owns[b]) {
            0.0
        } else {
            (cost / residual).min(1.0)
        }
    };
    let turns = node_turns(rows, &children, threads);
    let frames = rows.frames;
    let turn = |n: usize| &turns[n * frames..(n + 1) * frames];
    // The joins below a join (its children that are not pieces).
    let below = |j: usize| {
        children[j]
            .into_iter()
            .filter_map(|n| n.checked_sub(pieces))
    };
    let mut is_child = vec![false; inside];
    for j in 0..inside {
        below(j).for_each(|c| is_child[c] = true);
    }
    // Top down from the base segments; ties by the later join first. First the rigid splits,
    // then by the misfit a split removes, weighted by the share of the union's it removes.
    let finer = |j: usize| {
        let [a, b] = children[j];
        explained(j) * mean_squared_angle(turn(a), turn(b)) * joins[j].cost.max(0.0).sqrt()
    };
    let keyed = |j: usize, score: f64| (score.to_bits(), j);
    let mut frontier: BinaryHeap<(u64, usize)> = (0..inside)
        .filter(|&j| !is_child[j])
        .map(|j| keyed(j, explained(j)))
        .collect();
    let mut splits = Vec::with_capacity(inside);
    while let Some(&(score, j)) = frontier.peek() {
        if f64::from_bits(score) < RIGID_SPLIT {
            break;
        }
        frontier.pop();
        splits.push(j);
        frontier.extend(below(j).map(|c| keyed(c, explained(c))));
    }
    let rigid = splits.len();
    let mut frontier: BinaryHeap<(u64, usize)> = frontier
        .into_iter()
        .map(|(_, j)| keyed(j, finer(j)))
        .collect();
    while let Some((_, j)) = frontier.pop() {
        splits.push(j);
        frontier.extend(below(j).map(|c| keyed(c, finer(c))));
    }
    let mut out: Vec<Join> = splits.iter().rev().map(|&j| joins[j]).collect();
    out.extend_from_slice(&joins[inside..]);
    (out, rigid)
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
/// ([`owns_a_vertex`]), joins the other side as soon as it is whole, merging with whatever part
/// of that side its arc then touches: the same arcs, so the same segments at the base, but a
/// coarse mesh's stray triangles sit deep in the tree instead of in front of the joints (the
/// Fox's neck otherwise sheds a triangle per level). Costs, residuals and weights are
/// recomputed for the new order. Returns the join tree's children and which nodes own a vertex.
fn absorb_slivers(
    joins: &mut [Join],
    rows: &PieceSums,
    tree: (&[[u32; 2]], &[u32]),
    (mesh, vertex_groups): (&Mesh, Option<&[u32]>),
) -> (Vec<[usize; 2]>, Vec<bool>) {
    let pieces = rows.count;
    let children = join_children(joins, tree, pieces);
    let owns = owns_a_vertex(mesh, vertex_groups, tree, joins, &children);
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
        return (children, owns);
    }
    let before = joins.to_vec();
    let order: Vec<Join> = key.iter().map(|k| joins[k.1]).collect();
    joins.copy_from_slice(&order);
    recost(joins, &before, rows, tree);
    let children = join_children(joins, tree, pieces);
    let owns = owns_a_vertex(mesh, vertex_groups, tree, joins, &children);
    (children, owns)
}

/// Each join's ΔE, union residual and side weights in the new order `joins`, replayed from the
/// pieces' rows. A join that merges the same two sets as one of `before` (the old order) keeps
/// its numbers; only the joins the moves changed are fitted again.
fn recost(
    joins: &mut [Join],
    before: &[Join],
    rows: &PieceSums,
    (arc_faces, of_face): (&[[u32; 2]], &[u32]),
) {
    // The sets each join merges, by membership keys.
    let replay =
        |joins: &[Join], each: &mut dyn FnMut(usize, MemberKey, MemberKey, usize, usize)| {
            let mut uf = UnionFind::new(rows.count);
            let mut key: Vec<MemberKey> = (0..rows.count).map(piece_key).collect();
            for (j, join) in joins.iter().enumerate() {
                let [fa, fb] = arc_faces[join.arc as usize];
                let (ra, rb) = (
                    uf.find(of_face[fa as usize]) as usize,
                    uf.find(of_face[fb as usize]) as usize,
                );
                each(j, key[ra], key[rb], ra, rb);
                uf.union(ra as u32, rb as u32);
                let root = uf.find(ra as u32) as usize;
                key[root] = key[ra].wrapping_add(key[rb]);
            }
        };
    let pair = |a: MemberKey, b: MemberKey| (a.min(b), a.max(b));
    let mut known: HashMap<(MemberKey, MemberKey), usize> = HashMap::with_capacity(before.len());
    replay(before, &mut |j, ka, kb, _, _| {
        known.insert(pair(ka, kb), j);
    });
    let frames = rows.frames;
    let mut sums = rows.clone();
    // Per set root: its row in `sums`, and its residual once known.
    let mut row_of: Vec<usize> = (0..rows.count).collect();
    let mut energy: Vec<Option<f64>> = vec![None; rows.count];
    let mut merged: Vec<(usize, usize, Option<usize>)> = Vec::with_capacity(joins.len());
    replay(joins, &mut |_, ka, kb, ra, rb| {
        merged.push((ra, rb, known.get(&pair(ka, kb)).copied()));
    });
    let mut uf = UnionFind::new(rows.count);
    for (join, &(ra, rb, same)) in joins.iter_mut().zip(&merged) {
        let (ra, rb) = (uf.find(ra as u32) as usize, uf.find(rb as u32) as usize);
        let (a, b) = (row_of[ra], row_of[rb]);
        let (lo, hi) = (a.min(b), a.max(b));
        let mut own = |root: usize, row: usize, sums: &PieceSums| {
            *energy[root].get_or_insert_with(|| residual(sums.row(row), None, frames))
        };
        let union = match same {
            Some(i) => {
                let arc = join.arc;
                *join = before[i];
                join.arc = arc;
                join.residual
            }
            None => {
                let (ea, eb) = (own(ra, a, &sums), own(rb, b, &sums));
                join.weights = [sums.row(lo)[0], sums.row(hi)[0]];
                let union = residual(sums.row(lo), Some(sums.row(hi)), frames);
                join.cost = (union - ea - eb).max(0.0);
                join.residual = union;
                union
            }
        };
        sums.absorb(lo, hi);
        uf.union(ra as u32, rb as u32);
        let root = uf.find(ra as u32) as usize;
        row_of[root] = lo;
        energy[root] = Some(union);
    }
}

/// The fitted rotation of every node (pieces, then the inside joins' unions, whose moments are
/// their children's added) in every sampled frame, frames per node.
fn node_turns(rows: &PieceSums, children: &[[usize; 2]], threads: usize) -> Vec<DQuat> {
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
    let frames = rows.frames;
    let per_node = parallel_map(pieces + children.len(), threads, |i| {
        let row = match i.checked_sub(pieces) {
            None => rows.row(i),
            Some(k) => &unions[k * n..(k + 1) * n],
        };
        (0..frames)
            .map(|f| frame_sums(row, f).rotation())
            .collect::<Vec<_>>()
    });
    per_node.concat()
}

/// Mean over frames of the squared angle (radians) between two rotation sequences.
fn mean_squared_angle(a: &[DQuat], b: &[DQuat]) -> f64 {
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
    use crate::method::piece_sums::rows_from_sums;
    use crate::method::rigid::RigidSums;
    use glam::DVec3;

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
        let even = vec![join(1, 0.5, 1.0), join(0, 0.5, 1.0), join(2, 3.0, 6.0)];
        assert_eq!(order(even.clone(), &rows), (vec![0, 1, 2], 0));
        let swapped = turning_rows(&mesh, &[[0.0, 0.0], [0.0, 0.7], [0.0, 0.75], [0.0, 0.8]]);
        assert_eq!(order(even, &swapped), (vec![1, 0, 2], 0));
        // When the base segment itself is two rigid bodies, it stays split, and so does each
        // rigid pair below it; the blend does not.
        let joins = vec![join(1, 0.5, 0.52), join(0, 1.0, 10.0), join(2, 13.0, 13.52)];
        assert_eq!(order(joins, &rows), (vec![0, 1, 2], 2));
        // Merges below the noise floor never count as splits of their own.
        let joins = vec![
            join(1, 1e-14, 1.01e-14),
            join(0, 1.0, 10.0),
            join(2, 13.0, 13.52),
        ];
        assert_eq!(order(joins, &rows).1, 1);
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
        let mut joins = vec![join(0, 1.0, 1.0), join(1, 1.0, 1.0), join(2, 1.0, 1.0)];
        let children = join_children(&joins, tree, 4);
        let owns = owns_a_vertex(&mesh, None, tree, &joins, &children);
        assert_eq!(owns, vec![true, true, false, true, true, true, true]);
        // The sliver's join moves first, onto square 1.
        let rows = turning_rows(&mesh, &[[0.0, 0.0]; 4]);
        let (children, owns) = absorb_slivers(&mut joins, &rows, tree, (&mesh, None));
        assert_eq!(
            joins.iter().map(|j| j.arc).collect::<Vec<_>>(),
            vec![1, 0, 2]
        );
        assert_eq!(children[0], [1, 2]);
        // The two joins the move changed are fitted again (all rigid: 0); the last merges the
        // same two sets as before and keeps its numbers.
        let costs: Vec<f64> = joins.iter().map(|j| j.cost).collect();
        assert!(
            costs[0].abs() < 1e-12 && costs[1].abs() < 1e-12 && costs[2] == 1.0,
            "{costs:?}"
        );
        // Square 0 now splits from square 1 with the sliver: the split a level above it sees.
        assert_eq!(children[1], [0, 4]);
        assert!(owns[0] && owns[4]);
    }
}
