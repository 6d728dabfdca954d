//! Which cache frames a set of partials covers: runs read, gaps between them, overlaps.
//!
//! Each partial knows the cache frames just before and after what it read, so a gap is found
//! in the cache's own numbering (whatever its step or offset) without reopening the cache.

use crate::io::partial::Partial;

/// An inclusive run of frame numbers.
pub type Span = (f64, f64);

#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    /// Runs of cache frames read, ascending, with no cache frame missing inside a run.
    pub covered: Vec<Span>,
    /// Cache frames no partial read: from the first missing frame to the last one.
    pub gaps: Vec<Span>,
    /// Runs of frames read by more than one partial.
    pub overlaps: Vec<Span>,
    /// Every frame read, once, ascending.
    pub frames: Vec<f64>,
}

/// The coverage of `parts`; with `expected`, frames of that range that no partial read count
/// as gaps too.
pub fn coverage(parts: &[&Partial], expected: Option<Span>) -> Coverage {
    let mut runs: Vec<(f64, f64, f64, f64)> = parts
        .iter()
        .map(|p| (p.first_frame(), p.last_frame(), p.before, p.after))
        .collect();
    runs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let (mut covered, mut gaps) = (Vec::new(), Vec::new());
    let mut iter = runs.into_iter();
    if let Some(mut cur) = iter.next() {
        if let Some((a, _)) = expected {
            if cur.2 >= a {
                gaps.push((a, cur.2));
            }
        }
        for next in iter {
            // `cur.3` is the cache frame right after the run: starting at or before it leaves no hole.
            if next.0 <= cur.3 {
                if next.1 > cur.1 {
                    (cur.1, cur.3) = (next.1, next.3);
                }
            } else {
                gaps.push((cur.3, next.2));
                covered.push((cur.0, cur.1));
                cur = next;
            }
        }
        covered.push((cur.0, cur.1));
        if let Some((_, b)) = expected {
            if cur.3 <= b {
                gaps.push((cur.3, b));
            }
        }
    } else if let Some(range) = expected {
        gaps.push(range);
    }

    let mut all: Vec<f64> = parts
        .iter()
        .flat_map(|p| p.frames.iter().copied())
        .collect();
    all.sort_by(f64::total_cmp);
    let (mut frames, mut repeated) = (Vec::with_capacity(all.len()), Vec::new());
    for (i, &f) in all.iter().enumerate() {
        if i > 0 && all[i - 1] == f {
            if repeated.last() != Some(&(frames.len() - 1)) {
                repeated.push(frames.len() - 1);
            }
        } else {
            frames.push(f);
        }
    }
    let mut overlaps: Vec<Span> = Vec::new();
    let mut last_index = usize::MAX;
    for i in repeated {
        match overlaps.last_mut() {
            Some(span) if last_index.wrapping_add(1) == i => span.1 = frames[i],
            _ => overlaps.push((frames[i], frames[i])),
        }
        last_index = i;
    }
    Coverage {
        covered,
        gaps,
        overlaps,
        frames,
    }
}

/// "1-50, 61-100" (a single frame as "7").
pub fn format_spans(spans: &[Span]) -> String {
    let one = |&(a, b): &Span| {
        if a == b {
            format!("{a}")
        } else {
            format!("{a}-{b}")
        }
    };
    spans.iter().map(one).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A partial over cache frames 1..=100 (step 1) reading `a..=b`.
    fn part(a: i32, b: i32) -> Partial {
        Partial {
            topology_hash: 0,
            vertex_count: 0,
            face_count: 0,
            arc_count: 0,
            range: (f64::from(a), f64::from(b)),
            frames: (a..=b).map(f64::from).collect(),
            before: if a > 1 {
                f64::from(a - 1)
            } else {
                f64::NEG_INFINITY
            },
            after: if b < 100 {
                f64::from(b + 1)
            } else {
                f64::INFINITY
            },
            sample_origin: 1.0,
            source_size: 0,
            source_format: String::new(),
            source_name: String::new(),
            min: vec![],
            max: vec![],
            degenerate: vec![],
            apart: vec![],
            sample: Default::default(),
        }
    }

    #[test]
    fn contiguous_chunks_in_any_order_leave_no_gap() {
        let (a, b, c) = (part(51, 100), part(1, 25), part(26, 50));
        let cov = coverage(&[&a, &b, &c], Some((1.0, 100.0)));
        assert_eq!(cov.covered, vec![(1.0, 100.0)]);
        assert!(cov.gaps.is_empty() && cov.overlaps.is_empty());
        assert_eq!(cov.frames.len(), 100);
    }

    #[test]
    fn gaps_are_listed_by_range_including_the_ends() {
        let (a, b, c) = (part(11, 20), part(31, 40), part(41, 90));
        let cov = coverage(&[&c, &a, &b], Some((1.0, 100.0)));
        assert_eq!(cov.gaps, vec![(1.0, 10.0), (21.0, 30.0), (91.0, 100.0)]);
        assert_eq!(format_spans(&cov.gaps), "1-10, 21-30, 91-100");
        assert_eq!(cov.covered, vec![(11.0, 20.0), (31.0, 90.0)]);
        let cov = coverage(&[&a, &b], None);
        assert_eq!(
            cov.gaps,
            vec![(21.0, 30.0)],
            "without a range only inner gaps count"
        );
    }

    #[test]
    fn overlaps_and_repeats_are_found() {
        let (a, b, c, d) = (part(1, 50), part(41, 60), part(61, 61), part(61, 100));
        let cov = coverage(&[&a, &b, &c, &d, &a], Some((1.0, 100.0)));
        assert!(cov.gaps.is_empty());
        assert_eq!(cov.overlaps, vec![(1.0, 50.0), (61.0, 61.0)]);
        assert_eq!(cov.frames.len(), 100);
        assert_eq!(coverage(&[], Some((1.0, 5.0))).gaps, vec![(1.0, 5.0)]);
    }
}
