//! [`Phase`]: the acting controller, its goal and its length so far (`GCAgentState` of the
//! original's `risc/agents/gc_rf_agent.py`, without the logging fields).

use crate::env::{Cell, Direction};
use serde::{Deserialize, Serialize};

/// The current phase; `G` is the task's goal type (a 4rooms [`Cell`] by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phase<G = Cell> {
    /// Acting controller.
    pub direction: Direction,
    /// The phase goal; `None` until the phase's first act.
    pub goal: Option<G>,
    /// Steps taken in this phase.
    pub steps: u32,
}

impl<G: Copy> Copy for Phase<G> {}

impl<G> Phase<G> {
    /// A phase in `direction` that has not acted yet.
    pub fn new(direction: Direction) -> Self {
        Self {
            direction,
            goal: None,
            steps: 0,
        }
    }
}
