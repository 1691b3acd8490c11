//! [`ContinuousTrainer`]: the reset-free controller of spec §1.3 on the continuous tasks
//! (tabletop, tabletop-physics, point mass), with goal-conditioned SAC.
//!
//! One train step:
//! 1. If the phase has no goal yet, draw it: forward uniformly over the goal states,
//!    backward uniformly over the initial states (`FBGoalGenerator`).
//! 2. The acting agent picks an action for `s ⊕ g`; the phase counter `t` increments.
//! 3. The env steps to `s'`.
//! 4. `terminated = success(s', g)`; for RISC the switcher decides on the **pre-action**
//!    state (`p(s, g)` = mean success-critic value over 5 policy samples); `failure = t ≥ M`;
//!    the env horizon is reached when `train_horizon` steps have passed since the last
//!    intervention; `truncated = (¬terminated ∧ (failure ∨ switch)) ∨ horizon`.
//! 5. The agent stores `(s, a, reward(s', g), s', g, terminated, truncated)`, reward and
//!    success relabelled with the phase goal by the task's pure functions, and learns
//!    (one update per step once learning has started).
//! 6. If the phase ended the direction flips (naive and episodic stay forward). At the
//!    env horizon the env is reset to its initial state (an *intervention*, counted in
//!    `resets`) and the next phase is forward; the episodic oracle resets after every
//!    phase.
//! 7. Every `test_frequency` steps: `test_episodes` deployed-policy episodes of
//!    `test_max_steps` steps from the initial state, each with a freshly drawn forward
//!    goal, deterministic policy `tanh(μ)`, never cut at success; success = the goal was
//!    reached at any step.
//!
//! Both directions share one agent and one replay (`separate_agents = false`, the EARL
//! configs); goals distinguish them. The demos go into the replay before the first step
//! (`use_demo`), rewards and terminals as stored.

use super::trainer::{Counters, StepReport};
use crate::agent::sac::{SacAgent, SacConfig, SacTransition};
use crate::config::{ExperimentConfig, Method};
use crate::env::demos::Demos;
use crate::env::{ContinuousTask, Direction, EpisodeEnd, Truncation};
use crate::error::{Error, Result};
use crate::metrics::{EvalRecord, PhaseRecord, WalkerDiagnostics};
use crate::seed::{Rng, SeedStream};
use crate::switcher::RiscSwitcher;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// The current phase of the continuous controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContinuousPhase {
    /// Acting controller.
    pub direction: Direction,
    /// The phase goal; `None` until the phase's first act.
    pub goal: Option<Vec<f32>>,
    /// Steps taken in this phase.
    pub steps: u32,
}

impl ContinuousPhase {
    fn new(direction: Direction) -> Self {
        Self {
            direction,
            goal: None,
            steps: 0,
        }
    }
}

/// The whole state of a continuous reset-free run (serialisable for checkpoints).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ContinuousTrainer {
    config: ExperimentConfig,
    env: ContinuousTask,
    forward: SacAgent,
    backward: Option<SacAgent>,
    switcher: Option<RiscSwitcher>,
    goal_rng: Rng,
    eval_rng: Rng,
    phase: ContinuousPhase,
    step: u64,
    since_intervention: u64,
    counters: Counters,
    interventions: u64,
    demo_transitions: u64,
    evals: Vec<(u64, f64, f64)>,
    /// Train steps that ended with the walker fallen, and on its back.
    fallen_steps: u64,
    flipped_steps: u64,
}

fn load_demos(agent: &mut SacAgent, demos: &Demos, state_dim: usize) -> u64 {
    for t in &demos.transitions {
        agent.add_demo(SacTransition {
            obs: t.obs[..state_dim].to_vec(),
            goal: t.obs[state_dim..].to_vec(),
            action: t.action.clone(),
            reward: t.reward,
            next_obs: t.next_obs[..state_dim].to_vec(),
            terminated: t.terminal,
            truncated: false,
        });
    }
    demos.transitions.len() as u64
}

