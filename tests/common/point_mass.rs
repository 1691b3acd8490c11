//! The episodic point-mass loop of the SAC tests (`#[path = "common/point_mass.rs"] mod
//! episodes;` in each): a goal drawn per episode and a start drawn uniformly in the box;
//! an episode ends on success (terminated) or after [`HORIZON`] steps (truncated).

use risc::agent::sac::{SacConfig, SacDims, SacTransition};
use risc::env::point_mass::{self, PointMass};
use risc::seed::{Rng, SeedStream};

/// The most steps of an episode.
pub const HORIZON: usize = 50;

/// The task's SAC shapes: a 2-D position, a 2-D goal, a 2-D action.
pub const DIMS: SacDims = SacDims {
    obs: 2,
    goal: 2,
    action: 2,
};

/// The SAC config that learns the task within seconds (`tests/sac_learns_point_mass.rs`
/// says why each value departs from the paper's).
pub fn sac_config() -> SacConfig {
    SacConfig {
        hidden_units: vec![64, 64],
        batch_size: 64,
        min_replay_history: 500,
        replay_capacity: 100_000,
        discount_rate: 0.95,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        success_critic_lr: 1e-3,
        alpha_lr: 1e-3,
        ..SacConfig::default()
    }
}

/// The loop's env, its two streams (`env`, `goals` of the seed) and where it stands.
pub struct Episodes {
    env: PointMass,
    env_rng: Rng,
    goal_rng: Rng,
    goal: [f32; 2],
    step_in_episode: usize,
    /// Episodes begun so far.
    pub episodes: usize,
}

impl Episodes {
    pub fn new(seeds: &SeedStream) -> Self {
        let d = PointMass::default();
        Self {
            env: PointMass::new(d.start(), d.goals().to_vec(), 1.0),
            env_rng: seeds.rng("env"),
            goal_rng: seeds.rng("goals"),
            goal: [0.0; 2],
            step_in_episode: HORIZON,
            episodes: 0,
        }
    }

    /// The next step's transition, its action `act(obs, goal)`; an episode begins first
    /// where the last one ended.
    pub fn step(&mut self, act: impl FnOnce(&[f32; 2], &[f32; 2]) -> Vec<f32>) -> SacTransition {
        if self.step_in_episode == HORIZON {
            self.goal = self.env.sample_goal(&mut self.goal_rng);
            self.env.reset(&mut self.env_rng);
            self.step_in_episode = 0;
            self.episodes += 1;
        }
        let (obs, goal) = (self.env.position(), self.goal);
        let action = act(&obs, &goal);
        let next = self.env.step(&action);
        self.step_in_episode += 1;
        let terminated = point_mass::success(&next, &goal);
        let truncated = !terminated && self.step_in_episode == HORIZON;
        if terminated {
            self.step_in_episode = HORIZON;
        }
        SacTransition {
            obs: obs.to_vec(),
            goal: goal.to_vec(),
            action,
            reward: point_mass::reward(&next, &goal),
            next_obs: next.to_vec(),
            terminated,
            truncated,
        }
    }
}
