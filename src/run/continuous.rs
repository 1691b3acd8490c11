//! [`SacTask`]: the continuous tasks (tabletop, tabletop-physics, point mass, door, peg,
//! minitaur) with goal-conditioned SAC as a [`Task`] of the one controller.
//!
//! - Both directions share one agent and one replay unless `separate_agents` is set (the
//!   EARL configs share); goals distinguish them. The task's demos go into the replay
//!   before the first step (`use_demo`), rewards and terminals as stored.
//! - The SAC agent treats truncations as terminal when the method says so
//!   ([`MethodParts::bootstrap`]) or `sac.trunc_as_terminal` is set, and has a success
//!   critic only when the method's switch rule reads one.
//! - The evaluation runs `test_episodes` deployed-policy episodes of `test_max_steps` steps
//!   in lock-step (one batched actor call per step) from the initial state distribution,
//!   each towards a freshly drawn forward goal, deterministic policy `tanh(μ)`, never cut at
//!   success; success = the goal was reached at any step. With an evaluator
//!   ([`ContinuousTrainer::set_evaluator`], `--device`), the policy runs there.

use super::controller::Controller;
use super::evaluator::Evaluator;
use super::snapshot::{Tensor, tensor_values};
use super::task::{Agents, DemoEpisode, Learner, Task, Transition};
use crate::agent::sac::{SacAgent, SacConfig, SacTape, SacTransition};
use crate::agent::{Discriminator, Intrinsic, IntrinsicDiagnostics, NonFinite, Novelty};
use crate::compute::{GpuOptions, GpuTape, Input, Job, QEvaluator, SharedTape};
use crate::config::{BackwardReward, MethodParts, Relabel, Sharing};
use crate::config::{Bootstrap, ExperimentConfig};
use crate::env::demos::{DemoTransition, Demos};
use crate::env::{ContinuousTask, Direction};
use crate::error::{Error, Result};
use crate::metrics::{EvalRecord, Fig3Record, WalkerDiagnostics};
use crate::profile::{Zone, zone};
use crate::seed::{Rng, SeedStream};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// With `sac.demo_batch_share > 0`, every agent must hold demonstrations to draw from, and
/// the replay must keep them stored to the end: the run stores at most
/// `(demos + train_steps) · (1 + hindsight goals)` transitions, which must fit its capacity.
fn check_demo_share(
    config: &ExperimentConfig,
    parts: &MethodParts,
    forward: &SacAgent,
    backward: Option<&SacAgent>,
) -> Result<()> {
    let share = config.sac.demo_batch_share;
    if share == 0.0 {
        return Ok(());
    }
    let agents = std::iter::once(forward).chain(backward);
    if agents.clone().any(|a| a.demo_items() == 0) {
        return Err(Error::config(
            "sac.demo_batch_share",
            share,
            "0 unless every agent's replay holds demonstrations (it draws its rows from them)",
        ));
    }
    let copies = 1 + match parts.relabel {
        Relabel::None => 0,
        Relabel::Hindsight => config.vaprl.relabel_goals as u64,
    };
    let demos: usize = agents.map(SacAgent::demo_items).sum();
    let stored = (demos as u64 + config.train_steps) * copies;
    if stored > config.sac.replay_capacity as u64 {
        return Err(Error::config(
            "sac.replay_capacity",
            config.sac.replay_capacity,
            &format!(
                "at least {stored} with sac.demo_batch_share > 0, so that the demonstrations \
                 stay stored to the end of the run"
            ),
        ));
    }
    Ok(())
}

/// A continuous run: [`Controller`] over [`SacTask`].
pub type ContinuousTrainer = Controller<SacTask>;

impl Learner for SacAgent {
    type State = Vec<f32>;
    type Goal = Vec<f32>;
    type Action = Vec<f32>;

    fn act(&mut self, s: &Vec<f32>, g: &Vec<f32>) -> Vec<f32> {
        SacAgent::act(self, s, g)
    }

    /// The mean success-critic value over the policy's samples at `s` (every step, as the
    /// original computes it).
    fn success_prob(&mut self, s: &Vec<f32>, g: &Vec<f32>) -> Option<f32> {
        SacAgent::success_prob(self, s, g)
    }

    fn update(
        &mut self,
        tr: Transition<Vec<f32>, Vec<f32>, Vec<f32>>,
    ) -> std::result::Result<bool, NonFinite> {
        SacAgent::update(self, sac_transition(tr)).checked()
    }

