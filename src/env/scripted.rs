//! How the rapier tasks' scripted controllers (Door2D, Peg2D, the rapier tabletop) turn
//! their steps into demonstration transitions: the same noise, clipping, recording and
//! failure for all three, so that a task's script says only where its hand goes.

use super::demos::DemoTransition;
use crate::error::Error;
use crate::seed::{Rng, fill_standard_normal};

/// A task's rules for recording scripted steps: the plane command gets `N(0, noise²)` on
/// both axes (two standard normals from the episode's stream, in that order), is clipped
/// to `[−1, 1]` and takes the grip as its third entry; the next observation (state ⊕ goal,
/// its first `state_dim` entries the state) is judged by the task's success test and
/// sparse reward.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScriptedSteps {
    /// Standard deviation of the noise on the two plane entries.
    pub noise: f32,
    /// State entries at the front of an observation.
    pub state_dim: usize,
    /// Whether a state reaches a goal.
    pub success: fn(&[f32], &[f32]) -> bool,
    /// The sparse reward of a state for a goal.
    pub reward: fn(&[f32], &[f32]) -> f32,
}

impl ScriptedSteps {
    /// The noisy command: `clip(plane + noise·ε, −1, 1)` per plane axis, then `grip`.
    pub fn action(&self, rng: &mut Rng, plane: [f32; 2], grip: f32) -> Vec<f32> {
        let mut eps = [0.0f32; 2];
        fill_standard_normal(rng, &mut eps);
        vec![
            (plane[0] + self.noise * eps[0]).clamp(-1.0, 1.0),
            (plane[1] + self.noise * eps[1]).clamp(-1.0, 1.0),
            grip,
        ]
    }

    /// Takes one noisy step: `step` applies the action and returns the observations
    /// before and after it. The transition is appended to `out`; returns whether it
    /// reached the goal (the episode's end).
    pub fn record<const N: usize>(
        &self,
        out: &mut Vec<DemoTransition>,
        rng: &mut Rng,
        plane: [f32; 2],
        grip: f32,
        step: impl FnOnce(&[f32]) -> ([f32; N], [f32; N]),
    ) -> bool {
        let action = self.action(rng, plane, grip);
        let (obs, next_obs) = step(&action);
        let (ns, ng) = next_obs.split_at(self.state_dim);
        let terminal = (self.success)(ns, ng);
        out.push(DemoTransition {
            obs: obs.to_vec(),
            action,
            reward: (self.reward)(ns, ng),
            terminal,
            next_obs: next_obs.to_vec(),
        });
        terminal
    }
}

/// The error of a script that did not reach its goal within `max_steps` steps;
/// `source_name` names the demo (`"scripted door demo forward 3"`).
pub(crate) fn unreached(source_name: String, max_steps: usize) -> Error {
    Error::Data {
        source_name,
        line: max_steps,
        field: "success".into(),
        message: "the scripted controller did not reach the goal".into(),
    }
}
