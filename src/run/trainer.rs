//! [`Trainer`]: a steppable state machine that runs the exact phase mechanics of spec
//! §1.3 (the CLI loops over [`Trainer::step`]; the playground calls it per frame).
//!
//! One train step:
//! 1. If the phase has no goal yet, draw it (forward: a goal state; backward: an initial
//!    state).
//! 2. The acting agent picks an action for `s ⊕ g`; the phase counter `t` increments.
//! 3. The env steps to `s'`.
//! 4. `success = success(s', g)`; the switcher decides on the **pre-action** state `s`
//!    (`p(s, g)` of the acting agent); `failure = t ≥ M`;
//!    `truncated = ¬success ∧ (failure ∨ switch)`.
//! 5. The acting agent stores `(s, a, reward(s', g), s', g, terminated = success,
//!    truncated)` and maybe learns.
//! 6. If the phase ended, the direction flips (naive and episodic stay forward) and the
//!    next goal is drawn lazily; the episodic oracle resets the env to the start.
//! 7. Every `test_frequency` steps: deployed-policy evaluation; every `vis_frequency`
//!    steps: the Figure 3 maps.

use crate::agent::{GridDqn, GridInput, QOutput};
use crate::compute::{Input, Job, QEvaluator};
use crate::config::{ExperimentConfig, Method};
use crate::env::{Cell, Direction, EpisodeEnd, FourRooms, FourRoomsLayout, Truncation};
use crate::metrics::{EvalRecord, Fig3Record, PhaseRecord};
use crate::seed::{Rng, SeedStream};
use crate::switcher::{GoalGenerator, ReverseCurriculumSwitcher, RiscSwitcher};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Forward `max_a Q`, forward success probability and backward `max_a Q` over the free
/// cells (see [`Trainer::value_maps`]).
pub type ValueMaps = (Vec<f32>, Vec<f32>, Vec<f32>);

/// The current phase (`GCAgentState` of the original, without the logging fields).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phase {
    /// Acting controller.
    pub direction: Direction,
    /// The phase goal; `None` until the phase's first act.
    pub goal: Option<Cell>,
    /// Steps taken in this phase.
    pub steps: u32,
}

impl Phase {
    fn new(direction: Direction) -> Self {
        Self {
            direction,
            goal: None,
            steps: 0,
        }
    }
}

/// Running totals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Phases ended.
    pub phases: u64,
    /// Phases ended by a switch.
    pub switches: u64,
    /// Phases ended at the phase limit.
    pub phase_limits: u64,
    /// Forward phases that reached their goal.
    pub forward_successes: u64,
    /// Backward phases that reached their goal.
    pub backward_successes: u64,
    /// Env resets (episodic oracle).
    pub resets: u64,
    /// Gradient steps taken.
    pub updates: u64,
}

impl Counters {
    /// Counts one phase that ended with `end` in `direction`. An env-horizon truncation
    /// (an intervention) counts as a phase but as neither a switch nor a phase limit.
    pub fn record(&mut self, end: EpisodeEnd, direction: Direction) {
        self.phases += 1;
        match (end, direction) {
            (EpisodeEnd::Terminated, Direction::Forward) => self.forward_successes += 1,
            (EpisodeEnd::Terminated, Direction::Backward) => self.backward_successes += 1,
            (EpisodeEnd::Truncated(Truncation::Switch), _) => self.switches += 1,
            (EpisodeEnd::Truncated(Truncation::PhaseLimit), _) => self.phase_limits += 1,
            (EpisodeEnd::Truncated(Truncation::EnvHorizon), _) => {}
        }
    }
}

/// What one [`Trainer::step`] produced.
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
}

#[derive(Clone, Debug, Serialize, Deserialize)]
enum Switcher {
    Risc(RiscSwitcher),
    Rc(ReverseCurriculumSwitcher),
    Never,
}

/// The whole state of a reset-free run (serialisable for checkpoints).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Trainer {
    config: ExperimentConfig,
    env: FourRooms,
    forward: GridDqn,
    backward: Option<GridDqn>,
    switcher: Switcher,
    goals: GoalGenerator,
    phase: Phase,
    step: u64,
    counters: Counters,
    visitation: VecDeque<(Cell, Cell)>,
    visitation_global: Vec<u64>,
    eval_rng: Rng,
    evals: Vec<(u64, f64, f64)>,
    distances: Vec<u32>,
    fig3_written: bool,
    #[serde(skip)]
    evaluator: Evaluator,
}

