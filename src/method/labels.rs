//! Per-vertex labels from per-face labels, and the size of every label.

/// How many elements hold each label 0..=max (labels numbered from 0).
pub fn label_sizes(labels: &[u32]) -> Vec<u32> {
    let mut sizes = vec![0u32; labels.iter().max().map_or(0, |&m| m as usize + 1)];
    for &l in labels {
        sizes[l as usize] += 1;
    }
    sizes
}

/// Each vertex takes the label of the segment holding most of its incident faces (ties go to
/// the lower label); a vertex on no face gets −1.
pub fn vertex_labels(
    face_starts: &[u32],
    face_vertices: &[u32],
    vertex_count: usize,
    face_labels: &[u32],
) -> Vec<i32> {
    // Most vertices lie inside one segment: one pass finds them, and only the vertices on
    // segment borders need their incident labels gathered and counted.
    const NONE: u32 = u32::MAX;
    const MIXED: u32 = u32::MAX - 1;
    let mut only = vec![NONE; vertex_count];
    for (f, w) in face_starts.windows(2).enumerate() {
        let l = face_labels[f];
        for &v in &face_vertices[w[0] as usize..w[1] as usize] {
            let o = &mut only[v as usize];
            if *o == NONE {
                *o = l;
            } else if *o != l {
                *o = MIXED;
            }
        }
    }
    // (vertex, label) for every corner at a border vertex, sorted: runs of equal labels.
    let mut corners: Vec<(u32, u32)> = Vec::new();
    for (f, w) in face_starts.windows(2).enumerate() {
        for &v in &face_vertices[w[0] as usize..w[1] as usize] {
            if only[v as usize] == MIXED {
                corners.push((v, face_labels[f]));
            }
        }
    }
    corners.sort_unstable();
    let mut i = 0;
    while i < corners.len() {
        let v = corners[i].0;
        let (mut best, mut best_run, mut run) = (NONE, 0usize, 0usize);
        let mut k = i;
        while k < corners.len() && corners[k].0 == v {
            run = if k > i && corners[k].1 == corners[k - 1].1 {
                run + 1
            } else {
                1
            };
            // Strictly longer runs win; sorted ascending, so ties keep the lower label.
            if run > best_run {
                best_run = run;
                best = corners[k].1;
            }
            k += 1;
        }
        only[v as usize] = best;
        i = k;
    }
    only.into_iter()
        .map(|l| if l == NONE { -1 } else { l as i32 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn majority_with_ties_to_lower_label_and_isolated_vertices() {
        // Three triangles around vertex 0 labelled 2, 1, 2; vertex 4 on faces labelled 1 and 2 only once each.
        let starts = [0, 3, 6, 9];
        let verts = [0, 1, 2, 0, 2, 3, 0, 3, 4];
        let labels = vertex_labels(&starts, &verts, 6, &[2, 1, 2]);
        assert_eq!(labels[0], 2);
        assert_eq!(labels[2], 1); // faces 0 (2) and 1 (1): tie → 1
        assert_eq!(labels[4], 2);
        assert_eq!(labels[5], -1);
    }

    #[test]
    fn matches_counting_every_incident_face() {
        // A fan of 12 triangles around vertex 0 with mixed labels, and a quad strip.
        let mut polys: Vec<Vec<u32>> = (0..12).map(|i| vec![0, 1 + i, 1 + (i + 1) % 12]).collect();
        polys.extend((0..6).map(|i| vec![13 + i, 14 + i, 21 + i, 20 + i]));
        let (starts, verts) = crate::mesh::Mesh::from_polygons(vec![0.0; 3 * 28], &polys)
            .map(|m| (m.face_starts, m.face_vertices))
            .unwrap();
        let mut rng = crate::synth::Lcg(7);
        for _ in 0..50 {
            let labels: Vec<u32> = (0..polys.len())
                .map(|_| (rng.next() * 4.0) as u32)
                .collect();
            let got = vertex_labels(&starts, &verts, 28, &labels);
            for v in 0..28u32 {
                let mut count = [0usize; 4];
                for (f, p) in polys.iter().enumerate() {
                    count[labels[f] as usize] += p.iter().filter(|&&x| x == v).count();
                }
                let max = *count.iter().max().unwrap();
                let want = if max == 0 {
                    -1
                } else {
                    count.iter().position(|&c| c == max).unwrap() as i32
                };
                assert_eq!(got[v as usize], want, "vertex {v}");
            }
        }
    }
}
