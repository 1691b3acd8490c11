//! `ReverseCurriculumGoalSwitcher` (`risc/agents/goal_generators.py`; the RC of the
//! paper's Fig. 3): never switches in forward phases; in a
//! backward phase, switches to forward as soon as the *forward* agent's success
//! probability for a randomly drawn goal state falls below `success_threshold`, so forward
//! phases start at the frontier of the forward agent's competence. (The released class
//! returns a bare bool and crashes; this one returns the decision and the probability.)

use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// The reverse-curriculum switcher.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReverseCurriculumSwitcher {
    threshold: f32,
    rng: Rng,
}

impl ReverseCurriculumSwitcher {
    /// A switcher with the given threshold and stream.
    pub fn new(threshold: f32, rng: Rng) -> Self {
        Self { threshold, rng }
    }

    /// Draws the forward goal index to query (a new draw at every backward step).
    pub fn draw_goal(&mut self, n_goals: usize) -> usize {
        self.rng.random_range(0..n_goals)
    }

    /// Switch iff the forward agent's success probability `p_forward` is below threshold.
    pub fn should_switch(&self, p_forward: f32) -> bool {
        p_forward < self.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SeedStream;

    #[test]
    fn switches_below_threshold_only() {
        let s = ReverseCurriculumSwitcher::new(0.2, SeedStream::new(0).rng("rc"));
        assert!(
            s.should_switch(0.12),
            "the untrained DQN's ≈ σ(−2) is below 0.2"
        );
        assert!(!s.should_switch(0.2));
        assert!(!s.should_switch(0.9));
    }
}
