//! Per-vertex labels from per-face labels.

/// Each vertex takes the label of the segment holding most of its incident faces (ties go to
/// the lower label); a vertex on no face gets −1.
pub fn vertex_labels(
    face_starts: &[u32],
    face_vertices: &[u32],
    vertex_count: usize,
    face_labels: &[u32],
) -> Vec<i32> {
    // Vertex → incident faces, by counting sort.
    let mut start = vec![0u32; vertex_count + 1];
    for &v in face_vertices {
        start[v as usize + 1] += 1;
    }
    for i in 0..vertex_count {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut incident = vec![0u32; face_vertices.len()];
    for f in 0..face_starts.len() - 1 {
        for &v in &face_vertices[face_starts[f] as usize..face_starts[f + 1] as usize] {
            incident[fill[v as usize] as usize] = face_labels[f];
            fill[v as usize] += 1;
        }
    }
    let mut out = Vec::with_capacity(vertex_count);
    for v in 0..vertex_count {
        let labels = &mut incident[start[v] as usize..start[v + 1] as usize];
        // Most vertices lie inside one segment: no sort needed.
        if let Some(&first) = labels.first() {
            if labels.iter().all(|&l| l == first) {
                out.push(first as i32);
                continue;
            }
        }
        labels.sort_unstable();
        let (mut best, mut best_run, mut run) = (-1i32, 0usize, 0usize);
        for i in 0..labels.len() {
            run = if i > 0 && labels[i] == labels[i - 1] {
                run + 1
            } else {
                1
            };
            // Strictly longer runs win; sorted ascending, so ties keep the lower label.
            if run > best_run {
                best_run = run;
                best = labels[i] as i32;
            }
        }
        out.push(best);
    }
    out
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
}
