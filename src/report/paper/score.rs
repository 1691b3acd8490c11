//! Scoring: windows, synthetic Minitaur seeds, normalisation, per-seed scores, aggregates,
//! the per-environment table and the Figure 3 (bottom) summary.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::report::ReportError;
use crate::report::numpy_rng::NumpyGenerator;
use crate::report::stats::{
    ConfidenceInterval, aggregate_iqm, aggregate_mean, mean, percentile_bootstrap_ci,
    probability_of_improvement, rolling_mean_centred, stratified_bootstrap_ci,
};

use super::data::*;

/// A value with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Point estimate.
    pub value: f64,
    /// Lower CI bound.
    pub ci_low: f64,
    /// Upper CI bound.
    pub ci_high: f64,
}

impl Estimate {
    pub(super) fn new(value: f64, ci: ConfidenceInterval) -> Self {
        Self {
            value,
            ci_low: ci.low,
            ci_high: ci.high,
        }
    }
}

/// One seed's score on one task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedScore {
    /// Seed.
    pub seed: u32,
    /// Mean of the last `num_to_average` raw values in the window.
    pub raw: f64,
    /// Mean of the last `num_to_average` min–max normalised values.
    pub normalised: f64,
    /// Whether the seed is a synthetic Minitaur baseline draw.
    pub synthetic: bool,
}

/// Every seed's score of one method on one environment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskScores {
    /// Environment.
    pub env: PaperEnv,
    /// Method.
    pub method: String,
    /// Scores, by increasing seed.
    pub seeds: Vec<SeedScore>,
}

/// Min–max normalisation bounds of an environment (after the synthetic rows).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnvBounds {
    /// Environment.
    pub env: PaperEnv,
    /// Lowest windowed value.
    pub min: f64,
    /// Highest windowed value.
    pub max: f64,
}

/// The synthetic Minitaur seeds kept for one baseline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SyntheticDraw {
    /// The baseline and its reported mean ± std.
    pub baseline: SyntheticBaseline,
    /// The kept candidate `i` of `np.random.default_rng([i])`.
    pub rng_seed: u64,
    /// The drawn returns, seeds `0..n`.
    pub values: Vec<f64>,
    /// The method's normalised aggregate mean that selected it.
    pub selection_score: f64,
}

/// One cell of the per-environment table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Cell {
    /// Computed from the CSV curves.
    Measured {
        /// Mean over seeds of the per-seed scores (raw units).
        mean: f64,
        /// Lower bound of the percentile-bootstrap CI over seeds.
        ci_low: f64,
        /// Upper bound.
        ci_high: f64,
        /// Rank by mean within the environment, ties sharing the best rank (1 = best).
        rank: usize,
        /// Number of seeds.
        seeds: usize,
    },
    /// Only a reported mean ± std exists (the synthetic Minitaur baselines).
    Given {
        /// Reported mean.
        mean: f64,
        /// Reported standard deviation.
        std: f64,
    },
    /// No data.
    Missing,
}

/// One method's row of the per-environment table, cells in [`PaperEnv::ALL`] order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableRow {
    /// Method.
    pub method: String,
    /// Cells for Tabletop, Sawyer Door, Sawyer Peg, Minitaur.
    pub cells: [Cell; 4],
}

impl TableRow {
    /// The cell of `env`.
    pub fn cell(&self, env: PaperEnv) -> &Cell {
        &self.cells[env.index()]
    }
}

/// One method's normalised aggregate scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregateRow {
    /// Method.
    pub method: String,
    /// Number of tasks it is aggregated over.
    pub tasks: usize,
    /// IQM with its stratified-bootstrap CI.
    pub iqm: Estimate,
    /// Mean with its stratified-bootstrap CI.
    pub mean: Estimate,
    /// Rank by IQM (1 = best, ties share).
    pub rank: usize,
}

/// `P(RISC > Y)` for one method `Y`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImprovementRow {
    /// The method `Y`.
    pub method: String,
    /// The probability, with a CI from resampling `Y` (RISC fixed, as in `create_figure_6`).
    pub probability: Estimate,
}

