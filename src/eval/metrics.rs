//! Comparing a predicted partition with a ground-truth one, element by element, each element
//! weighted (by face area, or 1 per vertex). Everything is computed from the weighted
//! contingency table n_ij = weight of elements in truth segment i and predicted segment j, with
//! row sums n_i, column sums n_j and total W. Definitions follow Chen, Golovinskiy and
//! Funkhouser, "A Benchmark for 3D Mesh Segmentation" (SIGGRAPH 2009); README "Measuring
//! quality" spells them out.

/// Mean, min and max of a per-segment share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    fn of(values: &[f64]) -> Spread {
        if values.is_empty() {
            return Spread {
                mean: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in values {
            min = min.min(v);
            max = max.max(v);
        }
        Spread {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min,
            max,
        }
    }
}

/// One truth segment: its label, weight, the predicted segment overlapping it most and the
/// share of the truth segment that segment covers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSegment {
    pub label: i64,
    pub weight: f64,
    pub best_predicted: i64,
    pub covered: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Elements compared (truth and prediction both ≥ 0).
    pub elements: usize,
    /// Elements left out: truth −1 (unlabelled), prediction −1 (e.g. a vertex on no face).
    pub unlabelled: usize,
    pub unassigned: usize,
    pub total_weight: f64,
    pub truth_segments: usize,
    pub predicted_segments: usize,
    /// Per truth segment, the share covered by its best predicted segment (the method's measure).
    pub coverage: Spread,
    /// Per predicted segment, the share inside its best truth segment (the reverse).
    pub purity: Spread,
    pub truth_detail: Vec<TruthSegment>,
    /// Share of element pairs on which both partitions agree (same/different segment); 1 = same.
    pub rand_index: f64,
    /// The Rand index corrected for chance: 1 = same partition, ≈ 0 for a trivial answer.
    pub adjusted_rand_index: f64,
    /// Directional Hamming distances over W: truth segments' parts outside their best predicted
    /// segment (missing), and predicted segments' parts outside their best truth segment
    /// (false alarm); the distance is their mean.
    pub missing_rate: f64,
    pub false_alarm_rate: f64,
    pub hamming_distance: f64,
    /// Global and local consistency error (Martin et al. 2001 as the benchmark uses them).
    pub gce: f64,
    pub lce: f64,
}

