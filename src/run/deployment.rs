//! [`Deployment`]: one deployed-policy episode of a run's snapshot, stepped one env step at
//! a time so a viewer can draw it — the episode its evaluation runs (`tanh(μ)` on the
//! continuous tasks, the test-ε-greedy Q on 4rooms; `test_max_steps` steps from the initial
//! state distribution towards a forward goal, never cut at success; a success is the goal
//! reached at any step), drawn from its own seeded stream so that episode `k` of a snapshot
//! is the same everywhere.

use super::any_run::Run;
use super::snapshot::Snapshot;
use crate::agent::GridInput;
use crate::config::ExperimentConfig;
use crate::env::{Cell, ContinuousTask, Direction, FourRooms};
use crate::error::Result;
use crate::seed::{Rng, SeedStream};
use rand::Rng as _;

/// The env of the episode and its goal.
enum Episode {
    Grid { env: FourRooms, goal: Cell },
    Continuous { env: ContinuousTask, goal: Vec<f32> },
}

/// A deployed-policy episode of a snapshot.
pub struct Deployment {
    run: Run,
    snapshot_step: u64,
    episode: Episode,
    rng: Rng,
    t: usize,
    max_steps: usize,
    reached_at: Option<usize>,
    ret: f64,
}

impl Deployment {
    /// Episode `index` of the policy in `snapshot`, for a run of `config`.
    ///
    /// # Errors
    /// The config's own errors, or a snapshot of other networks than the config builds.
    pub fn new(config: &ExperimentConfig, snapshot: &Snapshot, index: u64) -> Result<Self> {
        let mut run = Run::new(config.clone())?;
        run.load_snapshot(snapshot)?;
        let (episode, rng) = Self::episode_of(&run, index);
        Ok(Self {
            run,
            snapshot_step: snapshot.step,
            episode,
            rng,
            t: 0,
            max_steps: config.test_max_steps,
            reached_at: None,
            ret: 0.0,
        })
    }

    /// Starts episode `index` of the same snapshot afresh, keeping its loaded networks
    /// (the same episode as [`Deployment::new`] with `index` gives).
    pub fn restart(&mut self, index: u64) {
        (self.episode, self.rng) = Self::episode_of(&self.run, index);
        self.t = 0;
        self.reached_at = None;
        self.ret = 0.0;
    }

    /// The env and goal of episode `index`, and the stream it goes on drawing from.
    fn episode_of(run: &Run, index: u64) -> (Episode, Rng) {
        let mut rng = SeedStream::new(run.config().seed).rng(&format!("viewer/episode-{index}"));
        let episode = match run {
            Run::Grid(t) => {
                let layout = t.layout().clone();
                let mut env = FourRooms::new(layout.clone());
                env.reset_to(layout.start());
                Episode::Grid {
                    env,
                    goal: layout.goal(),
                }
            }
            Run::Continuous(t) => {
                let mut env = t.env().sibling();
                env.reset_with(&mut rng);
                let pool = env.goal_states();
                let goal = pool[rng.random_range(0..pool.len())].clone();
                Episode::Continuous { env, goal }
            }
        };
        (episode, rng)
    }

    /// One env step of the deployed policy; `false` (and nothing done) once the episode's
    /// `test_max_steps` are done.
    pub fn step(&mut self) -> bool {
        if self.done() {
            return false;
        }
        let (reward, success) = match (&mut self.episode, &mut self.run) {
            (Episode::Grid { env, goal }, Run::Grid(t)) => {
                let input = GridInput {
                    agent: env.agent(),
                    goal: *goal,
                };
                let a = t
                    .agent_for(Direction::Forward)
                    .act_test(&[input], &mut self.rng)[0];
                let (next, r) = env.step(a);
                (f64::from(r), FourRooms::success(next, *goal))
            }
            (Episode::Continuous { env, goal }, Run::Continuous(t)) => {
                let obs = env.state();
                let agent = t.agent_mut(Direction::Forward);
                let a = agent.act_deterministic_batch(&obs, goal, 1);
                let s2 = env.step(&a);
                (f64::from(env.reward(&s2, goal)), env.success(&s2, goal))
            }
            _ => unreachable!("the episode is built from its run's kind"),
        };
        self.t += 1;
        self.ret += reward;
        if success && self.reached_at.is_none() {
            self.reached_at = Some(self.t);
        }
        true
    }

    /// Steps to the end of the episode.
    pub fn finish(&mut self) {
        while self.step() {}
    }

    /// Whether all `test_max_steps` steps are done.
    pub fn done(&self) -> bool {
        self.t >= self.max_steps
    }

    /// Steps done.
    pub fn t(&self) -> usize {
        self.t
    }

    /// The episode's length.
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }

    /// The step at which the goal was first reached.
    pub fn reached_at(&self) -> Option<usize> {
        self.reached_at
    }

    /// The undiscounted return so far.
    pub fn ret(&self) -> f64 {
        self.ret
    }

    /// The train step of the snapshot deployed.
    pub fn snapshot_step(&self) -> u64 {
        self.snapshot_step
    }

    /// The run holding the snapshot's networks (for maps and critic slices).
    pub fn run_mut(&mut self) -> &mut Run {
        &mut self.run
    }

    /// The continuous task's env and goal (`None` on 4rooms).
    pub fn continuous(&self) -> Option<(&ContinuousTask, &[f32])> {
        match &self.episode {
            Episode::Continuous { env, goal } => Some((env, goal)),
            Episode::Grid { .. } => None,
        }
    }

    /// The agent's cell and the goal on 4rooms (`None` on the continuous tasks).
    pub fn grid(&self) -> Option<(Cell, Cell)> {
        match &self.episode {
            Episode::Grid { env, goal } => Some((env.agent(), *goal)),
            Episode::Continuous { .. } => None,
        }
    }
}
