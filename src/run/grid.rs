//! [`GridTask`]: 4rooms with goal-conditioned DQN as a [`Task`] of the one controller,
//! with what only 4rooms measures: the lock-step evaluation through an optional batched
//! [`QEvaluator`] (a GPU), the visitation windows and the Figure 3 maps.

use super::controller::Controller;
use super::evaluator::Evaluator;
use super::snapshot::{Tensor, tensor_values};
use super::task::{Agents, DemoEpisode, Learner, Task, Transition};
use crate::agent::{GridDqn, GridInput, GridTransition, IntrinsicDiagnostics, NonFinite, QOutput};
use crate::compute::{ComputeError, Input, Job, QEvaluator};
use crate::config::ExperimentConfig;
use crate::config::MethodParts;
use crate::env::{Cell, Direction, FourRooms, FourRoomsLayout};
use crate::error::Result;
use crate::metrics::{EvalRecord, Fig3Record, WalkerDiagnostics};
use crate::seed::{Rng, SeedStream};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The 4rooms run: [`Controller`] over [`GridTask`].
pub type Trainer = Controller<GridTask>;

/// Forward `max_a Q`, forward success probability and backward `max_a Q` over the free
/// cells (see [`Trainer::value_maps`]).
pub type ValueMaps = (Vec<f32>, Vec<f32>, Vec<f32>);

impl Learner for GridDqn {
    type State = Cell;
    type Goal = Cell;
    type Action = usize;

    fn act(&mut self, s: &Cell, g: &Cell) -> usize {
        GridDqn::act(
            self,
            GridInput {
                agent: *s,
                goal: *g,
            },
        )
    }

    fn success_prob(&mut self, s: &Cell, g: &Cell) -> Option<f32> {
        Some(GridDqn::success_prob(
            self,
            GridInput {
                agent: *s,
                goal: *g,
            },
        ))
    }

    fn update(
        &mut self,
        tr: Transition<Cell, Cell, usize>,
    ) -> std::result::Result<bool, NonFinite> {
        GridDqn::update(self, grid_transition(tr)).checked()
    }

    fn store(&mut self, tr: Transition<Cell, Cell, usize>) {
        self.add_relabelled(grid_transition(tr));
    }

    /// Nothing: no grid agent has a reward model of its own.
    fn after_env_step(&mut self, _step: u64, _s2: &Cell, _acting: bool) {}

    /// `p(s, g)` (the success critic's greedy value) of every state.
    fn values(&mut self, states: &[Cell], goal: &Cell) -> Option<Vec<f32>> {
        let inputs: Vec<GridInput> = states
            .iter()
            .map(|&agent| GridInput { agent, goal: *goal })
            .collect();
        Some(self.success_probs(&inputs))
    }

    fn intrinsic(&self) -> Option<IntrinsicDiagnostics> {
        None
    }

    fn update_scalars(&self) -> Vec<(&'static str, f32)> {
        let u = self.last_update();
        if !u.learned {
            return Vec::new();
        }
        let mut out = vec![("q_loss", u.q_loss)];
        if self.trains_success() {
            out.push(("success_loss", u.success_loss));
        }
        out.push(("unique_inputs", u.unique_inputs as f32));
        out
    }

    /// The Q-net and, when it learns, the success net.
    fn snapshot_tensors(&self) -> Vec<(&'static str, &[f32])> {
        let mut out = vec![("q", self.q_params())];
        if self.trains_success() {
            out.push(("success", self.success_params()));
        }
        out
    }

    fn load_snapshot(&mut self, tensors: &[Tensor], prefix: &str) -> Result<()> {
        let q = tensor_values(tensors, &format!("{prefix}q"), self.q_params().len())?;
        let success = if self.trains_success() {
            let n = self.success_params().len();
            Some(tensor_values(tensors, &format!("{prefix}success"), n)?)
        } else {
            None
        };
        self.set_online_params(&q, success.as_deref());
        Ok(())
    }

    fn set_threads(&mut self, threads: usize) {
        GridDqn::set_threads(self, threads);
    }

    fn after_load(&mut self) {
        self.reset_caches();
    }
}

fn grid_transition(tr: Transition<Cell, Cell, usize>) -> GridTransition {
    GridTransition {
        obs: tr.obs,
        action: u8::try_from(tr.action).unwrap_or(u8::MAX),
        reward: tr.reward,
        next_obs: tr.next_obs,
        goal: tr.goal,
        terminated: tr.terminated,
        truncated: tr.truncated,
    }
}

