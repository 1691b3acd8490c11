//! The RISC paper's scoring pipeline on its published raw curves.
//!
//! A re-implementation of `visualization/create_figures.py` and `plot_utils.py` of
//! chandar-lab/RISC (commit `7194290`), on `risc.csv`, `baselines.csv` and
//! `minigrid_optimal_pd.csv` (shipped in `assets/paper/`):
//!
//! 1. **Window.** Keep evaluations with `train_step ≤ limit[env]` ([`Windows::FIG4`]:
//!    Tabletop 3M, Sawyer Door 5M, Sawyer Peg 7M, Minitaur 5M; [`Windows::FIG6`]: 500k, 1M,
//!    7M, 5M).
//! 2. **Synthetic Minitaur baselines.** The baselines have no Minitaur curves. For Episodic,
//!    Naive, R3L and FBRL (in that order, each seeing the rows added before it), candidate
//!    `i ∈ 0..1000` draws five seeds `np.random.default_rng([i]).normal(μ, σ, 5)` (bit-exact,
//!    [`NumpyGenerator`]) as evaluations at the Minitaur limit; the candidate with the highest
//!    normalised aggregate mean of that method (min–max bounds recomputed with the candidate
//!    included) is kept, the first one on ties ([`SyntheticBaseline::MINITAUR`]). (A method
//!    that already has real Minitaur curves gets no synthetic rows; the original would append
//!    them regardless, which never happens with the published CSVs.)
//! 3. **Normalisation.** Min–max per environment over *all* windowed rows: every method, every
//!    evaluation time, the synthetic rows included.
//! 4. **Per-seed score.** The mean of the last `num_to_average = 5` evaluations in the window
//!    (a run that stopped early is scored at its own end).
//! 5. **Aggregates.** rliable's `aggregate_iqm` and `aggregate_mean` over the `tasks × seeds`
//!    matrix of normalised scores, with stratified-bootstrap 95 % percentile CIs
//!    (2000 resamples). MEDAL and VapRL have three tasks.
//! 6. **Per-environment table** (raw units; `assets/results/paper/paper.md`): mean over
//!    seeds of the per-seed scores, 95 % percentile-bootstrap CI over seeds (20 000
//!    resamples), rank by mean with ties.
//! 7. **Figure 6.** The same at the Figure 6 windows, plus rliable's probability of improvement
//!    `P(RISC > Y)` (its CI resamples `Y` only, as the original lambda does).
//! 8. **Figure 3 (bottom).** The 4rooms optimal-Q percentage gap per method, with pandas'
//!    centred rolling mean of 50 and window means (first 5k steps, last 5k steps, 30–35k).
//!
//! The bootstrap CIs use a seeded `ChaCha8Rng`, not the unseeded NumPy streams of the original
//! (rliable draws its resamples from an unseeded generator), so CIs agree with the paper's
//! within bootstrap noise while every point estimate is exact.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::ReportError;
use super::numpy_rng::NumpyGenerator;
use super::stats::{
    ConfidenceInterval, aggregate_iqm, aggregate_mean, mean, percentile_bootstrap_ci,
    probability_of_improvement, rolling_mean_centred, stratified_bootstrap_ci,
};

/// The method names used in the paper's CSVs.
pub mod methods {
    /// RISC.
    pub const RISC: &str = "RISC (ours)";
    /// Ablation: no learned switching (`BasicGoalSwitcher`).
    pub const RISC_NO_SWITCHING: &str = "RISC w/o switching";
    /// Ablation: timeouts bootstrapped as terminals.
    pub const RISC_NO_BOOTSTRAP: &str = "RISC w/o timeout aware bootstrapping";
    /// The episodic oracle (SAC with resets).
    pub const EPISODIC: &str = "Episodic";
    /// MEDAL.
    pub const MEDAL: &str = "MEDAL";
    /// VapRL.
    pub const VAPRL: &str = "VapRL";
    /// Forward–backward RL.
    pub const FBRL: &str = "FBRL";
    /// R3L.
    pub const R3L: &str = "R3L";
    /// Naive reset-free SAC.
    pub const NAIVE: &str = "Naive";
    /// Display order of the per-environment table (`assets/results/paper/paper.md`).
    pub const ORDER: [&str; 9] = [
        RISC,
        RISC_NO_SWITCHING,
        RISC_NO_BOOTSTRAP,
        EPISODIC,
        MEDAL,
        VAPRL,
        FBRL,
        R3L,
        NAIVE,
    ];
    /// The methods of Figure 6, RISC first.
    pub const FIG6: [&str; 4] = [RISC, RISC_NO_SWITCHING, RISC_NO_BOOTSTRAP, FBRL];
}

/// The four EARL environments of the paper's result CSVs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum PaperEnv {
    /// `Tabletop Manipulation` (success fraction).
    Tabletop,
    /// `Sawyer Door` (success fraction).
    SawyerDoor,
    /// `Sawyer Peg` (success fraction).
    SawyerPeg,
    /// `Minitaur` (1000-step return).
    Minitaur,
}

impl PaperEnv {
    /// Display order (the paper's figures).
    pub const ALL: [PaperEnv; 4] = [
        PaperEnv::Tabletop,
        PaperEnv::SawyerDoor,
        PaperEnv::SawyerPeg,
        PaperEnv::Minitaur,
    ];

    /// The order of rliable's task columns: environment names sorted alphabetically.
    const RLIABLE_ORDER: [PaperEnv; 4] = [
        PaperEnv::Minitaur,
        PaperEnv::SawyerDoor,
        PaperEnv::SawyerPeg,
        PaperEnv::Tabletop,
    ];