/// An optional [`QEvaluator`] for the maps and the lock-step evaluation. It is not part of
/// the run's state: checkpoints skip it and a clone of the trainer evaluates with the
/// agents' own CPU networks.
#[derive(Default)]
struct Evaluator(Option<Box<dyn QEvaluator>>);

impl Clone for Evaluator {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for Evaluator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(e) => write!(f, "Evaluator({})", e.name()),
            None => write!(f, "Evaluator(agents' CPU networks)"),
        }
    }
}

impl Trainer {
    /// A fresh run of `config` (validated by the caller through
    /// [`ExperimentConfig::resolve`]).
    pub fn new(config: ExperimentConfig) -> Self {
        let seeds = SeedStream::new(config.seed);
        let layout = FourRoomsLayout::paper();
        let env = FourRooms::new(layout.clone());
        let uses_success = matches!(config.method, Method::Risc | Method::Rc);
        let mut init = seeds.rng("init");
        let walls = layout.walls().to_vec();
        let forward = GridDqn::new(
            &config.agent,
            &walls,
            uses_success,
            &mut init,
            seeds.rng("act/forward"),
            seeds.rng("replay/forward"),
        );
        let backward = (config.method.has_backward() && config.separate_agents).then(|| {
            GridDqn::new(
                &config.agent,
                &walls,
                config.method == Method::Risc,
                &mut init,
                seeds.rng("act/backward"),
                seeds.rng("replay/backward"),
            )
        });
        let switcher = match config.method {
            Method::Risc => {
                Switcher::Risc(RiscSwitcher::new(&config.switcher, seeds.rng("switcher")))
            }
            Method::Rc => Switcher::Rc(ReverseCurriculumSwitcher::new(
                config.switcher.success_threshold,
                seeds.rng("switcher"),
            )),
            _ => Switcher::Never,
        };
        let goals = GoalGenerator::new(env.goal_states(), env.initial_states(), seeds.rng("goals"));
        let distances = layout.distances_to(layout.goal());
        Self {
            env,
            forward,
            backward,
            switcher,
            goals,
            phase: Phase::new(Direction::Forward),
            step: 0,
            counters: Counters::default(),
            visitation: VecDeque::with_capacity(config.visitation_window),
            visitation_global: vec![0; 19 * 19],
            eval_rng: seeds.rng("eval"),
            evals: Vec::new(),
            distances,
            fig3_written: false,
            evaluator: Evaluator::default(),
            config,
        }
    }

    /// Evaluates the Figure 3 maps and the lock-step evaluation episodes with `evaluator`
    /// (a GPU, typically) instead of the agents' own networks; `None` goes back to them.
    /// Values agree to float tolerance (`tests/compute_parity.rs`), so evaluation actions
    /// can differ from a CPU run only where two Q-values tie to within it. On an evaluator
    /// error the trainer logs it and goes back to the CPU networks.
    pub fn set_evaluator(&mut self, evaluator: Option<Box<dyn QEvaluator>>) {
        self.evaluator = Evaluator(evaluator);
    }

    /// The evaluator's name, or `None` for the agents' CPU networks.
    pub fn evaluator_name(&self) -> Option<String> {
        self.evaluator.0.as_ref().map(|e| e.name())
    }

    /// Threads per gradient step (see [`GridDqn::set_threads`]; results do not change).
    pub fn set_threads(&mut self, threads: usize) {
        self.forward.set_threads(threads);
        if let Some(b) = self.backward.as_mut() {
            b.set_threads(threads);
        }
    }

    /// Re-creates scratch state after deserialisation.
    pub fn after_load(&mut self) {
        self.forward.reset_caches();
        if let Some(b) = self.backward.as_mut() {
            b.reset_caches();
        }
    }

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

    /// Running totals.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The agent's cell in the training env.
    pub fn agent_cell(&self) -> Cell {
        self.env.agent()
    }

    /// The forward agent.
    pub fn forward_agent(&self) -> &GridDqn {
        &self.forward
    }

    /// The backward agent, when the method has a separate one.
    pub fn backward_agent(&self) -> Option<&GridDqn> {
        self.backward.as_ref()
    }

    /// Mutable access to the agent acting in `direction` (for evaluation and maps).
    pub fn agent_for(&mut self, direction: Direction) -> &mut GridDqn {
        self.agent_mut(direction)
    }

    /// All evaluations so far as `(step, success, return)`.
    pub fn evals(&self) -> &[(u64, f64, f64)] {
        &self.evals
    }