/// Compares `predicted` with `truth` (same length as `weight`; −1 = no label).
pub fn compare(truth: &[i64], predicted: &[i64], weight: &[f64]) -> Comparison {
    let (mut unlabelled, mut unassigned) = (0, 0);
    let mut cells: Vec<(i64, i64, f64)> = Vec::with_capacity(truth.len());
    for ((&t, &p), &w) in truth.iter().zip(predicted).zip(weight) {
        if t < 0 {
            unlabelled += 1;
        } else if p < 0 {
            unassigned += 1;
        } else {
            cells.push((t, p, w));
        }
    }
    let elements = cells.len();
    let self_pairs: f64 = cells.iter().map(|c| c.2 * c.2).sum();
    // Sort by (truth, predicted) and sum runs: the non-empty cells of the contingency table.
    cells.sort_unstable_by_key(|c| (c.0, c.1));
    let mut table: Vec<(i64, i64, f64)> = Vec::new();
    // Per cell, Σ w² too: the weight of an element's pair with itself, left out of pair counts.
    let mut cell_self: Vec<f64> = Vec::new();
    for (t, p, w) in cells {
        match table.last_mut() {
            Some(last) if last.0 == t && last.1 == p => {
                last.2 += w;
                if let Some(s) = cell_self.last_mut() {
                    *s += w * w;
                }
            }
            _ => {
                table.push((t, p, w));
                cell_self.push(w * w);
            }
        }
    }
    let truth_ids = dense(table.iter().map(|c| c.0));
    let pred_ids = dense(table.iter().map(|c| c.1));
    let (nt, np) = (truth_ids.len(), pred_ids.len());
    let cell_ids: Vec<(usize, usize, f64)> = table
        .iter()
        .map(|&(t, p, w)| {
            (
                truth_ids.binary_search(&t).unwrap_or(0),
                pred_ids.binary_search(&p).unwrap_or(0),
                w,
            )
        })
        .collect();
    let (mut row, mut col) = (vec![0.0f64; nt], vec![0.0f64; np]);
    let (mut row_self, mut col_self) = (vec![0.0f64; nt], vec![0.0f64; np]);
    let (mut row_best, mut col_best) = (vec![(0.0f64, 0usize); nt], vec![(0.0f64, 0usize); np]);
    for (&(i, j, w), &ss) in cell_ids.iter().zip(&cell_self) {
        row[i] += w;
        col[j] += w;
        row_self[i] += ss;
        col_self[j] += ss;
        // Ties go to the lower label: cells come sorted, and only a larger overlap replaces.
        if w > row_best[i].0 {
            row_best[i] = (w, j);
        }
        if w > col_best[j].0 {
            col_best[j] = (w, i);
        }
    }
    let total: f64 = row.iter().sum();
    let share = |best: f64, of: f64| if of > 0.0 { best / of } else { 1.0 };
    let coverage: Vec<f64> = (0..nt).map(|i| share(row_best[i].0, row[i])).collect();
    let purity: Vec<f64> = (0..np).map(|j| share(col_best[j].0, col[j])).collect();
    let truth_detail = (0..nt)
        .map(|i| TruthSegment {
            label: truth_ids[i],
            weight: row[i],
            best_predicted: pred_ids[row_best[i].1],
            covered: coverage[i],
        })
        .collect();

    let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
    let both: f64 = cell_ids.iter().map(|c| c.2 * c.2).sum();
    // Pairs of distinct elements, weighted w_a·w_b: they disagree when together on one side only.
    let pairs = total * total - self_pairs;
    let rand_index = if pairs > 0.0 {
        1.0 - (sq(&row) + sq(&col) - 2.0 * both) / pairs
    } else {
        1.0
    };
    // Adjusted Rand index (Hubert & Arabie 1985) over weighted pairs of distinct elements: 1 for
    // the same partition, about 0 for one unrelated to the truth (all in one, or all apart).
    let pairs_of = |sums: &[f64], selfs: &[f64]| -> f64 {
        sums.iter().zip(selfs).map(|(a, s)| (a * a - s) / 2.0).sum()
    };
    let index = pairs_of(
        &cell_ids.iter().map(|c| c.2).collect::<Vec<_>>(),
        &cell_self,
    );
    let (rows_pairs, cols_pairs) = (pairs_of(&row, &row_self), pairs_of(&col, &col_self));
    let expected = if pairs > 0.0 {
        rows_pairs * cols_pairs / (pairs / 2.0)
    } else {
        0.0
    };
    let max_index = (rows_pairs + cols_pairs) / 2.0;
    let adjusted_rand_index = if max_index - expected > 0.0 {
        (index - expected) / (max_index - expected)
    } else {
        1.0
    };
    let ratio = |x: f64| if total > 0.0 { x / total } else { 0.0 };
    let missing_rate = ratio(total - row_best.iter().map(|b| b.0).sum::<f64>());
    let false_alarm_rate = ratio(total - col_best.iter().map(|b| b.0).sum::<f64>());
    // Local refinement error of an element in cell (i, j): E(T→P) = (n_i − n_ij)/n_i,
    // E(P→T) = (n_j − n_ij)/n_j; every element of a cell has the same pair.
    let (mut truth_in_pred, mut pred_in_truth, mut local) = (0.0, 0.0, 0.0);
    for &(i, j, w) in &cell_ids {
        let a = if row[i] > 0.0 {
            (row[i] - w) / row[i]
        } else {
            0.0
        };
        let b = if col[j] > 0.0 {
            (col[j] - w) / col[j]
        } else {
            0.0
        };
        truth_in_pred += w * a;
        pred_in_truth += w * b;
        local += w * a.min(b);
    }
    Comparison {
        elements,
        unlabelled,
        unassigned,
        total_weight: total,
        truth_segments: nt,
        predicted_segments: np,
        coverage: Spread::of(&coverage),
        purity: Spread::of(&purity),
        truth_detail,
        rand_index,
        adjusted_rand_index,
        missing_rate,
        false_alarm_rate,
        hamming_distance: (missing_rate + false_alarm_rate) / 2.0,
        gce: ratio(truth_in_pred.min(pred_in_truth)),
        lce: ratio(local),
    }
}