/// 4rooms and its measurements.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GridTask {
    env: FourRooms,
    /// The last `visitation_window` forward transitions `(s, s')`.
    visitation: VecDeque<(Cell, Cell)>,
    /// Visits of every cell over the run, indexed by [`Cell::index`].
    visitation_global: Vec<u64>,
    /// Shortest-path distance of every cell to the goal (the optimal Q).
    distances: Vec<u32>,
    fig3_written: bool,
    visitation_window: usize,
    #[serde(skip)]
    evaluator: Evaluator,
}

impl GridTask {
    /// Forward-agent Q-values `[n, 4]` of `inputs` from the evaluator, if one is set.
    fn evaluator_q(&mut self, forward: &GridDqn, inputs: &[GridInput]) -> Option<Vec<f32>> {
        let evaluator = self.evaluator.get()?;
        let program = match forward.q_net().program("q", QOutput::All) {
            Ok(p) => p,
            Err(e) => return self.evaluator.failed(&e),
        };
        let cells: Vec<[u32; 2]> = inputs.iter().map(GridInput::cells).collect();
        let job = Job {
            program: &program,
            weights: &[forward.q_params()],
            input: Input::Grid(&cells),
        };
        match evaluator.evaluate(&[job]) {
            Ok(mut out) => out.pop(),
            Err(e) => self.evaluator.failed(&e),
        }
    }

