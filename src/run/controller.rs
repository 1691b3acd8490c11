//! [`Controller`]: the reset-free loop, written once for every task and method.
//!
//! One train step (the order of the original's `gc_rf_agent.py` and `earl.py`):
//! 1. If the phase has no goal yet, draw it ([`GoalChoice`]: forward from the task's goal
//!    states, backward from its initial states; VaPRL's curriculum: backward to the
//!    subgoal for the task goal drawn for the next forward phase).
//! 2. The acting agent picks an action for `s ⊕ g`; the phase counter `t` increments.
//! 3. The env steps to `s'`.
//! 4. `terminated = success(s', g)` (never for a backward controller with its own reward,
//!    [`MethodParts::success_ends`]); the switch rule decides on the **pre-action** state
//!    `s` (RISC: the acting agent's `p(s, g)`; the reverse curriculum: the forward agent's
//!    towards a drawn task goal); `failure = t ≥ M`; the env horizon is reached when
//!    `train_horizon` steps have passed since the last intervention;
//!    `truncated = (¬terminated ∧ (failure ∨ switch)) ∨ horizon`.
//! 5. Every agent sees `s'` ([`Learner::after_env_step`]: MEDAL's and R3L's reward models
//!    learn there); the acting agent stores `(s, a, reward(s', g), s', g, terminated,
//!    truncated)` and maybe learns. A gradient step whose loss comes out NaN or infinite
//!    is reported as a [`Divergence`], which the run directory turns into an error.
//! 6. If the phase ended it is labelled ([`EpisodeEnd`]: `Terminated` on success, else
//!    `Truncated` by the env horizon, the phase limit or a switch, in that priority) and
//!    the next phase's direction is chosen ([`MethodParts::next_direction`]). At the env
//!    horizon the env is reset (an *intervention*) and the next phase is forward; the
//!    episodic oracle resets after every phase. With hindsight relabelling (VaPRL) the
//!    ended phase's transitions are stored again with achieved goals ([`Hindsight`]).
//! 7. Every `test_frequency` steps: the deployed-policy evaluation; every `vis_frequency`
//!    steps: the Figure 3 maps, for tasks that have them.

use super::counters::Counters;
use super::hindsight::Hindsight;
use super::phase::Phase;
use super::snapshot::{Snapshot, Tensor};
use super::task::{DemoEpisode, Goal, Learner, State, Task, Transition};
use crate::agent::NonFinite;
use crate::config::ExperimentConfig;
use crate::config::{GoalChoice, MethodParts, Relabel, Resets, SwitchRule};
use crate::env::{Direction, EpisodeEnd, Truncation};
use crate::error::{Error, Result};
use crate::metrics::{BaselineDiagnostics, EvalRecord, Fig3Record, PhaseRecord, WalkerDiagnostics};
use crate::profile::{Zone, zone};
use crate::seed::{Rng, SeedStream};
use crate::switcher::{GoalGenerator, ReverseCurriculumSwitcher, RiscSwitcher, SubgoalCurriculum};
use serde::{Deserialize, Serialize};

/// What one [`Controller::step`] produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// A phase ended at this step.
    pub phase_end: Option<PhaseRecord>,
    /// An evaluation ran after this step.
    pub eval: Option<EvalRecord>,
    /// Figure 3 maps were taken after this step.
    pub fig3: Option<Fig3Record>,
    /// Whether a gradient step was taken.
    pub learned: bool,
    /// The gradient step gave a NaN or infinite value (the parameters are no longer
    /// finite); a run that goes on from here learns nothing.
    pub diverged: Option<Divergence>,
}

/// A train step taken up to its update ([`Controller::begin_step`]), to be finished by
/// [`Controller::finish_step`].
#[derive(Debug)]
#[must_use = "a begun step is finished by Controller::finish_step"]
pub struct PendingStep {
    report: StepReport,
    direction: Direction,
    /// Steps of the phase so far, this one included.
    phase_steps: u32,
    /// How the phase ended at this step, if it did.
    end: Option<EpisodeEnd>,
    /// The success critic's `p` the switch rule read.
    success_prob: Option<f32>,
}

/// Where and how training diverged: the step whose gradient step gave `quantity` as NaN
/// or infinite, and the controller that took it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Divergence {
    /// The 1-based train step.
    pub step: u64,
    /// Which controller's agent learned at it.
    pub direction: Direction,
    /// The non-finite loss (or α), by name.
    pub quantity: &'static str,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "training diverged at step {}: the {} agent's {} is NaN or infinite, so its \
             parameters are no longer finite (lower the learning rates or the reward scale \
             and start a new run)",
            self.step,
            self.direction.as_str(),
            self.quantity
        )
    }
}