    fn agent_mut(&mut self, d: Direction) -> &mut GridDqn {
        match (d, self.backward.as_mut()) {
            (Direction::Backward, Some(b)) => b,
            _ => &mut self.forward,
        }
    }

    /// Decides a switch for the acting agent on the pre-action state `s`.
    fn decide_switch(&mut self, d: Direction, t: u32, s: Cell, goal: Cell) -> (bool, Option<f32>) {
        match &self.switcher {
            Switcher::Never => (false, None),
            Switcher::Risc(_) => {
                let p = self.agent_mut(d).success_prob(GridInput { agent: s, goal });
                let Switcher::Risc(sw) = &mut self.switcher else {
                    unreachable!("matched above")
                };
                (sw.should_switch(d, t, p), Some(p))
            }
            Switcher::Rc(_) => {
                if d == Direction::Forward {
                    return (false, None);
                }
                let Switcher::Rc(sw) = &mut self.switcher else {
                    unreachable!("matched above")
                };
                let gi = sw.draw_goal(self.goals.goal_states().len());
                let g_f = self.goals.goal_states()[gi];
                let p = self.forward.success_prob(GridInput {
                    agent: s,
                    goal: g_f,
                });
                let Switcher::Rc(sw) = &self.switcher else {
                    unreachable!("matched above")
                };
                (sw.should_switch(p), Some(p))
            }
        }
    }

    /// Runs one train step (see the module docs).
    pub fn step(&mut self) -> StepReport {
        let d = self.phase.direction;
        let goal = match self.phase.goal {
            Some(g) => g,
            None => {
                let g = self.goals.generate(d);
                self.phase.goal = Some(g);
                g
            }
        };
        let s = self.env.agent();
        let action = self.agent_mut(d).act(GridInput { agent: s, goal });
        self.phase.steps += 1;
        let t = self.phase.steps;
        let (s2, _env_reward) = self.env.step(action);
        let terminated = FourRooms::success(s2, goal);
        let (switch, p) = self.decide_switch(d, t, s, goal);
        let failure = t >= self.config.switcher.phase_step_limit;
        let truncated = !terminated && (failure || switch);
        let stats = self.agent_mut(d).update(crate::agent::GridTransition {
            obs: s,
            action: action as u8,
            reward: FourRooms::reward(s2, goal),
            next_obs: s2,
            goal,
            terminated,
            truncated,
        });
        if stats.learned {
            self.counters.updates += 1;
        }
        if d == Direction::Forward {
            if self.visitation.len() == self.config.visitation_window {
                self.visitation.pop_front();
            }
            self.visitation.push_back((s, s2));
        }
        self.visitation_global[s2.index()] += 1;
        self.step += 1;
        let mut report = StepReport {
            learned: stats.learned,
            ..StepReport::default()
        };
        if terminated || truncated {
            let end = if terminated {
                EpisodeEnd::Terminated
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
            let next = match self.config.method {
                Method::Naive | Method::Episodic => Direction::Forward,
                _ => d.flip(),
            };
            self.phase = Phase::new(next);
            if let Switcher::Risc(sw) = &mut self.switcher {
                sw.new_phase();
            }
            if self.config.method == Method::Episodic {
                self.env.reset();
                self.counters.resets += 1;
            }
        }
        if self.step.is_multiple_of(self.config.test_frequency) {
            report.eval = Some(self.evaluate(self.step));
        }
        if self.step.is_multiple_of(self.config.vis_frequency) {
            report.fig3 = Some(self.fig3_record());
        }
        report
    }

    /// The final evaluation, logged at `train_steps + 1` (spec §7).
    pub fn final_eval(&mut self) -> EvalRecord {
        self.evaluate(self.step + 1)
    }

    /// Deployed-policy evaluation: `test_episodes` episodes of `test_max_steps` steps from
    /// the start, forward agent, test ε, stepped in lock-step with one batched network
    /// call per step; success = the goal was reached at any step.
    pub fn evaluate(&mut self, step: u64) -> EvalRecord {
        let layout = self.env.layout().clone();
        let goal = layout.goal();
        let starts = vec![layout.start(); self.config.test_episodes];
        let (success, ret) = self.rollouts(&layout, &starts, goal);
        let success_all_states = self.config.eval_every_state.then(|| {
            let cells = layout.free_cells().to_vec();
            self.rollouts(&layout, &cells, goal).0
        });
        self.evals.push((step, success, ret));
        EvalRecord {
            step,
            success,
            ret,
            success_all_states,
        }
    }

    fn rollouts(&mut self, layout: &FourRoomsLayout, starts: &[Cell], goal: Cell) -> (f64, f64) {
        let mut envs: Vec<FourRooms> = starts
            .iter()
            .map(|&c| {
                let mut e = FourRooms::new(layout.clone());
                e.reset_to(c);
                e
            })
            .collect();
        let mut reached = vec![false; envs.len()];
        let mut returns = vec![0.0f64; envs.len()];
        let mut inputs = Vec::with_capacity(envs.len());
        for _ in 0..self.config.test_max_steps {
            inputs.clear();
            inputs.extend(envs.iter().map(|e| GridInput {
                agent: e.agent(),
                goal,
            }));
            let actions = match self.evaluator_q(&inputs) {
                Some(q) => self.forward.act_test_from_q(&q, &mut self.eval_rng),
                None => self.forward.act_test(&inputs, &mut self.eval_rng),
            };
            for (i, (e, a)) in envs.iter_mut().zip(actions).enumerate() {
                let (next, r) = e.step(a);
                returns[i] += f64::from(r);
                reached[i] |= FourRooms::success(next, goal);
            }
        }
        let n = envs.len() as f64;
        (
            reached.iter().filter(|&&r| r).count() as f64 / n,
            returns.iter().sum::<f64>() / n,
        )
    }

    /// Per-cell maps over the free cells: forward `max_a Q`, forward success probability,
    /// backward `max_a Q` (each from one batched call).
    pub fn value_maps(&mut self) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        if let Some(maps) = self.evaluator_maps() {
            return maps;
        }
        let layout = self.env.layout().clone();
        let g_f = layout.goal();
        let inputs: Vec<GridInput> = layout
            .free_cells()
            .iter()
            .map(|&c| GridInput {
                agent: c,
                goal: g_f,
            })
            .collect();
        let q_forward: Vec<f32> = self
            .forward
            .q_values(&inputs)
            .chunks_exact(4)
            .map(crate::agent::dqn_max)
            .collect();
        let success_forward = self.forward.success_probs(&inputs);
        let q_backward = match self.backward.as_mut() {
            Some(b) => {
                let g_b = layout.start();
                let inputs: Vec<GridInput> = layout
                    .free_cells()
                    .iter()
                    .map(|&c| GridInput {
                        agent: c,
                        goal: g_b,
                    })
                    .collect();
                b.q_values(&inputs)
                    .chunks_exact(4)
                    .map(crate::agent::dqn_max)
                    .collect()
            }
            None => Vec::new(),
        };
        (q_forward, success_forward, q_backward)
    }

