//! [`Hindsight`]: VaPRL's hindsight relabelling of a phase's transitions.
//!
//! The phase's `(s, a, s')` are kept as it runs; when it ends, every transition is stored
//! again `k` times, each with a goal achieved later in the same phase (Andrychowicz et al.,
//! "Hindsight Experience Replay", NeurIPS 2017, the `future` strategy): for transition `i`,
//! `j ~ U{i, …, n − 1}` and `g = achieved(s'_j)`, with the task's `reward(s'_i, g)` and
//! `terminated = success(s'_i, g)` (so `j = i` is always a success). Relabelled copies are
//! never truncated and are not update calls. The demonstrations are relabelled once, when
//! the run is built, each episode as if it were a phase (`Controller::relabel_demos`).

use super::task::{Action, Goal, State, Task, Transition};
use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// The current phase's transitions and the relabelling stream.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "T: Task", deserialize = "T: Task"))]
pub struct Hindsight<T: Task> {
    goals_per_transition: usize,
    phase: Vec<(State<T>, Action<T>, State<T>)>,
    rng: Rng,
}

impl<T: Task> Hindsight<T> {
    /// `goals_per_transition` relabels of every transition, drawn from `rng`.
    pub fn new(goals_per_transition: usize, rng: Rng) -> Self {
        Self {
            goals_per_transition,
            phase: Vec::new(),
            rng,
        }
    }

    /// Keeps a transition of the current phase.
    pub fn record(&mut self, s: &State<T>, a: &Action<T>, s2: &State<T>) {
        self.phase.push((s.clone(), a.clone(), s2.clone()));
    }

    /// The relabelled copies of the phase that just ended (and forgets it).
    pub fn relabel(&mut self, task: &T) -> Vec<Transition<State<T>, Goal<T>, Action<T>>> {
        let phase = std::mem::take(&mut self.phase);
        let n = phase.len();
        let mut out = Vec::with_capacity(n * self.goals_per_transition);
        for (i, (s, a, s2)) in phase.iter().enumerate() {
            for _ in 0..self.goals_per_transition {
                let j = self.rng.random_range(i..n);
                let Some(goal) = task.achieved_goal(&phase[j].2) else {
                    continue;
                };
                out.push(Transition {
                    obs: s.clone(),
                    action: a.clone(),
                    reward: task.reward(s2, &goal),
                    next_obs: s2.clone(),
                    terminated: task.success(s2, &goal),
                    truncated: false,
                    goal,
                });
            }
        }
        out
    }
}