/// The distinct values, ascending.
fn dense(values: impl Iterator<Item = i64>) -> Vec<i64> {
    let mut v: Vec<i64> = values.collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn identical_partitions_score_perfectly_whatever_the_names() {
        let truth = [0, 0, 1, 1, 1, 2, -1, 2];
        let renamed = [7, 7, 3, 3, 3, 9, 5, 9];
        let w = [1.0, 2.0, 0.5, 0.5, 3.0, 1.0, 4.0, 2.0];
        let c = compare(&truth, &renamed, &w);
        assert_eq!(
            (
                c.elements,
                c.unlabelled,
                c.truth_segments,
                c.predicted_segments
            ),
            (7, 1, 3, 3)
        );
        assert!(close(c.total_weight, 10.0));
        assert_eq!(
            c.coverage,
            Spread {
                mean: 1.0,
                min: 1.0,
                max: 1.0
            }
        );
        assert_eq!(
            c.purity,
            Spread {
                mean: 1.0,
                min: 1.0,
                max: 1.0
            }
        );
        assert!(close(c.rand_index, 1.0) && close(c.adjusted_rand_index, 1.0));
        assert_eq!(
            (
                c.missing_rate,
                c.false_alarm_rate,
                c.hamming_distance,
                c.gce,
                c.lce
            ),
            (0.0, 0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(c.truth_detail[1].best_predicted, 3);
    }

    #[test]
    fn six_unit_elements_by_hand() {
        // Predicted {0,1} {2,3} {4,5}; truth {0} {1} {2} {3,4,5}.
        let c = compare(&[0, 1, 3, 2, 2, 2], &[0, 0, 1, 1, 2, 2], &[1.0; 6]);
        // Truth {3,4,5} loses element 3 to predicted {2,3}: missing 1/6.
        assert!(close(c.missing_rate, 1.0 / 6.0));
        // Predicted {0,1} and {2,3} each hold one element outside their best truth segment.
        assert!(close(c.false_alarm_rate, 2.0 / 6.0));
        assert!(close(c.hamming_distance, 0.25));
        // Σn_i² = 12, Σn_j² = 12, Σn_ij² = 8: disagreeing pairs (12 + 12 − 16)/30.
        assert!(close(c.rand_index, 1.0 - 8.0 / 30.0));
        // ARI: Σ C(n_ij, 2) = 1, Σ C(a_i, 2) = 3, Σ C(b_j, 2) = 3, C(6, 2) = 15: expected 3·3/15,
        // so (1 − 0.6) / (3 − 0.6) = 1/6.
        assert!(close(c.adjusted_rand_index, 1.0 / 6.0));
        // Σ E(P→T) = 4 × 1/2 = 2; Σ E(T→P) = 2/3 + 1/3 + 1/3 = 4/3; GCE = (4/3)/6.
        assert!(close(c.gce, 2.0 / 9.0));
        // Only element 3 has both errors non-zero: min(1/2, 2/3) = 1/2.
        assert!(close(c.lce, 1.0 / 12.0));
        // Coverage: 1, 1, 1, 2/3; purity 1/2, 1/2, 1.
        assert!(
            close(c.coverage.mean, (3.0 + 2.0 / 3.0) / 4.0) && close(c.coverage.min, 2.0 / 3.0)
        );
        assert!(close(c.purity.mean, 2.0 / 3.0) && close(c.purity.max, 1.0));
    }

    #[test]
    fn weights_count_like_copies_of_an_element() {
        // Element 2 weighing 2 is the same as two unit elements with its labels.
        let weighted = compare(&[0, 0, 1], &[0, 1, 1], &[1.0, 1.0, 2.0]);
        let copies = compare(&[0, 0, 1, 1], &[0, 1, 1, 1], &[1.0; 4]);
        assert!(close(weighted.missing_rate, copies.missing_rate));
        assert!(close(weighted.gce, copies.gce) && close(weighted.lce, copies.lce));
        assert!(close(weighted.coverage.mean, copies.coverage.mean));
        // The Rand index sees the same disagreeing pairs but lacks the copies' own pair (which
        // always agrees): 10 ordered pairs of distinct elements instead of 12.
        assert!(close(
            1.0 - weighted.rand_index,
            (1.0 - copies.rand_index) * 12.0 / 10.0
        ));
    }

    #[test]
    fn one_giant_segment_covers_everything_but_is_impure() {
        let c = compare(&[0, 0, 1, 1], &[5, 5, 5, 5], &[1.0; 4]);
        assert_eq!(c.coverage.min, 1.0);
        assert!(close(c.purity.mean, 0.5));
        assert!(close(c.missing_rate, 0.0) && close(c.false_alarm_rate, 0.5));
        // Pairs: 6, of which the 4 across truth segments disagree.
        assert!(close(c.rand_index, 2.0 / 6.0));
        // Chance-corrected, one segment for everything and one per element both score 0.
        assert!(close(c.adjusted_rand_index, 0.0));
        let apart = compare(&[0, 0, 1, 1], &[0, 1, 2, 3], &[1.0; 4]);
        assert!(close(apart.adjusted_rand_index, 0.0));
        // Refinement: truth refines the prediction, so GCE is 0 but the Hamming distance is not.
        assert!(close(c.gce, 0.0) && close(c.lce, 0.0));
    }
}