    fn store(&mut self, tr: Transition<Vec<f32>, Vec<f32>, Vec<f32>>) {
        self.add_relabelled(sac_transition(tr));
    }

    fn after_env_step(&mut self, step: u64, s2: &Vec<f32>, acting: bool) {
        SacAgent::after_env_step(self, step, s2, acting);
    }

    /// The success critic at the deterministic action for `s_i ⊕ g`, in one batch.
    fn values(&mut self, states: &[Vec<f32>], goal: &Vec<f32>) -> Option<Vec<f32>> {
        let mut x = Vec::with_capacity(states.len() * (self.dims().obs + goal.len()));
        for s in states {
            x.extend_from_slice(&s[..self.dims().obs]);
            x.extend_from_slice(goal);
        }
        self.success_map(&x, states.len())
    }

    fn intrinsic(&self) -> Option<IntrinsicDiagnostics> {
        SacAgent::intrinsic(self).map(Intrinsic::diagnostics)
    }

    fn update_scalars(&self) -> Vec<(&'static str, f32)> {
        let u = self.last_update();
        if !u.learned {
            return Vec::new();
        }
        let mut out = vec![("critic_loss", u.critic_loss)];
        if self.success_critic().is_some() {
            out.push(("success_loss", u.success_loss));
        }
        out.extend([
            ("actor_loss", u.actor_loss),
            ("alpha", u.alpha),
            ("entropy", -u.mean_log_prob),
        ]);
        out
    }

    /// The actor (the deployed policy is its mean) and, when built, the success critic.
    fn snapshot_tensors(&self) -> Vec<(&'static str, &[f32])> {
        let mut out = vec![("actor", self.actor_params())];
        if self.success_critic().is_some() {
            out.push(("success", self.success_critic_params()));
        }
        out
    }

    fn load_snapshot(&mut self, tensors: &[Tensor], prefix: &str) -> Result<()> {
        let actor = tensor_values(
            tensors,
            &format!("{prefix}actor"),
            self.actor_params().len(),
        )?;
        self.set_actor_params(&actor);
        if self.success_critic().is_some() {
            let n = self.success_critic_params().len();
            let success = tensor_values(tensors, &format!("{prefix}success"), n)?;
            self.set_success_critic_params(&success);
        }
        Ok(())
    }

    fn set_threads(&mut self, threads: usize) {
        SacAgent::set_threads(self, threads);
    }

    /// Nothing to do: the SAC scratch buffers are rebuilt lazily.
    fn after_load(&mut self) {}

    fn before_save(&mut self) -> Result<()> {
        self.sync_device()
    }

    fn refresh(&mut self) {
        SacAgent::refresh(self);
    }

    fn poll_device(&mut self) -> bool {
        SacAgent::poll_device(self)
    }
}

fn sac_transition(tr: Transition<Vec<f32>, Vec<f32>, Vec<f32>>) -> SacTransition {
    SacTransition {
        obs: tr.obs,
        goal: tr.goal,
        action: tr.action,
        reward: tr.reward,
        next_obs: tr.next_obs,
        terminated: tr.terminated,
        truncated: tr.truncated,
    }
}

/// A continuous task and its measurements.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SacTask {
    env: ContinuousTask,
    demo_transitions: u64,
    /// Train steps that ended with the walker fallen, and on its back.
    fallen_steps: u64,
    flipped_steps: u64,
    #[serde(skip)]
    evaluator: Evaluator,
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

/// Gives the backward agent of MEDAL or R3L its reward model.
fn add_backward_reward(
    agent: &mut SacAgent,
    config: &ExperimentConfig,
    parts: &MethodParts,
    env: &ContinuousTask,
    seeds: &SeedStream,
) -> Result<()> {
    let o = env.dims().obs;
    let rng = seeds.rng("intrinsic/backward");
    match parts.backward_reward {
        BackwardReward::Task => {}
        BackwardReward::Discriminator => {
            let positives = match env.demos()? {
                Some(d) if config.use_demo => d
                    .forward
                    .transitions
                    .iter()
                    .map(|t| t.obs[..o].to_vec())
                    .collect(),
                _ => Vec::new(),
            };
            let d = Discriminator::new(&config.medal, o, positives, rng)?;
            agent.set_intrinsic(Intrinsic::Discriminator(d));
        }
        BackwardReward::Novelty => {
            agent.set_intrinsic(Intrinsic::Novelty(Novelty::new(&config.r3l, o, rng)?));
        }
    }
    Ok(())
}

