//! `PointMass`: a fast continuous goal-reaching sanity task for SAC.
//!
//! A point in the box `[−1, 1]²`. An action `a ∈ [−1, 1]²` (clipped) moves it by
//! `0.1·a`, and the result is clipped to the box. The observation is the position, the
//! desired goal a target position; `success(s', g) = ‖s' − g‖ ≤ 0.1` and
//! `reward(s', g) = success as f32` are pure functions, so transitions can be relabelled.
//! By default the start is the origin and the goals are the four points `(±0.6, ±0.6)`,
//! each at least 6 steps away.

use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// Half-width of the box the point lives in.
pub const BOUND: f32 = 1.0;
/// Displacement per unit of action.
pub const STEP_SIZE: f32 = 0.1;
/// Distance to the goal within which a state is a success.
pub const SUCCESS_RADIUS: f32 = 0.1;
/// Observation, goal and action width.
pub const DIM: usize = 2;

/// `‖s' − g‖ ≤ 0.1`.
pub fn success(next: &[f32], goal: &[f32]) -> bool {
    let d2: f32 = next
        .iter()
        .zip(goal)
        .take(DIM)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    d2 <= SUCCESS_RADIUS * SUCCESS_RADIUS
}

/// `success(s', g)` as 0 or 1.
pub fn reward(next: &[f32], goal: &[f32]) -> f32 {
    f32::from(u8::from(success(next, goal)))
}

/// The deterministic dynamics: `clip(s + 0.1·clip(a, −1, 1), −1, 1)`.
pub fn transition(position: [f32; 2], action: &[f32]) -> [f32; 2] {
    let mut next = position;
    for (p, &a) in next.iter_mut().zip(action) {
        *p = (*p + STEP_SIZE * a.clamp(-1.0, 1.0)).clamp(-BOUND, BOUND);
    }
    next
}

/// The task: the current position, its start state and its goal states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointMass {
    position: [f32; 2],
    start: [f32; 2],
    goals: Vec<[f32; 2]>,
    reset_noise: f32,
}

impl Default for PointMass {
    /// Start at the origin, goals `(±0.6, ±0.6)`, no reset noise.
    fn default() -> Self {
        Self::new(
            [0.0, 0.0],
            vec![[0.6, 0.6], [-0.6, 0.6], [-0.6, -0.6], [0.6, -0.6]],
            0.0,
        )
    }
}

impl PointMass {
    /// A task starting at `start` (perturbed by `U(±reset_noise)` per coordinate at each
    /// reset) with goal states `goals`; the point is placed at `start`.
    pub fn new(start: [f32; 2], goals: Vec<[f32; 2]>, reset_noise: f32) -> Self {
        Self {
            position: start,
            start,
            goals,
            reset_noise,
        }
    }

    /// The current position (the observation).
    pub fn position(&self) -> [f32; 2] {
        self.position
    }

    /// The start state.
    pub fn start(&self) -> [f32; 2] {
        self.start
    }

    /// The goal states.
    pub fn goals(&self) -> &[[f32; 2]] {
        &self.goals
    }

    /// Places the point at `start + U(−noise, noise)²` (clipped to the box) and returns
    /// it. Always draws two uniforms from `rng`, so the stream advances the same way
    /// whatever the noise.
    pub fn reset(&mut self, rng: &mut Rng) -> [f32; 2] {
        let mut p = self.start;
        for v in &mut p {
            let u: f32 = rng.random_range(-1.0..1.0);
            *v = (*v + self.reset_noise * u).clamp(-BOUND, BOUND);
        }
        self.position = p;
        p
    }

    /// Places the point at `position` (clipped to the box).
    pub fn set_position(&mut self, position: [f32; 2]) {
        self.position = position.map(|v| v.clamp(-BOUND, BOUND));
    }

    /// Applies `action` (see [`transition`]) and returns the new position.
    pub fn step(&mut self, action: &[f32]) -> [f32; 2] {
        self.position = transition(self.position, action);
        self.position
    }

    /// A goal drawn uniformly from the goal states.
    ///
    /// # Panics
    /// If there are no goal states.
    pub fn sample_goal(&self, rng: &mut Rng) -> [f32; 2] {
        self.goals[rng.random_range(0..self.goals.len())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_clip_actions_and_the_box() {
        assert_eq!(transition([0.0, 0.0], &[0.5, -2.0]), [0.05, -0.1]);
        assert_eq!(transition([0.95, -0.98], &[1.0, -1.0]), [1.0, -1.0]);
    }

    #[test]
    fn success_is_a_closed_ball() {
        assert!(success(&[0.6, 0.52], &[0.6, 0.6]));
        assert!(!success(&[0.6, 0.49], &[0.6, 0.6]));
        assert_eq!(reward(&[0.55, 0.55], &[0.6, 0.6]), 1.0);
        assert_eq!(reward(&[0.0, 0.0], &[0.6, 0.6]), 0.0);
    }

    #[test]
    fn reset_is_seeded() {
        let seeds = crate::seed::SeedStream::new(3);
        let mut env = PointMass::new([0.0, 0.0], vec![[0.5, 0.5]], 0.05);
        let a = env.reset(&mut seeds.rng("env"));
        let b = env.reset(&mut seeds.rng("env"));
        assert_eq!(a, b);
        assert!(a.iter().all(|v| v.abs() <= 0.05));
        env.step(&[1.0, 1.0]);
        assert_ne!(env.position(), a);
    }
}