    /// Lock-step episodes from `starts` towards `goal` with the forward agent at test ε;
    /// the success-anywhere fraction and the mean return.
    fn rollouts(
        &mut self,
        config: &ExperimentConfig,
        forward: &mut GridDqn,
        rng: &mut Rng,
        starts: &[Cell],
        goal: Cell,
    ) -> (f64, f64) {
        let layout = self.env.layout().clone();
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
        for _ in 0..config.test_max_steps {
            inputs.clear();
            inputs.extend(envs.iter().map(|e| GridInput {
                agent: e.agent(),
                goal,
            }));
            let actions = match self.evaluator_q(forward, &inputs) {
                Some(q) => forward.act_test_from_q(&q, rng),
                None => forward.act_test(&inputs, rng),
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

    /// The three maps from the evaluator, in one submission (waiting for it: native only;
    /// the browser uses [`Trainer::submit_value_maps`]).
    fn evaluator_maps(
        &mut self,
        forward: &GridDqn,
        backward: Option<&GridDqn>,
    ) -> Option<ValueMaps> {
        let mut evaluator = self.evaluator.take()?;
        match value_map_jobs(self.env.layout(), forward, backward, |jobs| {
            evaluator.evaluate(jobs)
        }) {
            Ok(out) => {
                self.evaluator = Evaluator::new(Some(evaluator));
                Some(split_maps(out))
            }
            Err(e) => self.evaluator.failed(&e),
        }
    }

    /// Per-cell maps over the free cells: forward `max_a Q`, forward success probability,
    /// backward `max_a Q` (each from one batched call).
    fn value_maps(&mut self, forward: &mut GridDqn, backward: Option<&mut GridDqn>) -> ValueMaps {
        if let Some(maps) = self.evaluator_maps(forward, backward.as_deref()) {
            return maps;
        }
        let layout = self.env.layout();
        let towards = |goal: Cell| -> Vec<GridInput> {
            layout
                .free_cells()
                .iter()
                .map(|&agent| GridInput { agent, goal })
                .collect()
        };
        let max_q = |agent: &mut GridDqn, inputs: &[GridInput]| -> Vec<f32> {
            agent
                .q_values(inputs)
                .chunks_exact(4)
                .map(crate::agent::dqn_max)
                .collect()
        };
        let fwd = towards(layout.goal());
        let q_forward = max_q(forward, &fwd);
        let success_forward = forward.success_probs(&fwd);
        let q_backward = match backward {
            Some(b) => max_q(b, &towards(layout.start())),
            None => Vec::new(),
        };
        (q_forward, success_forward, q_backward)
    }

    /// The Figure 3 record after `step` from maps computed by the caller.
    fn fig3_with(&mut self, config: &ExperimentConfig, maps: ValueMaps, step: u64) -> Fig3Record {
        let layout = self.env.layout().clone();
        let (q_forward, success_forward, q_backward) = maps;
        let mut slot = vec![usize::MAX; layout.cell_count()];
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
        let gamma = f64::from(config.agent.discount_rate);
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
            step,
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

fn split_maps(mut out: Vec<Vec<f32>>) -> ValueMaps {
    let q_backward = if out.len() == 3 {
        out.pop().unwrap_or_default()
    } else {
        Vec::new()
    };
    let success_forward = out.pop().unwrap_or_default();
    let q_forward = out.pop().unwrap_or_default();
    (q_forward, success_forward, q_backward)
}

/// Calls `f` with the jobs of the three maps: all free cells, forward Q and success nets
/// towards the task goal, backward Q net towards the start.
fn value_map_jobs<T>(
    layout: &FourRoomsLayout,
    forward: &GridDqn,
    backward: Option<&GridDqn>,
    f: impl FnOnce(&[Job<'_>]) -> std::result::Result<T, ComputeError>,
) -> std::result::Result<T, ComputeError> {
    let cells = |goal: Cell| -> Vec<[u32; 2]> {
        layout
            .free_cells()
            .iter()
            .map(|&agent| GridInput { agent, goal }.cells())
            .collect()
    };
    let (fwd, bwd) = (cells(layout.goal()), cells(layout.start()));
    let q = forward.q_net().program("q", QOutput::Max)?;
    let success = forward.success_net().program("success", QOutput::Max)?;
    let (fq, fs) = (forward.q_params(), forward.success_params());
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
    let bq = backward.map(GridDqn::q_params);
    if let Some(bq) = bq.as_ref() {
        jobs.push(Job {
            program: &q,
            weights: std::slice::from_ref(bq),
            input: Input::Grid(&bwd),
        });
    }
    f(&jobs)
}

impl Task for GridTask {
    type Agent = GridDqn;
    const KIND: &'static str = "four-rooms";

    fn build(
        config: &ExperimentConfig,
        parts: &MethodParts,
        seeds: &SeedStream,
    ) -> Result<(Self, Agents<GridDqn>)> {
        let layout = FourRoomsLayout::paper();
        let env = FourRooms::new(layout.clone());
        let walls = layout.walls().to_vec();
        let mut init = seeds.rng("init");
        let forward = GridDqn::new(
            &config.agent,
            &walls,
            parts.needs_success_critic(Direction::Forward),
            &mut init,
            seeds.rng("act/forward"),
            seeds.rng("replay/forward"),
        );
        let backward = parts.separate_agents(config.separate_agents).then(|| {
            GridDqn::new(
                &config.agent,
                &walls,
                parts.needs_success_critic(Direction::Backward),
                &mut init,
                seeds.rng("act/backward"),
                seeds.rng("replay/backward"),
            )
        });
        let task = GridTask {
            visitation: VecDeque::with_capacity(config.visitation_window),
            visitation_global: vec![0; layout.cell_count()],
            distances: layout.distances_to(layout.goal()),
            fig3_written: false,
            visitation_window: config.visitation_window,
            evaluator: Evaluator::default(),
            env,
        };
        Ok((task, Agents { forward, backward }))
    }

    fn state(&self) -> Cell {
        self.env.agent()
    }

    fn step(&mut self, action: &usize) -> Cell {
        self.env.step(*action).0
    }

    fn success(&self, s2: &Cell, g: &Cell) -> bool {
        FourRooms::success(*s2, *g)
    }

    fn reward(&self, s2: &Cell, g: &Cell) -> f32 {
        FourRooms::reward(*s2, *g)
    }

    fn reset(&mut self) {
        self.env.reset();
    }

    fn goal_states(&self) -> Vec<Cell> {
        self.env.goal_states()
    }

    fn initial_states(&self) -> Vec<Cell> {
        self.env.initial_states()
    }

    /// The cell itself.
    fn achieved_goal(&self, s: &Cell) -> Option<Cell> {
        Some(*s)
    }

    /// 4rooms has no demonstrations.
    fn demo_episodes(&self) -> Result<[Vec<DemoEpisode<Self>>; 2]> {
        Ok([Vec::new(), Vec::new()])
    }

    fn observe(&mut self, d: Direction, s: &Cell, s2: &Cell) {
        if d == Direction::Forward {
            if self.visitation.len() == self.visitation_window {
                self.visitation.pop_front();
            }
            self.visitation.push_back((*s, *s2));
        }
        self.visitation_global[s2.index()] += 1;
    }

    /// `test_episodes` episodes of `test_max_steps` steps from the start, forward agent,
    /// test ε, in lock-step with one batched network call per step; success = the goal was
    /// reached at any step. With `eval_every_state`, also one episode from every free cell.
    fn evaluate(
        &mut self,
        config: &ExperimentConfig,
        forward: &mut GridDqn,
        rng: &mut Rng,
        step: u64,
    ) -> EvalRecord {
        let layout = self.env.layout().clone();
        let goal = layout.goal();
        let starts = vec![layout.start(); config.test_episodes];
        let (success, ret) = self.rollouts(config, forward, rng, &starts, goal);
        let success_all_states = config.eval_every_state.then(|| {
            let cells = layout.free_cells().to_vec();
            self.rollouts(config, forward, rng, &cells, goal).0
        });
        EvalRecord {
            step,
            success,
            ret,
            success_all_states,
        }
    }

    fn fig3(
        &mut self,
        config: &ExperimentConfig,
        (forward, backward): (&mut GridDqn, Option<&mut GridDqn>),
        step: u64,
    ) -> Option<Fig3Record> {
        let maps = self.value_maps(forward, backward);
        Some(self.fig3_with(config, maps, step))
    }

    fn walker(&self, _steps: u64) -> Option<WalkerDiagnostics> {
        None
    }
}

/// What only the 4rooms run has: the agent's cell, the value maps and the evaluator.
impl Controller<GridTask> {
    /// Evaluates the Figure 3 maps and the lock-step evaluation episodes with `evaluator`
    /// (a GPU, typically) instead of the agents' own networks; `None` goes back to them.
    /// Values agree to float tolerance (`tests/compute_parity.rs`), so evaluation actions
    /// can differ from a CPU run only where two Q-values tie to within it. On an evaluator
    /// error the run logs it and goes back to the CPU networks.
    pub fn set_evaluator(&mut self, evaluator: Option<Box<dyn QEvaluator>>) {
        self.task_and_agents().0.evaluator = Evaluator::new(evaluator);
    }

    /// The evaluator's name, or `None` for the agents' CPU networks.
    pub fn evaluator_name(&self) -> Option<String> {
        self.task().evaluator.name()
    }

    /// The grid the run trains in.
    pub fn layout(&self) -> &FourRoomsLayout {
        self.task().env.layout()
    }

    /// The agent's cell in the training env.
    pub fn agent_cell(&self) -> Cell {
        self.task().env.agent()
    }

    /// The agent acting in `direction`, mutably (for evaluation and maps).
    pub fn agent_for(&mut self, direction: Direction) -> &mut GridDqn {
        self.agent_mut(direction)
    }

    /// Per-cell maps over the free cells: forward `max_a Q`, forward success probability,
    /// backward `max_a Q` (each from one batched call).
    pub fn value_maps(&mut self) -> ValueMaps {
        let (task, forward, backward) = self.task_and_agents();
        task.value_maps(forward, backward)
    }

    /// Starts computing the maps of [`Trainer::value_maps`] on `evaluator` without waiting
    /// (the playground in a browser submits in one frame and collects in a later one with
    /// [`Trainer::collect_value_maps`]). The maps are of the parameters at this call.
    ///
    /// # Errors
    /// The evaluator's error (e.g. [`ComputeError::NotReady`] while an earlier submission
    /// is pending).
    pub fn submit_value_maps(
        &self,
        evaluator: &mut dyn QEvaluator,
    ) -> std::result::Result<(), ComputeError> {
        value_map_jobs(
            self.task().env.layout(),
            self.forward_agent(),
            self.backward_agent(),
            |jobs| evaluator.submit(jobs),
        )
    }

    /// The maps of the last [`Trainer::submit_value_maps`] if `evaluator` has them:
    /// forward `max_a Q`, forward success probability, backward `max_a Q`.
    pub fn collect_value_maps(
        &self,
        evaluator: &mut dyn QEvaluator,
    ) -> Option<std::result::Result<ValueMaps, ComputeError>> {
        evaluator.try_collect().map(|r| r.map(split_maps))
    }

    /// The Figure 3 record at the current step with maps computed elsewhere (e.g. by
    /// [`Trainer::collect_value_maps`]).
    pub fn fig3_record_with(&mut self, maps: ValueMaps) -> Fig3Record {
        let step = self.steps_done();
        let config = self.config().clone();
        self.task_and_agents().0.fig3_with(&config, maps, step)
    }
}