    /// The name in the CSVs' `environment` column.
    pub fn csv_name(self) -> &'static str {
        match self {
            PaperEnv::Tabletop => "Tabletop Manipulation",
            PaperEnv::SawyerDoor => "Sawyer Door",
            PaperEnv::SawyerPeg => "Sawyer Peg",
            PaperEnv::Minitaur => "Minitaur",
        }
    }

    /// A short column label.
    pub fn label(self) -> &'static str {
        match self {
            PaperEnv::Tabletop => "Tabletop",
            other => other.csv_name(),
        }
    }

    /// Parses a CSV `environment` value.
    pub fn from_csv_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|env| env.csv_name() == name)
    }

    /// Whether scores are success fractions (else returns).
    pub fn is_success_fraction(self) -> bool {
        self != PaperEnv::Minitaur
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Per-environment `train_step` limits (inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Windows {
    /// Tabletop limit.
    pub tabletop: f64,
    /// Sawyer Door limit.
    pub sawyer_door: f64,
    /// Sawyer Peg limit.
    pub sawyer_peg: f64,
    /// Minitaur limit (also the `train_step` of the synthetic baseline rows).
    pub minitaur: f64,
}

impl Windows {
    /// Figures 4 and 5 and the per-environment table (`create_figures.py:39-45`).
    pub const FIG4: Windows = Windows {
        tabletop: 3_000_000.0,
        sawyer_door: 5_000_000.0,
        sawyer_peg: 7_000_000.0,
        minitaur: 5_000_000.0,
    };
    /// Figure 6 (`create_figure_6`).
    pub const FIG6: Windows = Windows {
        tabletop: 500_000.0,
        sawyer_door: 1_000_000.0,
        sawyer_peg: 7_000_000.0,
        minitaur: 5_000_000.0,
    };

    /// The limit of `env`.
    pub fn limit(&self, env: PaperEnv) -> f64 {
        match env {
            PaperEnv::Tabletop => self.tabletop,
            PaperEnv::SawyerDoor => self.sawyer_door,
            PaperEnv::SawyerPeg => self.sawyer_peg,
            PaperEnv::Minitaur => self.minitaur,
        }
    }
}

/// A baseline whose Minitaur seeds the paper synthesises from a reported mean ± std.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SyntheticBaseline {
    /// The method.
    pub method: &'static str,
    /// The reported mean return.
    pub mean: f64,
    /// The reported standard deviation.
    pub std: f64,
}

impl SyntheticBaseline {
    /// `create_figures.py:86-100`, in the order the script adds them.
    pub const MINITAUR: [SyntheticBaseline; 4] = [
        SyntheticBaseline {
            method: methods::EPISODIC,
            mean: -41.5,
            std: 3.4,
        },
        SyntheticBaseline {
            method: methods::NAIVE,
            mean: -1041.10,
            std: 44.58,
        },
        SyntheticBaseline {
            method: methods::R3L,
            mean: -186.30,
            std: 34.79,
        },
        SyntheticBaseline {
            method: methods::FBRL,
            mean: -986.34,
            std: 67.95,
        },
    ];
}

/// Parameters of the pipeline; [`Default`] gives the paper's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportConfig {
    /// Evaluations averaged per seed (5).
    pub num_to_average: usize,
    /// Stratified-bootstrap resamples for the aggregate CIs (2000).
    pub aggregate_reps: usize,
    /// Percentile-bootstrap resamples for the per-environment CIs (20 000).
    pub table_reps: usize,
    /// Confidence level of every interval (0.95).
    pub confidence: f64,
    /// Candidate draws per synthetic baseline (1000).
    pub synthetic_candidates: u64,
    /// Seeds per synthetic baseline (5).
    pub synthetic_seeds: usize,
    /// Seed of the bootstrap streams (`ChaCha8Rng`).
    pub seed: u64,
    /// Centred rolling window of the 4rooms curve (50).
    pub four_rooms_smoothing: usize,
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            num_to_average: 5,
            aggregate_reps: 2000,
            table_reps: 20_000,
            confidence: 0.95,
            synthetic_candidates: 1000,
            synthetic_seeds: 5,
            seed: 0,
            four_rooms_smoothing: 50,
        }
    }
}

/// One evaluation point of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalPoint {
    /// Training step of the evaluation.
    pub train_step: f64,
    /// Success fraction (sparse tasks) or return (Minitaur).
    pub value: f64,
}

/// One (environment, method, seed) learning curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// Environment.
    pub env: PaperEnv,
    /// Method (CSV name).
    pub method: String,
    /// Seed.
    pub seed: u32,
    /// CSV `source` of the first row (`risc` or `baseline`).
    pub source: String,
    /// Evaluations, stably sorted by `train_step`.
    pub points: Vec<EvalPoint>,
}

/// The 4rooms optimal-Q percentage-gap curve of one method (Figure 3, bottom).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FourRoomsCurve {
    /// Method (`RISC` or `Reverse Curriculum`).
    pub method: String,
    /// Distinct training steps, increasing.
    pub steps: Vec<f64>,
    /// Mean `forward_agent/optimal_pd` (percent) at each step.
    pub values: Vec<f64>,
}

/// The paper's raw result data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperData {
    /// Every EARL learning curve (`baselines.csv` then `risc.csv`).
    pub runs: Vec<Run>,
    /// The 4rooms curves, in order of first appearance.
    pub four_rooms: Vec<FourRoomsCurve>,
}

/// File names inside a paper-data directory.
impl PaperData {
    /// RISC and its ablations.
    pub const RISC_CSV: &'static str = "risc.csv";
    /// The baselines.
    pub const BASELINES_CSV: &'static str = "baselines.csv";
    /// The 4rooms optimal-Q gap.
    pub const FOUR_ROOMS_CSV: &'static str = "minigrid_optimal_pd.csv";

    /// Loads `baselines.csv`, `risc.csv` and `minigrid_optimal_pd.csv` from `dir`.
    ///
    /// # Errors
    /// Any [`ReportError`] of [`PaperData::load_runs_csv`] or
    /// [`PaperData::load_four_rooms_csv`].
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, ReportError> {
        let dir = dir.as_ref();
        let mut runs = Vec::new();
        let mut index = HashMap::new();
        for name in [Self::BASELINES_CSV, Self::RISC_CSV] {
            Self::append_runs_csv(&dir.join(name), &mut runs, &mut index)?;
        }
        for run in &mut runs {
            run.points
                .sort_by(|a, b| a.train_step.total_cmp(&b.train_step));
        }
        let four_rooms = Self::load_four_rooms_csv(dir.join(Self::FOUR_ROOMS_CSV))?;
        Ok(Self { runs, four_rooms })
    }

