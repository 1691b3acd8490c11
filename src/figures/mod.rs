//! Figures and the report of run directories, as SVG and PNG: what `risc plot` and
//! `risc report` write, and what Python's `risc.report` and `risc.plot` call.
//!
//! - [`charts`]: line, band and map-sheet charts (plotters), the runs' eval curves and
//!   Figure 3 sheets ([`write_all`]).
//! - [`write_runs_report`]: per task × method tables (last-5 scores with bootstrap CIs,
//!   ranks, aggregates with P(X > Y)), learning curves, AUCs, IQM progress and the optimal-Q
//!   gap beside the paper's ([`crate::report`] computes the statistics).
//! - [`write_paper_report`]: the paper's own table from its raw curves.
//! - [`svg_png`]: every figure is written as SVG and rendered to PNG with `resvg` and egui's
//!   bundled fonts, so the PNG is the same on every machine.
//!
//! Behind the `figures` feature (plotters, resvg), natively: the core builds without it.

pub mod charts;
mod group_figures;
mod run_report;
pub mod svg_png;

pub use charts::{pick_steps, read_eval, read_evals, read_fig3, write_all};
pub use run_report::{RunsOptions, RunsReport, write_paper_report, write_runs_report};
pub use svg_png::{svg_to_png, write_svg_png};

use crate::error::{Error, Result};

/// What was being done when an error happened, as [`Error::Figure`] (the figure code's
/// counterpart of `anyhow::Context`).
pub(crate) trait Context<T> {
    /// The error, if any, as [`Error::Figure`] with `what`.
    fn context(self, what: &str) -> Result<T>;
    /// The error, if any, as [`Error::Figure`] with what `what` returns.
    fn with_context(self, what: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: std::fmt::Display> Context<T> for std::result::Result<T, E> {
    fn context(self, what: &str) -> Result<T> {
        self.map_err(|e| Error::figure(what, e.to_string()))
    }
    fn with_context(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| Error::figure(what(), e.to_string()))
    }
}