impl SacTask {
    /// The train env.
    pub fn env(&self) -> &ContinuousTask {
        &self.env
    }

    /// Demonstration transitions loaded into the replay at the start.
    pub fn demo_transitions(&self) -> u64 {
        self.demo_transitions
    }

    /// The deterministic actions `tanh(μ)` `[n, |A|]` of `forward` for `obs` `[n, obs]`
    /// and `goals` `[n, goal]`: through the evaluator when one is set (its values agree
    /// with the CPU's within the parity tolerance), else the agent's own networks.
    fn deployed_actions(
        &mut self,
        forward: &mut SacAgent,
        obs: &[f32],
        goals: &[f32],
        n: usize,
    ) -> Vec<f32> {
        if let Some(actions) = self.evaluator_actions(forward, obs, goals, n) {
            return actions;
        }
        forward.act_deterministic_batch(obs, goals, n)
    }

    fn evaluator_actions(
        &mut self,
        forward: &SacAgent,
        obs: &[f32],
        goals: &[f32],
        n: usize,
    ) -> Option<Vec<f32>> {
        let evaluator = self.evaluator.get()?;
        let program = match forward.actor().program("actor") {
            Ok(p) => p,
            Err(e) => return self.evaluator.failed(&e),
        };
        let (o, g) = (self.env.dims().obs, self.env.dims().goal);
        let mut x = Vec::with_capacity(n * (o + g));
        for b in 0..n {
            x.extend_from_slice(&obs[b * o..(b + 1) * o]);
            x.extend_from_slice(&goals[b * g..(b + 1) * g]);
        }
        let job = Job {
            program: &program,
            weights: &[forward.actor_params()],
            input: Input::Dense(&x),
        };
        match evaluator.evaluate(&[job]) {
            Ok(mut out) => out.pop(),
            Err(e) => self.evaluator.failed(&e),
        }
    }
}

impl Task for SacTask {
    type Agent = SacAgent;
    const KIND: &'static str = "continuous";

    fn build(
        config: &ExperimentConfig,
        parts: &MethodParts,
        seeds: &SeedStream,
    ) -> Result<(Self, Agents<SacAgent>)> {
        let kind = config.env.task_kind().ok_or_else(|| {
            Error::config(
                "env",
                config.env.as_str(),
                "a continuous task (tabletop, tabletop-physics, point-mass, door, peg, minitaur)",
            )
        })?;
        let mut env =
            ContinuousTask::with_options(kind, config.reward_type, config.task_options(), seeds);
        env.reset();
        let dims = env.dims();
        let sac = SacConfig {
            trunc_as_terminal: parts.bootstrap == Some(Bootstrap::Terminal)
                || config.sac.trunc_as_terminal,
            compute_success_probability: config.sac.compute_success_probability
                && parts.needs_success_critic(Direction::Forward),
            ..config.sac.clone()
        };
        let mut forward = SacAgent::new(&sac, dims, seeds, "forward")?;
        let mut backward = if parts.separate_agents(config.separate_agents) {
            Some(SacAgent::new(&sac, dims, seeds, "backward")?)
        } else {
            None
        };
        let mut demo_transitions = 0;
        if config.use_demo
            && let Some(demos) = env.demos()?
        {
            demo_transitions += load_demos(&mut forward, &demos.forward, dims.obs);
            if parts.has_backward() {
                let agent = backward.as_mut().unwrap_or(&mut forward);
                demo_transitions += load_demos(agent, &demos.backward, dims.obs);
            }
        }
        check_demo_share(config, parts, &forward, backward.as_ref())?;
        if let Some(agent) = backward.as_mut() {
            add_backward_reward(agent, config, parts, &env, seeds)?;
            if parts.sharing == Sharing::Separate {
                agent.count_global_seed_frames();
                forward.count_global_seed_frames();
            }
        }
        let task = SacTask {
            env,
            demo_transitions,
            fallen_steps: 0,
            flipped_steps: 0,
            evaluator: Evaluator::default(),
        };
        Ok((task, Agents { forward, backward }))
    }

    fn state(&self) -> Vec<f32> {
        self.env.state()
    }