    /// Forward-agent Q-values `[n, 4]` of `inputs` from the evaluator, if one is set.
    fn evaluator_q(&mut self, inputs: &[GridInput]) -> Option<Vec<f32>> {
        let evaluator = self.evaluator.0.as_mut()?;
        let program = match self.forward.q_net().program("q", QOutput::All) {
            Ok(p) => p,
            Err(e) => return self.evaluator_failed(&e),
        };
        let cells: Vec<[u32; 2]> = inputs.iter().map(GridInput::cells).collect();
        let job = Job {
            program: &program,
            weights: &[self.forward.q_params()],
            input: Input::Grid(&cells),
        };
        match evaluator.evaluate(&[job]) {
            Ok(mut out) => out.pop(),
            Err(e) => self.evaluator_failed(&e),
        }
    }

    /// The three maps of [`Trainer::value_maps`] from the evaluator, in one submission
    /// (waiting for it: native only; the browser uses [`Trainer::submit_value_maps`]).
    fn evaluator_maps(&mut self) -> Option<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        let mut evaluator = self.evaluator.0.take()?;
        match self.with_value_map_jobs(|jobs| evaluator.evaluate(jobs)) {
            Ok(out) => {
                self.evaluator.0 = Some(evaluator);
                Some(self.split_maps(out))
            }
            Err(e) => self.evaluator_failed(&e),
        }
    }

    /// Starts computing the maps of [`Trainer::value_maps`] on `evaluator` without waiting
    /// (the playground in a browser submits in one frame and collects in a later one with
    /// [`Trainer::collect_value_maps`]). The maps are of the parameters at this call.
    ///
    /// # Errors
    /// The evaluator's error (e.g. [`crate::compute::ComputeError::NotReady`] while an
    /// earlier submission is pending).
    pub fn submit_value_maps(
        &self,
        evaluator: &mut dyn QEvaluator,
    ) -> Result<(), crate::compute::ComputeError> {
        self.with_value_map_jobs(|jobs| evaluator.submit(jobs))
    }

    /// The maps of the last [`Trainer::submit_value_maps`] if `evaluator` has them:
    /// forward `max_a Q`, forward success probability, backward `max_a Q`.
    pub fn collect_value_maps(
        &self,
        evaluator: &mut dyn QEvaluator,
    ) -> Option<Result<ValueMaps, crate::compute::ComputeError>> {
        evaluator
            .try_collect()
            .map(|r| r.map(|out| self.split_maps(out)))
    }

    fn split_maps(&self, mut out: Vec<Vec<f32>>) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let q_backward = if out.len() == 3 {
            out.pop().unwrap_or_default()
        } else {
            Vec::new()
        };
        let success_forward = out.pop().unwrap_or_default();
        let q_forward = out.pop().unwrap_or_default();
        (q_forward, success_forward, q_backward)
    }

    /// Calls `f` with the jobs of the three maps: all free cells, forward Q and success
    /// nets towards the task goal, backward Q net towards the start.
    fn with_value_map_jobs<T>(
        &self,
        f: impl FnOnce(&[Job<'_>]) -> Result<T, crate::compute::ComputeError>,
    ) -> Result<T, crate::compute::ComputeError> {
        let layout = self.env.layout();
        let cells = |goal: Cell| -> Vec<[u32; 2]> {
            layout
                .free_cells()
                .iter()
                .map(|&agent| GridInput { agent, goal }.cells())
                .collect()
        };
        let (fwd, bwd) = (cells(layout.goal()), cells(layout.start()));
        let q = self.forward.q_net().program("q", QOutput::Max)?;
        let success = self
            .forward
            .success_net()
            .program("success", QOutput::Max)?;
        let (fq, fs) = (self.forward.q_params(), self.forward.success_params());
        let mut jobs = vec![
            Job {
                program: &q,
                weights: std::slice::from_ref(&fq),
                input: Input::Grid(&fwd),
            },
            Job {
                program: &success,
                weights: std::slice::from_ref(&fs),
                input: Input::Grid(&fwd),
            },
        ];
        let bq = self.backward.as_ref().map(|b| b.q_params());
        if let Some(bq) = bq.as_ref() {
            jobs.push(Job {
                program: &q,
                weights: std::slice::from_ref(bq),
                input: Input::Grid(&bwd),
            });
        }
        f(&jobs)
    }

    fn evaluator_failed<T>(&mut self, e: &dyn std::fmt::Display) -> Option<T> {
        tracing::warn!("evaluator failed, using the CPU networks from now on: {e}");
        self.evaluator = Evaluator(None);
        None
    }

    /// The Figure 3 record at the current step.
    pub fn fig3_record(&mut self) -> Fig3Record {
        let maps = self.value_maps();
        self.fig3_record_with(maps)
    }

    /// The Figure 3 record at the current step with maps computed elsewhere (e.g. by
    /// [`Trainer::collect_value_maps`]).
    pub fn fig3_record_with(&mut self, maps: ValueMaps) -> Fig3Record {
        let layout = self.env.layout().clone();
        let (q_forward, success_forward, q_backward) = maps;
        let mut slot = vec![usize::MAX; 19 * 19];
        for (i, c) in layout.free_cells().iter().enumerate() {
            slot[c.index()] = i;
        }
        let mut visitation_local = vec![0u32; layout.free_cells().len()];
        for &(_, s2) in &self.visitation {
            visitation_local[slot[s2.index()]] += 1;
        }
        let visitation_global = layout
            .free_cells()
            .iter()
            .map(|c| self.visitation_global[c.index()])
            .collect();
        let gamma = f64::from(self.config.agent.discount_rate);
        let gap = (!self.visitation.is_empty()).then(|| {
            let total: f64 = self
                .visitation
                .iter()
                .map(|&(s, _)| {
                    let q_star = gamma.powi(self.distances[s.index()] as i32);
                    (f64::from(q_forward[slot[s.index()]]) - q_star).abs() / q_star
                })
                .sum();
            100.0 * total / self.visitation.len() as f64
        });
        let cells =
            (!self.fig3_written).then(|| layout.free_cells().iter().map(|c| (c.x, c.y)).collect());
        self.fig3_written = true;
        Fig3Record {
            step: self.step,
            cells,
            q_forward,
            success_forward,
            q_backward,
            visitation_local,
            visitation_global,
            optimal_q_gap_pct: gap,
        }
    }
}
