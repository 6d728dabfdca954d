//! The rigid method's face labels from its vertex labels. The hierarchy cuts faces along piece
//! borders; the fitted vertex labels then move those borders to where the skin follows one bone
//! more (on a game mesh a blend covers whole faces; on the generated hands the palm's cut held
//! the finger bases). Written faces follow their corners, so that a face-based consumer (shading
//! masks, USD face subsets, the previews) gets the parts the vertex labels score.

use crate::method::tree::TreeArc;

/// Face labels that follow `vertex_labels` (−1: on no face), and the vertex labels renumbered
/// with them. Each face takes the label most of its corners hold (a tie keeps `cut`, the
/// hierarchy's label of the face, when it is among the tied, else the lowest); a vertex label
/// that wins no face takes the face where it holds the most corners; then every label keeps its
/// largest face-connected part, and its other parts join the neighbour they share most links
/// with. Faces are linked by their shared `edges` ([`EdgeLinks`]) and by the `tree`'s arcs
/// between faces that share none (bridges between separate pieces). Both label sets are
/// numbered 0.. by lowest face, as the hierarchy numbers its segments.
pub fn faces_following_vertices(
    face_starts: &[u32],
    face_vertices: &[u32],
    edges: &EdgeLinks,
    tree: &[TreeArc],
    vertex_labels: &[i32],
    cut: &[u32],
) -> (Vec<u32>, Vec<i32>) {
    let mesh = Corners {
        starts: face_starts,
        vertices: face_vertices,
    };
    let mut label = votes(&mesh, vertex_labels, cut);
    give_every_label_a_face(&mut label, &mesh, vertex_labels);
    match with_bridges(&edges.0, tree) {
        Some(links) => join_stray_parts(&mut label, &links),
        None => join_stray_parts(&mut label, &edges.0),
    }
    renumber(&label, vertex_labels)
}

/// The faces every face shares an edge with, between vertex `groups` (welded copies: their
/// lowest member). Built apart from the labels, so `segment` can build it while it merges.
pub struct EdgeLinks(Links);

impl EdgeLinks {
    pub fn new(face_starts: &[u32], face_vertices: &[u32], groups: &[u32]) -> EdgeLinks {
        let mesh = Corners {
            starts: face_starts,
            vertices: face_vertices,
        };
        EdgeLinks(edge_links(&mesh, groups))
    }
}

/// The corners of every face.
struct Corners<'a> {
    starts: &'a [u32],
    vertices: &'a [u32],
}

impl Corners<'_> {
    fn of(&self, f: usize) -> &[u32] {
        &self.vertices[self.starts[f] as usize..self.starts[f + 1] as usize]
    }

    fn faces(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }
}

/// The labels `corners` hold (−1 left out) with how many hold each, ascending by label, in
/// `tally` (reused between faces, so a face costs no allocation and an n-gon k log k).
fn count_labels(corners: &[u32], vertex_labels: &[i32], tally: &mut Vec<(i32, usize)>) {
    tally.clear();
    tally.extend(
        corners
            .iter()
            .map(|&v| (vertex_labels[v as usize], 1))
            .filter(|&(l, _)| l >= 0),
    );
    tally.sort_unstable();
    tally.dedup_by(|later, first| {
        let same = later.0 == first.0;
        if same {
            first.1 += later.1;
        }
        same
    });
}

/// The label most of the corners hold (`tally`, [`count_labels`]); ties keep `own` when it is
/// among them, else the lowest. `own` when no corner is labelled.
fn vote(tally: &[(i32, usize)], own: u32) -> u32 {
    let most = tally.iter().map(|t| t.1).max().unwrap_or(0);
    let tied = || tally.iter().filter(|t| t.1 == most).map(|t| t.0 as u32);
    if most == 0 || tied().any(|l| l == own) {
        own
    } else {
        tied().min().unwrap_or(own)
    }
}