    fn step(&mut self, action: &Vec<f32>) -> Vec<f32> {
        self.env.step(action)
    }

    fn success(&self, s2: &Vec<f32>, g: &Vec<f32>) -> bool {
        self.env.success(s2, g)
    }

    fn reward(&self, s2: &Vec<f32>, g: &Vec<f32>) -> f32 {
        self.env.reward(s2, g)
    }

    fn reset(&mut self) {
        self.env.reset();
    }

    fn goal_states(&self) -> Vec<Vec<f32>> {
        self.env.goal_states()
    }

    /// The state itself, on the tasks whose goals are states (all but the walker).
    fn achieved_goal(&self, s: &Vec<f32>) -> Option<Vec<f32>> {
        let dims = self.env.dims();
        (dims.obs == dims.goal).then(|| s.clone())
    }

    fn demo_episodes(&self) -> Result<[Vec<DemoEpisode<Self>>; 2]> {
        let Some(demos) = self.env.demos()? else {
            return Ok([Vec::new(), Vec::new()]);
        };
        let o = self.env.dims().obs;
        let transitions = |episode: &[DemoTransition]| {
            episode
                .iter()
                .map(|tr| {
                    (
                        tr.obs[..o].to_vec(),
                        tr.action.clone(),
                        tr.next_obs[..o].to_vec(),
                    )
                })
                .collect()
        };
        let episodes = |d: &Demos| d.episodes().into_iter().map(transitions).collect();
        Ok([episodes(&demos.forward), episodes(&demos.backward)])
    }

    fn initial_states(&self) -> Vec<Vec<f32>> {
        self.env.initial_states()
    }

    fn observe(&mut self, _d: Direction, _s: &Vec<f32>, _s2: &Vec<f32>) {
        if let Some(m) = self.env.as_minitaur() {
            self.fallen_steps += u64::from(m.is_fallen());
            self.flipped_steps += u64::from(m.is_flipped());
        }
    }

    fn evaluate(
        &mut self,
        config: &ExperimentConfig,
        forward: &mut SacAgent,
        rng: &mut Rng,
        step: u64,
    ) -> EvalRecord {
        let n = config.test_episodes;
        let dims = self.env.dims();
        let goals_pool = self.env.goal_states();
        let mut envs = Vec::with_capacity(n);
        let mut goals = Vec::with_capacity(n * dims.goal);
        let setup_zone = zone(Zone::EvalSetup);
        for _ in 0..n {
            let mut e = self.env.sibling();
            e.reset_with(rng);
            envs.push(e);
            let i = rng.random_range(0..goals_pool.len());
            goals.extend_from_slice(&goals_pool[i]);
        }
        drop(setup_zone);
        let mut reached = vec![false; n];
        let mut returns = vec![0.0f64; n];
        let mut obs = Vec::with_capacity(n * dims.obs);
        for _ in 0..config.test_max_steps {
            obs.clear();
            for e in &envs {
                obs.extend(e.state());
            }
            let actions = {
                let _z = zone(Zone::EvalPolicy);
                self.deployed_actions(forward, &obs, &goals, n)
            };
            let _z = zone(Zone::EvalEnvStep);
            for (i, e) in envs.iter_mut().enumerate() {
                let a = &actions[i * dims.action..(i + 1) * dims.action];
                let s2 = e.step(a);
                let g = &goals[i * dims.goal..(i + 1) * dims.goal];
                returns[i] += f64::from(e.reward(&s2, g));
                reached[i] |= e.success(&s2, g);
            }
        }
        let k = n as f64;
        if let Some(w) = self.walker(step) {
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
            success: reached.iter().filter(|&&r| r).count() as f64 / k,
            ret: returns.iter().sum::<f64>() / k,
            success_all_states: None,
        }
    }

    fn fig3(
        &mut self,
        _config: &ExperimentConfig,
        _agents: (&mut SacAgent, Option<&mut SacAgent>),
        _step: u64,
    ) -> Option<Fig3Record> {
        None
    }

    fn walker(&self, steps: u64) -> Option<WalkerDiagnostics> {
        self.env.as_minitaur().map(|m| WalkerDiagnostics {
            fallen_fraction: self.fallen_steps as f64 / steps.max(1) as f64,
            flipped_fraction: self.flipped_steps as f64 / steps.max(1) as f64,
            motor_shutdowns: m.shutdowns(),
        })
    }
}

