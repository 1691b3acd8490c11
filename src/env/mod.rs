//! Environments: goal-conditioned tasks and the typed vocabulary of episode ends.
//!
//! Every task keeps its observation and its desired goal apart, and exposes
//! `success(s', g)` and `reward(s', g)` as pure functions, so that any transition can be
//! relabelled with the goal of the phase it belongs to (the reset-free controller gives
//! the forward and the backward agent different goals in the same world).

pub mod continuous;
pub mod demos;
pub mod door;
mod four_rooms;
pub mod hand2d;
pub mod minitaur;
pub mod peg;
pub mod point_mass;
mod reward;
pub mod scene;
mod scripted;
pub mod tabletop;
pub mod tabletop_physics;
mod task_row;

pub use continuous::{ContinuousTask, TaskDims, TaskKind, TaskOptions};
pub use four_rooms::{
    Action, CELLS as GRID_CELLS, Cell, FourRooms, FourRoomsLayout, SIZE as GRID_SIZE,
};
pub use reward::RewardType;
pub use task_row::{ContinuousRow, EnvName, TASKS, TaskRow};

use serde::{Deserialize, Serialize};

/// The two controllers of reset-free training.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Doing the task: goals are the task's goal states.
    Forward,
    /// Undoing it: goals are the task's initial states.
    Backward,
}

impl Direction {
    /// The other direction.
    pub fn flip(self) -> Self {
        match self {
            Direction::Forward => Direction::Backward,
            Direction::Backward => Direction::Forward,
        }
    }

    /// `"forward"` or `"backward"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Backward => "backward",
        }
    }

    /// The direction [`Direction::as_str`] names, if `label` is one.
    pub fn from_label(label: &str) -> Option<Self> {
        [Direction::Forward, Direction::Backward]
            .into_iter()
            .find(|d| d.as_str() == label)
    }
}

/// Why a phase or an episode was cut without reaching a terminal state.
///
/// Every truncation is *non-terminal*: the TD target bootstraps through it unless the
/// `bootstrap = "terminal"` ablation is selected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Truncation {
    /// The switcher decided to hand control to the other controller.
    Switch,
    /// The phase reached its step limit `M` (`phase_step_limit`).
    PhaseLimit,
    /// The environment's own horizon (an intervention follows: the env is reset).
    EnvHorizon,
}

/// How a phase or an episode ended (Gymnasium's terminated / truncated, with the reason).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
    /// The goal was reached: a true terminal state, no bootstrapping.
    Terminated,
    /// Cut short for the given reason.
    Truncated(Truncation),
}

impl EpisodeEnd {
    /// The label written to `phases.csv`.
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeEnd::Terminated => "success",
            EpisodeEnd::Truncated(Truncation::Switch) => "switch",
            EpisodeEnd::Truncated(Truncation::PhaseLimit) => "phase_limit",
            EpisodeEnd::Truncated(Truncation::EnvHorizon) => "env_horizon",
        }
    }

    /// The end [`EpisodeEnd::as_str`] labels, if `label` is one.
    pub fn from_label(label: &str) -> Option<Self> {
        [
            EpisodeEnd::Terminated,
            EpisodeEnd::Truncated(Truncation::Switch),
            EpisodeEnd::Truncated(Truncation::PhaseLimit),
            EpisodeEnd::Truncated(Truncation::EnvHorizon),
        ]
        .into_iter()
        .find(|e| e.as_str() == label)
    }
}
