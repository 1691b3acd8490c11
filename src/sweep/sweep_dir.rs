//! [`Sweep`]: a plan read from its file, with its runs and its directory.

use super::run_state::RunState;
use crate::config::{RunSpec, SweepPlan};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// A plan read from its file, with its runs and output directory.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The plan.
    pub plan: SweepPlan,
    /// Its runs, in the plan's order.
    pub runs: Vec<RunSpec>,
    /// The sweep directory (the plan's `out`, else `runs/sweeps/<name>`).
    pub out: PathBuf,
}

impl Sweep {
    /// Reads and expands the plan at `plan_path`.
    ///
    /// # Errors
    /// I/O errors naming the file, and what [`SweepPlan::parse`] refuses.
    pub fn load(plan_path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(plan_path).map_err(|e| Error::io(plan_path, e))?;
        let plan = SweepPlan::parse(&text, &plan_path.display().to_string())?;
        let out = plan
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs/sweeps").join(&plan.name));
        let runs = plan.expand();
        Ok(Self { plan, runs, out })
    }

    /// The directory of `run`.
    pub fn dir(&self, run: &RunSpec) -> PathBuf {
        self.out.join(&run.name)
    }

    /// Where `run` stands.
    pub fn state(&self, run: &RunSpec) -> RunState {
        RunState::of(&self.dir(run))
    }

    /// `logs/<run>.log`.
    pub fn log(&self, run: &RunSpec) -> PathBuf {
        self.out.join("logs").join(format!("{}.log", run.name))
    }

    /// The run named `name`.
    ///
    /// # Errors
    /// [`Error::Config`] when the plan has no such run.
    pub fn run_named(&self, name: &str) -> Result<&RunSpec> {
        self.runs.iter().find(|r| r.name == name).ok_or_else(|| {
            Error::config(
                "run",
                name,
                &format!("one of the {} runs of the plan", self.runs.len()),
            )
        })
    }
}