/// The state of the method's switch rule.
#[derive(Clone, Debug, Serialize, Deserialize)]
enum Switcher {
    Never,
    Risc(RiscSwitcher),
    ReverseCurriculum(ReverseCurriculumSwitcher),
}

impl Switcher {
    fn new(rule: SwitchRule, config: &ExperimentConfig, rng: Rng) -> Self {
        match rule {
            SwitchRule::Never => Switcher::Never,
            SwitchRule::Risc => Switcher::Risc(RiscSwitcher::new(&config.switcher, rng)),
            SwitchRule::ReverseCurriculum => Switcher::ReverseCurriculum(
                ReverseCurriculumSwitcher::new(config.switcher.success_threshold, rng),
            ),
        }
    }
}

/// The whole state of a reset-free run of task family `T` (serialisable for checkpoints).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Serialize",
    deserialize = "T: serde::de::DeserializeOwned"
))]
pub struct Controller<T: Task> {
    config: ExperimentConfig,
    parts: MethodParts,
    task: T,
    forward: T::Agent,
    backward: Option<T::Agent>,
    switcher: Switcher,
    goals: GoalGenerator<Goal<T>>,
    /// VaPRL's curriculum over the demo states, and the goal drawn for the next forward
    /// phase.
    curriculum: Option<SubgoalCurriculum<State<T>>>,
    next_forward_goal: Option<Goal<T>>,
    hindsight: Option<Hindsight<T>>,
    eval_rng: Rng,
    phase: Phase<Goal<T>>,
    step: u64,
    since_intervention: u64,
    interventions: u64,
    counters: Counters,
    evals: Vec<(u64, f64, f64)>,
}

impl<T: Task> Controller<T> {
    /// A fresh run of `config` (validated by [`ExperimentConfig::resolve`]).
    ///
    /// # Errors
    /// What the task family fails with while building the env, its demos or the agents.
    pub fn new(config: ExperimentConfig) -> Result<Self> {
        let parts = config.method_parts();
        let seeds = SeedStream::new(config.seed);
        let (task, agents) = T::build(&config, &parts, &seeds)?;
        let goals = GoalGenerator::new(
            task.goal_states(),
            task.initial_states(),
            seeds.rng("goals"),
        );
        let demos = Self::demos_for(&task, &config, &parts)?;
        let curriculum = match parts.goals {
            GoalChoice::TaskGoals => None,
            GoalChoice::Curriculum => Some(Self::curriculum_of(&task, &config, &demos[0])?),
        };
        let hindsight = match parts.relabel {
            Relabel::None => None,
            Relabel::Hindsight => Some(Hindsight::new(
                config.vaprl.relabel_goals,
                seeds.rng("relabel"),
            )),
        };
        let mut run = Self {
            curriculum,
            next_forward_goal: None,
            hindsight,
            switcher: Switcher::new(parts.switch, &config, seeds.rng("switcher")),
            parts,
            task,
            forward: agents.forward,
            backward: agents.backward,
            goals,
            eval_rng: seeds.rng("eval"),
            phase: Phase::new(Direction::Forward),
            step: 0,
            since_intervention: 0,
            interventions: 0,
            counters: Counters::default(),
            evals: Vec::new(),
            config,
        };
        run.relabel_demos(demos, &seeds);
        Ok(run)
    }

    /// The task's demonstrations, forward and backward, when VaPRL's curriculum or
    /// hindsight reads them (loaded once: door's and peg's are scripted rollouts); empty
    /// without `use_demo` or for the other methods.
    fn demos_for(
        task: &T,
        config: &ExperimentConfig,
        parts: &MethodParts,
    ) -> Result<[Vec<DemoEpisode<T>>; 2]> {
        let reads = parts.goals == GoalChoice::Curriculum || parts.relabel == Relabel::Hindsight;
        if config.use_demo && reads {
            task.demo_episodes()
        } else {
            Ok([Vec::new(), Vec::new()])
        }
    }

