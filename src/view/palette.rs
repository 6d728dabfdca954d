//! Segment colours: a palette of well-separated hues, assigned by greedy graph colouring of the
//! segment adjacency so that neighbouring parts always differ clearly (while the palette lasts).
//! The viewer's JavaScript runs the same algorithm, so the page and the PNG agree.

/// sRGB colours, hues far apart, none close to the white background or the dark caption text
/// (after Trubetskoy's "20 simple, distinct colours", lightest and darkest dropped).
pub const PALETTE: [[u8; 3]; 14] = [
    [0xe6, 0x19, 0x4b], // red
    [0x3c, 0xb4, 0x4b], // green
    [0x43, 0x63, 0xd8], // blue
    [0xff, 0xe1, 0x19], // yellow
    [0xf5, 0x82, 0x31], // orange
    [0x91, 0x1e, 0xb4], // purple
    [0x42, 0xd4, 0xf4], // cyan
    [0xf0, 0x32, 0xe6], // magenta
    [0xbf, 0xef, 0x45], // lime
    [0x46, 0x99, 0x90], // teal
    [0xfa, 0xbe, 0xd4], // pink
    [0x9a, 0x63, 0x24], // brown
    [0xdc, 0xbe, 0xff], // lavender
    [0x80, 0x00, 0x00], // maroon
];

/// Unordered pairs of different labels that share an edge somewhere, sorted and without repeats.
pub fn adjacent_pairs(face_pairs: impl Iterator<Item = [u32; 2]>, labels: &[u32]) -> Vec<[u32; 2]> {
    let mut pairs: Vec<u64> = face_pairs
        .filter_map(|[f, g]| {
            let (a, b) = (labels[f as usize], labels[g as usize]);
            (a != b).then(|| ((a.min(b) as u64) << 32) | a.max(b) as u64)
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
        .into_iter()
        .map(|k| [(k >> 32) as u32, k as u32])
        .collect()
}

/// A palette index for each of `sizes.len()` segments. Segments are coloured largest first (ties
/// by label); each takes, of the palette entries fewest of its coloured neighbours have (none,
/// while the palette lasts), the one fewest segments have so far, lowest on ties. So up to 14
/// segments all differ, and beyond that neighbours still do.
pub fn colour_segments(sizes: &[u32], pairs: &[[u32; 2]]) -> Vec<u8> {
    let n = sizes.len();
    // Neighbour lists in CSR form.
    let mut start = vec![0usize; n + 1];
    for &[a, b] in pairs {
        start[a as usize + 1] += 1;
        start[b as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut nbr = vec![0u32; start[n]];
    for &[a, b] in pairs {
        nbr[fill[a as usize]] = b;
        fill[a as usize] += 1;
        nbr[fill[b as usize]] = a;
        fill[b as usize] += 1;
    }
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by_key(|&s| (std::cmp::Reverse(sizes[s as usize]), s));
    const NONE: u8 = u8::MAX;
    let mut colour = vec![NONE; n];
    let mut overall = [0u32; PALETTE.len()];
    for s in order {
        let mut used = [0u32; PALETTE.len()];
        for &t in &nbr[start[s as usize]..start[s as usize + 1]] {
            if let Some(u) = used.get_mut(colour[t as usize] as usize) {
                *u += 1;
            }
        }
        let best = (0..PALETTE.len())
            .min_by_key(|&c| (used[c], overall[c], c))
            .unwrap_or(0);
        colour[s as usize] = best as u8;
        overall[best] += 1;
    }
    colour
}

/// `base` lit at `intensity` / 255, rounded: the only colours a segment's faces take in a preview.
pub fn shade(base: [u8; 3], intensity: u8) -> [u8; 3] {
    base.map(|c| ((c as u32 * intensity as u32 + 127) / 255) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_get_different_colours_and_big_segments_come_first() {
        // A wheel: hub 0 (largest) touching a ring of 1..=6, ring neighbours touching each other.
        let mut pairs = vec![];
        for i in 1..=6u32 {
            pairs.push([0, i]);
            pairs.push([i.min(i % 6 + 1), i.max(i % 6 + 1)]);
        }
        let sizes = [50, 5, 5, 5, 5, 5, 5];
        let c = colour_segments(&sizes, &pairs);
        assert_eq!(c[0], 0);
        // Fewer segments than colours: all different.
        let mut distinct = c.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), 7);
        for &[a, b] in &pairs {
            assert_ne!(c[a as usize], c[b as usize], "{a} {b}");
        }
        assert_eq!(c, colour_segments(&sizes, &pairs));
    }

    #[test]
    fn pairs_are_unique_and_skip_same_label_faces() {
        let labels = [0, 0, 1, 2];
        let p = adjacent_pairs(
            [[0, 1], [1, 2], [2, 1], [3, 0], [0, 2]].into_iter(),
            &labels,
        );
        assert_eq!(p, vec![[0, 1], [0, 2]]);
    }

    #[test]
    fn palette_shades_never_collide() {
        let mut seen = std::collections::HashMap::new();
        for (i, &c) in PALETTE.iter().enumerate() {
            for k in super::super::raster::MIN_INTENSITY..=255 {
                if let Some(j) = seen.insert(shade(c, k), i) {
                    assert_eq!(j, i, "palette {i} and {j} share shade {:?}", shade(c, k));
                }
            }
        }
    }
}