/// Everything computed at one set of windows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowReport {
    /// The windows.
    pub windows: Windows,
    /// The synthetic Minitaur seeds, in the order they were added.
    pub synthetic: Vec<SyntheticDraw>,
    /// Normalisation bounds per environment.
    pub bounds: Vec<EnvBounds>,
    /// Per-seed scores of every (environment, method).
    pub scores: Vec<TaskScores>,
    /// The per-environment table (raw units), in [`methods::ORDER`] then other methods.
    pub table: Vec<TableRow>,
    /// Normalised aggregates, best IQM first.
    pub aggregates: Vec<AggregateRow>,
    /// `P(RISC > Y)` for every other method with RISC's tasks.
    pub improvement: Vec<ImprovementRow>,
}

impl WindowReport {
    /// The table row of `method`.
    pub fn row(&self, method: &str) -> Option<&TableRow> {
        self.table.iter().find(|r| r.method == method)
    }

    /// The aggregate row of `method`.
    pub fn aggregate(&self, method: &str) -> Option<&AggregateRow> {
        self.aggregates.iter().find(|r| r.method == method)
    }

    /// `P(RISC > method)`.
    pub fn improvement_over(&self, method: &str) -> Option<&ImprovementRow> {
        self.improvement.iter().find(|r| r.method == method)
    }

    /// The `tasks × seeds` normalised score matrix of `method`, tasks in rliable's column
    /// order (environment names sorted), seeds increasing; empty if the method is unknown.
    pub fn normalised_matrix(&self, method: &str) -> Vec<Vec<f64>> {
        matrix_of(&self.scores, method)
    }
}

/// The 4rooms summary of one method (Figure 3, bottom).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FourRoomsSummary {
    /// Method.
    pub method: String,
    /// Distinct steps.
    pub steps: Vec<f64>,
    /// Optimal-Q percentage gap at each step.
    pub values: Vec<f64>,
    /// Its centred rolling mean (pandas `rolling(50, center=True, min_periods=1)`).
    pub smoothed: Vec<f64>,
    /// Mean gap over steps `≤ 5000`.
    pub first_5k_mean: Option<f64>,
    /// Mean gap over the last 5000 steps (`step > last_step − 5000`).
    pub last_5k_mean: Option<f64>,
    /// Mean gap over steps in `[30 000, 35 000)`.
    pub steps_30k_35k_mean: Option<f64>,
}

/// The reproduction of the paper's numbers (its output: `assets/results/paper/paper.md`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperReport {
    /// The parameters used.
    pub config: ReportConfig,
    /// Figure 4 (left) and the per-environment table, at [`Windows::FIG4`].
    pub main: WindowReport,
    /// Figure 6, at [`Windows::FIG6`].
    pub ablation: WindowReport,
    /// Figure 3 (bottom).
    pub four_rooms: Vec<FourRoomsSummary>,
}

/// A windowed learning curve (internal).
pub(super) struct Series {
    env: PaperEnv,
    method: String,
    seed: u32,
    values: Vec<f64>,
    synthetic: bool,
}

/// Mean of the last `k` elements of `values` after `f`, summed left to right like pandas.
pub(super) fn tail_mean(values: &[f64], k: usize, f: impl Fn(f64) -> f64) -> f64 {
    let start = values.len().saturating_sub(k);
    let tail = &values[start..];
    tail.iter().map(|&v| f(v)).sum::<f64>() / tail.len() as f64
}

pub(super) fn normalise(v: f64, (low, high): (f64, f64)) -> f64 {
    (v - low) / (high - low)
}

pub(super) fn matrix_of(scores: &[TaskScores], method: &str) -> Vec<Vec<f64>> {
    PaperEnv::RLIABLE_ORDER
        .iter()
        .filter_map(|&env| {
            scores
                .iter()
                .find(|t| t.env == env && t.method == method)
                .map(|t| t.seeds.iter().map(|s| s.normalised).collect())
        })
        .collect()
}

/// Competition ranks (1 = highest), values within `1e-9` tying.
pub(super) fn competition_ranks(values: &[f64]) -> Vec<usize> {
    values
        .iter()
        .map(|&v| 1 + values.iter().filter(|&&other| other > v + 1e-9).count())
        .collect()
}