    /// VaPRL's curriculum over the forward demos' states.
    fn curriculum_of(
        task: &T,
        config: &ExperimentConfig,
        demos: &[DemoEpisode<T>],
    ) -> Result<SubgoalCurriculum<State<T>>> {
        let episodes = demos.iter().map(states_of::<T>).collect();
        let curriculum = SubgoalCurriculum::new(episodes, config.vaprl.epsilon)?;
        if task.achieved_goal(curriculum.first_state()).is_none() {
            return Err(Error::config(
                "env",
                config.env.as_str(),
                "a task whose goals are states (VaPRL's subgoals are demo states)",
            ));
        }
        Ok(curriculum)
    }

    /// Makes every agent whole before the run is saved ([`Learner::before_save`]).
    ///
    /// # Errors
    /// [`crate::Error::Compute`] from a device an agent trains on.
    pub fn before_save(&mut self) -> Result<()> {
        self.forward.before_save()?;
        if let Some(b) = self.backward.as_mut() {
            b.before_save()?;
        }
        Ok(())
    }

    /// Re-creates scratch state after deserialisation.
    pub fn after_load(&mut self) {
        self.forward.after_load();
        if let Some(b) = self.backward.as_mut() {
            b.after_load();
        }
    }

    /// Threads per gradient step (results never depend on it).
    pub fn set_threads(&mut self, threads: usize) {
        self.forward.set_threads(threads);
        if let Some(b) = self.backward.as_mut() {
            b.set_threads(threads);
        }
    }

    /// The config.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// What the method is made of.
    pub fn parts(&self) -> &MethodParts {
        &self.parts
    }

    /// The task (env and its measurements).
    pub fn task(&self) -> &T {
        &self.task
    }

    /// Train steps done.
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// Whether all train steps are done.
    pub fn finished(&self) -> bool {
        self.step >= self.config.train_steps
    }

    /// Running totals.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Interventions so far: env resets at the `train_horizon`.
    pub fn num_interventions(&self) -> u64 {
        self.interventions
    }

    /// The current phase.
    pub fn phase(&self) -> &Phase<Goal<T>> {
        &self.phase
    }

    /// All evaluations so far as `(step, success, return)`.
    pub fn evals(&self) -> &[(u64, f64, f64)] {
        &self.evals
    }

    /// With hindsight relabelling (VaPRL), relabels every demonstration episode in the
    /// replays (`[forward, backward]`; the backward ones only where the method has backward
    /// phases, as they were loaded) as a phase is relabelled when it ends ([`Hindsight`],
    /// goals achieved later in the same episode), into the agent that holds it, from the
    /// stream `relabel/demos`. The agent's own phases never move the mug to where the
    /// demonstrations carry it, so only the demos' relabels teach it to reach their states,
    /// which are the curriculum's subgoals.
    fn relabel_demos(&mut self, demos: [Vec<DemoEpisode<T>>; 2], seeds: &SeedStream) {
        if self.hindsight.is_none() {
            return;
        }
        let mut h = Hindsight::new(self.config.vaprl.relabel_goals, seeds.rng("relabel/demos"));
        let [forward, backward] = demos;
        let backward = if self.parts.has_backward() {
            backward
        } else {
            Vec::new()
        };
        for (d, episodes) in [
            (Direction::Forward, forward),
            (Direction::Backward, backward),
        ] {
            for episode in &episodes {
                for (s, a, s2) in episode {
                    h.record(s, a, s2);
                }
                for tr in h.relabel(&self.task) {
                    self.agent_mut(d).store(tr);
                }
            }
        }
    }

    /// The walker's falls and motor shutdowns so far (`None` for the other tasks).
    pub fn walker(&self) -> Option<WalkerDiagnostics> {
        self.task.walker(self.step)
    }

    /// What MEDAL's, R3L's and VaPRL's own machinery reports (`None` for the other
    /// methods).
    pub fn baseline(&self) -> Option<BaselineDiagnostics> {
        let model = self.backward.as_ref().and_then(Learner::intrinsic);
        let curriculum = self.curriculum.as_ref().and_then(SubgoalCurriculum::stats);
        if model.is_none() && self.curriculum.is_none() {
            return None;
        }
        Some(BaselineDiagnostics {
            discriminator_accuracy: model.and_then(|m| m.discriminator_accuracy),
            mean_novelty: model.and_then(|m| m.mean_novelty),
            model_steps: model.map(|m| m.model_steps),
            subgoal_distance: curriculum.map(|c| c.last_distance),
            mean_subgoal_distance: curriculum.map(|c| c.mean_distance),
            qualified_subgoal_share: curriculum.map(|c| c.qualified_share),
            subgoal_max_value: curriculum.map(|c| f64::from(c.last_max_value)),
            mean_subgoal_max_value: curriculum.map(|c| c.mean_max_value),
        })
    }

