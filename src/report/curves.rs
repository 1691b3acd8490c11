//! Learning curves over seeds (the paper's Figure 5) and their areas (Figure 7).
//!
//! A seed's curve is a list of `(step, value)` evaluations in increasing step order. Seeds of
//! one group may have been evaluated on different step grids (a different `test_frequency`, or
//! a run that stopped early): [`MeanCurve::from_seeds`] aggregates at every step that *some*
//! seed evaluated, over exactly the seeds that evaluated there, and records how many did.

use serde::Serialize;

use super::ReportError;
use super::stats::{area_under_curve, mean, rolling_mean_centred, standard_error};

/// Which evaluation column a task's learning curves show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveMetric {
    /// The success fraction of the evaluation episodes (`eval.csv` column `success`).
    Success,
    /// The mean evaluation return (`eval.csv` column `return`).
    Return,
}

impl CurveMetric {
    /// The metric of a task: success for the sparse goal-reaching tasks (as the paper's
    /// Tabletop, Sawyer Door and Peg); the 1000-step dense return for the walker (as the
    /// paper's Minitaur).
    pub fn for_env(env: crate::config::EnvName) -> Self {
        if env.row().scored_by_return {
            CurveMetric::Return
        } else {
            CurveMetric::Success
        }
    }

    /// The column name used in text.
    pub fn name(self) -> &'static str {
        match self {
            CurveMetric::Success => "eval success",
            CurveMetric::Return => "eval return",
        }
    }
}

/// The mean ± standard error over seeds of one group's learning curves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeanCurve {
    /// Every step at which at least one seed was evaluated, increasing.
    pub steps: Vec<f64>,
    /// The mean over the seeds evaluated at each step.
    pub mean: Vec<f64>,
    /// The standard error of that mean (`ddof = 1`, as pandas' `sem`); `0` where only one seed
    /// was evaluated at the step (the band collapses onto the line).
    pub standard_error: Vec<f64>,
    /// How many seeds were evaluated at each step.
    pub seeds: Vec<usize>,
}

impl MeanCurve {
    /// Aggregates per-seed curves.
    ///
    /// With `window = Some(n)`, each seed's values are first smoothed along its own grid with
    /// pandas' centred rolling mean (`rolling(n, center=True, min_periods=1)`, as the paper's
    /// Figure 5 does with `n = 10`); the mean and standard error are then taken over seeds.
    /// Steps are matched exactly; a seed contributes only to the steps it evaluated.
    ///
    /// # Errors
    /// [`ReportError::InvalidParameter`] for `window = Some(0)`.
    pub fn from_seeds(
        curves: &[Vec<(f64, f64)>],
        window: Option<usize>,
    ) -> Result<Self, ReportError> {
        let smoothed: Vec<Vec<(f64, f64)>> = curves
            .iter()
            .map(|c| -> Result<Vec<(f64, f64)>, ReportError> {
                let values: Vec<f64> = c.iter().map(|p| p.1).collect();
                let values = match window {
                    Some(w) => rolling_mean_centred(&values, w)?,
                    None => values,
                };
                Ok(c.iter().map(|p| p.0).zip(values).collect())
            })
            .collect::<Result<_, _>>()?;
        let mut steps: Vec<f64> = smoothed.iter().flatten().map(|p| p.0).collect();
        steps.sort_by(f64::total_cmp);
        steps.dedup();
        let mut curve = MeanCurve {
            steps: Vec::with_capacity(steps.len()),
            mean: Vec::with_capacity(steps.len()),
            standard_error: Vec::with_capacity(steps.len()),
            seeds: Vec::with_capacity(steps.len()),
        };
        for step in steps {
            let at: Vec<f64> = smoothed
                .iter()
                .filter_map(|c| c.iter().find(|p| p.0 == step).map(|p| p.1))
                .collect();
            let Some(m) = mean(&at) else { continue };
            curve.steps.push(step);
            curve.mean.push(m);
            curve
                .standard_error
                .push(standard_error(&at).unwrap_or(0.0));
            curve.seeds.push(at.len());
        }
        Ok(curve)
    }

    /// `(step, mean, mean − s.e., mean + s.e.)` at every step, for drawing.
    pub fn band(&self) -> Vec<(f64, f64, f64, f64)> {
        self.steps
            .iter()
            .zip(&self.mean)
            .zip(&self.standard_error)
            .map(|((&s, &m), &e)| (s, m, m - e, m + e))
            .collect()
    }

