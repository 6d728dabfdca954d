//! The links the joint tree may use (`rigidseg motion`): shared borders, and where they leave
//! segments apart (a robot's rigid meshes, eyes), pairs across pieces weighted by how well a
//! joint fits their motions ([`joint_between`]), with those joints.

use crate::mesh::Mesh;
use crate::method::bridges::bridge_arcs;
use crate::method::skeleton::{bridge_contacts, joint_between, segment_centres, Link, LinkKind};
use crate::method::topology::dual_graph;
use crate::method::unionfind::UnionFind;
use glam::DVec3;

/// Pieces turning less than this against each other (RMS over the frames, radians: 1°) show
/// no joint between them.
const STILL_TURN: f64 = std::f64::consts::PI / 180.0;

/// A pair of segments (a < b) and the rest-pose point their motions keep together.
pub type PairJoint = ((u32, u32), DVec3);

/// Segments on separate pieces are tried in every pair up to this many segments; above it,
/// only pieces that touch (the pairs grow as the square).
const APART_PAIRS_UP_TO: usize = 128;

/// The links the joint tree may use: shared borders, and where they leave segments apart,
/// pairs across pieces weighted by how well a joint fits their motions
/// ([`joint_between`]), with those joints (per pair, sorted).
pub fn joint_links(
    welded: &Mesh,
    face_labels: &[u32],
    n: usize,
    borders: &[((u32, u32), f64)],
    transforms: &[f32],
) -> (Vec<Link>, Vec<PairJoint>) {
    let mut links: Vec<Link> = borders
        .iter()
        .map(|&(pair, weight)| Link {
            pair,
            kind: LinkKind::Border,
            weight,
        })
        .collect();
    if borders_connect(n, borders) {
        return (links, Vec::new());
    }
    let centres = segment_centres(welded, face_labels, n);
    // (pair, where to hold the joint along directions the motions leave free)
    let mut pairs: Vec<((u32, u32), DVec3)> = Vec::new();
    if n <= APART_PAIRS_UP_TO {
        // Every pair, held at the middle of their centres: finding which pieces touch (the
        // bridges) costs far more than fitting them all (BrainStem's 403 pieces: 2 s to 0.1 s).
        let bordered: std::collections::HashSet<(u32, u32)> = borders.iter().map(|b| b.0).collect();
        for a in 0..n as u32 {
            for b in a + 1..n as u32 {
                if !bordered.contains(&(a, b)) {
                    let near = (centres[a as usize] + centres[b as usize]) / 2.0;
                    pairs.push(((a, b), near));
                }
            }
        }
    } else {
        // Only pieces that touch, held at the middle of their contacts.
        let bridges = bridge_arcs(welded, &dual_graph(welded));
        let contacts = bridge_contacts(welded, face_labels, &bridges);
        pairs.extend(
            contacts
                .iter()
                .map(|&(pair, count, sum)| (pair, sum / count as f64)),
        );
    }
    let mut joints = Vec::with_capacity(pairs.len());
    for ((a, b), near) in pairs {
        let (point, drift, turn) = joint_between(transforms, n, (a, b), near);
        let (kind, weight) = if turn >= STILL_TURN {
            (LinkKind::Pieces, -drift)
        } else {
            let apart = centres[a as usize].distance(centres[b as usize]);
            (LinkKind::Still, -apart)
        };
        links.push(Link {
            pair: (a, b),
            kind,
            weight,
        });
        joints.push(((a, b), point));
    }
    joints.sort_by_key(|j| j.0);
    (links, joints)
}

/// Whether the shared borders join all `n` segments into one (then no contact across pieces is
/// needed and the bridges are not looked for).
fn borders_connect(n: usize, borders: &[((u32, u32), f64)]) -> bool {
    let mut uf = UnionFind::new(n);
    for &((a, b), _) in borders {
        if (a as usize) < n && (b as usize) < n {
            uf.union(a, b);
        }
    }
    let labels = uf.labels();
    labels.iter().all(|&l| l == labels[0])
}
