//! Pure statistics in the conventions of the paper's Python tooling.
//!
//! Conventions:
//! - Score matrices are `tasks × seeds`: `scores[t]` holds every seed's score on task `t`
//!   (rliable's arrays are the transpose, `runs × tasks`). Tasks may have different numbers of
//!   seeds.
//! - Descriptive statistics return `None` on empty input instead of NumPy's `nan`.
//! - Random functions take a caller-seeded `&mut impl Rng`; nothing uses a global generator.
//! - Quantiles use NumPy's default linear interpolation (`np.percentile(..., method="linear")`),
//!   which is also what rliable's percentile intervals (via `arch`) use.

use rand::Rng;

use super::ReportError;

/// The arithmetic mean, or `None` for an empty slice. Values are summed left to right.
pub fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    Some(values.iter().sum::<f64>() / values.len() as f64)
}

/// The standard error of the mean, `s / √n` with the sample standard deviation `s`
/// (`ddof = 1`), as pandas' `sem()` and `scipy.stats.sem`. `None` when `n < 2`.
pub fn standard_error(values: &[f64]) -> Option<f64> {
    let n = values.len();
    if n < 2 {
        return None;
    }
    let m = mean(values)?;
    let ss: f64 = values.iter().map(|v| (v - m) * (v - m)).sum();
    let variance = ss / (n - 1) as f64;
    Some((variance / n as f64).sqrt())
}

/// The symmetric trimmed mean as `scipy.stats.trim_mean(values, proportion)`.
///
/// The values are sorted and `k = ⌊proportion · n⌋` of them are cut from **each** end
/// (`int(proportion * n)` in SciPy); the mean of the remaining `n − 2k` is returned. `None` for
/// an empty slice or a `proportion` outside `[0, 0.5)`. NaNs sort last (`f64::total_cmp`).
pub fn trimmed_mean(values: &[f64], proportion: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..0.5).contains(&proportion) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = (proportion * sorted.len() as f64) as usize;
    mean(sorted.get(cut..sorted.len() - cut)?)
}

/// The interquartile mean: the 25 % trimmed mean, `scipy.stats.trim_mean(values, 0.25)`.
///
/// For `n` values, `⌊n/4⌋` are cut from each end; e.g. `n = 5` keeps 3 values, `n = 6` keeps
/// 4, `n = 3` keeps all 3, `n = 20` keeps the middle 10. `None` for an empty slice.
pub fn iqm(values: &[f64]) -> Option<f64> {
    trimmed_mean(values, 0.25)
}

/// rliable's `aggregate_iqm`: the [`iqm`] of the flattened `tasks × seeds` matrix.
pub fn aggregate_iqm(scores: &[Vec<f64>]) -> Option<f64> {
    let flat: Vec<f64> = scores.iter().flatten().copied().collect();
    iqm(&flat)
}

/// rliable's `aggregate_mean`: the mean over tasks of each task's mean over seeds. `None` if
/// there are no tasks or some task has no seeds.
pub fn aggregate_mean(scores: &[Vec<f64>]) -> Option<f64> {
    let task_means = scores
        .iter()
        .map(|task| mean(task))
        .collect::<Option<Vec<f64>>>()?;
    mean(&task_means)
}

/// The `q`-th percentile (`0 ≤ q ≤ 100`) with NumPy's default linear interpolation:
/// position `(n − 1)·q/100` in the sorted values. `None` for an empty slice or `q` outside
/// `[0, 100]`.
pub fn percentile_linear(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=100.0).contains(&q) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(percentile_of_sorted(&sorted, q))
}

/// Linear-interpolation percentile of an already sorted, non-empty slice.
fn percentile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let position = (n - 1) as f64 * q / 100.0;
    let lower = (position.floor() as usize).min(n - 1);
    let upper = (lower + 1).min(n - 1);
    let fraction = position - lower as f64;
    let (a, b) = (sorted[lower], sorted[upper]);
    // NumPy's `_lerp`: a + (b - a)·t, evaluated from the nearer end for t ≥ 0.5.
    let diff = b - a;
    if fraction >= 0.5 {
        b - diff * (1.0 - fraction)
    } else {
        a + diff * fraction
    }
}

/// A two-sided confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConfidenceInterval {
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