    /// Loads one EARL result CSV (columns `train_step, returns, method, seed, environment,
    /// source` in any order) into runs.
    ///
    /// # Errors
    /// [`ReportError::Io`], [`ReportError::Csv`], [`ReportError::MissingColumn`],
    /// [`ReportError::InvalidField`] (unparsable number, non-finite value, unknown
    /// environment, non-integral seed) or [`ReportError::EmptyFile`].
    pub fn load_runs_csv(path: impl AsRef<Path>) -> Result<Vec<Run>, ReportError> {
        let mut runs = Vec::new();
        Self::append_runs_csv(path.as_ref(), &mut runs, &mut HashMap::new())?;
        for run in &mut runs {
            run.points
                .sort_by(|a, b| a.train_step.total_cmp(&b.train_step));
        }
        Ok(runs)
    }

    fn append_runs_csv(
        path: &Path,
        runs: &mut Vec<Run>,
        index: &mut HashMap<(PaperEnv, String, u32), usize>,
    ) -> Result<(), ReportError> {
        let mut csv = CsvFile::open(path)?;
        let step_col = csv.column("train_step")?;
        let returns_col = csv.column("returns")?;
        let method_col = csv.column("method")?;
        let seed_col = csv.column("seed")?;
        let env_col = csv.column("environment")?;
        let source_col = csv.column("source")?;
        let mut rows = 0usize;
        while let Some((line, record)) = csv.next_record()? {
            rows += 1;
            let field = |col: (usize, &'static str)| -> Result<&str, ReportError> {
                record.get(col.0).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: col.1,
                    value: String::new(),
                    reason: "missing field",
                })
            };
            let train_step = parse_finite(path, line, step_col.1, field(step_col)?)?;
            let value = parse_finite(path, line, returns_col.1, field(returns_col)?)?;
            let seed = parse_seed(path, line, seed_col.1, field(seed_col)?)?;
            let env_text = field(env_col)?;
            let env =
                PaperEnv::from_csv_name(env_text).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: env_col.1,
                    value: env_text.to_string(),
                    reason: "unknown environment (expected Tabletop Manipulation, Sawyer Door, \
                         Sawyer Peg or Minitaur)",
                })?;
            let method = field(method_col)?.to_string();
            let key = (env, method, seed);
            let slot = match index.get(&key) {
                Some(&slot) => slot,
                None => {
                    runs.push(Run {
                        env,
                        method: key.1.clone(),
                        seed,
                        source: field(source_col)?.to_string(),
                        points: Vec::new(),
                    });
                    index.insert(key, runs.len() - 1);
                    runs.len() - 1
                }
            };
            runs[slot].points.push(EvalPoint { train_step, value });
        }
        if rows == 0 {
            return Err(ReportError::EmptyFile {
                path: path.to_path_buf(),
            });
        }
        Ok(())
    }

    /// Loads `minigrid_optimal_pd.csv` (columns `train_step, forward_agent/optimal_pd,
    /// method`): one curve per method, duplicate steps averaged (pandas'
    /// `groupby("train_step").mean()`).
    ///
    /// # Errors
    /// As [`PaperData::load_runs_csv`].
    pub fn load_four_rooms_csv(path: impl AsRef<Path>) -> Result<Vec<FourRoomsCurve>, ReportError> {
        let path = path.as_ref();
        let mut csv = CsvFile::open(path)?;
        let step_col = csv.column("train_step")?;
        let value_col = csv.column("forward_agent/optimal_pd")?;
        let method_col = csv.column("method")?;
        let mut order: Vec<String> = Vec::new();
        let mut points: HashMap<String, Vec<(f64, f64)>> = HashMap::new();
        while let Some((line, record)) = csv.next_record()? {
            let field = |col: (usize, &'static str)| -> Result<&str, ReportError> {
                record.get(col.0).ok_or_else(|| ReportError::InvalidField {
                    path: path.to_path_buf(),
                    line,
                    column: col.1,
                    value: String::new(),
                    reason: "missing field",
                })
            };
            let step = parse_finite(path, line, step_col.1, field(step_col)?)?;
            let value = parse_finite(path, line, value_col.1, field(value_col)?)?;
            let method = field(method_col)?.to_string();
            if !points.contains_key(&method) {
                order.push(method.clone());
            }
            points.entry(method).or_default().push((step, value));
        }
        if order.is_empty() {
            return Err(ReportError::EmptyFile {
                path: path.to_path_buf(),
            });
        }
        let curves = order
            .into_iter()
            .map(|method| {
                let mut pts = points.remove(&method).unwrap_or_default();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut steps: Vec<f64> = Vec::new();
                let mut values: Vec<f64> = Vec::new();
                let mut i = 0;
                while i < pts.len() {
                    let step = pts[i].0;
                    let mut j = i;
                    let mut sum = 0.0;
                    while j < pts.len() && pts[j].0 == step {
                        sum += pts[j].1;
                        j += 1;
                    }
                    steps.push(step);
                    values.push(sum / (j - i) as f64);
                    i = j;
                }
                FourRoomsCurve {
                    method,
                    steps,
                    values,
                }
            })
            .collect();
        Ok(curves)
    }
}

/// A CSV file with a header, read record by record.
struct CsvFile {
    path: PathBuf,
    headers: csv::StringRecord,
    reader: csv::Reader<std::fs::File>,
    record: csv::StringRecord,
}

