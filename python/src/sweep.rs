//! `risc.sweep`: a sweep plan's runs on N threads of this process ([`risc::sweep`] with
//! [`Launcher::Thread`]): the same run directories, `sweep_status.json` and resumption as
//! `risc sweep`, whose workers are `risc train` processes.

use super::{interruptible, py_err};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use risc::sweep::{Launcher, Sweep, run_sweep};
use std::path::PathBuf;

/// Runs the plan at `plan` on `workers` threads (default: one per core) and returns
/// `sweep_status.json` as JSON text. Ctrl-C checkpoints the running runs and raises
/// `KeyboardInterrupt`; calling it again continues where it stopped.
#[pyfunction]
#[pyo3(signature = (plan, workers = None))]
pub fn sweep(py: Python<'_>, plan: PathBuf, workers: Option<usize>) -> PyResult<String> {
    if workers == Some(0) {
        return Err(PyValueError::new_err(
            "workers: 0 would run nothing; at least 1",
        ));
    }
    let loaded = Sweep::load(&plan).map_err(py_err)?;
    let workers = workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
    let (result, interrupted) = interruptible(py, "sweep", move |stop| {
        run_sweep(&loaded, workers, &Launcher::Thread, stop, &mut |_| {})
    })?;
    let end = result.map_err(py_err)?;
    if interrupted.is_some() {
        return Err(PyKeyboardInterrupt::new_err(format!(
            "interrupted: the running runs checkpointed, {} were not started; call risc.sweep \
             again to continue",
            end.not_started
        )));
    }
    serde_json::to_string(&end.status).map_err(|e| PyValueError::new_err(format!("status: {e}")))
}