fn check_bootstrap_parameters(reps: usize, confidence: f64) -> Result<(), ReportError> {
    if reps == 0 {
        return Err(ReportError::InvalidParameter {
            name: "reps",
            value: reps.to_string(),
            reason: "at least one bootstrap resample is needed",
        });
    }
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(ReportError::InvalidParameter {
            name: "confidence",
            value: confidence.to_string(),
            reason: "must lie strictly between 0 and 1",
        });
    }
    Ok(())
}

/// Percentile interval of bootstrap replicates: the `(1 − c)/2` and `(1 + c)/2` quantiles.
fn percentile_interval(
    mut replicates: Vec<f64>,
    confidence: f64,
    what: &'static str,
) -> Result<ConfidenceInterval, ReportError> {
    if replicates.iter().any(|v| !v.is_finite()) {
        return Err(ReportError::NonFiniteStatistic { what });
    }
    replicates.sort_by(f64::total_cmp);
    let tail = 100.0 * (1.0 - confidence) / 2.0;
    Ok(ConfidenceInterval {
        low: percentile_of_sorted(&replicates, tail),
        high: percentile_of_sorted(&replicates, 100.0 - tail),
    })
}

/// Percentile-bootstrap confidence interval of `statistic(values)`.
///
/// Draws `reps` resamples of `values` with replacement (each of the same size), evaluates
/// `statistic` on each and returns the `(1 − confidence)/2` and `(1 + confidence)/2`
/// percentiles of the replicates (linear interpolation).
///
/// # Errors
/// [`ReportError::EmptyInput`] for no values, [`ReportError::InvalidParameter`] for
/// `reps == 0` or `confidence ∉ (0, 1)`, [`ReportError::NonFiniteStatistic`] if a replicate is
/// NaN or infinite.
pub fn percentile_bootstrap_ci<F>(
    values: &[f64],
    statistic: F,
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
) -> Result<ConfidenceInterval, ReportError>
where
    F: Fn(&[f64]) -> f64,
{
    if values.is_empty() {
        return Err(ReportError::EmptyInput {
            what: "percentile bootstrap values",
        });
    }
    check_bootstrap_parameters(reps, confidence)?;
    let n = values.len();
    let mut sample = vec![0.0; n];
    let mut replicates = Vec::with_capacity(reps);
    for _ in 0..reps {
        for slot in sample.iter_mut() {
            *slot = values[rng.random_range(0..n)];
        }
        replicates.push(statistic(&sample));
    }
    percentile_interval(replicates, confidence, "percentile bootstrap")
}

/// rliable's stratified-bootstrap percentile interval of `aggregate(scores)`.
///
/// `scores` is `tasks × seeds`. Each resample redraws, independently within every task, as
/// many seeds as that task has, with replacement (rliable's `StratifiedBootstrap`); the
/// task structure is kept. Returns the `(1 − confidence)/2` and `(1 + confidence)/2`
/// percentiles of `reps` replicates of `aggregate`. The paper uses `reps = 2000` and
/// `confidence = 0.95` (rliable's defaults).
///
/// # Errors
/// [`ReportError::EmptyInput`] if there are no tasks or a task has no seeds,
/// [`ReportError::InvalidParameter`] for `reps == 0` or `confidence ∉ (0, 1)`,
/// [`ReportError::NonFiniteStatistic`] if a replicate is NaN or infinite.
pub fn stratified_bootstrap_ci<F>(
    scores: &[Vec<f64>],
    aggregate: F,
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
) -> Result<ConfidenceInterval, ReportError>
where
    F: Fn(&[Vec<f64>]) -> f64,
{
    if scores.is_empty() || scores.iter().any(Vec::is_empty) {
        return Err(ReportError::EmptyInput {
            what: "stratified bootstrap scores (no tasks, or a task without seeds)",
        });
    }
    check_bootstrap_parameters(reps, confidence)?;
    let mut sample: Vec<Vec<f64>> = scores.to_vec();
    let mut replicates = Vec::with_capacity(reps);
    for _ in 0..reps {
        for (task, resampled) in scores.iter().zip(sample.iter_mut()) {
            let n = task.len();
            for slot in resampled.iter_mut() {
                *slot = task[rng.random_range(0..n)];
            }
        }
        replicates.push(aggregate(&sample));
    }
    percentile_interval(replicates, confidence, "stratified bootstrap")
}