impl ContinuousTrainer {
    /// A fresh run of `config` (validated by [`ExperimentConfig::resolve`]).
    ///
    /// The SAC agent gets `trunc_as_terminal` from [`Method::trunc_as_terminal`] and a
    /// success critic only for the methods that switch on it (`risc`,
    /// `risc_no_bootstrap`).
    ///
    /// # Errors
    /// [`Error::Config`] if the env is not a continuous task or the SAC config is invalid;
    /// [`Error::Data`] if the demos cannot be built.
    pub fn new(config: ExperimentConfig) -> Result<Self> {
        let kind = config.env.task_kind().ok_or_else(|| {
            Error::config(
                "env",
                config.env.as_str(),
                "a continuous task (tabletop, tabletop-physics, point-mass, door, peg, minitaur)",
            )
        })?;
        let seeds = SeedStream::new(config.seed);
        let mut env =
            ContinuousTask::with_options(kind, config.reward_type, config.task_options(), &seeds);
        env.reset();
        let dims = env.dims();
        let method = config.method;
        let sac = SacConfig {
            trunc_as_terminal: method.trunc_as_terminal(config.sac.trunc_as_terminal),
            compute_success_probability: config.sac.compute_success_probability
                && method.uses_risc_switcher(),
            ..config.sac.clone()
        };
        let mut forward = SacAgent::new(&sac, dims, &seeds, "forward")?;
        let mut backward = if config.separate_agents && method.has_backward() {
            Some(SacAgent::new(&sac, dims, &seeds, "backward")?)
        } else {
            None
        };
        let mut demo_transitions = 0;
        if config.use_demo
            && let Some(demos) = env.demos()?
        {
            demo_transitions += load_demos(&mut forward, &demos.forward, dims.obs);
            if method.has_backward() {
                let agent = backward.as_mut().unwrap_or(&mut forward);
                demo_transitions += load_demos(agent, &demos.backward, dims.obs);
            }
        }
        let switcher = method
            .uses_risc_switcher()
            .then(|| RiscSwitcher::new(&config.switcher, seeds.rng("switcher")));
        Ok(Self {
            env,
            forward,
            backward,
            switcher,
            goal_rng: seeds.rng("goals"),
            eval_rng: seeds.rng("eval"),
            phase: ContinuousPhase::new(Direction::Forward),
            step: 0,
            since_intervention: 0,
            counters: Counters::default(),
            interventions: 0,
            demo_transitions,
            evals: Vec::new(),
            fallen_steps: 0,
            flipped_steps: 0,
            config,
        })
    }

    /// Re-creates scratch state after deserialisation (nothing to do: the SAC scratch
    /// buffers are rebuilt lazily).
    pub fn after_load(&mut self) {}

    /// Threads per gradient step (the SAC path is single-threaded; results never depend
    /// on it).
    pub fn set_threads(&mut self, _threads: usize) {}

    /// The config.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// Train steps done.
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// Whether all train steps are done.
    pub fn finished(&self) -> bool {
        self.step >= self.config.train_steps
    }

    /// Running totals (`resets` counts interventions and episodic resets).
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The current phase.
    pub fn phase(&self) -> &ContinuousPhase {
        &self.phase
    }

    /// The train env.
    pub fn env(&self) -> &ContinuousTask {
        &self.env
    }

    /// The forward (or shared) agent.
    pub fn agent(&self) -> &SacAgent {
        &self.forward
    }

    /// Interventions so far (`num_interventions`): env resets at the `train_horizon`.
    pub fn num_interventions(&self) -> u64 {
        self.interventions
    }

    /// Demonstration transitions loaded into the replay at the start.
    pub fn demo_transitions(&self) -> u64 {
        self.demo_transitions
    }

    /// All evaluations so far as `(step, success, return)`.
    pub fn evals(&self) -> &[(u64, f64, f64)] {
        &self.evals
    }

    /// The walker's falls and motor shutdowns so far (`None` for the other tasks).
    pub fn walker(&self) -> Option<WalkerDiagnostics> {
        self.env.as_minitaur().map(|m| WalkerDiagnostics {
            fallen_fraction: self.fallen_steps as f64 / self.step.max(1) as f64,
            flipped_fraction: self.flipped_steps as f64 / self.step.max(1) as f64,
            motor_shutdowns: m.shutdowns(),
        })
    }

    /// The agent acting in direction `d` (the shared one unless agents are separate).
    pub fn agent_mut(&mut self, d: Direction) -> &mut SacAgent {
        match (d, self.backward.as_mut()) {
            (Direction::Backward, Some(b)) => b,
            _ => &mut self.forward,
        }
    }

    fn draw_goal(&mut self, d: Direction) -> Vec<f32> {
        let pool = match d {
            Direction::Forward => self.env.goal_states(),
            Direction::Backward => self.env.initial_states(),
        };
        let i = self.goal_rng.random_range(0..pool.len());
        pool[i].clone()
    }

