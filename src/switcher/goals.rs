//! `FBGoalGenerator` (`risc/agents/goal_generators.py`): forward phases draw a goal
//! uniformly from the goal states, backward phases from the initial states; drawn lazily
//! at a phase's first act.

use crate::env::{Cell, Direction};
use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// Draws phase goals from its own stream.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GoalGenerator<G = Cell> {
    goal_states: Vec<G>,
    initial_states: Vec<G>,
    rng: Rng,
}

impl<G: Clone> GoalGenerator<G> {
    /// A generator over the task's goal and initial states.
    ///
    /// # Panics
    /// If either list is empty.
    pub fn new(goal_states: Vec<G>, initial_states: Vec<G>, rng: Rng) -> Self {
        assert!(
            !goal_states.is_empty() && !initial_states.is_empty(),
            "goal lists"
        );
        Self {
            goal_states,
            initial_states,
            rng,
        }
    }

    /// The goal of a new phase in `direction`.
    pub fn generate(&mut self, direction: Direction) -> G {
        let list = match direction {
            Direction::Forward => &self.goal_states,
            Direction::Backward => &self.initial_states,
        };
        list[self.rng.random_range(0..list.len())].clone()
    }

    /// The forward goals.
    pub fn goal_states(&self) -> &[G] {
        &self.goal_states
    }
}