/// rliable's `probability_of_improvement(X, Y)`: the mean over tasks of
/// `P(X_t > Y_t) + ½·P(X_t = Y_t)`, the Mann–Whitney `U` statistic of task `t` divided by
/// `n_x · n_y`.
///
/// `x` and `y` are `tasks × seeds` with the same tasks in the same order. As in rliable, a
/// task whose two score vectors are identical counts exactly ½.
///
/// # Errors
/// [`ReportError::LengthMismatch`] if the task counts differ, [`ReportError::EmptyInput`] if
/// there are no tasks or a task has no seeds.
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> Result<f64, ReportError> {
    if x.len() != y.len() {
        return Err(ReportError::LengthMismatch {
            what: "probability of improvement task counts",
            left: x.len(),
            right: y.len(),
        });
    }
    if x.is_empty() || x.iter().chain(y.iter()).any(Vec::is_empty) {
        return Err(ReportError::EmptyInput {
            what: "probability of improvement scores",
        });
    }
    let mut per_task = Vec::with_capacity(x.len());
    for (xs, ys) in x.iter().zip(y) {
        if xs == ys {
            per_task.push(0.5);
            continue;
        }
        let mut u = 0.0;
        for a in xs {
            for b in ys {
                if a > b {
                    u += 1.0;
                } else if a == b {
                    u += 0.5;
                }
            }
        }
        per_task.push(u / (xs.len() * ys.len()) as f64);
    }
    mean(&per_task).ok_or(ReportError::EmptyInput {
        what: "probability of improvement scores",
    })
}

/// The trapezoidal area under the curve `values(steps)`, as `np.trapezoid(values, steps)`.
///
/// Fewer than two points give `0`. Steps need not be increasing (decreasing segments count
/// negatively, as in NumPy).
///
/// # Errors
/// [`ReportError::LengthMismatch`] if `steps` and `values` differ in length.
pub fn area_under_curve(steps: &[f64], values: &[f64]) -> Result<f64, ReportError> {
    if steps.len() != values.len() {
        return Err(ReportError::LengthMismatch {
            what: "area under curve steps and values",
            left: steps.len(),
            right: values.len(),
        });
    }
    Ok(steps
        .windows(2)
        .zip(values.windows(2))
        .map(|(s, v)| (s[1] - s[0]) * (v[0] + v[1]) / 2.0)
        .sum())
}

