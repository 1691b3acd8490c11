//! [`RunTrainer`]: what the `risc train` loop (run files, checkpoints, summary) needs from a
//! trainer, so the 4rooms [`Trainer`] and the [`ContinuousTrainer`] share one driver.

use super::continuous::ContinuousTrainer;
use super::trainer::{Counters, StepReport, Trainer};
use crate::config::ExperimentConfig;
use crate::metrics::{EvalRecord, WalkerDiagnostics};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// A steppable, checkpointable reset-free run.
pub trait RunTrainer: Serialize + DeserializeOwned {
    /// The run's config.
    fn config(&self) -> &ExperimentConfig;
    /// Train steps done.
    fn steps_done(&self) -> u64;
    /// Whether all train steps are done.
    fn finished(&self) -> bool;
    /// Running totals.
    fn counters(&self) -> Counters;
    /// One train step.
    fn step(&mut self) -> StepReport;
    /// The final evaluation (logged at `train_steps + 1`).
    fn final_eval(&mut self) -> EvalRecord;
    /// All evaluations so far as `(step, success, return)`.
    fn evals(&self) -> &[(u64, f64, f64)];
    /// Threads per gradient step (never changes results).
    fn set_threads(&mut self, threads: usize);
    /// Re-creates scratch state after deserialisation.
    fn after_load(&mut self);
    /// Env resets at the intervention horizon so far (none by default).
    fn num_interventions(&self) -> u64 {
        0
    }
    /// The walker's falls and motor shutdowns (none for the other tasks).
    fn walker(&self) -> Option<WalkerDiagnostics> {
        None
    }
}

macro_rules! forward_run_trainer {
    ($t:ty, { $($extra:item)* }) => {
        impl RunTrainer for $t {
            fn config(&self) -> &ExperimentConfig {
                <$t>::config(self)
            }
            fn steps_done(&self) -> u64 {
                <$t>::steps_done(self)
            }
            fn finished(&self) -> bool {
                <$t>::finished(self)
            }
            fn counters(&self) -> Counters {
                <$t>::counters(self)
            }
            fn step(&mut self) -> StepReport {
                <$t>::step(self)
            }
            fn final_eval(&mut self) -> EvalRecord {
                <$t>::final_eval(self)
            }
            fn evals(&self) -> &[(u64, f64, f64)] {
                <$t>::evals(self)
            }
            fn set_threads(&mut self, threads: usize) {
                <$t>::set_threads(self, threads)
            }
            fn after_load(&mut self) {
                <$t>::after_load(self)
            }
            $($extra)*
        }
    };
}

forward_run_trainer!(Trainer, {});
forward_run_trainer!(ContinuousTrainer, {
    fn num_interventions(&self) -> u64 {
        ContinuousTrainer::num_interventions(self)
    }
    fn walker(&self) -> Option<WalkerDiagnostics> {
        ContinuousTrainer::walker(self)
    }
});