/// Each face's label by [`vote`].
fn votes(mesh: &Corners, vertex_labels: &[i32], cut: &[u32]) -> Vec<u32> {
    let mut tally = Vec::new();
    (0..mesh.faces())
        .map(|f| {
            count_labels(mesh.of(f), vertex_labels, &mut tally);
            vote(&tally, cut[f])
        })
        .collect()
}

/// One more than the highest label of the faces and the vertices (0 when none).
fn label_count(label: &[u32], vertex_labels: &[i32]) -> usize {
    vertex_labels
        .iter()
        .map(|&l| (l + 1).max(0) as usize)
        .chain(label.iter().map(|&l| l as usize + 1))
        .max()
        .unwrap_or(0)
}

/// A vertex label that won no face takes the face where it holds the most corners (the lowest
/// such face), when that face's label keeps another face.
fn give_every_label_a_face(label: &mut [u32], mesh: &Corners, vertex_labels: &[i32]) {
    let count = label_count(label, vertex_labels);
    let mut size = vec![0usize; count];
    for &l in label.iter() {
        size[l as usize] += 1;
    }
    // (corners held, face) of the best face so far for every label without a face.
    let mut best: Vec<(usize, usize)> = vec![(0, 0); count];
    let mut tally = Vec::new();
    for f in 0..mesh.faces() {
        let corners = mesh.of(f);
        if corners
            .iter()
            .all(|&v| vertex_labels[v as usize] < 0 || size[vertex_labels[v as usize] as usize] > 0)
        {
            continue;
        }
        count_labels(corners, vertex_labels, &mut tally);
        for &(l, held) in &tally {
            if size[l as usize] == 0 && held > best[l as usize].0 {
                best[l as usize] = (held, f);
            }
        }
    }
    for (l, &(held, f)) in best.iter().enumerate() {
        if held > 0 && size[label[f] as usize] > 1 {
            size[label[f] as usize] -= 1;
            label[f] = l as u32;
            size[l] += 1;
        }
    }
}

/// Faces linked to every face, compressed.
struct Links {
    starts: Vec<u32>,
    faces: Vec<u32>,
}

impl Links {
    fn of(&self, f: usize) -> &[u32] {
        &self.faces[self.starts[f] as usize..self.starts[f + 1] as usize]
    }
}

/// `items` (key, value) grouped by key (0..keys), compressed: (starts, values).
fn by_key<T: Copy + Default>(keys: usize, items: &[(u32, T)]) -> (Vec<u32>, Vec<T>) {
    let mut starts = vec![0u32; keys + 1];
    for &(k, _) in items {
        starts[k as usize + 1] += 1;
    }
    for i in 0..keys {
        starts[i + 1] += starts[i];
    }
    let mut fill = starts.clone();
    let mut values = vec![T::default(); items.len()];
    for &(k, v) in items {
        values[fill[k as usize] as usize] = v;
        fill[k as usize] += 1;
    }
    (starts, values)
}

/// Every face's linked faces (ascending): faces sharing an edge between vertex groups (the
/// faces of one edge chained in face order, so a crowded edge costs its count, not its square).
fn edge_links(mesh: &Corners, groups: &[u32]) -> Links {
    let faces = mesh.faces();
    // Half-edges as (lower group, [upper group, face]).
    let mut half = Vec::with_capacity(mesh.vertices.len());
    for f in 0..faces {
        let c = mesh.of(f);
        for (i, &a) in c.iter().enumerate() {
            let (ga, gb) = (groups[a as usize], groups[c[(i + 1) % c.len()] as usize]);
            if ga != gb {
                half.push((ga.min(gb), [ga.max(gb), f as u32]));
            }
        }
    }
    let (starts, mut ends) = by_key(groups.len(), &half);
    drop(half);
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(3 * faces);
    for w in starts.windows(2) {
        let edges = &mut ends[w[0] as usize..w[1] as usize];
        edges.sort_unstable();
        for k in 1..edges.len() {
            let ([hi, f], [prev_hi, g]) = (edges[k], edges[k - 1]);
            if hi == prev_hi && f != g {
                pairs.push((f, g));
                pairs.push((g, f));
            }
        }
    }
    compressed(faces, &pairs)
}