/// pandas' `Series.rolling(window, center=True, min_periods=1).mean()`.
///
/// Output `i` is the mean of the non-NaN values with indices in
/// `[i − ⌊window/2⌋, i − ⌊window/2⌋ + window − 1]`, clipped to the series. For an even
/// window the extra element is on the left, as in pandas (e.g. `window = 4` averages
/// `i−2 ..= i+1`). A window with no non-NaN value gives NaN.
///
/// # Errors
/// [`ReportError::InvalidParameter`] for `window == 0`.
pub fn rolling_mean_centred(values: &[f64], window: usize) -> Result<Vec<f64>, ReportError> {
    if window == 0 {
        return Err(ReportError::InvalidParameter {
            name: "window",
            value: window.to_string(),
            reason: "a rolling window needs at least one element",
        });
    }
    let n = values.len();
    let half = window / 2;
    let out = (0..n)
        .map(|i| {
            let start = i.saturating_sub(half);
            let end = (i + window - half).min(n);
            let (sum, count) = values[start..end]
                .iter()
                .filter(|v| !v.is_nan())
                .fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        })
        .collect();
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn mean_and_standard_error() {
        assert_eq!(mean(&[]), None);
        assert_eq!(mean(&[1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(standard_error(&[1.0]), None);
        // s² = ((1-3)² + (2-3)² + (6-3)²) / 2 = 7, sem = √(7/3).
        assert!(close(
            standard_error(&[1.0, 2.0, 6.0]).unwrap(),
            (7.0f64 / 3.0).sqrt()
        ));
    }

    #[test]
    fn iqm_cuts_floor_quarter_like_scipy() {
        // scipy.stats.trim_mean(np.arange(n)**2, 0.25) for n = 1..9.
        let expected = [0.0, 0.5, 5.0 / 3.0, 2.5, 14.0 / 3.0, 7.5, 11.0, 13.5, 18.0];
        for (n, want) in (1..=9).zip(expected) {
            let x: Vec<f64> = (0..n).map(|i| f64::from(i * i)).collect();
            assert!(close(iqm(&x).unwrap(), want), "n = {n}");
        }
        // Order does not matter; n = 5 cuts one from each end.
        assert!(close(iqm(&[9.0, -100.0, 1.0, 100.0, 2.0]).unwrap(), 4.0));
        assert_eq!(iqm(&[]), None);
        assert_eq!(trimmed_mean(&[1.0], 0.5), None);
        assert_eq!(trimmed_mean(&[1.0, 5.0], 0.0), Some(3.0));
    }

    #[test]
    fn aggregates_over_a_tasks_by_seeds_matrix() {
        let scores = vec![vec![0.0, 1.0], vec![1.0, 1.0, 1.0, 0.0]];
        // Flattened [0,1,1,1,1,0]: cut 1 each end → [0,1,1,1] → 0.75.
        assert!(close(aggregate_iqm(&scores).unwrap(), 0.75));
        // Mean of task means (0.5 + 0.75) / 2.
        assert!(close(aggregate_mean(&scores).unwrap(), 0.625));
        assert_eq!(aggregate_mean(&[vec![1.0], vec![]]), None);
        assert_eq!(aggregate_mean(&[]), None);
    }

    #[test]
    fn percentile_matches_numpy_linear() {
        let x = [3.0, 1.0, 2.0, 10.0];
        // np.percentile([1,2,3,10], [0, 25, 50, 97.5, 100]) = [1, 1.75, 2.5, 9.475, 10].
        assert_eq!(percentile_linear(&x, 0.0), Some(1.0));
        assert!(close(percentile_linear(&x, 25.0).unwrap(), 1.75));
        assert!(close(percentile_linear(&x, 50.0).unwrap(), 2.5));
        assert!(close(percentile_linear(&x, 97.5).unwrap(), 9.475));
        assert_eq!(percentile_linear(&x, 100.0), Some(10.0));
        assert_eq!(percentile_linear(&x, 101.0), None);
        assert_eq!(percentile_linear(&[], 50.0), None);
    }

    #[test]
    fn percentile_bootstrap_is_seeded_and_sane() {
        let values = [0.0, 0.1, 0.2, 0.3, 0.4];
        let stat = |s: &[f64]| mean(s).unwrap_or(f64::NAN);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let ci = percentile_bootstrap_ci(&values, stat, 20_000, 0.95, &mut rng).unwrap();
        // The bootstrap distribution of the mean of 5 has sd √(0.02/5) ≈ 0.063; the 95 %
        // interval is ≈ 0.2 ± 0.12.
        assert!(ci.low > 0.05 && ci.low < 0.11, "{ci:?}");
        assert!(ci.high > 0.29 && ci.high < 0.35, "{ci:?}");
        let mut again = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(
            percentile_bootstrap_ci(&values, stat, 20_000, 0.95, &mut again).unwrap(),
            ci
        );
        // Constant data gives a degenerate interval.
        let ci = percentile_bootstrap_ci(&[1.0; 5], stat, 100, 0.95, &mut rng).unwrap();
        assert_eq!((ci.low, ci.high), (1.0, 1.0));
        assert!(percentile_bootstrap_ci(&[], stat, 100, 0.95, &mut rng).is_err());
        assert!(percentile_bootstrap_ci(&values, stat, 0, 0.95, &mut rng).is_err());
        assert!(percentile_bootstrap_ci(&values, stat, 10, 1.0, &mut rng).is_err());
        assert!(matches!(
            percentile_bootstrap_ci(&values, |_| f64::NAN, 10, 0.9, &mut rng),
            Err(ReportError::NonFiniteStatistic { .. })
        ));
    }

    #[test]
    fn stratified_bootstrap_keeps_tasks_apart() {
        // Task 0 is always 0, task 1 always 1: every resample keeps one of each per seed, so
        // the mean over tasks is exactly 0.5 in every replicate.
        let scores = vec![vec![0.0; 5], vec![1.0; 5]];
        let agg = |m: &[Vec<f64>]| aggregate_mean(m).unwrap_or(f64::NAN);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ci = stratified_bootstrap_ci(&scores, agg, 500, 0.95, &mut rng).unwrap();
        assert_eq!((ci.low, ci.high), (0.5, 0.5));
        // A varying task widens the interval around the point estimate.
        let scores = vec![vec![0.0, 0.0, 1.0, 1.0, 1.0], vec![0.5; 5]];
        let ci = stratified_bootstrap_ci(&scores, agg, 2000, 0.95, &mut rng).unwrap();
        assert!(ci.low < 0.55 && ci.high > 0.55 && ci.low >= 0.25 && ci.high <= 0.75);
        assert!(stratified_bootstrap_ci(&[vec![]], agg, 10, 0.95, &mut rng).is_err());
        assert!(stratified_bootstrap_ci(&[], agg, 10, 0.95, &mut rng).is_err());
    }

    #[test]
    fn probability_of_improvement_hand_cases() {
        // Task 0: x = [1,2], y = [0,2]: pairs (1>0), (1<2), (2>0), (2=2) → (2 + 0.5)/4.
        // Task 1: identical → 0.5.
        let x = vec![vec![1.0, 2.0], vec![3.0, 3.0]];
        let y = vec![vec![0.0, 2.0], vec![3.0, 3.0]];
        assert!(close(
            probability_of_improvement(&x, &y).unwrap(),
            (0.625 + 0.5) / 2.0
        ));
        // Strict dominance on every task.
        let y = vec![vec![-1.0], vec![0.0]];
        assert_eq!(probability_of_improvement(&x, &y).unwrap(), 1.0);
        assert!(probability_of_improvement(&x, &y[..1]).is_err());
        assert!(probability_of_improvement(&[], &[]).is_err());
    }

    #[test]
    fn trapezoid_area() {
        assert_eq!(area_under_curve(&[], &[]).unwrap(), 0.0);
        assert_eq!(area_under_curve(&[1.0], &[5.0]).unwrap(), 0.0);
        // ∫ over [0,1] of 0→1 (0.5) plus [1,3] of 1→0 (1.0).
        assert!(close(
            area_under_curve(&[0.0, 1.0, 3.0], &[0.0, 1.0, 0.0]).unwrap(),
            1.5
        ));
        assert!(area_under_curve(&[0.0, 1.0], &[0.0]).is_err());
    }

    #[test]
    fn rolling_mean_matches_pandas() {
        let x: Vec<f64> = (0..10).map(|i| f64::from(i * i)).collect();
        // pd.Series(np.arange(10.)**2).rolling(w, center=True, min_periods=1).mean().
        let w4 = [
            0.5,
            5.0 / 3.0,
            3.5,
            7.5,
            13.5,
            21.5,
            31.5,
            43.5,
            57.5,
            194.0 / 3.0,
        ];
        let w3 = [
            0.5,
            5.0 / 3.0,
            14.0 / 3.0,
            29.0 / 3.0,
            50.0 / 3.0,
            77.0 / 3.0,
            110.0 / 3.0,
            149.0 / 3.0,
            194.0 / 3.0,
            72.5,
        ];
        let w2 = [0.0, 0.5, 2.5, 6.5, 12.5, 20.5, 30.5, 42.5, 56.5, 72.5];
        for (window, want) in [(4, &w4), (3, &w3), (2, &w2)] {
            let got = rolling_mean_centred(&x, window).unwrap();
            for (g, w) in got.iter().zip(want.iter()) {
                assert!(close(*g, *w), "window {window}: {got:?}");
            }
        }
        assert_eq!(rolling_mean_centred(&x, 1).unwrap(), x);
        // A window wider than the series averages everything: 285 / 10.
        assert!(
            rolling_mean_centred(&x, 50)
                .unwrap()
                .iter()
                .all(|v| close(*v, 28.5))
        );
        // NaNs are skipped (min_periods = 1): [1, 2, nan, 4] with window 3.
        let got = rolling_mean_centred(&[1.0, 2.0, f64::NAN, 4.0], 3).unwrap();
        assert_eq!(got, vec![1.5, 1.5, 3.0, 4.0]);
        assert!(rolling_mean_centred(&[f64::NAN], 1).unwrap()[0].is_nan());
        assert!(rolling_mean_centred(&x, 0).is_err());
    }
}
