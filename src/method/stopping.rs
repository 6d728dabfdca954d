//! The automatic segment count: where along the merge order the costs say "these were parts".

use crate::method::rigid_merge::Join;

/// How many of `joins` to apply, the cost threshold, and the rule's name.
pub fn automatic_count(joins: &[Join]) -> (usize, f64, &'static str) {
    // Placeholder (prototype): the finest merge whose cost doubles every earlier one's, among
    // merges above the mean cost.
    if joins.is_empty() {
        return (0, 0.0, "no merges");
    }
    let mean = joins.iter().map(|j| j.cost).sum::<f64>() / joins.len() as f64;
    let mut running = 0.0f64;
    let mut stop = joins.len();
    for (i, j) in joins.iter().enumerate() {
        if j.cost > mean && j.cost > 2.0 * running {
            stop = i;
            break;
        }
        running = running.max(j.cost);
    }
    (stop, running, "last doubling")
}
