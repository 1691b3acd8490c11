//! The reset-free controller: one unbroken run of a forward and a backward agent.
//!
//! [`Controller`] is the loop, written once; a [`Task`] (the env and what the run measures
//! about it) and a [`Learner`] (one goal-conditioned agent) are what it drives, and
//! [`MethodParts`] is what a method is made of. [`Run`] is a run of either task family
//! (4rooms with DQN, [`Trainer`]; the continuous tasks with SAC, [`ContinuousTrainer`]):
//! what the CLI, the sweeps, the checkpoints and the playground hold. A [`Snapshot`] is
//! the part of a run a viewer needs at one step (the deployed policy and the critics its
//! maps draw), written into the run directory every `snapshot_frequency` steps.

mod any_run;
mod checkpoint;
mod continuous;
mod controller;
mod counters;
mod deployment;
mod evaluator;
mod grid;
mod hindsight;
mod phase;
mod snapshot;
mod task;

pub use crate::config::{
    BackwardReward, Directions, GoalChoice, MethodParts, Relabel, Resets, Sharing, SwitchRule,
};
pub use any_run::Run;
pub use checkpoint::{
    BUILD, Checkpoint, Checkpointed, load_checkpoint, load_checkpoint_as, save_checkpoint,
};
pub use continuous::{ContinuousTrainer, SacTask};
pub use controller::{Controller, Divergence, PendingStep, StepReport};
pub use counters::Counters;
pub use deployment::Deployment;
pub use evaluator::Evaluator;
pub use grid::{GridTask, Trainer, ValueMaps};
pub use hindsight::Hindsight;
pub use phase::Phase;
pub use snapshot::{SNAPSHOT_FORMAT, Snapshot, Tensor, tensor_values};
pub use task::{Action, Agents, DemoEpisode, Goal, Learner, State, Task, Transition};
