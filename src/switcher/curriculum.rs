//! [`SubgoalCurriculum`]: VaPRL's curriculum of starting subgoals drawn from the
//! demonstrations' states.
//!
//! VaPRL (Sharma, Gupta, Levine, Hausman, Finn, "Autonomous Reinforcement Learning via
//! Subgoal Curricula", NeurIPS 2021, §4, Eq. 3 and Algorithm 1) alternates between
//! practising the task goal `g*` and going back to a subgoal
//! `C(g*) = argmin_{s ∈ D} d(s, ρ0)  s.t.  V(s, g*) ≥ ε`: the demonstration state nearest
//! the initial-state distribution among those from which the value function says the goal
//! is already reachable. As the agent improves, more demo states qualify and the subgoal
//! moves back towards ρ0, until the agent practises the whole task from where it starts.
//! No public code of VaPRL exists; the RISC authors' rerun (`gc_vaprl_sac` in RISC's
//! `config_generator.py`) compares a critic's values against the threshold and measures
//! `d(s, ρ0)` in timesteps, and we read the paper that way:
//! - `D`: every state of the forward demonstrations, with `d(s, ρ0)` = its timestep within
//!   its episode (the episodes start in ρ0);
//! - `V(s, g*)`: the forward agent's success critic at its deterministic action, a value in
//!   `[0, 1]` (the discounted probability of reaching `g*`), so `ε` is a probability;
//! - when no demo state qualifies, the subgoal is the demo state nearest the goal (the
//!   largest timestep), where practice is shortest.
//!
//! The controller draws the goal `g*` the next forward phase will chase *before* the
//! backward phase, so the subgoal is chosen for that goal.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// VaPRL's settings (the `[vaprl]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VaprlConfig {
    /// The value threshold `ε` of a qualifying subgoal (default 0.2: with γ = 0.99 a
    /// competent agent's success value from a state `k` steps from the goal is `0.99^k`,
    /// and 0.2 admits starts up to ≈ 160 steps away, longer than the tabletop's demo
    /// episodes of ≈ 106 steps, so the curriculum can reach ρ0).
    pub epsilon: f32,
    /// Hindsight goals per stored transition (default 4, the RISC authors' rerun): each is
    /// a state reached later in the same phase (HER's `future` strategy).
    pub relabel_goals: usize,
}

impl Default for VaprlConfig {
    fn default() -> Self {
        Self {
            epsilon: 0.2,
            relabel_goals: 4,
        }
    }
}

impl VaprlConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending key (`vaprl.<field>`).
    pub fn validate(&self) -> Result<()> {
        if !(self.epsilon > 0.0 && self.epsilon <= 1.0) {
            return Err(Error::config(
                "vaprl.epsilon",
                self.epsilon,
                "a success value in (0, 1]",
            ));
        }
        if self.relabel_goals > 64 {
            return Err(Error::config(
                "vaprl.relabel_goals",
                self.relabel_goals,
                "at most 64 hindsight goals per transition",
            ));
        }
        Ok(())
    }
}

/// The curriculum over candidate subgoals `S` (demo states).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SubgoalCurriculum<S> {
    candidates: Vec<S>,
    distance: Vec<u32>,
    epsilon: f32,
    picks: u64,
    distance_sum: u64,
    last: Option<u32>,
}

impl<S: Clone> SubgoalCurriculum<S> {
    /// Candidates with their timestep distance to ρ0.
    ///
    /// # Errors
    /// [`Error::Config`] if there are no candidates (the task has no demonstrations).
    pub fn new(candidates: Vec<(S, u32)>, epsilon: f32) -> Result<Self> {
        if candidates.is_empty() {
            return Err(Error::config(
                "use_demo",
                "no forward demonstration states",
                "forward demos: VaPRL draws its subgoals from their states",
            ));
        }
        let (candidates, distance) = candidates.into_iter().unzip();
        Ok(Self {
            candidates,
            distance,
            epsilon,
            picks: 0,
            distance_sum: 0,
            last: None,
        })
    }

