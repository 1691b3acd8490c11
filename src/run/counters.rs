//! [`Counters`]: a run's running totals.

use crate::env::{Direction, EpisodeEnd, Truncation};
use serde::{Deserialize, Serialize};

/// Running totals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Phases ended.
    pub phases: u64,
    /// Phases ended by a switch.
    pub switches: u64,
    /// Phases ended at the phase limit.
    pub phase_limits: u64,
    /// Forward phases that reached their goal.
    pub forward_successes: u64,
    /// Backward phases that reached their goal.
    pub backward_successes: u64,
    /// Env resets: interventions and episodic resets.
    pub resets: u64,
    /// Gradient steps taken.
    pub updates: u64,
}

impl Counters {
    /// Counts one phase that ended with `end` in `direction`. An env-horizon truncation
    /// (an intervention) counts as a phase but as neither a switch nor a phase limit.
    pub fn record(&mut self, end: EpisodeEnd, direction: Direction) {
        self.phases += 1;
        match (end, direction) {
            (EpisodeEnd::Terminated, Direction::Forward) => self.forward_successes += 1,
            (EpisodeEnd::Terminated, Direction::Backward) => self.backward_successes += 1,
            (EpisodeEnd::Truncated(Truncation::Switch), _) => self.switches += 1,
            (EpisodeEnd::Truncated(Truncation::PhaseLimit), _) => self.phase_limits += 1,
            (EpisodeEnd::Truncated(Truncation::EnvHorizon), _) => {}
        }
    }
}
