//! The fixed budget of frames the rigidity measure sees, chosen so that the choice does not
//! depend on how the frames arrive: in one run, in farm chunks, through a pipe.
//!
//! Every frame gets a key from its frame number counted from the source's first frame (which
//! counts as frame 1, so a shot numbered from 1001 samples as the same shot numbered from 1):
//! the bit-reversed integer count (sub-frame time codes at 1/1024 of a frame). The sample is the
//! [`FRAME_BUDGET`] frames with the smallest keys. For integer frames 0..N that is every 2^k-th
//! frame (the largest k that leaves at least the budget), topped up with the odd multiples of
//! 2^(k−1) in van der Corput order: spread evenly over the animation. The smallest-B-keys set of
//! a union is the smallest-B-keys set of the parts' samples, so chunks' samples merge exactly
//! (every chunk of one cache has the same first frame), and memory is B frames whatever the
//! frame count.

/// Frames the rigidity measure keeps: B × vertices × 12 bytes of memory (30 MB for 80,000
/// vertices), and the merge's cost is linear in it.
pub const FRAME_BUDGET: usize = 32;

/// The frame number counted as frame 1 for sampling: the first frame of the source (the whole
/// cache, not the frames selected), so that every chunk of it keys its frames alike.
pub fn origin_of(source_frames: &[f64]) -> f64 {
    source_frames.first().copied().unwrap_or(1.0)
}

/// The sampling key of a frame number, counted from `origin` (as frame 1); ties (frames closer
/// than 1/1024) fall back to the number.
pub fn sample_key(frame: f64, origin: f64) -> (u64, u64) {
    (
        (ticks(frame - origin + 1.0) as u64).reverse_bits(),
        frame.to_bits(),
    )
}

/// Ticks per frame of the sampling key: frames must be at least one tick apart
/// ([`crate::source::frame_number_problem`]).
pub const TICKS_PER_FRAME: f64 = 1024.0;

/// A frame number in sampling ticks (1/1024 of a frame).
pub fn ticks(frame: f64) -> i64 {
    (frame * TICKS_PER_FRAME).round() as i64
}

/// Which of `frames` (frame numbers, any order; the source's first frame is `origin`) are in
/// the sample of at most `budget`.
pub fn chosen(frames: &[f64], budget: usize, origin: f64) -> Vec<bool> {
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.sort_by_key(|&i| sample_key(frames[i], origin));
    let mut keep = vec![false; frames.len()];
    for &i in order.iter().take(budget) {
        keep[i] = true;
    }
    keep
}

/// Sampled frames: numbers ascending, positions (xyz f32 per vertex) alongside.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameSample {
    pub numbers: Vec<f64>,
    pub positions: Vec<Vec<f32>>,
}

impl FrameSample {
    /// The union of samples (of one source, whose first frame is `origin`) cut back to `budget`
    /// frames by key; a frame number that appears in several (overlapping chunks) is kept once.
    /// Ascending by frame number.
    pub fn merge(parts: Vec<FrameSample>, budget: usize, origin: f64) -> FrameSample {
        let mut all: Vec<(f64, Vec<f32>)> = parts
            .into_iter()
            .flat_map(|s| s.numbers.into_iter().zip(s.positions))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        all.dedup_by(|a, b| a.0.to_bits() == b.0.to_bits());
        let numbers: Vec<f64> = all.iter().map(|f| f.0).collect();
        let keep = chosen(&numbers, budget, origin);
        let mut out = FrameSample::default();
        for ((n, p), k) in all.into_iter().zip(keep) {
            if k {
                out.numbers.push(n);
                out.positions.push(p);
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.numbers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.numbers.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_frames_are_sampled_at_a_power_of_two_stride() {
        let frames: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        // With origin 1 the numbers count as themselves.
        let keep = chosen(&frames, 32, 1.0);
        let picked: Vec<usize> = (0..1000).filter(|&i| keep[i]).collect();
        assert_eq!(picked.len(), 32);
        // 1000 frames hold 16 multiples of 64; the other 16 are odd multiples of 32.
        assert!(picked.iter().all(|i| i % 32 == 0));
        assert_eq!(picked.iter().filter(|&&i| i % 64 == 0).count(), 16);
        assert_eq!(chosen(&frames[..10], 32, 1.0), vec![true; 10]);
    }

    #[test]
    fn chunks_merge_to_the_whole_sample() {
        let frames: Vec<f64> = (1..=777).map(|i| i as f64).collect();
        let sample_of = |fs: &[f64]| {
            let keep = chosen(fs, 32, 1.0);
            let mut s = FrameSample::default();
            for (&f, k) in fs.iter().zip(keep) {
                if k {
                    s.numbers.push(f);
                    s.positions.push(vec![f as f32]);
                }
            }
            s
        };
        let whole = sample_of(&frames);
        // Uneven, overlapping chunks, in shuffled order.
        let parts = vec![
            sample_of(&frames[300..777]),
            sample_of(&frames[0..120]),
            sample_of(&frames[100..310]),
        ];
        assert_eq!(FrameSample::merge(parts, 32, 1.0), whole);
        assert_eq!(whole.len(), 32);
    }

    #[test]
    fn a_shot_numbered_from_1001_samples_the_frames_it_would_from_1() {
        let from_one: Vec<f64> = (1..=100).map(f64::from).collect();
        let from_1001: Vec<f64> = from_one.iter().map(|f| f + 1000.0).collect();
        let one = chosen(&from_one, 32, origin_of(&from_one));
        assert_eq!(chosen(&from_1001, 32, origin_of(&from_1001)), one);
        // Keyed on the bare numbers, 1001.. would sample other frames.
        assert_ne!(chosen(&from_1001, 32, 1.0), one);
        // Sub-frames keep their place too.
        let halves: Vec<f64> = (0..80).map(|i| 101.0 + 0.5 * i as f64).collect();
        let shifted: Vec<f64> = halves.iter().map(|f| f - 100.0).collect();
        assert_eq!(
            chosen(&halves, 32, origin_of(&halves)),
            chosen(&shifted, 32, origin_of(&shifted))
        );
    }
}