    /// The agents' last gradient-step scalars ([`Learner::update_scalars`]) as
    /// `forward/<name>` and `backward/<name>`; an agent that acts in both directions is
    /// `shared/<name>`.
    pub fn agent_scalars(&self) -> Vec<(String, f32)> {
        let shared = self.backward.is_none() && self.parts.has_backward();
        let first = if shared { "shared" } else { "forward" };
        let agents = [
            (first, Some(&self.forward)),
            ("backward", self.backward.as_ref()),
        ];
        let mut out = Vec::new();
        for (name, agent) in agents {
            let Some(agent) = agent else { continue };
            let scalars = agent.update_scalars().into_iter();
            out.extend(scalars.map(|(k, v)| (format!("{name}/{k}"), v)));
        }
        out
    }

    /// The forward agent (shared by both directions unless agents are separate).
    pub fn forward_agent(&self) -> &T::Agent {
        &self.forward
    }

    /// The backward agent, when the method has a separate one.
    pub fn backward_agent(&self) -> Option<&T::Agent> {
        self.backward.as_ref()
    }

    /// The agent acting in direction `d`.
    pub fn agent_mut(&mut self, d: Direction) -> &mut T::Agent {
        match (d, self.backward.as_mut()) {
            (Direction::Backward, Some(b)) => b,
            _ => &mut self.forward,
        }
    }

    /// The task and both agents at once (for maps that read several of them).
    pub fn task_and_agents(&mut self) -> (&mut T, &mut T::Agent, Option<&mut T::Agent>) {
        (&mut self.task, &mut self.forward, self.backward.as_mut())
    }

    fn phase_goal(&mut self) -> Goal<T> {
        if let Some(g) = &self.phase.goal {
            return g.clone();
        }
        let d = self.phase.direction;
        let g = match (self.parts.goals, d) {
            (GoalChoice::TaskGoals, _) => self.goals.generate(d),
            (GoalChoice::Curriculum, Direction::Forward) => self
                .next_forward_goal
                .take()
                .unwrap_or_else(|| self.goals.generate(d)),
            (GoalChoice::Curriculum, Direction::Backward) => self.subgoal(),
        };
        self.phase.goal = Some(g.clone());
        g
    }

    /// VaPRL: draws the next forward phase's task goal `g*` and returns the curriculum's
    /// subgoal for it (the forward agent's values of every demo state towards `g*`).
    fn subgoal(&mut self) -> Goal<T> {
        let task_goal = self.goals.generate(Direction::Forward);
        let Some(c) = self.curriculum.as_mut() else {
            return self.goals.generate(Direction::Backward);
        };
        let (task, forward) = (&self.task, &mut self.forward);
        let s = c.pick(
            |end| task.success(end, &task_goal),
            |states| {
                forward
                    .values(states, &task_goal)
                    .unwrap_or_else(|| vec![0.0; states.len()])
            },
        );
        self.next_forward_goal = Some(task_goal);
        self.task
            .achieved_goal(&s)
            .unwrap_or_else(|| self.goals.generate(Direction::Backward))
    }

    /// Decides a switch for the agent acting in `d` at phase step `t` on the pre-action
    /// state `s`, and the success probability it decided on.
    fn decide_switch(
        &mut self,
        d: Direction,
        t: u32,
        s: &State<T>,
        goal: &Goal<T>,
    ) -> (bool, Option<f32>) {
        match self.switcher {
            Switcher::Never => (false, None),
            Switcher::Risc(_) => {
                let p = self.agent_mut(d).success_prob(s, goal);
                let Switcher::Risc(sw) = &mut self.switcher else {
                    unreachable!("matched above")
                };
                (sw.should_switch(d, t, p.unwrap_or(0.0)), p)
            }
            Switcher::ReverseCurriculum(_) if d == Direction::Forward => (false, None),
            Switcher::ReverseCurriculum(ref mut sw) => {
                let gi = sw.draw_goal(self.goals.goal_states().len());
                let p = self.forward.success_prob(s, &self.goals.goal_states()[gi]);
                (sw.should_switch(p.unwrap_or(0.0)), p)
            }
        }
    }

    /// Runs one train step (see the module docs): [`Controller::begin_step`], then
    /// [`Controller::finish_step`].
    pub fn step(&mut self) -> StepReport {
        let pending = self.begin_step();
        self.finish_step(pending)
    }