/// What only the continuous runs have.
impl Controller<SacTask> {
    /// Runs the deterministic policy of the evaluation episodes on `evaluator` (a GPU,
    /// typically) instead of the agent's own networks; `None` goes back to them. Actions
    /// agree with the CPU's within the parity tolerance (`tests/compute_parity.rs`), so an
    /// evaluation's returns can differ from a CPU run's in their last digits; training is
    /// unchanged. On an evaluator error the run logs it and goes back to the CPU.
    pub fn set_evaluator(&mut self, evaluator: Option<Box<dyn QEvaluator>>) {
        self.task_and_agents().0.evaluator = Evaluator::new(evaluator);
    }

    /// The training tape of each agent (forward, then backward) that can train on a device,
    /// `None` for one that stays on the CPU (the agents of MEDAL's and R3L's backward
    /// direction, which learn a reward model). The device's replay holds every transition
    /// the run can store, as the CPU's does: every demonstration and every train step, so
    /// that runs of one config but their seeds have the same tapes at any step (a resumed
    /// seed's replay holds what its own phases gave each agent), and `K` of them can share
    /// one runner of `K` slots per agent.
    ///
    /// # Errors
    /// [`Error::Config`] for an agent a tape does not cover.
    pub fn training_tapes(&self) -> Result<Vec<Option<SacTape>>> {
        let copies = 1 + match self.parts().relabel {
            Relabel::None => 0,
            Relabel::Hindsight => self.config().vaprl.relabel_goals as u64,
        };
        let transitions = self.demo_transitions() + self.config().train_steps;
        let agents = std::iter::once(self.forward_agent()).chain(self.backward_agent());
        agents
            .map(|agent| {
                if agent.intrinsic().is_some() {
                    return Ok(None);
                }
                let capacity = agent.replay().capacity() as u64;
                let rows = capacity.min(transitions * copies);
                SacTape::new(agent, rows as usize).map(Some)
            })
            .collect()
    }

    /// Trains each agent on its slot of a shared tape (forward, then backward; `None`: on
    /// the CPU). Returns what each agent trains on. Updates agree with the CPU's within
    /// the parity tolerance (`tests/tape_parity.rs`), so a run drifts from its CPU twin by
    /// rounding.
    ///
    /// # Errors
    /// [`Error::Config`] for a tape of another agent; [`Error::Compute`] from the device.
    pub fn train_on_tapes(
        &mut self,
        tapes: &[Option<(Arc<SharedTape>, usize)>],
    ) -> Result<Vec<String>> {
        let (_, forward, backward) = self.task_and_agents();
        let mut names = Vec::new();
        for (agent, tape) in std::iter::once(forward).chain(backward).zip(tapes) {
            match tape {
                Some((shared, slot)) => {
                    agent.train_on(Arc::clone(shared), *slot)?;
                    names.push(agent.device_name().unwrap_or_default());
                }
                None => names.push("cpu (a learned reward model)".to_string()),
            }
        }
        Ok(names)
    }

    /// Trains every agent that can on its own GPU tape (one slot) on the adapter `options`
    /// finds: [`Controller::training_tapes`], then [`Controller::train_on_tapes`].
    ///
    /// # Errors
    /// [`Error::Compute`] when no adapter works or a tape does not fit it.
    pub async fn train_on_gpu(&mut self, options: GpuOptions) -> Result<Vec<String>> {
        let mut shared = Vec::new();
        for tape in self.training_tapes()? {
            shared.push(match tape {
                Some(t) => {
                    let runner = GpuTape::new(t.tape, 1, options).await?;
                    let s = SharedTape::new(Box::new(runner), std::time::Duration::ZERO)?;
                    Some((Arc::new(s), 0))
                }
                None => None,
            });
        }
        self.train_on_tapes(&shared)
    }

    /// The evaluator's name, or `None` for the agent's CPU networks.
    pub fn evaluator_name(&self) -> Option<String> {
        self.task().evaluator.name()
    }

    /// The train env.
    pub fn env(&self) -> &ContinuousTask {
        self.task().env()
    }

    /// The forward (or shared) agent.
    pub fn agent(&self) -> &SacAgent {
        self.forward_agent()
    }

    /// Demonstration transitions loaded into the replay at the start.
    pub fn demo_transitions(&self) -> u64 {
        self.task().demo_transitions()
    }
}