impl CsvFile {
    fn open(path: &Path) -> Result<Self, ReportError> {
        let file = std::fs::File::open(path).map_err(|source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(file);
        let headers = reader
            .headers()
            .map_err(|source| ReportError::Csv {
                path: path.to_path_buf(),
                source,
            })?
            .clone();
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            reader,
            record: csv::StringRecord::new(),
        })
    }

    fn column(&self, name: &'static str) -> Result<(usize, &'static str), ReportError> {
        self.headers
            .iter()
            .position(|h| h.trim() == name)
            .map(|i| (i, name))
            .ok_or_else(|| ReportError::MissingColumn {
                path: self.path.clone(),
                column: name,
            })
    }

    /// The next record with its 1-based line number, or `None` at the end.
    fn next_record(&mut self) -> Result<Option<(u64, &csv::StringRecord)>, ReportError> {
        let more = self
            .reader
            .read_record(&mut self.record)
            .map_err(|source| ReportError::Csv {
                path: self.path.clone(),
                source,
            })?;
        if !more {
            return Ok(None);
        }
        let line = self.record.position().map_or(0, csv::Position::line);
        Ok(Some((line, &self.record)))
    }
}

fn parse_finite(
    path: &Path,
    line: u64,
    column: &'static str,
    text: &str,
) -> Result<f64, ReportError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(ReportError::InvalidField {
            path: path.to_path_buf(),
            line,
            column,
            value: text.to_string(),
            reason: "expected a finite number",
        }),
    }
}

fn parse_seed(
    path: &Path,
    line: u64,
    column: &'static str,
    text: &str,
) -> Result<u32, ReportError> {
    let trimmed = text.trim();
    if let Ok(seed) = trimmed.parse::<u32>() {
        return Ok(seed);
    }
    match trimmed.parse::<f64>() {
        Ok(v) if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) => Ok(v as u32),
        _ => Err(ReportError::InvalidField {
            path: path.to_path_buf(),
            line,
            column,
            value: text.to_string(),
            reason: "expected a non-negative integer seed",
        }),
    }
}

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
    fn new(value: f64, ci: ConfidenceInterval) -> Self {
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
struct Series {
    env: PaperEnv,
    method: String,
    seed: u32,
    values: Vec<f64>,
    synthetic: bool,
}

/// Mean of the last `k` elements of `values` after `f`, summed left to right like pandas.
fn tail_mean(values: &[f64], k: usize, f: impl Fn(f64) -> f64) -> f64 {
    let start = values.len().saturating_sub(k);
    let tail = &values[start..];
    tail.iter().map(|&v| f(v)).sum::<f64>() / tail.len() as f64
}

fn normalise(v: f64, (low, high): (f64, f64)) -> f64 {
    (v - low) / (high - low)
}

fn matrix_of(scores: &[TaskScores], method: &str) -> Vec<Vec<f64>> {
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
fn competition_ranks(values: &[f64]) -> Vec<usize> {
    values
        .iter()
        .map(|&v| 1 + values.iter().filter(|&&other| other > v + 1e-9).count())
        .collect()
}

/// Orders method names: [`methods::ORDER`] first, then the rest alphabetically.
fn ordered_methods<'a>(names: impl Iterator<Item = &'a str>) -> Vec<String> {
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
struct Streams {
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

    /// A Markdown rendering: the per-environment table, the aggregate ranking, Figure 6, the
    /// synthetic draws and the 4rooms numbers.
    pub fn to_markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# RISC paper numbers (recomputed from the published curves)\n"
        );
        let _ = writeln!(
            out,
            "## Per-environment final scores (raw; windows TM 3M, SD 5M, SP 7M, Minitaur 5M)\n"
        );
        let _ = writeln!(
            out,
            "Mean over seeds of the mean of each seed's last {} evaluations, [95% percentile \
             bootstrap CI over seeds, {} resamples], #rank (ties share). Success fraction for \
             the sparse tasks, return for Minitaur.\n",
            self.config.num_to_average, self.config.table_reps
        );
        write_table(&mut out, &self.main);
        let _ = writeln!(
            out,
            "\n## Aggregate normalised scores (Figure 4, left)\n\nIQM and mean over the tasks × \
             seeds matrix of min–max normalised scores, [95% stratified-bootstrap CI, {} \
             resamples].\n",
            self.config.aggregate_reps
        );
        write_aggregates(&mut out, &self.main, None);
        let ranking: Vec<&str> = self
            .main
            .aggregates
            .iter()
            .map(|a| a.method.as_str())
            .collect();
        let _ = writeln!(out, "\nRanking by IQM: {}.", ranking.join(" > "));
        let _ = writeln!(
            out,
            "\n## Ablations (Figure 6; windows TM 500k, SD 1M, SP 7M, Minitaur 5M)\n"
        );
        let fig6: Vec<&AggregateRow> = methods::FIG6
            .iter()
            .filter_map(|m| self.ablation.aggregate(m))
            .collect();
        write_aggregate_rows(&mut out, &fig6, Some(&self.ablation));
        let _ = writeln!(out, "\nPer-environment scores at the Figure 6 windows:\n");
        write_table(&mut out, &self.ablation);
        let _ = writeln!(out, "\n## Synthetic Minitaur baselines\n");
        let _ = writeln!(
            out,
            "`np.random.default_rng([i]).normal(mean, std, 5)`, the candidate `i` with the best \
             normalised aggregate mean kept (bit-exact NumPy replica).\n"
        );
        let _ = writeln!(out, "| window | method | given | kept i | draws |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for (label, window) in [("Fig. 4", &self.main), ("Fig. 6", &self.ablation)] {
            for draw in &window.synthetic {
                let values: Vec<String> = draw.values.iter().map(|v| format!("{v:.2}")).collect();
                let _ = writeln!(
                    out,
                    "| {label} | {} | {}±{} | {} | {} |",
                    draw.baseline.method,
                    draw.baseline.mean,
                    draw.baseline.std,
                    draw.rng_seed,
                    values.join(", ")
                );
            }
        }
        let _ = writeln!(
            out,
            "\n## 4rooms optimal-Q percentage gap (Figure 3, bottom)\n"
        );
        let _ = writeln!(
            out,
            "| method | first 5k steps | 30k–35k steps | last 5k steps |"
        );
        let _ = writeln!(out, "|---|---|---|---|");
        for s in &self.four_rooms {
            let f = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{v:.1}%"));
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} |",
                s.method,
                f(s.first_5k_mean),
                f(s.steps_30k_35k_mean),
                f(s.last_5k_mean)
            );
        }
        out
    }

    /// A long-format CSV with columns `table,task,method,seed,step,metric,value,ci_low,ci_high`
    /// (empty where not applicable), readable with `pandas.read_csv` without glue.
    ///
    /// Tables (`fig4_*` at the Figure 4 windows, `fig6_*` at the Figure 6 ones):
    /// `*_per_env` (metrics `mean` with CI, `rank`, `seeds`, or `given_mean` / `given_std`),
    /// `*_seed_scores` (per seed: `raw`, `normalised`, `synthetic` 0/1 — rebuild rliable's
    /// score dicts from these), `*_aggregate` (task `all`: `iqm`, `mean` with CIs, `tasks`,
    /// `rank`), `*_improvement` (`p_risc_gt_y` with CI), `*_synthetic` (`rng_seed`,
    /// `selection_score`, per-seed `draw`), `*_bounds` (`min`, `max`), `fig3_four_rooms`
    /// (`first_5k_mean`, `steps_30k_35k_mean`, `last_5k_mean`) and `fig3_four_rooms_curve`
    /// (per step: `optimal_pd`, `optimal_pd_smoothed`).
    pub fn to_long_csv(&self) -> String {
        let mut out = String::from("table,task,method,seed,step,metric,value,ci_low,ci_high\n");
        for (prefix, window) in [("fig4", &self.main), ("fig6", &self.ablation)] {
            write_window_csv(&mut out, prefix, window);
        }
        for s in &self.four_rooms {
            for (metric, value) in [
                ("first_5k_mean", s.first_5k_mean),
                ("steps_30k_35k_mean", s.steps_30k_35k_mean),
                ("last_5k_mean", s.last_5k_mean),
            ] {
                if let Some(v) = value {
                    csv_row(
                        &mut out,
                        "fig3_four_rooms",
                        "4rooms",
                        &s.method,
                        None,
                        None,
                        metric,
                        v,
                        None,
                    );
                }
            }
            for ((step, value), smoothed) in s.steps.iter().zip(&s.values).zip(&s.smoothed) {
                for (metric, v) in [("optimal_pd", *value), ("optimal_pd_smoothed", *smoothed)] {
                    csv_row(
                        &mut out,
                        "fig3_four_rooms_curve",
                        "4rooms",
                        &s.method,
                        None,
                        Some(*step),
                        metric,
                        v,
                        None,
                    );
                }
            }
        }
        out
    }
}

