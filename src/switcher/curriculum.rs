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
//! - `D` for a goal `g*` is the demonstrations *of* `g*`: those whose last state reaches
//!   it (`success(last, g*)`). A task with several goals (EARL's tabletop: four mug
//!   places, three demos each) has one curriculum per goal; a goal no demonstration
//!   reaches uses all of them;
//! - when no demo state qualifies, the subgoal is the state of those demonstrations
//!   nearest the goal (the largest timestep: a demo's end, at `g*`), where practice is
//!   shortest.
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
    /// a state reached later in the same phase (HER's `future` strategy). The
    /// demonstrations in the replay are relabelled the same way, each within its episode.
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

/// The curriculum over candidate subgoals `S`: the forward demonstrations' states.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SubgoalCurriculum<S> {
    /// Each demonstration's states in order; a state's index is its distance to ρ0.
    episodes: Vec<Vec<S>>,
    epsilon: f32,
    picks: u64,
    qualified: u64,
    distance_sum: u64,
    value_sum: f64,
    last: Option<(u32, f32)>,
}

/// What the curriculum reports: the last subgoal's distance to ρ0 (demo timesteps), the
/// mean over all picks, the share of picks where some demo state qualified, and the
/// largest value among the candidates (whether the critic rates any of them near `ε`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurriculumStats {
    /// The last subgoal's timestep in its demonstration.
    pub last_distance: u32,
    /// The mean of that over every pick.
    pub mean_distance: f64,
    /// The share of picks with a qualifying state (the rest fell back to a demo's end).
    pub qualified_share: f64,
    /// The largest `V(s, g*)` among the last pick's candidates.
    pub last_max_value: f32,
    /// The mean of that over every pick.
    pub mean_max_value: f64,
}

impl<S: Clone> SubgoalCurriculum<S> {
    /// The demonstrations, each as its states in order (the first in ρ0).
    ///
    /// # Errors
    /// [`Error::Config`] if there are no states (the task has no demonstrations).
    pub fn new(episodes: Vec<Vec<S>>, epsilon: f32) -> Result<Self> {
        let episodes: Vec<Vec<S>> = episodes.into_iter().filter(|e| !e.is_empty()).collect();
        if episodes.is_empty() {
            return Err(Error::config(
                "use_demo",
                "no forward demonstration states",
                "forward demos: VaPRL draws its subgoals from their states",
            ));
        }
        Ok(Self {
            episodes,
            epsilon,
            picks: 0,
            qualified: 0,
            distance_sum: 0,
            value_sum: 0.0,
            last: None,
        })
    }

    /// The first demo state (the controller checks that it is a goal).
    pub fn first_state(&self) -> &S {
        &self.episodes[0][0]
    }

    /// The subgoal for a goal `g*`. `reaches(s)` says whether a demonstration ending in
    /// `s` is one of `g*`; `values(states)` gives `V(s, g*)` for those demonstrations'
    /// states, in order. The pick: the qualifying state (`≥ ε`) nearest ρ0 (the first of
    /// equals), else the one farthest from it (a demo's end, the first of equals).
    ///
    /// # Panics
    /// If `values` returns fewer values than it was given states.
    pub fn pick(
        &mut self,
        reaches: impl Fn(&S) -> bool,
        values: impl FnOnce(&[S]) -> Vec<f32>,
    ) -> S {
        let (states, distance) = self.candidates_for(reaches);
        let values = values(&states);
        assert!(values.len() >= states.len(), "a value per candidate");
        let qualifying = (0..states.len())
            .filter(|&i| values[i] >= self.epsilon)
            .min_by_key(|&i| (distance[i], i));
        self.qualified += u64::from(qualifying.is_some());
        let i = qualifying.unwrap_or_else(|| {
            (0..states.len())
                .max_by_key(|&i| (distance[i], std::cmp::Reverse(i)))
                .unwrap_or(0)
        });
        let max_value = values[..states.len()].iter().copied().fold(0.0, f32::max);
        tracing::debug!(
            candidates = states.len(),
            max_value,
            qualified = qualifying.is_some(),
            distance = distance[i],
            "VaPRL subgoal"
        );
        self.picks += 1;
        self.distance_sum += u64::from(distance[i]);
        self.value_sum += f64::from(max_value);
        self.last = Some((distance[i], max_value));
        states[i].clone()
    }

    /// The states, with their distances, of the demonstrations whose end `reaches` the
    /// goal (of all of them when none does).
    fn candidates_for(&self, reaches: impl Fn(&S) -> bool) -> (Vec<S>, Vec<u32>) {
        let aimed: Vec<&Vec<S>> = self
            .episodes
            .iter()
            .filter(|e| e.last().is_some_and(&reaches))
            .collect();
        let aimed = if aimed.is_empty() {
            self.episodes.iter().collect()
        } else {
            aimed
        };
        aimed
            .into_iter()
            .flat_map(|e| e.iter().cloned().zip(0u32..))
            .unzip()
    }