    /// Runs one train step (see the module docs).
    pub fn step(&mut self) -> StepReport {
        let d = self.phase.direction;
        let goal = match self.phase.goal.clone() {
            Some(g) => g,
            None => {
                let g = self.draw_goal(d);
                self.phase.goal = Some(g.clone());
                g
            }
        };
        let s = self.env.state();
        let action = self.agent_mut(d).act(&s, &goal);
        self.phase.steps += 1;
        let t = self.phase.steps;
        let s2 = self.env.step(&action);
        self.since_intervention += 1;
        if let Some(m) = self.env.as_minitaur() {
            self.fallen_steps += u64::from(m.is_fallen());
            self.flipped_steps += u64::from(m.is_flipped());
        }
        let terminated = self.env.success(&s2, &goal);
        // RISC: p(s, g) on the pre-action state, computed every step (as the original).
        let (switch, p) = if self.switcher.is_some() {
            let p = self.agent_mut(d).success_prob(&s, &goal);
            let sw = self
                .switcher
                .as_mut()
                .is_some_and(|sw| sw.should_switch(d, t, p.unwrap_or(0.0)));
            (sw, p)
        } else {
            (false, None)
        };
        let failure = t >= self.config.switcher.phase_step_limit;
        let horizon =
            self.config.train_horizon > 0 && self.since_intervention >= self.config.train_horizon;
        let truncated = (!terminated && (failure || switch)) || horizon;
        let reward = self.env.reward(&s2, &goal);
        let stats = self.agent_mut(d).update(SacTransition {
            obs: s,
            goal,
            action,
            reward,
            next_obs: s2,
            terminated,
            truncated,
        });
        if stats.learned {
            self.counters.updates += 1;
        }
        self.step += 1;
        let mut report = StepReport {
            learned: stats.learned,
            ..StepReport::default()
        };
        if terminated || truncated {
            let end = if terminated {
                EpisodeEnd::Terminated
            } else if horizon {
                EpisodeEnd::Truncated(Truncation::EnvHorizon)
            } else if failure {
                EpisodeEnd::Truncated(Truncation::PhaseLimit)
            } else {
                EpisodeEnd::Truncated(Truncation::Switch)
            };
            self.counters.record(end, d);
            report.phase_end = Some(PhaseRecord {
                step: self.step,
                direction: d,
                length: t,
                end,
                success_prob: p,
            });
            let reset = horizon || self.config.method == Method::Episodic;
            let next = match self.config.method {
                _ if reset => Direction::Forward,
                Method::Naive | Method::Episodic => Direction::Forward,
                _ => d.flip(),
            };
            self.phase = ContinuousPhase::new(next);
            if let Some(sw) = self.switcher.as_mut() {
                sw.new_phase();
            }
            if reset {
                self.env.reset();
                self.counters.resets += 1;
                if horizon {
                    self.since_intervention = 0;
                    self.interventions += 1;
                    tracing::info!(
                        step = self.step,
                        num_interventions = self.interventions,
                        "intervention: train env reset"
                    );
                }
            }
        }
        if self.step.is_multiple_of(self.config.test_frequency) {
            report.eval = Some(self.evaluate(self.step));
        }
        report
    }

    /// The final evaluation, logged at `train_steps + 1` (spec §7).
    pub fn final_eval(&mut self) -> EvalRecord {
        self.evaluate(self.step + 1)
    }

    /// Deployed-policy evaluation: `test_episodes` episodes in lock-step (one batched
    /// actor call per step) from the initial state, each with a forward goal drawn from
    /// the `eval` stream, `test_max_steps` steps, deterministic forward policy; returns
    /// the success-anywhere fraction and the mean undiscounted return.
    pub fn evaluate(&mut self, step: u64) -> EvalRecord {
        let n = self.config.test_episodes;
        let dims = self.env.dims();
        let goals_pool = self.env.goal_states();
        let mut envs = Vec::with_capacity(n);
        let mut goals = Vec::with_capacity(n * dims.goal);
        for _ in 0..n {
            let mut e = self.env.sibling();
            e.reset_with(&mut self.eval_rng);
            envs.push(e);
            let i = self.eval_rng.random_range(0..goals_pool.len());
            goals.extend_from_slice(&goals_pool[i]);
        }
        let mut reached = vec![false; n];
        let mut returns = vec![0.0f64; n];
        let mut obs = Vec::with_capacity(n * dims.obs);
        for _ in 0..self.config.test_max_steps {
            obs.clear();
            for e in &envs {
                obs.extend(e.state());
            }
            let actions = self.forward.act_deterministic_batch(&obs, &goals, n);
            for (i, e) in envs.iter_mut().enumerate() {
                let a = &actions[i * dims.action..(i + 1) * dims.action];
                let s2 = e.step(a);
                let g = &goals[i * dims.goal..(i + 1) * dims.goal];
                returns[i] += f64::from(e.reward(&s2, g));
                reached[i] |= e.success(&s2, g);
            }
        }
        let k = n as f64;
        let success = reached.iter().filter(|&&r| r).count() as f64 / k;
        let ret = returns.iter().sum::<f64>() / k;
        self.evals.push((step, success, ret));
        if let Some(w) = self.walker() {
            tracing::info!(
                step,
                fallen_fraction = w.fallen_fraction,
                flipped_fraction = w.flipped_fraction,
                motor_shutdowns = w.motor_shutdowns,
                "walker"
            );
        }
        EvalRecord {
            step,
            success,
            ret,
            success_all_states: None,
        }
    }
}