    /// The candidate states, in order (the controller's critic evaluates them).
    pub fn candidates(&self) -> &[S] {
        &self.candidates
    }

    /// The subgoal for the values `values[i] = V(candidate i, g*)`: the qualifying
    /// candidate (`≥ ε`) nearest ρ0 (the first of equals), else the one farthest from it.
    ///
    /// # Panics
    /// If `values` is shorter than the candidates.
    pub fn pick(&mut self, values: &[f32]) -> S {
        assert!(
            values.len() >= self.candidates.len(),
            "a value per candidate"
        );
        let qualifying = (0..self.candidates.len())
            .filter(|&i| values[i] >= self.epsilon)
            .min_by_key(|&i| (self.distance[i], i));
        let i = qualifying.unwrap_or_else(|| {
            (0..self.candidates.len())
                .max_by_key(|&i| (self.distance[i], std::cmp::Reverse(i)))
                .unwrap_or(0)
        });
        self.picks += 1;
        self.distance_sum += u64::from(self.distance[i]);
        self.last = Some(self.distance[i]);
        self.candidates[i].clone()
    }

    /// The last subgoal's distance to ρ0 in demo timesteps, and the mean over all picks.
    pub fn distances(&self) -> Option<(u32, f64)> {
        self.last
            .map(|d| (d, self.distance_sum as f64 / self.picks.max(1) as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain 0 → 1 → … → 9 (the goal): with γ = 0.9 a competent agent's value from
    /// state `i` is `0.9^(9 − i)`; with an agent that is competent only within `r` steps
    /// of the goal, values beyond are 0.
    fn values(reach: u32) -> Vec<f32> {
        (0..10u32)
            .map(|i| {
                if 9 - i <= reach {
                    0.9f32.powi((9 - i) as i32)
                } else {
                    0.0
                }
            })
            .collect()
    }

    #[test]
    fn picks_the_qualifying_state_nearest_the_start_and_moves_back_as_values_grow() {
        let chain: Vec<(u32, u32)> = (0..10).map(|i| (i, i)).collect();
        let mut c = SubgoalCurriculum::new(chain, 0.5).expect("candidates");
        // Nobody qualifies: the state nearest the goal.
        assert_eq!(c.pick(&[0.0; 10]), 9);
        // Competent within 2 steps: values 0.81 at 7, 0.9 at 8, 1 at 9.
        assert_eq!(c.pick(&values(2)), 7);
        // Within 5: 0.9^5 = 0.59 ≥ 0.5 at state 4.
        assert_eq!(c.pick(&values(5)), 4);
        // Everywhere: 0.9^6 = 0.53 qualifies at state 3, 0.9^7 = 0.48 at state 2 does not.
        assert_eq!(c.pick(&values(9)), 3);
        let (last, mean) = c.distances().expect("picked");
        assert_eq!(last, 3);
        assert!((mean - (9.0 + 7.0 + 4.0 + 3.0) / 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_lower_threshold_reaches_the_initial_states() {
        let chain: Vec<(u32, u32)> = (0..10).map(|i| (i, i)).collect();
        let mut c = SubgoalCurriculum::new(chain, 0.2).expect("candidates");
        assert_eq!(c.pick(&values(9)), 0);
    }

    #[test]
    fn no_demos_and_bad_thresholds_are_errors_naming_the_key() {
        let e = SubgoalCurriculum::<u32>::new(Vec::new(), 0.2).expect_err("empty");
        assert!(e.to_string().contains("use_demo"), "{e}");
        let e = VaprlConfig {
            epsilon: 0.0,
            ..VaprlConfig::default()
        }
        .validate()
        .expect_err("zero");
        assert!(e.to_string().contains("vaprl.epsilon"), "{e}");
    }
}
