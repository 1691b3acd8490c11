//! The IQM-vs-training-progress curve (the paper's Figure 4, right).
//!
//! As in the original `visualization/plot_utils.py`: every run is padded to its task's step
//! limit with its last value (`process_to_size`), and at evenly spaced fractions of that
//! limit the aggregate IQM over tasks of the per-task min–max normalised values is taken,
//! with a stratified-bootstrap percentile interval. Here a run's value at step `s` is its
//! last evaluation at or before `s` ([`value_at`]); a run with no evaluation yet at `s` is
//! left out of that point.

use rand::Rng;
use serde::Serialize;

use super::ReportError;
use super::stats::{ConfidenceInterval, aggregate_iqm, stratified_bootstrap_ci};

/// One task's runs of one method, with the task's step limit and normalisation bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressTask<'a> {
    /// The step that is 100 % of training on this task.
    pub limit: f64,
    /// Min–max normalisation bounds `(low, high)` of the task (`high == low` maps to `v − low`).
    pub bounds: (f64, f64),
    /// Each run's `(step, value)` evaluations, increasing in step.
    pub runs: Vec<&'a [(f64, f64)]>,
}

/// One point of the IQM-vs-training-progress curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProgressPoint {
    /// Fraction of each task's limit, in `(0, 1]`.
    pub fraction: f64,
    /// Aggregate IQM over tasks × runs of the normalised values.
    pub iqm: f64,
    /// Stratified-bootstrap percentile interval of the IQM; `None` if it could not be formed.
    pub ci: Option<ConfidenceInterval>,
    /// Runs that contributed (summed over tasks).
    pub runs: usize,
}

/// The fractions `k / n` for `k = 1 ..= n` (the paper uses `n = 20`).
pub fn progress_fractions(n: usize) -> Vec<f64> {
    (1..=n).map(|k| k as f64 / n as f64).collect()
}

/// The last value of `curve` at or before `step` (later steps are padded with the last
/// evaluation); `None` before its first evaluation.
pub fn value_at(curve: &[(f64, f64)], step: f64) -> Option<f64> {
    curve.iter().take_while(|p| p.0 <= step).last().map(|p| p.1)
}

fn normalise(v: f64, (low, high): (f64, f64)) -> f64 {
    let span = if high > low { high - low } else { 1.0 };
    (v - low) / span
}

/// The aggregate IQM at each fraction, over `tasks` (one method), with `reps` stratified
/// bootstrap resamples at `confidence`. A fraction at which some task has no run with an
/// evaluation yet is skipped.
///
/// # Errors
/// [`ReportError::InvalidParameter`] for `reps == 0` or `confidence ∉ (0, 1)`, and
/// [`ReportError::EmptyInput`] for no tasks.
pub fn iqm_progress(
    tasks: &[ProgressTask<'_>],
    fractions: &[f64],
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
) -> Result<Vec<ProgressPoint>, ReportError> {
    if tasks.is_empty() {
        return Err(ReportError::EmptyInput {
            what: "IQM progress tasks",
        });
    }
    if reps == 0 || !(confidence > 0.0 && confidence < 1.0) {
        return Err(ReportError::InvalidParameter {
            name: "reps / confidence",
            value: format!("{reps} / {confidence}"),
            reason: "need at least one resample and a confidence strictly between 0 and 1",
        });
    }
    let mut out = Vec::new();
    for &fraction in fractions {
        let scores: Vec<Vec<f64>> = tasks
            .iter()
            .map(|t| {
                t.runs
                    .iter()
                    .filter_map(|r| value_at(r, fraction * t.limit))
                    .map(|v| normalise(v, t.bounds))
                    .collect()
            })
            .collect();
        if scores.iter().any(Vec::is_empty) {
            continue;
        }
        let Some(iqm) = aggregate_iqm(&scores) else {
            continue;
        };
        let ci = stratified_bootstrap_ci(
            &scores,
            |s| aggregate_iqm(s).unwrap_or(f64::NAN),
            reps,
            confidence,
            rng,
        )
        .ok();
        out.push(ProgressPoint {
            fraction,
            iqm,
            ci,
            runs: scores.iter().map(Vec::len).sum(),
        });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn fractions_are_evenly_spaced_up_to_one() {
        assert_eq!(progress_fractions(4), vec![0.25, 0.5, 0.75, 1.0]);
        assert_eq!(progress_fractions(20).len(), 20);
        assert!(progress_fractions(0).is_empty());
    }

    #[test]
    fn value_at_pads_with_the_last_evaluation() {
        let c = [(1000.0, 0.1), (2000.0, 0.4)];
        assert_eq!(value_at(&c, 999.0), None);
        assert_eq!(value_at(&c, 1000.0), Some(0.1));
        assert_eq!(value_at(&c, 1999.0), Some(0.1));
        assert_eq!(value_at(&c, 1.0e9), Some(0.4));
    }

    #[test]
    fn iqm_at_each_fraction_of_a_hand_case() {
        // Task A (limit 4000, bounds 0..1): run 1 rises, run 2 stopped at 2000 (padded).
        let a1 = [(1000.0, 0.0), (2000.0, 0.5), (3000.0, 0.5), (4000.0, 1.0)];
        let a2 = [(1000.0, 0.2), (2000.0, 1.0)];
        // Task B (limit 10, bounds 0..10, raw returns).
        let b1 = [(5.0, 2.0), (10.0, 8.0)];
        let tasks = [
            ProgressTask {
                limit: 4000.0,
                bounds: (0.0, 1.0),
                runs: vec![&a1, &a2],
            },
            ProgressTask {
                limit: 10.0,
                bounds: (0.0, 10.0),
                runs: vec![&b1],
            },
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let pts = iqm_progress(&tasks, &[0.25, 0.5, 1.0], 200, 0.95, &mut rng).unwrap();
        // 0.25: A at 1000 → {0, 0.2}; B at 2.5 → no evaluation yet → skipped.
        assert_eq!(pts.len(), 2, "{pts:?}");
        // 0.5: A at 2000 → {0.5, 1.0}, B at 5 → {0.2}; IQM of 3 values keeps all: 1.7/3.
        assert_eq!(pts[0].fraction, 0.5);
        assert!((pts[0].iqm - 1.7 / 3.0).abs() < 1e-12, "{pts:?}");
        assert_eq!(pts[0].runs, 3);
        // 1.0: A at 4000 → {1.0, 1.0 (padded)}, B → {0.8}; IQM = 2.8/3.
        assert!((pts[1].iqm - 2.8 / 3.0).abs() < 1e-12, "{pts:?}");
        let ci = pts[1].ci.unwrap();
        assert!(ci.low <= pts[1].iqm && pts[1].iqm <= ci.high, "{ci:?}");
        assert!(ci.low >= 0.8 - 1e-12 && ci.high <= 1.0 + 1e-12, "{ci:?}");
        assert!(iqm_progress(&tasks, &[1.0], 0, 0.95, &mut rng).is_err());
        assert!(iqm_progress(&[], &[1.0], 10, 0.95, &mut rng).is_err());
    }
}