    /// The curve restricted to steps in `[lo, hi]`.
    pub fn clipped(&self, lo: f64, hi: f64) -> Self {
        let keep: Vec<usize> = (0..self.steps.len())
            .filter(|&i| self.steps[i] >= lo && self.steps[i] <= hi)
            .collect();
        MeanCurve {
            steps: keep.iter().map(|&i| self.steps[i]).collect(),
            mean: keep.iter().map(|&i| self.mean[i]).collect(),
            standard_error: keep.iter().map(|&i| self.standard_error[i]).collect(),
            seeds: keep.iter().map(|&i| self.seeds[i]).collect(),
        }
    }
}

/// The area under one seed's curve: `np.trapezoid(values, steps)` over its evaluations, with
/// the first and last step it covers. `None` for fewer than two evaluations.
///
/// # Errors
/// None in practice (the step and value lists come from the same points); the signature
/// forwards [`area_under_curve`]'s.
pub fn curve_area(points: &[(f64, f64)]) -> Result<Option<(f64, f64, f64)>, ReportError> {
    if points.len() < 2 {
        return Ok(None);
    }
    let steps: Vec<f64> = points.iter().map(|p| p.0).collect();
    let values: Vec<f64> = points.iter().map(|p| p.1).collect();
    let area = area_under_curve(&steps, &values)?;
    Ok(Some((steps[0], steps[steps.len() - 1], area)))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn mean_and_standard_error_per_step_over_differing_grids() {
        // Seed A every 1000 steps, seed B every 2000 steps, seed C stopped at 2000.
        let a = vec![(1000.0, 0.0), (2000.0, 0.2), (3000.0, 0.4), (4000.0, 1.0)];
        let b = vec![(2000.0, 0.6), (4000.0, 0.5)];
        let c = vec![(1000.0, 0.5), (2000.0, 0.7)];
        let m = MeanCurve::from_seeds(&[a, b, c], None).unwrap();
        assert_eq!(m.steps, vec![1000.0, 2000.0, 3000.0, 4000.0]);
        assert_eq!(m.seeds, vec![2, 3, 1, 2]);
        // Step 1000: {0, 0.5} → mean 0.25, s = √0.125, s.e. = s/√2 = 0.25.
        assert!(close(m.mean[0], 0.25), "{m:?}");
        assert!(close(m.standard_error[0], 0.25), "{m:?}");
        // Step 2000: {0.2, 0.6, 0.7} → mean 0.5; s² = (0.09 + 0.01 + 0.04)/2 = 0.07.
        assert!(close(m.mean[1], 0.5), "{m:?}");
        assert!(close(m.standard_error[1], (0.07f64 / 3.0).sqrt()), "{m:?}");
        // Step 3000: one seed, no spread.
        assert!(close(m.mean[2], 0.4) && m.standard_error[2] == 0.0, "{m:?}");
        // Step 4000: {1.0, 0.5} → 0.75 ± 0.25.
        assert!(close(m.mean[3], 0.75) && close(m.standard_error[3], 0.25));
        let band = m.band();
        assert!(close(band[3].2, 0.5) && close(band[3].3, 1.0), "{band:?}");
    }

    #[test]
    fn window_smooths_each_seed_before_averaging() {
        let a = vec![(1.0, 0.0), (2.0, 1.0), (3.0, 0.0), (4.0, 1.0)];
        let m = MeanCurve::from_seeds(std::slice::from_ref(&a), Some(3)).unwrap();
        // Centred window 3, min_periods 1: [0.5, 1/3, 2/3, 0.5].
        let want = [0.5, 1.0 / 3.0, 2.0 / 3.0, 0.5];
        for (got, want) in m.mean.iter().zip(want) {
            assert!(close(*got, want), "{m:?}");
        }
        assert!(MeanCurve::from_seeds(&[a], Some(0)).is_err());
    }

    #[test]
    fn clipped_keeps_the_step_range() {
        let a = vec![(1.0, 0.1), (2.0, 0.2), (3.0, 0.3)];
        let m = MeanCurve::from_seeds(&[a], None).unwrap().clipped(1.5, 3.0);
        assert_eq!(m.steps, vec![2.0, 3.0]);
        assert_eq!(m.mean, vec![0.2, 0.3]);
    }

    #[test]
    fn curve_area_is_the_trapezoid_over_the_covered_range() {
        // (0→1000: 0→0.5) 250, (1000→3000: 0.5→1) 1500.
        let pts = vec![(0.0, 0.0), (1000.0, 0.5), (3000.0, 1.0)];
        assert_eq!(curve_area(&pts).unwrap(), Some((0.0, 3000.0, 1750.0)));
        assert_eq!(curve_area(&pts[..1]).unwrap(), None);
    }
}