fn window_report(
    data: &PaperData,
    windows: Windows,
    config: &ReportConfig,
    streams: &mut Streams,
) -> Result<WindowReport, ReportError> {
    let k = config.num_to_average;
    // 1. Window.
    let mut series: Vec<Series> = data
        .runs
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
        .collect();
    let mut bounds: [Option<(f64, f64)>; 4] = [None; 4];
    for s in &series {
        for &v in &s.values {
            let b = &mut bounds[s.env.index()];
            *b = Some(b.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
        }
    }
    // 2. Synthetic Minitaur baselines.
    let mut synthetic = Vec::new();
    for baseline in SyntheticBaseline::MINITAUR {
        let has_real = series
            .iter()
            .any(|s| s.env == PaperEnv::Minitaur && s.method == baseline.method);
        if has_real || config.synthetic_candidates == 0 || config.synthetic_seeds == 0 {
            continue;
        }
        // The method's other tasks: per-seed normalised scores with fixed bounds.
        let mut other_tasks: Vec<(PaperEnv, Vec<f64>)> = Vec::new();
        for env in PaperEnv::RLIABLE_ORDER {
            if env == PaperEnv::Minitaur {
                continue;
            }
            let mut seeds: Vec<(u32, f64)> = Vec::new();
            if let Some(b) = bounds[env.index()] {
                for s in series
                    .iter()
                    .filter(|s| s.env == env && s.method == baseline.method)
                {
                    seeds.push((s.seed, tail_mean(&s.values, k, |v| normalise(v, b))));
                }
            }
            if !seeds.is_empty() {
                seeds.sort_by_key(|(seed, _)| *seed);
                other_tasks.push((env, seeds.into_iter().map(|(_, v)| v).collect()));
            }
        }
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
            // Tasks in rliable's order: Minitaur first.
            let mut matrix: Vec<Vec<f64>> = Vec::with_capacity(1 + other_tasks.len());
            matrix.push(draw.iter().map(|&v| normalise(v, (lo, hi))).collect());
            matrix.extend(other_tasks.iter().map(|(_, seeds)| seeds.clone()));
            let Some(score) = aggregate_mean(&matrix) else {
                continue;
            };
            if best.as_ref().is_none_or(|(b, _, _)| score > *b) {
                best = Some((score, i, draw));
            }
        }
        if let Some((score, i, draw)) = best {
            for (seed, &v) in draw.iter().enumerate() {
                let b = &mut bounds[PaperEnv::Minitaur.index()];
                *b = Some(b.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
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
    }
    // 3. Normalisation bounds.
    let mut env_bounds = Vec::new();
    for env in PaperEnv::ALL {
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
        env_bounds.push(EnvBounds { env, min, max });
    }
    // 4. Per-seed scores.
    let method_names = ordered_methods(series.iter().map(|s| s.method.as_str()));
    let mut scores: Vec<TaskScores> = Vec::new();
    for method in &method_names {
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
    // 6. Per-environment table (raw units).
    let mut table: Vec<TableRow> = method_names
        .iter()
        .map(|method| TableRow {
            method: method.clone(),
            cells: [Cell::Missing; 4],
        })
        .collect();
    for (row, method) in table.iter_mut().zip(&method_names) {
        for env in PaperEnv::ALL {
            let Some(task) = scores.iter().find(|t| t.env == env && &t.method == method) else {
                continue;
            };
            if task.seeds.iter().any(|s| s.synthetic) {
                if let Some(b) = SyntheticBaseline::MINITAUR
                    .iter()
                    .find(|b| b.method == method)
                {
                    row.cells[env.index()] = Cell::Given {
                        mean: b.mean,
                        std: b.std,
                    };
                }
                continue;
            }
            let raw: Vec<f64> = task.seeds.iter().map(|s| s.raw).collect();
            let m = mean(&raw).unwrap_or(f64::NAN);
            let ci = percentile_bootstrap_ci(
                &raw,
                |s| mean(s).unwrap_or(f64::NAN),
                config.table_reps,
                config.confidence,
                &mut streams.next_rng(),
            )?;
            row.cells[env.index()] = Cell::Measured {
                mean: m,
                ci_low: ci.low,
                ci_high: ci.high,
                rank: 0,
                seeds: raw.len(),
            };
        }
    }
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
    // 5. Aggregates.
    let iqm_of = |m: &[Vec<f64>]| aggregate_iqm(m).unwrap_or(f64::NAN);
    let mean_of = |m: &[Vec<f64>]| aggregate_mean(m).unwrap_or(f64::NAN);
    let mut aggregates = Vec::new();
    for method in &method_names {
        let matrix = matrix_of(&scores, method);
        if matrix.is_empty() {
            continue;
        }
        let iqm_ci = stratified_bootstrap_ci(
            &matrix,
            iqm_of,
            config.aggregate_reps,
            config.confidence,
            &mut streams.next_rng(),
        )?;
        let mean_ci = stratified_bootstrap_ci(
            &matrix,
            mean_of,
            config.aggregate_reps,
            config.confidence,
            &mut streams.next_rng(),
        )?;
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
    // 7. P(RISC > Y).
    let risc_tasks: Vec<PaperEnv> = scores
        .iter()
        .filter(|t| t.method == methods::RISC)
        .map(|t| t.env)
        .collect();
    if risc_tasks.is_empty() {
        return Err(ReportError::MissingData {
            what: format!("no `{}` runs within the windows", methods::RISC),
        });
    }
    let risc = matrix_of(&scores, methods::RISC);
    let mut improvement = Vec::new();
    for method in method_names.iter().filter(|m| *m != methods::RISC) {
        let tasks: Vec<PaperEnv> = scores
            .iter()
            .filter(|t| &t.method == method)
            .map(|t| t.env)
            .collect();
        if tasks != risc_tasks {
            continue;
        }
        let y = matrix_of(&scores, method);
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

fn four_rooms_summary(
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

/// Formats with `decimals` decimals, without a negative zero.
fn fixed(value: f64, decimals: usize) -> String {
    let s = format!("{value:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn write_table(out: &mut String, window: &WindowReport) {
    let _ = writeln!(
        out,
        "| method | Tabletop | Sawyer Door | Sawyer Peg | Minitaur |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for row in &window.table {
        let cells: Vec<String> = PaperEnv::ALL
            .iter()
            .map(|&env| {
                let decimals = if env.is_success_fraction() { 2 } else { 0 };
                match *row.cell(env) {
                    Cell::Measured {
                        mean,
                        ci_low,
                        ci_high,
                        rank,
                        ..
                    } => {
                        if ci_high > ci_low {
                            format!(
                                "{} [{}, {}] #{rank}",
                                fixed(mean, decimals),
                                fixed(ci_low, decimals),
                                fixed(ci_high, decimals)
                            )
                        } else {
                            format!("{} #{rank}", fixed(mean, decimals))
                        }
                    }
                    Cell::Given { mean, std } => format!("({mean}±{std} given)"),
                    Cell::Missing => "—".to_string(),
                }
            })
            .collect();
        let _ = writeln!(out, "| {} | {} |", row.method, cells.join(" | "));
    }
}

fn write_aggregates(out: &mut String, window: &WindowReport, improvement: Option<&WindowReport>) {
    let rows: Vec<&AggregateRow> = window.aggregates.iter().collect();
    write_aggregate_rows(out, &rows, improvement);
}

fn write_aggregate_rows(
    out: &mut String,
    rows: &[&AggregateRow],
    improvement: Option<&WindowReport>,
) {
    let est = |e: &Estimate| {
        format!(
            "{} [{}, {}]",
            fixed(e.value, 3),
            fixed(e.ci_low, 3),
            fixed(e.ci_high, 3)
        )
    };
    if improvement.is_some() {
        let _ = writeln!(
            out,
            "| method | tasks | IQM [95% CI] | Mean [95% CI] | P(RISC > Y) [95% CI] |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
    } else {
        let _ = writeln!(
            out,
            "| rank | method | tasks | IQM [95% CI] | Mean [95% CI] |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
    }
    for row in rows {
        match improvement {
            Some(window) => {
                let p = window
                    .improvement_over(&row.method)
                    .map_or_else(|| "—".to_string(), |r| est(&r.probability));
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {p} |",
                    row.method,
                    row.tasks,
                    est(&row.iqm),
                    est(&row.mean)
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} |",
                    row.rank,
                    row.method,
                    row.tasks,
                    est(&row.iqm),
                    est(&row.mean)
                );
            }
        }
    }
}

/// Quotes a CSV field if needed.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn csv_number(value: f64) -> String {
    if value.is_nan() {
        "NaN".to_string()
    } else {
        format!("{value}")
    }
}

#[allow(clippy::too_many_arguments)]
fn csv_row(
    out: &mut String,
    table: &str,
    task: &str,
    method: &str,
    seed: Option<u32>,
    step: Option<f64>,
    metric: &str,
    value: f64,
    ci: Option<(f64, f64)>,
) {
    let seed = seed.map_or_else(String::new, |s| s.to_string());
    let step = step.map_or_else(String::new, csv_number);
    let (low, high) = ci.map_or_else(
        || (String::new(), String::new()),
        |(l, h)| (csv_number(l), csv_number(h)),
    );
    let _ = writeln!(
        out,
        "{},{},{},{seed},{step},{},{},{low},{high}",
        csv_field(table),
        csv_field(task),
        csv_field(method),
        csv_field(metric),
        csv_number(value)
    );
}

fn write_window_csv(out: &mut String, prefix: &str, window: &WindowReport) {
    let t = |name: &str| format!("{prefix}_{name}");
    for row in &window.table {
        for env in PaperEnv::ALL {
            let task = env.csv_name();
            match *row.cell(env) {
                Cell::Measured {
                    mean,
                    ci_low,
                    ci_high,
                    rank,
                    seeds,
                } => {
                    let table = t("per_env");
                    csv_row(
                        out,
                        &table,
                        task,
                        &row.method,
                        None,
                        None,
                        "mean",
                        mean,
                        Some((ci_low, ci_high)),
                    );
                    csv_row(
                        out,
                        &table,
                        task,
                        &row.method,
                        None,
                        None,
                        "rank",
                        rank as f64,
                        None,
                    );
                    csv_row(
                        out,
                        &table,
                        task,
                        &row.method,
                        None,
                        None,
                        "seeds",
                        seeds as f64,
                        None,
                    );
                }
                Cell::Given { mean, std } => {
                    let table = t("per_env");
                    csv_row(
                        out,
                        &table,
                        task,
                        &row.method,
                        None,
                        None,
                        "given_mean",
                        mean,
                        None,
                    );
                    csv_row(
                        out,
                        &table,
                        task,
                        &row.method,
                        None,
                        None,
                        "given_std",
                        std,
                        None,
                    );
                }
                Cell::Missing => {}
            }
        }
    }
    let table = t("seed_scores");
    for task in &window.scores {
        for s in &task.seeds {
            let env = task.env.csv_name();
            csv_row(
                out,
                &table,
                env,
                &task.method,
                Some(s.seed),
                None,
                "raw",
                s.raw,
                None,
            );
            csv_row(
                out,
                &table,
                env,
                &task.method,
                Some(s.seed),
                None,
                "normalised",
                s.normalised,
                None,
            );
            csv_row(
                out,
                &table,
                env,
                &task.method,
                Some(s.seed),
                None,
                "synthetic",
                f64::from(u8::from(s.synthetic)),
                None,
            );
        }
    }
    let table = t("aggregate");
    for a in &window.aggregates {
        csv_row(
            out,
            &table,
            "all",
            &a.method,
            None,
            None,
            "iqm",
            a.iqm.value,
            Some((a.iqm.ci_low, a.iqm.ci_high)),
        );
        csv_row(
            out,
            &table,
            "all",
            &a.method,
            None,
            None,
            "mean",
            a.mean.value,
            Some((a.mean.ci_low, a.mean.ci_high)),
        );
        csv_row(
            out,
            &table,
            "all",
            &a.method,
            None,
            None,
            "tasks",
            a.tasks as f64,
            None,
        );
        csv_row(
            out,
            &table,
            "all",
            &a.method,
            None,
            None,
            "rank",
            a.rank as f64,
            None,
        );
    }
    let table = t("improvement");
    for r in &window.improvement {
        let p = &r.probability;
        csv_row(
            out,
            &table,
            "all",
            &r.method,
            None,
            None,
            "p_risc_gt_y",
            p.value,
            Some((p.ci_low, p.ci_high)),
        );
    }
    let table = t("synthetic");
    for d in &window.synthetic {
        let env = PaperEnv::Minitaur.csv_name();
        let m = d.baseline.method;
        csv_row(
            out,
            &table,
            env,
            m,
            None,
            None,
            "rng_seed",
            d.rng_seed as f64,
            None,
        );
        csv_row(
            out,
            &table,
            env,
            m,
            None,
            None,
            "selection_score",
            d.selection_score,
            None,
        );
        csv_row(
            out,
            &table,
            env,
            m,
            None,
            None,
            "given_mean",
            d.baseline.mean,
            None,
        );
        csv_row(
            out,
            &table,
            env,
            m,
            None,
            None,
            "given_std",
            d.baseline.std,
            None,
        );
        for (seed, &v) in d.values.iter().enumerate() {
            let seed = u32::try_from(seed).unwrap_or(u32::MAX);
            csv_row(out, &table, env, m, Some(seed), None, "draw", v, None);
        }
    }
    let table = t("bounds");
    for b in &window.bounds {
        csv_row(
            out,
            &table,
            b.env.csv_name(),
            "",
            None,
            None,
            "min",
            b.min,
            None,
        );
        csv_row(
            out,
            &table,
            b.env.csv_name(),
            "",
            None,
            None,
            "max",
            b.max,
            None,
        );
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn env_names_round_trip() {
        for env in PaperEnv::ALL {
            assert_eq!(PaperEnv::from_csv_name(env.csv_name()), Some(env));
        }
        assert_eq!(PaperEnv::from_csv_name("Franka Kitchen"), None);
        assert_eq!(Windows::FIG6.limit(PaperEnv::Tabletop), 500_000.0);
    }

    #[test]
    fn ranks_share_ties() {
        assert_eq!(
            competition_ranks(&[1.0, 1.0, 0.5, 1.0, 0.0]),
            vec![1, 1, 4, 1, 5]
        );
        assert_eq!(competition_ranks(&[0.2, 0.2 + 1e-12, 0.3]), vec![2, 2, 1]);
    }

    #[test]
    fn tail_mean_uses_last_k() {
        assert_eq!(tail_mean(&[9.0, 1.0, 2.0, 3.0], 3, |v| v), 2.0);
        assert_eq!(tail_mean(&[4.0], 5, |v| 2.0 * v), 8.0);
    }

    #[test]
    fn fixed_has_no_negative_zero() {
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(-367.6, 0), "-368");
        assert_eq!(fixed(0.155, 3), "0.155");
    }

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    fn scratch_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("risc-report-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn load_errors_name_the_file_line_and_column() {
        let dir = scratch_dir("errors");
        let header = "train_step,returns,method,source,environment,seed\n";
        write(
            &dir,
            "bad_env.csv",
            &format!("{header}10000.0,0.5,RISC (ours),risc,Kitchen,0\n"),
        );
        match PaperData::load_runs_csv(dir.join("bad_env.csv")) {
            Err(ReportError::InvalidField {
                line,
                column,
                value,
                ..
            }) => {
                assert_eq!(
                    (line, column, value.as_str()),
                    (2, "environment", "Kitchen")
                );
            }
            other => panic!("{other:?}"),
        }
        write(
            &dir,
            "bad_num.csv",
            &format!(
                "{header}10000.0,0.5,RISC (ours),risc,Minitaur,0\n2.0,abc,RISC (ours),risc,Minitaur,0\n"
            ),
        );
        match PaperData::load_runs_csv(dir.join("bad_num.csv")) {
            Err(ReportError::InvalidField { line, column, .. }) => {
                assert_eq!((line, column), (3, "returns"))
            }
            other => panic!("{other:?}"),
        }
        write(
            &dir,
            "bad_seed.csv",
            &format!("{header}1.0,0.5,RISC (ours),risc,Minitaur,1.5\n"),
        );
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("bad_seed.csv")),
            Err(ReportError::InvalidField { column: "seed", .. })
        ));
        write(&dir, "no_col.csv", "train_step,returns,method\n1,2,x\n");
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("no_col.csv")),
            Err(ReportError::MissingColumn { column: "seed", .. })
        ));
        write(&dir, "empty.csv", header);
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("empty.csv")),
            Err(ReportError::EmptyFile { .. })
        ));
        write(&dir, "ragged.csv", &format!("{header}1.0,0.5\n"));
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("ragged.csv")),
            Err(ReportError::Csv { .. })
        ));
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("absent.csv")),
            Err(ReportError::Io { .. })
        ));
        assert!(matches!(
            PaperData::load(dir.join("nowhere")),
            Err(ReportError::Io { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A tiny synthetic data set exercises the whole pipeline, including a run that stops
    /// early, the synthetic draws and the CSV/Markdown writers.
    #[test]
    fn tiny_pipeline() {
        let dir = scratch_dir("tiny");
        let mut risc = String::from("train_step,returns,method,source,environment,seed\n");
        let mut baselines = String::from("returns,train_step,method,seed,environment,source\n");
        for env in PaperEnv::ALL {
            for seed in 0..3 {
                for step in 1..=8 {
                    let x = f64::from(step) / 8.0 * (1.0 + f64::from(seed) / 10.0);
                    let v = if env == PaperEnv::Minitaur {
                        -1000.0 + 800.0 * x
                    } else {
                        x.min(1.0)
                    };
                    let _ = writeln!(
                        risc,
                        "{},{v},RISC (ours),risc,{},{seed}",
                        f64::from(step) * 1e5,
                        env.csv_name()
                    );
                    if env != PaperEnv::Minitaur && step <= 6 {
                        let _ = writeln!(
                            baselines,
                            "{},{},FBRL,{seed},{},baseline",
                            v / 2.0,
                            f64::from(step) * 1e5,
                            env.csv_name()
                        );
                    }
                }
            }
        }
        write(&dir, PaperData::RISC_CSV, &risc);
        write(&dir, PaperData::BASELINES_CSV, &baselines);
        write(
            &dir,
            PaperData::FOUR_ROOMS_CSV,
            "train_step,forward_agent/optimal_pd,method,source\n10,80,RISC,risc\n10,60,RISC,risc\n6000,10,RISC,risc\n",
        );
        let data = PaperData::load(&dir).unwrap();
        assert_eq!(data.four_rooms[0].steps, vec![10.0, 6000.0]);
        assert_eq!(data.four_rooms[0].values, vec![70.0, 10.0]);
        let config = ReportConfig {
            table_reps: 200,
            aggregate_reps: 200,
            synthetic_candidates: 20,
            ..ReportConfig::default()
        };
        let report = PaperReport::compute(&data, &config).unwrap();
        // As in the paper, all four baselines get synthetic Minitaur seeds, in order (even
        // Episodic, Naive and R3L, which have no other data here).
        let added: Vec<&str> = report
            .main
            .synthetic
            .iter()
            .map(|d| d.baseline.method)
            .collect();
        assert_eq!(
            added,
            [
                methods::EPISODIC,
                methods::NAIVE,
                methods::R3L,
                methods::FBRL
            ]
        );
        let fbrl = report.main.row(methods::FBRL).unwrap();
        assert!(matches!(fbrl.cell(PaperEnv::Minitaur), Cell::Given { .. }));
        let risc_row = report.main.row(methods::RISC).unwrap();
        assert!(matches!(
            risc_row.cell(PaperEnv::Tabletop),
            Cell::Measured { rank: 1, .. }
        ));
        let rank = |m: &str| report.main.aggregate(m).unwrap().rank;
        assert!(rank(methods::RISC) < rank(methods::FBRL));
        assert_eq!(report.main.aggregate(methods::FBRL).unwrap().tasks, 4);
        assert!(report.main.improvement_over(methods::FBRL).is_some());
        // The Fig. 6 window cuts Tabletop at 500k: 5 evaluations of each run remain.
        let md = report.to_markdown();
        assert!(md.contains("| RISC (ours) |"));
        let csv = report.to_long_csv();
        assert!(csv.starts_with("table,task,method,seed,step,metric,value,ci_low,ci_high\n"));
        let columns = csv
            .lines()
            .map(|l| l.split(',').count())
            .collect::<Vec<_>>();
        assert!(columns.iter().all(|&c| c == 9), "ragged CSV");
        assert!(csv.contains("fig4_aggregate,all,RISC (ours),,,iqm,"));
        assert_eq!(report.four_rooms[0].last_5k_mean, Some(10.0));
        let bad = ReportConfig {
            num_to_average: 0,
            ..config
        };
        assert!(PaperReport::compute(&data, &bad).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