/// Orders method names: [`methods::ORDER`] first, then the rest alphabetically.
pub(super) fn ordered_methods<'a>(names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut all: Vec<String> = Vec::new();
    for name in names {
        if !all.iter().any(|m| m == name) {
            all.push(name.to_string());
        }
    }
    all.sort_by_key(|m| {
        let known = methods::ORDER.iter().position(|k| k == m);
        (known.unwrap_or(usize::MAX), m.clone())
    });
    all
}

/// Deterministic bootstrap streams derived from the configured seed.
pub(super) struct Streams {
    seed: u64,
    next: u64,
}

impl Streams {
    fn next_rng(&mut self) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(self.next);
        self.next += 1;
        rng
    }
}

impl PaperReport {
    /// Loads the data in `dir` and computes the report with the paper's parameters.
    ///
    /// # Errors
    /// As [`PaperData::load`] and [`PaperReport::compute`].
    pub fn from_dir(dir: impl AsRef<Path>) -> Result<Self, ReportError> {
        Self::compute(&PaperData::load(dir)?, &ReportConfig::default())
    }

    /// Runs the paper's pipeline on `data`.
    ///
    /// # Errors
    /// [`ReportError::MissingData`] if an environment has no rows in a window or RISC is
    /// absent, [`ReportError::DegenerateNormalisation`] if an environment's values are all
    /// equal, [`ReportError::InvalidParameter`] for a zero `num_to_average`, bootstrap size
    /// or an invalid confidence, and bootstrap errors.
    pub fn compute(data: &PaperData, config: &ReportConfig) -> Result<Self, ReportError> {
        if config.num_to_average == 0 {
            return Err(ReportError::InvalidParameter {
                name: "num_to_average",
                value: "0".into(),
                reason: "at least one evaluation must be averaged",
            });
        }
        let mut streams = Streams {
            seed: config.seed,
            next: 0,
        };
        let main = window_report(data, Windows::FIG4, config, &mut streams)?;
        let ablation = window_report(data, Windows::FIG6, config, &mut streams)?;
        let four_rooms = data
            .four_rooms
            .iter()
            .map(|curve| four_rooms_summary(curve, config.four_rooms_smoothing))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            config: config.clone(),
            main,
            ablation,
            four_rooms,
        })
    }
}

/// Each environment's lowest and highest windowed value, in [`PaperEnv::index`] order.
type ValueBounds = [Option<(f64, f64)>; 4];