    /// Whether every agent's networks are up to date, without waiting
    /// ([`Learner::poll_device`]): what a browser checks before each part of a step, since
    /// its GPU answers only between turns of its event loop. Always true on the CPU.
    pub fn poll_devices(&mut self) -> bool {
        let forward = self.forward.poll_device();
        let backward = self.backward.as_mut().is_none_or(|b| b.poll_device());
        forward && backward
    }

    /// The first part of a train step: acting, the env step, the switch decision and the
    /// agent's update. Its agent acts with its networks as they are, so an agent on a device
    /// must be up to date ([`Controller::poll_devices`]) where waiting is impossible.
    pub fn begin_step(&mut self) -> PendingStep {
        let d = self.phase.direction;
        let goal = self.phase_goal();
        let s = self.task.state();
        let action = {
            let _z = zone(Zone::Act);
            self.agent_mut(d).act(&s, &goal)
        };
        self.phase.steps += 1;
        let t = self.phase.steps;
        let s2 = {
            let _z = zone(Zone::EnvStep);
            self.task.step(&action)
        };
        self.since_intervention += 1;
        self.task.observe(d, &s, &s2);
        let terminated = self.parts.success_ends(d) && self.task.success(&s2, &goal);
        let (switch, p) = {
            let _z = zone(Zone::SwitchRule);
            self.decide_switch(d, t, &s, &goal)
        };
        let failure = t >= self.config.switcher.phase_step_limit;
        let horizon =
            self.config.train_horizon > 0 && self.since_intervention >= self.config.train_horizon;
        let truncated = (!terminated && (failure || switch)) || horizon;
        let reward = self.task.reward(&s2, &goal);
        self.after_env_step(d, &s2);
        if let Some(h) = self.hindsight.as_mut() {
            let _z = zone(Zone::Relabel);
            h.record(&s, &action, &s2);
        }
        let _update = zone(Zone::Update);
        let update = self.agent_mut(d).update(Transition {
            obs: s,
            action,
            reward,
            next_obs: s2,
            goal,
            terminated,
            truncated,
        });
        drop(_update);
        let learned = update.unwrap_or(true);
        self.counters.updates += u64::from(learned);
        self.step += 1;
        let report = StepReport {
            learned,
            diverged: update.err().map(|NonFinite(quantity)| Divergence {
                step: self.step,
                direction: d,
                quantity,
            }),
            ..StepReport::default()
        };
        let end = if terminated {
            Some(EpisodeEnd::Terminated)
        } else if horizon {
            Some(EpisodeEnd::Truncated(Truncation::EnvHorizon))
        } else if failure {
            Some(EpisodeEnd::Truncated(Truncation::PhaseLimit))
        } else if switch {
            Some(EpisodeEnd::Truncated(Truncation::Switch))
        } else {
            None
        };
        PendingStep {
            report,
            direction: d,
            phase_steps: t,
            end,
            success_prob: p,
        }
    }

    /// Whether [`Controller::finish_step`] of the step begun last reads the networks (an
    /// evaluation or Figure 3 is due after it): an agent on a device must then be up to
    /// date with that step's update first.
    pub fn finish_reads_networks(&self) -> bool {
        self.step.is_multiple_of(self.config.test_frequency)
            || self.step.is_multiple_of(self.config.vis_frequency)
    }

    /// The rest of the step `pending` began: the phase end, and the evaluation and Figure 3
    /// maps when due ([`Controller::finish_reads_networks`]).
    pub fn finish_step(&mut self, pending: PendingStep) -> StepReport {
        let mut report = pending.report;
        if let Some(end) = pending.end {
            let (d, t, p) = (pending.direction, pending.phase_steps, pending.success_prob);
            report.phase_end = Some(self.end_phase(d, t, end, p));
        }
        if self.step.is_multiple_of(self.config.test_frequency) {
            report.eval = Some(self.evaluate(self.step));
        }
        if self.step.is_multiple_of(self.config.vis_frequency) {
            report.fig3 = self.fig3_record();
        }
        report
    }

    /// Lets every agent see the state train step `self.step + 1` reached.
    fn after_env_step(&mut self, d: Direction, s2: &State<T>) {
        let _z = zone(Zone::RewardModel);
        let step = self.step + 1;
        let shared = self.backward.is_none();
        self.forward
            .after_env_step(step, s2, shared || d == Direction::Forward);
        if let Some(b) = self.backward.as_mut() {
            b.after_env_step(step, s2, d == Direction::Backward);
        }
    }