/// `edges` with the tree's arcs between faces that share no edge, when there are such arcs.
fn with_bridges(edges: &Links, tree: &[TreeArc]) -> Option<Links> {
    let faces = edges.starts.len() - 1;
    let mut pairs = Vec::new();
    for a in tree {
        let [f, g] = a.faces;
        if f != g
            && (f as usize) < faces
            && (g as usize) < faces
            && !edges.of(f as usize).contains(&g)
        {
            pairs.push((f, g));
            pairs.push((g, f));
        }
    }
    if pairs.is_empty() {
        return None;
    }
    for f in 0..faces {
        pairs.extend(edges.of(f).iter().map(|&g| (f as u32, g)));
    }
    Some(compressed(faces, &pairs))
}

/// The (face, linked face) `pairs` as every face's linked faces, ascending and distinct.
fn compressed(faces: usize, pairs: &[(u32, u32)]) -> Links {
    let (starts, linked) = by_key(faces, pairs);
    let mut links = Links {
        starts: Vec::with_capacity(faces + 1),
        faces: Vec::with_capacity(linked.len()),
    };
    links.starts.push(0);
    for w in starts.windows(2) {
        let from = links.faces.len();
        links
            .faces
            .extend_from_slice(&linked[w[0] as usize..w[1] as usize]);
        links.faces[from..].sort_unstable();
        let mut kept = from;
        for k in from..links.faces.len() {
            if k == from || links.faces[k] != links.faces[kept - 1] {
                links.faces[kept] = links.faces[k];
                kept += 1;
            }
        }
        links.faces.truncate(kept);
        links.starts.push(kept as u32);
    }
    links
}

/// Makes every label one linked part where it can: its largest part stays (ties: the part
/// with the lowest face), and each other part takes the label it shares most links with (ties:
/// the lowest). A part joins a part it touches, so the parts only ever get fewer. A part with
/// no link to another label (a separate piece without bridges) stays. A round moves every
/// stray part at once, so a few rounds settle it; the cap only bounds contrived inputs.
fn join_stray_parts(label: &mut [u32], links: &Links) {
    for _ in 0..JOIN_ROUNDS {
        let parts = linked_parts(label, links);
        let mut largest: std::collections::HashMap<u32, usize> = Default::default();
        for (i, part) in parts.iter().enumerate() {
            let l = label[part[0] as usize];
            let keep = largest.entry(l).or_insert(i);
            if part.len() > parts[*keep].len() {
                *keep = i;
            }
        }
        let mut moved = false;
        let mut in_part = vec![false; label.len()];
        for (i, part) in parts.iter().enumerate() {
            let own = label[part[0] as usize];
            if largest[&own] == i {
                continue;
            }
            // A part an earlier move this round joined to its own label is stray no more.
            part.iter().for_each(|&f| in_part[f as usize] = true);
            let rejoined = part.iter().any(|&f| {
                links
                    .of(f as usize)
                    .iter()
                    .any(|&g| label[g as usize] == own && !in_part[g as usize])
            });
            part.iter().for_each(|&f| in_part[f as usize] = false);
            if rejoined {
                continue;
            }
            let mut shared: std::collections::BTreeMap<u32, usize> = Default::default();
            for &f in part {
                for &g in links.of(f as usize) {
                    let l = label[g as usize];
                    if l != own {
                        *shared.entry(l).or_insert(0) += 1;
                    }
                }
            }
            // The most shared links; the BTreeMap's order makes ties go to the lowest label.
            let target =
                shared
                    .iter()
                    .fold(None, |best: Option<(u32, usize)>, (&l, &n)| match best {
                        Some((_, m)) if m >= n => best,
                        _ => Some((l, n)),
                    });
            if let Some((l, _)) = target {
                for &f in part {
                    label[f as usize] = l;
                }
                moved = true;
            }
        }
        if !moved {
            return;
        }
    }
}

