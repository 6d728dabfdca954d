//! The automatic segment count: where along the merge order the costs say "these were parts".
//!
//! Ward merge costs against the count they reach follow a smooth power law (skinning blends make
//! non-rigidity appear at every scale), and merges joining parts that move differently stand
//! out. The rule ("last doubling"): scanning merges from fine to coarse, stop before the first
//! one that costs more than the mean merge and more than twice every merge before it. Costs
//! are dimensionless (area share × diagonal²), so the rule does not see the resolution. Rules
//! that lost (power-law trend excess, largest log gap, t1-like ln 4 × mean, BIC) are in the
//! docs/quality.md.

use crate::method::rigid_merge::Join;

/// Costs below this per sampled frame are float rounding (f32 positions: ~1e-7 of the
/// diagonal, squared, is 1e-14 per unit of area share), not motion.
pub const NOISE_PER_FRAME: f64 = 1e-11;

/// How many of `joins` to apply (their costs over `frames` sampled frames), the cost threshold
/// (the costliest merge applied) and the rule's name.
pub fn automatic_count(joins: &[Join], frames: usize) -> (usize, f64, &'static str) {
    let noise = NOISE_PER_FRAME * frames.max(1) as f64;
    let mean = joins.iter().map(|j| j.cost).sum::<f64>() / joins.len().max(1) as f64;
    let floor = mean.max(noise);
    let mut running = 0.0f64;
    for (i, j) in joins.iter().enumerate() {
        if j.cost > floor && j.cost > 2.0 * running {
            return (i, running, "last doubling of merge costs");
        }
        running = running.max(j.cost);
    }
    (joins.len(), running, "last doubling of merge costs")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joins(costs: &[f64]) -> Vec<Join> {
        costs
            .iter()
            .map(|&cost| Join {
                arc: 0,
                cost,
                weights: [0.5, 0.5],
                residual: cost,
            })
            .collect()
    }

    #[test]
    fn stops_before_the_first_merge_that_doubles_the_costs_so_far() {
        // Fine merges creep up; the fourth jumps; the last two are larger still.
        let (stop, threshold, _) =
            automatic_count(&joins(&[1e-6, 2e-6, 3e-6, 9e-3, 1.2e-2, 1.5e-2]), 4);
        assert_eq!((stop, threshold), (3, 3e-6));
        // Merges inside rigid parts (float noise) never count as a jump.
        let (stop, _, _) = automatic_count(&joins(&[0.0, 1e-13, 4e-13]), 4);
        assert_eq!(stop, 3);
    }
}