    /// Counts and records the end of the phase in `d` after `t` steps, starts the next
    /// one, and resets the env at the horizon or after every episodic phase.
    fn end_phase(&mut self, d: Direction, t: u32, end: EpisodeEnd, p: Option<f32>) -> PhaseRecord {
        self.counters.record(end, d);
        if let Some(h) = self.hindsight.as_mut() {
            let _z = zone(Zone::Relabel);
            for tr in h.relabel(&self.task) {
                self.agent_mut(d).store(tr);
            }
        }
        let horizon = end == EpisodeEnd::Truncated(Truncation::EnvHorizon);
        let reset = horizon || self.parts.resets == Resets::EveryPhase;
        self.phase = Phase::new(self.parts.next_direction(d, reset));
        if let Switcher::Risc(sw) = &mut self.switcher {
            sw.new_phase();
        }
        if reset {
            let _z = zone(Zone::Reset);
            self.task.reset();
            self.counters.resets += 1;
        }
        if horizon {
            self.since_intervention = 0;
            self.interventions += 1;
            tracing::info!(
                step = self.step,
                num_interventions = self.interventions,
                "intervention: train env reset"
            );
        }
        PhaseRecord {
            step: self.step,
            direction: d,
            length: t,
            end,
            success_prob: p,
        }
    }

    /// The networks a viewer needs at this step ([`Snapshot`]).
    pub fn snapshot(&self) -> Snapshot {
        let mut tensors = Vec::new();
        let agents = [
            ("forward/", Some(&self.forward)),
            ("backward/", self.backward.as_ref()),
        ];
        for (prefix, agent) in agents {
            for (name, values) in agent.map(Learner::snapshot_tensors).unwrap_or_default() {
                tensors.push(Tensor::from_f32(format!("{prefix}{name}"), values));
            }
        }
        Snapshot {
            env: self.config.env.as_str().into(),
            method: self.config.method.as_str().into(),
            seed: self.config.seed,
            step: self.step,
            tensors,
        }
    }

    /// Puts a snapshot's networks into this run's agents, so that its deployed policy and
    /// maps are those of the snapshot's step (a viewer's run, built from the same config).
    ///
    /// # Errors
    /// [`Error::Snapshot`] if the snapshot is of another task or method, or a tensor is
    /// missing or of another size than this run's network.
    pub fn load_snapshot(&mut self, snapshot: &Snapshot) -> Result<()> {
        let (env, method) = (self.config.env.as_str(), self.config.method.as_str());
        if snapshot.env != env || snapshot.method != method {
            return Err(Error::Snapshot {
                source_name: format!("of step {}", snapshot.step),
                reason: format!(
                    "it is of {} × {}, this run is {env} × {method}",
                    snapshot.env, snapshot.method
                ),
            });
        }
        self.forward.load_snapshot(&snapshot.tensors, "forward/")?;
        if let Some(b) = self.backward.as_mut() {
            b.load_snapshot(&snapshot.tensors, "backward/")?;
        }
        Ok(())
    }

    /// The final evaluation, logged at `train_steps + 1` (as the original's logger does).
    pub fn final_eval(&mut self) -> EvalRecord {
        self.evaluate(self.step + 1)
    }

    /// The deployed-policy evaluation, recorded as after train step `step`.
    pub fn evaluate(&mut self, step: u64) -> EvalRecord {
        let _z = zone(Zone::Evaluation);
        self.forward.refresh();
        let record = self
            .task
            .evaluate(&self.config, &mut self.forward, &mut self.eval_rng, step);
        self.evals.push((step, record.success, record.ret));
        record
    }

    /// The Figure 3 record at the current step, for tasks that have one.
    pub fn fig3_record(&mut self) -> Option<Fig3Record> {
        let _z = zone(Zone::Fig3);
        self.forward.refresh();
        if let Some(b) = self.backward.as_mut() {
            b.refresh();
        }
        self.task.fig3(
            &self.config,
            (&mut self.forward, self.backward.as_mut()),
            self.step,
        )
    }
}

/// A demonstration's states: every transition's `s`, then the last one's `s'`.
fn states_of<T: Task>(episode: &DemoEpisode<T>) -> Vec<State<T>> {
    let last = episode.last().map(|(_, _, s2)| s2.clone());
    episode
        .iter()
        .map(|(s, _, _)| s.clone())
        .chain(last)
        .collect()
}
