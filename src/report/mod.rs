//! `risc report`: statistics and the reproduction of the RISC paper's headline numbers.
//!
//! - [`stats`]: pure statistics in the conventions of the paper's tooling (NumPy, SciPy,
//!   pandas and rliable): mean, standard error, IQM (25 % trimmed mean), percentile and
//!   stratified bootstrap confidence intervals, probability of improvement, the area under a
//!   learning curve and pandas' centred rolling mean. Every random function takes a
//!   caller-seeded `&mut impl rand::Rng`.
//! - [`paper`]: loads the paper's raw result curves (`assets/paper/*.csv`, from
//!   `chandar-lab/RISC/visualization/results/`) and recomputes, exactly as
//!   `visualization/create_figures.py` does, the per-environment table, the Figure 4 (left)
//!   aggregate IQM / mean with stratified-bootstrap CIs, the Figure 6 ablation IQMs and
//!   `P(RISC > Y)`, and the Figure 3 (bottom) 4rooms optimal-Q gap. The result is a typed
//!   [`PaperReport`] that renders to Markdown or to a long-format CSV.
//! - [`curves`]: learning curves aggregated over seeds (mean ± standard error per step, on
//!   differing step grids) and the area under each seed's curve (Figures 5 and 7).
//! - [`progress`]: the IQM-vs-training-progress curve of Figure 4 (right).
//! - [`numpy_rng`]: a bit-exact port of `np.random.default_rng([i]).normal(μ, σ, n)`
//!   (SeedSequence → PCG64 → NumPy's ziggurat), which the paper uses to draw its synthetic
//!   Minitaur baseline rows; with it the aggregate numbers match the original script to
//!   floating-point precision.
//!
//! All failures are reported through [`ReportError`], naming the file, line and column (or
//! the argument) that was wrong.

use std::path::PathBuf;

pub mod curves;
pub mod numpy_rng;
pub mod paper;
pub mod progress;
pub mod stats;
mod ziggurat;

pub use curves::{CurveMetric, MeanCurve, curve_area};
pub use numpy_rng::{NumpyGenerator, Pcg64, SeedSequence};
pub use paper::{
    AggregateRow, Cell, EnvBounds, Estimate, EvalPoint, FourRoomsCurve, FourRoomsSummary,
    ImprovementRow, PaperData, PaperEnv, PaperReport, ReportConfig, Run, SeedScore,
    SyntheticBaseline, SyntheticDraw, TableRow, TaskScores, WindowReport, Windows,
};
pub use progress::{ProgressPoint, ProgressTask, iqm_progress, progress_fractions, value_at};
pub use stats::{
    ConfidenceInterval, aggregate_iqm, aggregate_mean, area_under_curve, iqm, mean,
    percentile_bootstrap_ci, percentile_linear, probability_of_improvement, rolling_mean_centred,
    standard_error, stratified_bootstrap_ci, trimmed_mean,
};

/// Everything that can go wrong while loading paper data or computing statistics.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file is malformed (e.g. a row with the wrong number of fields).
    #[error("malformed CSV {path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The underlying error (it carries the line number).
        #[source]
        source: csv::Error,
    },
    /// A CSV header lacks a required column.
    #[error("{path}: missing column `{column}` in the header")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column that was expected.
        column: &'static str,
    },
    /// A CSV field could not be interpreted.
    #[error("{path}, line {line}, column `{column}`: invalid value {value:?} ({reason})")]
    InvalidField {
        /// The file.
        path: PathBuf,
        /// 1-based line number in the file (the header is line 1).
        line: u64,
        /// The column.
        column: &'static str,
        /// The offending text.
        value: String,
        /// What was expected.
        reason: &'static str,
    },
    /// A file holds no data rows.
    #[error("{path}: no data rows")]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// A statistic was asked of an empty input.
    #[error("empty input: {what}")]
    EmptyInput {
        /// What was empty.
        what: &'static str,
    },
    /// An argument is out of its domain.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The argument.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
    /// Two inputs that must have the same length do not.
    #[error("length mismatch in {what}: {left} vs {right}")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// The first length.
        left: usize,
        /// The second length.
        right: usize,
    },
    /// A bootstrap statistic returned NaN or ±∞ on some resample.
    #[error("the statistic for {what} is not finite on a bootstrap resample")]
    NonFiniteStatistic {
        /// Which computation.
        what: &'static str,
    },
    /// Min–max normalisation is impossible: every row of an environment has the same value.
    #[error("cannot normalise {env}: all returns equal {value}")]
    DegenerateNormalisation {
        /// The environment.
        env: String,
        /// The single value.
        value: f64,
    },
    /// Data that the paper's pipeline needs is absent.
    #[error("missing data: {what}")]
    MissingData {
        /// What is missing.
        what: String,
    },
}
