//! [`Run`]: a reset-free run of any task, the one type the CLI, the sweep workers, the
//! checkpoints and the playground session drive.

use super::continuous::ContinuousTrainer;
use super::controller::{Controller, StepReport};
use super::counters::Counters;
use super::grid::Trainer;
use super::snapshot::Snapshot;
use super::task::Task;
use crate::config::ExperimentConfig;
use crate::env::Direction;
use crate::error::Result;
use crate::metrics::{BaselineDiagnostics, EvalRecord, WalkerDiagnostics};
use serde::{Deserialize, Serialize};

/// A run of 4rooms (DQN) or of a continuous task (SAC): the same [`Controller`] over
/// either task family.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Run {
    /// 4rooms.
    Grid(Box<Trainer>),
    /// A continuous task.
    Continuous(Box<ContinuousTrainer>),
}

/// Calls `$body` with `$c` bound to the controller inside `$run`, whichever family it is.
macro_rules! with_controller {
    ($run:expr, $c:ident => $body:expr) => {
        match $run {
            Run::Grid($c) => $body,
            Run::Continuous($c) => $body,
        }
    };
}

impl Run {
    /// A fresh run of `config` (validated by [`ExperimentConfig::resolve`]); the task
    /// decides the family.
    ///
    /// # Errors
    /// What building the task, its demos or the agents fails with.
    pub fn new(config: ExperimentConfig) -> Result<Self> {
        Ok(if config.env.task_kind().is_some() {
            Run::Continuous(Box::new(Controller::new(config)?))
        } else {
            Run::Grid(Box::new(Controller::new(config)?))
        })
    }

    /// What each agent's gradient steps run on (forward, then backward when separate): a
    /// GPU tape's name, or [`crate::metrics::CPU`].
    pub fn trains_on(&self) -> Vec<String> {
        match self {
            Run::Grid(_) => vec![crate::metrics::CPU.into()],
            Run::Continuous(c) => std::iter::once(c.forward_agent())
                .chain(c.backward_agent())
                .map(|a| {
                    a.device_name()
                        .unwrap_or_else(|| crate::metrics::CPU.into())
                })
                .collect(),
        }
    }

    /// The family's name as checkpoints record it (`"four-rooms"`, `"continuous"`).
    pub fn kind(&self) -> &'static str {
        fn kind<T: Task>(_: &Controller<T>) -> &'static str {
            T::KIND
        }
        with_controller!(self, c => kind(c))
    }

    /// The run's config (the effective one: what runs).
    pub fn config(&self) -> &ExperimentConfig {
        with_controller!(self, c => c.config())
    }

    /// Train steps done.
    pub fn steps_done(&self) -> u64 {
        with_controller!(self, c => c.steps_done())
    }

    /// Whether all train steps are done.
    pub fn finished(&self) -> bool {
        with_controller!(self, c => c.finished())
    }

    /// Running totals.
    pub fn counters(&self) -> Counters {
        with_controller!(self, c => c.counters())
    }

    /// The acting direction and the steps of the current phase.
    pub fn phase_progress(&self) -> (Direction, u32) {
        with_controller!(self, c => (c.phase().direction, c.phase().steps))
    }

    /// One train step.
    pub fn step(&mut self) -> StepReport {
        with_controller!(self, c => c.step())
    }

    /// The final evaluation (logged at `train_steps + 1`).
    pub fn final_eval(&mut self) -> EvalRecord {
        with_controller!(self, c => c.final_eval())
    }

    /// All evaluations so far as `(step, success, return)`.
    pub fn evals(&self) -> &[(u64, f64, f64)] {
        with_controller!(self, c => c.evals())
    }

    /// The networks a viewer needs at this step.
    pub fn snapshot(&self) -> Snapshot {
        with_controller!(self, c => c.snapshot())
    }

    /// Puts a snapshot's networks into this run's agents (see [`Controller::load_snapshot`]).
    ///
    /// # Errors
    /// A snapshot of another task, method or network size.
    pub fn load_snapshot(&mut self, snapshot: &Snapshot) -> Result<()> {
        with_controller!(self, c => c.load_snapshot(snapshot))
    }

    /// The deployed-policy evaluation as if after train step `step`, from the run's
    /// evaluation stream (a viewer's check of a loaded snapshot: it advances that stream).
    pub fn evaluate(&mut self, step: u64) -> EvalRecord {
        with_controller!(self, c => c.evaluate(step))
    }

    /// Threads per gradient step (never changes results).
    pub fn set_threads(&mut self, threads: usize) {
        with_controller!(self, c => c.set_threads(threads))
    }

    /// Re-creates scratch state after deserialisation.
    pub fn after_load(&mut self) {
        with_controller!(self, c => c.after_load())
    }

    /// Makes every agent whole before the run is saved (an agent training on a GPU reads
    /// its targets and optimiser state back).
    ///
    /// # Errors
    /// [`crate::Error::Compute`] from the device.
    pub fn before_save(&mut self) -> crate::error::Result<()> {
        with_controller!(self, c => c.before_save())
    }

    /// Env resets at the intervention horizon so far.
    pub fn num_interventions(&self) -> u64 {
        with_controller!(self, c => c.num_interventions())
    }

    /// The walker's falls and motor shutdowns (none for the other tasks).
    pub fn walker(&self) -> Option<WalkerDiagnostics> {
        with_controller!(self, c => c.walker())
    }

    /// The baselines' own diagnostics (MEDAL, VaPRL, R3L).
    pub fn baseline(&self) -> Option<BaselineDiagnostics> {
        with_controller!(self, c => c.baseline())
    }

    /// The agents' last gradient-step scalars, by agent and name
    /// ([`Controller::agent_scalars`]).
    pub fn agent_scalars(&self) -> Vec<(String, f32)> {
        with_controller!(self, c => c.agent_scalars())
    }

    /// The `(x, y)` of each entry of the Figure 3 maps, in order (4rooms only).
    pub fn fig3_cells(&self) -> Option<Vec<(u8, u8)>> {
        let layout = self.grid()?.layout();
        Some(layout.free_cells().iter().map(|c| (c.x, c.y)).collect())
    }

    /// Whether the run writes Figure 3 records (`fig3.jsonl`): 4rooms only.
    pub fn has_fig3(&self) -> bool {
        match self {
            Run::Grid(_) => true,
            Run::Continuous(_) => false,
        }
    }

    /// The 4rooms run, if it is one.
    pub fn grid(&self) -> Option<&Trainer> {
        match self {
            Run::Grid(t) => Some(t),
            Run::Continuous(_) => None,
        }
    }

    /// The 4rooms run, mutably.
    pub fn grid_mut(&mut self) -> Option<&mut Trainer> {
        match self {
            Run::Grid(t) => Some(t),
            Run::Continuous(_) => None,
        }
    }

    /// The continuous run, if it is one.
    pub fn continuous(&self) -> Option<&ContinuousTrainer> {
        match self {
            Run::Continuous(t) => Some(t),
            Run::Grid(_) => None,
        }
    }

    /// The continuous run, mutably.
    pub fn continuous_mut(&mut self) -> Option<&mut ContinuousTrainer> {
        match self {
            Run::Continuous(t) => Some(t),
            Run::Grid(_) => None,
        }
    }
}
