//! `risc.report` and `risc.plot`: the library's report and figures of run directories
//! ([`risc::figures`]), exactly what `risc report` and `risc plot` write.

use super::py_err;
use pyo3::prelude::*;
use risc::figures::{RunsOptions, write_all, write_paper_report, write_runs_report};
use std::path::PathBuf;

/// Writes `risc report`'s tables and figures of `runs` (run or sweep directories) to `out`
/// and returns `runs.md`'s text; with `paper`, first the paper's own table from its raw
/// curves (`paper.md`), whose text leads the return value.
#[pyfunction]
#[pyo3(signature = (runs, out, paper = None, gap_step = 50_000, upto = u64::MAX, base = None, window = None, compare_paper = None))]
#[allow(clippy::too_many_arguments)]
pub fn report(
    py: Python<'_>,
    runs: Vec<PathBuf>,
    out: PathBuf,
    paper: Option<PathBuf>,
    gap_step: u64,
    upto: u64,
    base: Option<String>,
    window: Option<usize>,
    compare_paper: Option<PathBuf>,
) -> PyResult<String> {
    py.detach(|| {
        let mut text = String::new();
        if let Some(dir) = &paper {
            text.push_str(&write_paper_report(dir, &out)?);
        }
        if !runs.is_empty() {
            let opts = RunsOptions {
                gap_step,
                upto,
                base: base.as_deref(),
                window,
                compare_paper: compare_paper.as_deref(),
            };
            text.push_str(&write_runs_report(&runs, &out, &opts)?.markdown);
        }
        Ok(text)
    })
    .map_err(py_err)
}

/// Writes `risc plot`'s figures of `runs` to `out` (eval curves; on 4rooms the Figure 3
/// sheets at `steps` and the optimal-Q gap) and returns the files written.
#[pyfunction]
#[pyo3(signature = (runs, out, steps = Vec::new(), compare_paper = None))]
pub fn plot(
    py: Python<'_>,
    runs: Vec<PathBuf>,
    out: PathBuf,
    steps: Vec<u64>,
    compare_paper: Option<PathBuf>,
) -> PyResult<Vec<PathBuf>> {
    py.detach(|| write_all(&runs, &out, &steps, compare_paper.as_deref()))
        .map_err(py_err)
}