    /// The curriculum's diagnostics, once it has picked.
    pub fn stats(&self) -> Option<CurriculumStats> {
        let picks = self.picks.max(1) as f64;
        self.last.map(|(d, v)| CurriculumStats {
            last_distance: d,
            mean_distance: self.distance_sum as f64 / picks,
            qualified_share: self.qualified as f64 / picks,
            last_max_value: v,
            mean_max_value: self.value_sum / picks,
        })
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
        let mut c = SubgoalCurriculum::new(vec![(0..10).collect()], 0.5).expect("candidates");
        let any = |_: &u32| true;
        // Nobody qualifies: the state nearest the goal.
        assert_eq!(c.pick(any, |_| vec![0.0; 10]), 9);
        // Competent within 2 steps: values 0.81 at 7, 0.9 at 8, 1 at 9.
        assert_eq!(c.pick(any, |_| values(2)), 7);
        // Within 5: 0.9^5 = 0.59 ≥ 0.5 at state 4.
        assert_eq!(c.pick(any, |_| values(5)), 4);
        // Everywhere: 0.9^6 = 0.53 qualifies at state 3, 0.9^7 = 0.48 at state 2 does not.
        assert_eq!(c.pick(any, |_| values(9)), 3);
        let stats = c.stats().expect("picked");
        assert_eq!(stats.last_distance, 3);
        assert!((stats.mean_distance - (9.0 + 7.0 + 4.0 + 3.0) / 4.0).abs() < 1e-12);
        assert!((stats.qualified_share - 0.75).abs() < 1e-12);
        // The largest values: 0, then 1 (at the goal) three times.
        assert_eq!(stats.last_max_value, 1.0);
        assert!((stats.mean_max_value - 0.75).abs() < 1e-12);
    }

    #[test]
    fn a_lower_threshold_reaches_the_initial_states() {
        let mut c = SubgoalCurriculum::new(vec![(0..10).collect()], 0.2).expect("candidates");
        assert_eq!(c.pick(|_| true, |_| values(9)), 0);
    }

    /// Two goals, `A` (reached by demos ending in 109 and 205) and `B` (one demo ending
    /// in 307): states are `100·goal + timestep`, and a demo ends at its goal.
    fn two_goal_demos() -> SubgoalCurriculum<u32> {
        let demo = |goal: u32, len: u32| (0..len).map(|t| 100 * goal + t).collect();
        SubgoalCurriculum::new(vec![demo(1, 10), demo(3, 8), demo(2, 6)], 0.5).expect("candidates")
    }

    #[test]
    fn each_goal_draws_on_its_own_demonstrations() {
        let mut c = two_goal_demos();
        let reaches_a = |end: &u32| *end == 109 || *end == 205;
        let reaches_b = |end: &u32| *end == 307;
        // Nobody qualifies: B's demo end, not the longest demo's (A's 109).
        assert_eq!(c.pick(reaches_b, |s| vec![0.0; s.len()]), 307);
        // The critic is asked about B's states only.
        assert_eq!(
            c.pick(reaches_b, |s| {
                assert_eq!(s, (300..308).collect::<Vec<_>>());
                s.iter()
                    .map(|&x| if x >= 305 { 0.9 } else { 0.1 })
                    .collect()
            }),
            305
        );
        // A has two demos: its fallback is the longer one's end; qualifying states of
        // both count, nearest ρ0 first (202 at timestep 2 beats 104 at 4).
        assert_eq!(c.pick(reaches_a, |s| vec![0.0; s.len()]), 109);
        let v = |s: &[u32]| {
            s.iter()
                .map(|&x| if x == 104 || x == 202 { 0.6 } else { 0.0 })
                .collect()
        };
        assert_eq!(c.pick(reaches_a, v), 202);
        // A goal no demonstration reaches: all of them.
        assert_eq!(
            c.pick(
                |_| false,
                |s| {
                    assert_eq!(s.len(), 24);
                    vec![0.0; s.len()]
                }
            ),
            109
        );
    }

    #[test]
    fn no_demos_and_bad_thresholds_are_errors_naming_the_key() {
        let e = SubgoalCurriculum::<u32>::new(Vec::new(), 0.2).expect_err("empty");
        assert!(e.to_string().contains("use_demo"), "{e}");
        let e = SubgoalCurriculum::<u32>::new(vec![Vec::new()], 0.2).expect_err("empty demo");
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