/// At most this many rounds of [`join_stray_parts`].
const JOIN_ROUNDS: usize = 64;

/// The linked parts of equal label, in order of lowest face, each its lowest face first (a part
/// starts at the lowest face not yet seen).
fn linked_parts(label: &[u32], links: &Links) -> Vec<Vec<u32>> {
    let mut seen = vec![false; label.len()];
    let mut parts = Vec::new();
    for start in 0..label.len() {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let mut part = vec![start as u32];
        let mut next = 0;
        while next < part.len() {
            let f = part[next] as usize;
            next += 1;
            for &g in links.of(f) {
                if !seen[g as usize] && label[g as usize] == label[f] {
                    seen[g as usize] = true;
                    part.push(g);
                }
            }
        }
        parts.push(part);
    }
    parts
}

/// Face labels numbered 0.. by lowest face, and the vertex labels mapped alike (a vertex label
/// left without a face numbered after every face's, by lowest vertex).
fn renumber(label: &[u32], vertex_labels: &[i32]) -> (Vec<u32>, Vec<i32>) {
    let count = label_count(label, vertex_labels);
    let mut new = vec![u32::MAX; count];
    let mut next = 0u32;
    for &l in label {
        if new[l as usize] == u32::MAX {
            new[l as usize] = next;
            next += 1;
        }
    }
    for &l in vertex_labels {
        if l >= 0 && new[l as usize] == u32::MAX {
            new[l as usize] = next;
            next += 1;
        }
    }
    let faces = label.iter().map(|&l| new[l as usize]).collect();
    let vertices = vertex_labels
        .iter()
        .map(|&l| if l < 0 { -1 } else { new[l as usize] as i32 })
        .collect();
    (faces, vertices)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strip of `n` quads: columns 0..=n of a top and a bottom vertex (2c, 2c + 1), quad q
    /// between columns q and q + 1.
    fn strip(n: u32) -> (Vec<u32>, Vec<u32>) {
        let starts = (0..=n).map(|q| 4 * q).collect();
        let vertices = (0..n)
            .flat_map(|q| [2 * q, 2 * q + 2, 2 * q + 3, 2 * q + 1])
            .collect();
        (starts, vertices)
    }

    /// Vertex labels from (top, bottom) per column.
    fn columns(labels: &[(i32, i32)]) -> Vec<i32> {
        labels.iter().flat_map(|&(t, b)| [t, b]).collect()
    }

    fn follow(n: u32, vertex: &[i32], cut: &[u32]) -> (Vec<u32>, Vec<i32>) {
        let (starts, vertices) = strip(n);
        let groups: Vec<u32> = (0..vertex.len() as u32).collect();
        let edges = EdgeLinks::new(&starts, &vertices, &groups);
        faces_following_vertices(&starts, &vertices, &edges, &[], vertex, cut)
    }

    #[test]
    fn a_face_takes_the_label_most_of_its_corners_hold() {
        // Column 3 is half 0, so the third quad has three corners of 0 against its cut's 1.
        let vertex = columns(&[(0, 0), (0, 0), (0, 0), (0, 1), (1, 1)]);
        let (faces, _) = follow(4, &vertex, &[0, 0, 1, 1]);
        assert_eq!(faces, [0, 0, 0, 1]);
    }

    #[test]
    fn an_ngon_takes_its_corners_majority() {
        // One face of 1,000 corners, 600 of label 1 (interleaved with 400 of label 0); its cut
        // says 0. Label 1 wins the face, so it is numbered 0; label 0 keeps no face (its one
        // face has no other to spare) and is numbered after.
        let vertex: Vec<i32> = (0..1000).map(|v| i32::from(v % 5 < 3)).collect();
        let vertices: Vec<u32> = (0..1000).collect();
        let edges = EdgeLinks::new(&[0, 1000], &vertices, &vertices);
        let (faces, numbered) =
            faces_following_vertices(&[0, 1000], &vertices, &edges, &[], &vertex, &[0]);
        assert_eq!(faces, [0]);
        assert_eq!((numbered[0], numbered[3]), (0, 1));
    }

    #[test]
    fn a_tie_keeps_the_cut() {
        let vertex = columns(&[(0, 0), (0, 0), (0, 0), (1, 1), (1, 1)]);
        assert_eq!(follow(4, &vertex, &[0, 0, 1, 1]).0, [0, 0, 1, 1]);
        assert_eq!(follow(4, &vertex, &[0, 0, 0, 1]).0, [0, 0, 0, 1]);
    }

    #[test]
    fn a_stray_part_joins_its_neighbour_and_every_label_stays_one_part() {
        // The votes give 0 0 1 0 1 1: label 1's single quad joins the zeros around it (and the
        // zeros' own stray quad is theirs again once it has).
        let vertex = columns(&[(0, 0), (0, 0), (1, 1), (1, 0), (0, 0), (1, 1), (1, 1)]);
        let cut = [0, 0, 0, 0, 1, 1];
        let (starts, vertices) = strip(6);
        let mesh = Corners {
            starts: &starts,
            vertices: &vertices,
        };
        assert_eq!(votes(&mesh, &vertex, &cut), [0, 0, 1, 0, 1, 1]);
        let groups: Vec<u32> = (0..vertex.len() as u32).collect();
        let edges = EdgeLinks::new(&starts, &vertices, &groups);
        let (faces, _) = faces_following_vertices(&starts, &vertices, &edges, &[], &vertex, &cut);
        assert_eq!(faces, [0, 0, 0, 0, 1, 1]);
    }

    #[test]
    fn a_vertex_label_without_a_face_takes_the_face_it_holds_most_of() {
        // Label 2 holds one corner of the last quad only; label 1 keeps its other quad.
        let vertex = columns(&[(0, 0), (0, 1), (1, 1), (2, 1)]);
        let (faces, vertices) = follow(3, &vertex, &[0, 1, 1]);
        assert_eq!(faces, [0, 1, 2]);
        assert_eq!(vertices, vertex);
    }

    #[test]
    fn labels_are_numbered_by_lowest_face_and_vertices_follow_the_numbers() {
        let vertex = columns(&[(1, 1), (1, 1), (0, 0), (0, 0)]);
        let (faces, vertices) = follow(3, &vertex, &[1, 1, 0]);
        assert_eq!(faces, [0, 0, 1]);
        assert_eq!(vertices, columns(&[(0, 0), (0, 0), (1, 1), (1, 1)]));
    }

    #[test]
    fn welded_copies_and_tree_arcs_link_faces() {
        // Two triangles along the edge 1-2, the second with its own copies (4, 5) of it.
        let starts = [0, 3, 6];
        let vertices = [0, 1, 2, 4, 3, 5];
        let mesh = Corners {
            starts: &starts,
            vertices: &vertices,
        };
        let apart: Vec<u32> = (0..6).collect();
        let lists = |l: Links| (0..2).map(|f| l.of(f).to_vec()).collect::<Vec<Vec<u32>>>();
        assert_eq!(
            lists(edge_links(&mesh, &apart)),
            [Vec::<u32>::new(), Vec::new()]
        );
        let welded = [0, 1, 2, 3, 1, 2];
        assert_eq!(lists(edge_links(&mesh, &welded)), [vec![1], vec![0]]);
        let bridge = TreeArc {
            arc: 0,
            faces: [0, 1],
            weight: 0.0,
        };
        let apart_links = edge_links(&mesh, &apart);
        assert!(
            with_bridges(&apart_links, &[bridge]).is_some_and(|l| lists(l) == [vec![1], vec![0]])
        );
        // A tree arc between faces that share an edge adds nothing.
        assert!(with_bridges(&edge_links(&mesh, &welded), &[bridge]).is_none());
    }
}