/// Widens `bounds` of `env` to hold `v`.
fn widen(bounds: &mut ValueBounds, env: PaperEnv, v: f64) {
    let b = &mut bounds[env.index()];
    *b = Some(b.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
}

/// The paper's pipeline over one set of windows: its steps in the order of the original
/// notebook (which is also the order the bootstrap streams are drawn in: the table's, then
/// the aggregates', then P(RISC > Y)'s).
pub(super) fn window_report(
    data: &PaperData,
    windows: Windows,
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<WindowReport, ReportError> {
    let k = config.num_to_average;
    // 1. Window.
    let mut series = windowed_series(data, windows);
    let mut bounds: ValueBounds = [None; 4];
    for s in &series {
        for &v in &s.values {
            widen(&mut bounds, s.env, v);
        }
    }
    // 2. Synthetic Minitaur baselines.
    let synthetic = add_synthetic_minitaur(&mut series, &mut bounds, config);
    // 3. Normalisation bounds.
    let env_bounds = normalisation_bounds(&bounds)?;
    // 4. Per-seed scores.
    let method_names = ordered_methods(series.iter().map(|s| s.method.as_str()));
    let scores = seed_scores(&series, &method_names, &env_bounds, k);
    // 6. Per-environment table (raw units), then 5. aggregates, then 7. P(RISC > Y).
    let table = environment_table(&scores, &method_names, config, streams)?;
    let aggregates = aggregate_rows(&scores, &method_names, config, streams)?;
    let improvement = improvement_rows(&scores, &method_names, config, streams)?;
    Ok(WindowReport {
        windows,
        synthetic,
        bounds: env_bounds,
        scores,
        table,
        aggregates,
        improvement,
    })
}

/// Every run's values up to its environment's window limit; runs with none are dropped.
fn windowed_series(data: &PaperData, windows: Windows) -> Vec<Series> {
    data.runs
        .iter()
        .filter_map(|run| {
            let limit = windows.limit(run.env);
            let values: Vec<f64> = run
                .points
                .iter()
                .filter(|p| p.train_step <= limit)
                .map(|p| p.value)
                .collect();
            (!values.is_empty()).then(|| Series {
                env: run.env,
                method: run.method.clone(),
                seed: run.seed,
                values,
                synthetic: false,
            })
        })
        .collect()
}

/// Adds the synthetic Minitaur seeds of every baseline that has no Minitaur runs (the
/// candidate draw with the best normalised aggregate mean), widening `bounds` by them;
/// returns the draws kept.
fn add_synthetic_minitaur(
    series: &mut Vec<Series>,
    bounds: &mut ValueBounds,
    config: &ReportConfig,
) -> Vec<SyntheticDraw> {
    let mut synthetic = Vec::new();
    if config.synthetic_candidates == 0 || config.synthetic_seeds == 0 {
        return synthetic;
    }
    for baseline in SyntheticBaseline::MINITAUR {
        let has_real = series
            .iter()
            .any(|s| s.env == PaperEnv::Minitaur && s.method == baseline.method);
        if has_real {
            continue;
        }
        let other_tasks = other_task_scores(series, bounds, baseline.method, config);
        let Some((score, i, draw)) = best_candidate(&baseline, &other_tasks, bounds, config) else {
            continue;
        };
        for (seed, &v) in draw.iter().enumerate() {
            widen(bounds, PaperEnv::Minitaur, v);
            series.push(Series {
                env: PaperEnv::Minitaur,
                method: baseline.method.to_string(),
                seed: u32::try_from(seed).unwrap_or(u32::MAX),
                values: vec![v],
                synthetic: true,
            });
        }
        synthetic.push(SyntheticDraw {
            baseline,
            rng_seed: i,
            values: draw,
            selection_score: score,
        });
    }
    synthetic
}

/// `method`'s per-seed normalised scores (fixed bounds) on every task but Minitaur, in
/// rliable's task order, seeds ascending.
fn other_task_scores(
    series: &[Series],
    bounds: &ValueBounds,
    method: &str,
    config: &ReportConfig,
) -> Vec<Vec<f64>> {
    let mut other_tasks = Vec::new();
    for env in PaperEnv::RLIABLE_ORDER {
        let Some(b) = bounds[env.index()].filter(|_| env != PaperEnv::Minitaur) else {
            continue;
        };
        let mut seeds: Vec<(u32, f64)> = series
            .iter()
            .filter(|s| s.env == env && s.method == method)
            .map(|s| {
                (
                    s.seed,
                    tail_mean(&s.values, config.num_to_average, |v| normalise(v, b)),
                )
            })
            .collect();
        if !seeds.is_empty() {
            seeds.sort_by_key(|(seed, _)| *seed);
            other_tasks.push(seeds.into_iter().map(|(_, v)| v).collect());
        }
    }
    other_tasks
}

/// The candidate `i < synthetic_candidates` of `np.random.default_rng([i])` whose Minitaur
/// draw gives the method the best aggregate mean (Minitaur first, as in rliable), with that
/// score and the draw; the first of equal ones wins.
fn best_candidate(
    baseline: &SyntheticBaseline,
    other_tasks: &[Vec<f64>],
    bounds: &ValueBounds,
    config: &ReportConfig,
) -> Option<(f64, u64, Vec<f64>)> {
    let mut best: Option<(f64, u64, Vec<f64>)> = None;
    for i in 0..config.synthetic_candidates {
        let draw = NumpyGenerator::default_rng(&[i]).normal_vec(
            baseline.mean,
            baseline.std,
            config.synthetic_seeds,
        );
        let (mut lo, mut hi) =
            bounds[PaperEnv::Minitaur.index()].unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
        for &v in &draw {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let mut matrix: Vec<Vec<f64>> = Vec::with_capacity(1 + other_tasks.len());
        matrix.push(draw.iter().map(|&v| normalise(v, (lo, hi))).collect());
        matrix.extend(other_tasks.iter().cloned());
        let Some(score) = aggregate_mean(&matrix) else {
            continue;
        };
        if best.as_ref().is_none_or(|(b, _, _)| score > *b) {
            best = Some((score, i, draw));
        }
    }
    best
}

/// Every environment's min–max bounds.
///
/// # Errors
/// [`ReportError::MissingData`] for an environment without values,
/// [`ReportError::DegenerateNormalisation`] for one whose values are all equal.
fn normalisation_bounds(bounds: &ValueBounds) -> Result<Vec<EnvBounds>, ReportError> {
    PaperEnv::ALL
        .iter()
        .map(|&env| {
            let Some((min, max)) = bounds[env.index()] else {
                return Err(ReportError::MissingData {
                    what: format!("no evaluations of {} within its window", env.csv_name()),
                });
            };
            if max - min <= 0.0 {
                return Err(ReportError::DegenerateNormalisation {
                    env: env.csv_name().to_string(),
                    value: min,
                });
            }
            Ok(EnvBounds { env, min, max })
        })
        .collect()
}

/// Every method × environment's per-seed scores (raw and normalised means of the last `k`
/// values), methods in `method_names` order, environments in [`PaperEnv::ALL`] order.
fn seed_scores(
    series: &[Series],
    method_names: &[String],
    env_bounds: &[EnvBounds],
    k: usize,
) -> Vec<TaskScores> {
    let mut scores = Vec::new();
    for method in method_names {
        for env in PaperEnv::ALL {
            let b = (env_bounds[env.index()].min, env_bounds[env.index()].max);
            let mut seeds: Vec<SeedScore> = series
                .iter()
                .filter(|s| s.env == env && &s.method == method)
                .map(|s| SeedScore {
                    seed: s.seed,
                    raw: tail_mean(&s.values, k, |v| v),
                    normalised: tail_mean(&s.values, k, |v| normalise(v, b)),
                    synthetic: s.synthetic,
                })
                .collect();
            if seeds.is_empty() {
                continue;
            }
            seeds.sort_by_key(|s| s.seed);
            scores.push(TaskScores {
                env,
                method: method.clone(),
                seeds,
            });
        }
    }
    scores
}

/// The per-environment table in raw units: measured cells with a percentile-bootstrap CI
/// over seeds, the synthetic baselines' reported mean ± std, then ranks within each
/// environment.
fn environment_table(
    scores: &[TaskScores],
    method_names: &[String],
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<Vec<TableRow>, ReportError> {
    let mut table = Vec::with_capacity(method_names.len());
    for method in method_names {
        let mut row = TableRow {
            method: method.clone(),
            cells: [Cell::Missing; 4],
        };
        for env in PaperEnv::ALL {
            if let Some(task) = scores.iter().find(|t| t.env == env && &t.method == method) {
                row.cells[env.index()] = table_cell(task, config, streams)?;
            }
        }
        table.push(row);
    }
    rank_table(&mut table);
    Ok(table)
}

/// One measured task's cell (rank still 0), or the reported numbers of a synthetic one.
fn table_cell(
    task: &TaskScores,
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<Cell, ReportError> {
    if task.seeds.iter().any(|s| s.synthetic) {
        let given = SyntheticBaseline::MINITAUR
            .iter()
            .find(|b| b.method == task.method);
        return Ok(given.map_or(Cell::Missing, |b| Cell::Given {
            mean: b.mean,
            std: b.std,
        }));
    }
    let raw: Vec<f64> = task.seeds.iter().map(|s| s.raw).collect();
    let ci = percentile_bootstrap_ci(
        &raw,
        |s| mean(s).unwrap_or(f64::NAN),
        config.table_reps,
        config.confidence,
        &mut streams.next_rng(),
    )?;
    Ok(Cell::Measured {
        mean: mean(&raw).unwrap_or(f64::NAN),
        ci_low: ci.low,
        ci_high: ci.high,
        rank: 0,
        seeds: raw.len(),
    })
}

/// Competition ranks of the measured cells by mean, within each environment.
fn rank_table(table: &mut [TableRow]) {
    for env in PaperEnv::ALL {
        let measured: Vec<(usize, f64)> = table
            .iter()
            .enumerate()
            .filter_map(|(i, row)| match row.cells[env.index()] {
                Cell::Measured { mean, .. } => Some((i, mean)),
                _ => None,
            })
            .collect();
        let values: Vec<f64> = measured.iter().map(|(_, m)| *m).collect();
        for ((i, _), r) in measured.iter().zip(competition_ranks(&values)) {
            if let Cell::Measured { rank, .. } = &mut table[*i].cells[env.index()] {
                *rank = r;
            }
        }
    }
}

/// Every method's IQM and mean over its tasks × seeds with stratified-bootstrap CIs,
/// sorted and ranked by IQM.
fn aggregate_rows(
    scores: &[TaskScores],
    method_names: &[String],
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<Vec<AggregateRow>, ReportError> {
    let iqm_of = |m: &[Vec<f64>]| aggregate_iqm(m).unwrap_or(f64::NAN);
    let mean_of = |m: &[Vec<f64>]| aggregate_mean(m).unwrap_or(f64::NAN);
    let mut aggregates = Vec::new();
    for method in method_names {
        let matrix = matrix_of(scores, method);
        if matrix.is_empty() {
            continue;
        }
        let (reps, confidence) = (config.aggregate_reps, config.confidence);
        let iqm_ci =
            stratified_bootstrap_ci(&matrix, iqm_of, reps, confidence, &mut streams.next_rng())?;
        let mean_ci =
            stratified_bootstrap_ci(&matrix, mean_of, reps, confidence, &mut streams.next_rng())?;
        aggregates.push(AggregateRow {
            method: method.clone(),
            tasks: matrix.len(),
            iqm: Estimate::new(iqm_of(&matrix), iqm_ci),
            mean: Estimate::new(mean_of(&matrix), mean_ci),
            rank: 0,
        });
    }
    aggregates.sort_by(|a, b| b.iqm.value.total_cmp(&a.iqm.value));
    let iqms: Vec<f64> = aggregates.iter().map(|a| a.iqm.value).collect();
    for (row, rank) in aggregates.iter_mut().zip(competition_ranks(&iqms)) {
        row.rank = rank;
    }
    Ok(aggregates)
}

/// P(RISC > Y) with its stratified-bootstrap CI, for every method run on exactly RISC's
/// tasks.
///
/// # Errors
/// [`ReportError::MissingData`] if RISC has no scores, and bootstrap errors.
fn improvement_rows(
    scores: &[TaskScores],
    method_names: &[String],
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<Vec<ImprovementRow>, ReportError> {
    let tasks_of = |method: &str| -> Vec<PaperEnv> {
        scores
            .iter()
            .filter(|t| t.method == method)
            .map(|t| t.env)
            .collect()
    };
    let risc_tasks = tasks_of(methods::RISC);
    if risc_tasks.is_empty() {
        return Err(ReportError::MissingData {
            what: format!("no `{}` runs within the windows", methods::RISC),
        });
    }
    let risc = matrix_of(scores, methods::RISC);
    let mut improvement = Vec::new();
    for method in method_names.iter().filter(|m| *m != methods::RISC) {
        if tasks_of(method) != risc_tasks {
            continue;
        }
        let y = matrix_of(scores, method);
        let p = probability_of_improvement(&risc, &y)?;
        let ci = stratified_bootstrap_ci(
            &y,
            |y| probability_of_improvement(&risc, y).unwrap_or(f64::NAN),
            config.aggregate_reps,
            config.confidence,
            &mut streams.next_rng(),
        )?;
        improvement.push(ImprovementRow {
            method: method.clone(),
            probability: Estimate::new(p, ci),
        });
    }
    Ok(improvement)
}

pub(super) fn four_rooms_summary(
    curve: &FourRoomsCurve,
    window: usize,
) -> Result<FourRoomsSummary, ReportError> {
    let smoothed = rolling_mean_centred(&curve.values, window)?;
    let window_mean = |keep: &dyn Fn(f64) -> bool| {
        let picked: Vec<f64> = curve
            .steps
            .iter()
            .zip(&curve.values)
            .filter(|(s, _)| keep(**s))
            .map(|(_, v)| *v)
            .collect();
        mean(&picked)
    };
    let last = curve.steps.last().copied().unwrap_or(0.0);
    Ok(FourRoomsSummary {
        method: curve.method.clone(),
        steps: curve.steps.clone(),
        values: curve.values.clone(),
        smoothed,
        first_5k_mean: window_mean(&|s| s <= 5000.0),
        last_5k_mean: window_mean(&|s| s > last - 5000.0),
        steps_30k_35k_mean: window_mean(&|s| (30_000.0..35_000.0).contains(&s)),
    })
}
