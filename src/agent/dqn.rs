//! Goal-conditioned DQN with its success critic, faithful to the original
//! `risc/agents/dqn.py` (on RLHive's DQN) with `risc/configs/risc_4r.yaml`.
//!
//! * Q-net and success net are separate [`ConvQNet`]s over `observation ⊕ goal`; the success
//!   net ends in `σ(x − 2)`.
//! * One `update` call per env step: add the transition; if learning (more than
//!   `min_replay_history` update calls), sample `batch_size` transitions uniformly with
//!   replacement, take one Adam step on the Q-net with
//!   `y = r + γ(1 − d)·max_a Q̄(s', g, a)` (MSE on the taken action; `d = terminated`, or
//!   `terminated ∨ truncated` under the timeout-terminal ablation), then one Adam step on the
//!   success net on the **same batch** with `y = term + γ(1 − term)·max_a S̄(s', g, a)`;
//!   on every `target_net_update_period`-th call, hard-copy both targets.
//! * ε-greedy acting: ε = 1 while learning is off, then `LinearSchedule(1 → 0.1, 10 000)`
//!   advanced once per act; test ε = 0.001; ties go to the first action.
//!
//! Two exact speed-ups keep results equal to the textbook computation up to float
//! summation order: samples with the same network input are evaluated once (their output
//! gradients are summed), and the target networks — which change only every 500 update
//! calls — are evaluated once per distinct `(s', g)` and cached until the next copy.

use super::NonFinite;
use super::conv_qnet::{ConvQNet, ConvQNetConfig, GridInput, Head, NetCache};
use super::schedule::{LinearSchedule, PeriodicSchedule, SwitchSchedule};
use crate::config::Bootstrap;
use crate::env::{Cell, GRID_CELLS, GRID_SIZE};
use crate::nn::Adam;
use crate::nn::init::hard_update;
use crate::profile::{Zone, zone};
use crate::replay::CircularReplay;
use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// ε-greedy exploration schedule (`epsilon_schedule` in `risc_4r.yaml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpsilonSchedule {
    /// ε at the first act after learning starts (default 1.0).
    pub init_value: f64,
    /// Final ε (default 0.1).
    pub end_value: f64,
    /// Acts over which ε decays linearly (default 10 000).
    pub steps: u64,
}

impl Default for EpsilonSchedule {
    fn default() -> Self {
        Self {
            init_value: 1.0,
            end_value: 0.1,
            steps: 10_000,
        }
    }
}

/// Hyperparameters of the goal-conditioned DQN (names as in `risc_4r.yaml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Discount γ of both the Q-net and the success critic (default 0.95; there is no
    /// separate γ for the success critic in `risc/agents/dqn.py`).
    pub discount_rate: f32,
    /// Transitions per gradient step (default 128).
    pub batch_size: usize,
    /// Update calls before learning starts (default 512; learning starts at call 513).
    pub min_replay_history: u64,
    /// Replay capacity per agent (default 100 000).
    pub replay_capacity: usize,
    /// Hard target copy every this many update calls (default 500).
    pub target_net_update_period: u64,
    /// Adam learning rate of both networks (default 1e-3, PyTorch's default).
    pub lr: f32,
    /// ε used at evaluation (default 0.001).
    pub test_epsilon: f64,
    /// ε schedule while training.
    pub epsilon_schedule: EpsilonSchedule,
    /// Q-net and success-net architecture.
    pub representation_net: ConvQNetConfig,
    /// Offset `c` of the success head `σ(x − c)` (default 2.0, `SuccessNet`'s `correction`).
    pub success_correction: f32,
    /// What the Q target does at truncations (default `nonterminal`: bootstrap through
    /// them, the paper's timeout-nonterminal bootstrapping). The success critic always
    /// bootstraps through truncations.
    pub bootstrap: Bootstrap,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            discount_rate: 0.95,
            batch_size: 128,
            min_replay_history: 512,
            replay_capacity: 100_000,
            target_net_update_period: 500,
            lr: 1e-3,
            test_epsilon: 0.001,
            epsilon_schedule: EpsilonSchedule::default(),
            representation_net: ConvQNetConfig::default(),
            success_correction: 2.0,
            bootstrap: Bootstrap::Nonterminal,
        }
    }
}

/// One stored transition of a grid task: positions only (the wall map is constant).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridTransition {
    /// Agent cell before the action.
    pub obs: Cell,
    /// Action taken.
    pub action: u8,
    /// `reward_fn(s', g)` for the phase goal.
    pub reward: f32,
    /// Agent cell after the action.
    pub next_obs: Cell,
    /// The phase goal (reused for `s'`).
    pub goal: Cell,
    /// `success(s', g)`: a true terminal state.
    pub terminated: bool,
    /// Cut by a switch, the phase limit or the env horizon.
    pub truncated: bool,
}

/// Whether an action is for training (ε schedule) or evaluation (test ε).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActMode {
    /// Training: advances the ε schedule.
    Train,
    /// Evaluation: test ε, no schedule change.
    Test,
}

/// What one `update` call did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Whether a gradient step was taken.
    pub learned: bool,
    /// Q-net MSE loss of the step.
    pub q_loss: f32,
    /// Success-net MSE loss of the step.
    pub success_loss: f32,
    /// Distinct network inputs in the batch.
    pub unique_inputs: usize,
}

impl UpdateStats {
    /// Whether a gradient step was taken, unless one of its losses is NaN or infinite (see
    /// [`crate::agent::sac::SacUpdateStats::checked`]).
    ///
    /// # Errors
    /// The first of the Q loss and the success loss that is not finite.
    pub fn checked(&self) -> Result<bool, NonFinite> {
        NonFinite::check(
            self.learned,
            &[("Q loss", self.q_loss), ("success loss", self.success_loss)],
        )
    }
}

/// Cached `max_a` of a target network per `(s', g)`; cleared at every target copy.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct TargetTable {
    goals: Vec<Cell>,
    values: Vec<Vec<f32>>,
}

impl TargetTable {
    fn clear(&mut self) {
        self.goals.clear();
        self.values.clear();
    }

    fn slot(&mut self, goal: Cell) -> &mut Vec<f32> {
        let i = match self.goals.iter().position(|&g| g == goal) {
            Some(i) => i,
            None => {
                self.goals.push(goal);
                self.values.push(vec![f32::NAN; GRID_CELLS]);
                self.goals.len() - 1
            }
        };
        &mut self.values[i]
    }
}

/// One network with its target, optimiser and caches.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Critic {
    net: ConvQNet,
    params: Vec<f32>,
    target: Vec<f32>,
    adam: Adam,
    version: u64,
    table: TargetTable,
    #[serde(skip)]
    cache: NetCache,
    #[serde(skip)]
    target_cache: NetCache,
    #[serde(skip)]
    grads: Vec<f32>,
}

impl Critic {
    fn new(net: ConvQNet, lr: f32, rng: &mut Rng) -> Self {
        let params = net.init_params(rng);
        Self {
            adam: Adam::new(lr, params.len()),
            target: params.clone(),
            params,
            net,
            version: 0,
            table: TargetTable::default(),
            cache: NetCache::default(),
            target_cache: NetCache::default(),
            grads: Vec::new(),
        }
    }

    fn reset_caches(&mut self, cfg: &ConvQNetConfig) {
        self.cache = NetCache::new(cfg.evaluation);
        self.target_cache = NetCache::new(cfg.evaluation);
    }

    fn outputs(&mut self, inputs: &[GridInput]) -> &[f32] {
        self.net
            .forward(&self.params, Some(self.version), inputs, &mut self.cache)
    }

    /// `max_a target(s', g)` for each input, from the table (filled on demand).
    fn target_max(&mut self, next: &[GridInput], out: &mut Vec<f32>) {
        let mut missing: Vec<GridInput> = Vec::new();
        for inp in next {
            let v = self.table.slot(inp.goal)[inp.agent.index()];
            if v.is_nan() && !missing.contains(inp) {
                missing.push(*inp);
            }
        }
        let a = self.net.n_outputs();
        for chunk in missing.chunks(MAP_CHUNK) {
            let vals = self
                .net
                .forward(&self.target, None, chunk, &mut self.target_cache)
                .to_vec();
            for (inp, row) in chunk.iter().zip(vals.chunks_exact(a)) {
                self.table.slot(inp.goal)[inp.agent.index()] = max(row);
            }
        }
        out.clear();
        for inp in next {
            out.push(self.table.slot(inp.goal)[inp.agent.index()]);
        }
    }

    /// One Adam step on `mean((out[u_i, a_i] − y_i)²)`.
    fn step(&mut self, unique: &[GridInput], idx: &[usize], actions: &[u8], y: &[f32]) -> f32 {
        let a = self.net.n_outputs();
        let n = y.len() as f32;
        let out = self.outputs(unique).to_vec();
        let mut dout = vec![0.0f32; out.len()];
        let mut loss = 0.0f64;
        for ((&u, &act), &t) in idx.iter().zip(actions).zip(y) {
            let k = u * a + usize::from(act);
            let e = out[k] - t;
            loss += f64::from(e * e);
            dout[k] += 2.0 * e / n;
        }
        self.grads.clear();
        self.grads.resize(self.params.len(), 0.0);
        self.net
            .backward(&self.params, &mut self.cache, &dout, &mut self.grads);
        self.adam.step(&mut self.params, &self.grads);
        self.version += 1;
        (loss / f64::from(n)) as f32
    }

    fn set_params(&mut self, params: &[f32]) {
        self.params.copy_from_slice(params);
        // Cached outputs are keyed by the version: none of them describe these parameters.
        self.version += 1;
    }

    fn copy_target(&mut self) {
        hard_update(&mut self.target, &self.params);
        self.table.clear();
    }
}

/// Inputs per network call when evaluating whole-grid maps.
pub const MAP_CHUNK: usize = 130;

/// Largest element (`-inf` for an empty slice).
pub fn max(v: &[f32]) -> f32 {
    v.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// Index of the first largest element (PyTorch's argmax tie rule).
pub fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// A goal-conditioned DQN agent on a grid task, with its success critic and replay.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GridDqn {
    config: DqnConfig,
    q: Critic,
    success: Critic,
    train_success: bool,
    replay: CircularReplay<GridTransition>,
    learn: SwitchSchedule,
    epsilon: LinearSchedule,
    target_update: PeriodicSchedule,
    act_rng: Rng,
    replay_rng: Rng,
    /// The last gradient step's losses (what TensorBoard logs; `learned` false before the
    /// first).
    last_update: UpdateStats,
    #[serde(skip)]
    batch: Vec<GridTransition>,
    #[serde(skip)]
    threads: usize,
}

impl GridDqn {
    /// A fresh agent. `train_success` turns the success-critic step on (the switchers that
    /// read it need it; when nothing reads it, skipping it changes no other quantity).
    pub fn new(
        config: &DqnConfig,
        walls: &[bool],
        train_success: bool,
        init_rng: &mut Rng,
        act_rng: Rng,
        replay_rng: Rng,
    ) -> Self {
        let rn = &config.representation_net;
        let qnet = ConvQNet::new(rn, GRID_SIZE, walls, 4, Head::Linear);
        let snet = ConvQNet::new(
            rn,
            GRID_SIZE,
            walls,
            4,
            Head::ShiftedSigmoid(config.success_correction),
        );
        let mut agent = Self {
            q: Critic::new(qnet, config.lr, init_rng),
            success: Critic::new(snet, config.lr, init_rng),
            train_success,
            replay: CircularReplay::new(config.replay_capacity),
            learn: SwitchSchedule::new(config.min_replay_history),
            epsilon: LinearSchedule::new(
                config.epsilon_schedule.init_value,
                config.epsilon_schedule.end_value,
                config.epsilon_schedule.steps,
            ),
            target_update: PeriodicSchedule::new(config.target_net_update_period),
            act_rng,
            replay_rng,
            last_update: UpdateStats::default(),
            batch: Vec::new(),
            threads: 1,
            config: config.clone(),
        };
        agent.reset_caches();
        agent
    }

    /// Threads for a gradient step (default 1). With 2 or more, the Q step and the
    /// success-critic step on the same batch run concurrently; they touch disjoint
    /// networks, so results are identical to the sequential order. Native only.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Re-creates the evaluation caches (after a checkpoint is loaded).
    pub fn reset_caches(&mut self) {
        let cfg = self.config.representation_net.clone();
        self.q.reset_caches(&cfg);
        self.success.reset_caches(&cfg);
    }

    /// The replay buffer.
    pub fn replay(&self) -> &CircularReplay<GridTransition> {
        &self.replay
    }

    /// Update calls so far.
    pub fn update_calls(&self) -> u64 {
        self.learn.calls()
    }

    /// The Q-network shapes.
    pub fn q_net(&self) -> &ConvQNet {
        &self.q.net
    }

    /// Current Q-net parameters.
    pub fn q_params(&self) -> &[f32] {
        &self.q.params
    }

    /// The success-net shapes.
    pub fn success_net(&self) -> &ConvQNet {
        &self.success.net
    }

    /// Current success-net parameters.
    pub fn success_params(&self) -> &[f32] {
        &self.success.params
    }

    /// Whether the success net learns (the methods that read `p(s, g)`).
    pub fn trains_success(&self) -> bool {
        self.train_success
    }

    /// Replaces the online Q-net's and (when given) the success net's parameters, as a
    /// viewer loading a snapshot does; targets and optimisers are left as they are.
    ///
    /// # Panics
    /// If a slice's length differs from its network's.
    pub fn set_online_params(&mut self, q: &[f32], success: Option<&[f32]>) {
        self.q.set_params(q);
        if let Some(s) = success {
            self.success.set_params(s);
        }
    }

    /// Q-values `[n, 4]` of the online net (evaluated in chunks of `MAP_CHUNK` inputs,
    /// which bounds the scratch memory of whole-grid maps).
    pub fn q_values(&mut self, inputs: &[GridInput]) -> Vec<f32> {
        inputs
            .chunks(MAP_CHUNK)
            .flat_map(|c| self.q.outputs(c).to_vec())
            .collect()
    }

    /// `p(s, g) = max_a S(s ⊕ g, a)` with the online success net, per input.
    pub fn success_probs(&mut self, inputs: &[GridInput]) -> Vec<f32> {
        inputs
            .chunks(MAP_CHUNK)
            .flat_map(|c| {
                self.success
                    .outputs(c)
                    .chunks_exact(4)
                    .map(max)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// `p(s, g)` for one input.
    pub fn success_prob(&mut self, input: GridInput) -> f32 {
        max(self.success.outputs(&[input]))
    }

    /// ε-greedy action for training (advances the ε schedule once learning is on).
    pub fn act(&mut self, input: GridInput) -> usize {
        let eps = if self.learn.is_on() {
            self.epsilon.update()
        } else {
            1.0
        };
        let random = self.act_rng.random_range(0..4usize);
        let u: f64 = self.act_rng.random();
        if u < eps {
            random
        } else {
            argmax(self.q.outputs(&[input]))
        }
    }

    /// Test-ε-greedy actions for a batch of evaluation states, one batched network call;
    /// randomness from `rng` (the evaluation stream), so training streams are untouched.
    pub fn act_test(&mut self, inputs: &[GridInput], rng: &mut Rng) -> Vec<usize> {
        let q = self.q.outputs(inputs).to_vec();
        self.act_test_from_q(&q, rng)
    }

    /// [`GridDqn::act_test`] on Q-values `[n, 4]` computed elsewhere (e.g. by a
    /// [`crate::compute`] evaluator); the same draws from `rng`.
    pub fn act_test_from_q(&self, q: &[f32], rng: &mut Rng) -> Vec<usize> {
        let eps = self.config.test_epsilon;
        q.chunks_exact(4)
            .map(|row| {
                let random = rng.random_range(0..4usize);
                let u: f64 = rng.random();
                if u < eps { random } else { argmax(row) }
            })
            .collect()
    }

    /// Adds a transition to the replay without an update call (hindsight relabels).
    pub fn add_relabelled(&mut self, tr: GridTransition) {
        self.replay.add(tr);
    }

    /// The last gradient step's losses (`learned` false before the first).
    pub fn last_update(&self) -> UpdateStats {
        self.last_update
    }

    /// Adds a transition and, when the schedules say so, learns (see the module docs).
    pub fn update(&mut self, tr: GridTransition) -> UpdateStats {
        {
            let _z = zone(Zone::Replay);
            self.replay.add(tr);
        }
        let mut stats = UpdateStats::default();
        if self.learn.update() && !self.replay.is_empty() {
            stats = self.learn_step();
            self.last_update = stats;
        }
        if self.target_update.update() {
            let _z = zone(Zone::Target);
            self.q.copy_target();
            self.success.copy_target();
        }
        stats
    }

    /// One gradient step on a replay batch: the Q-network on the TD targets of its target
    /// network, and the success critic on `1` at termination and `γ·max S'` elsewhere
    /// (beside it on a second thread with `threads ≥ 2`); each distinct input is evaluated once.
    fn learn_step(&mut self) -> UpdateStats {
        let replay_zone = zone(Zone::Replay);
        let mut batch = std::mem::take(&mut self.batch);
        self.replay
            .sample_into(self.config.batch_size, &mut self.replay_rng, &mut batch);
        let (unique, idx) = unique_inputs(&batch);
        let next: Vec<GridInput> = batch
            .iter()
            .map(|t| GridInput {
                agent: t.next_obs,
                goal: t.goal,
            })
            .collect();
        let actions: Vec<u8> = batch.iter().map(|t| t.action).collect();
        let gamma = self.config.discount_rate;
        drop(replay_zone);
        let critic_zone = zone(Zone::Critic);
        let mut next_max = Vec::new();
        self.q.target_max(&next, &mut next_max);
        let y = td_targets(&batch, &next_max, gamma, self.config.bootstrap);
        let success_targets = |critic: &mut Critic| -> Vec<f32> {
            let mut m = Vec::new();
            critic.target_max(&next, &mut m);
            batch
                .iter()
                .zip(&m)
                .map(|(t, &m)| if t.terminated { 1.0 } else { gamma * m })
                .collect()
        };
        let (q, success) = (&mut self.q, &mut self.success);
        let (q_loss, success_loss) = match (self.train_success, self.threads) {
            (false, _) => (q.step(&unique, &idx, &actions, &y), 0.0),
            (true, 1) => {
                let q_loss = q.step(&unique, &idx, &actions, &y);
                drop(critic_zone);
                let _z = zone(Zone::SuccessCritic);
                let ys = success_targets(success);
                (q_loss, success.step(&unique, &idx, &actions, &ys))
            }
            (true, _) => std::thread::scope(|scope| {
                let handle = scope.spawn(|| {
                    let ys = success_targets(success);
                    success.step(&unique, &idx, &actions, &ys)
                });
                let q_loss = q.step(&unique, &idx, &actions, &y);
                let s_loss = handle.join().unwrap_or(f32::NAN);
                (q_loss, s_loss)
            }),
        };
        self.batch = batch;
        UpdateStats {
            learned: true,
            q_loss,
            success_loss,
            unique_inputs: unique.len(),
        }
    }
}

/// The distinct (cell, goal) inputs of a batch's observations, in first-seen order, and
/// each transition's index among them (a per-cell slot finds the common repeats at once).
fn unique_inputs(batch: &[GridTransition]) -> (Vec<GridInput>, Vec<usize>) {
    let mut unique: Vec<GridInput> = Vec::new();
    let mut idx = Vec::with_capacity(batch.len());
    let mut slot = [usize::MAX; GRID_CELLS];
    for t in batch {
        let inp = GridInput {
            agent: t.obs,
            goal: t.goal,
        };
        let k = t.obs.index();
        let u = if slot[k] != usize::MAX && unique[slot[k]] == inp {
            slot[k]
        } else if let Some(u) = unique.iter().position(|x| *x == inp) {
            u
        } else {
            unique.push(inp);
            slot[k] = unique.len() - 1;
            unique.len() - 1
        };
        idx.push(u);
    }
    (unique, idx)
}

/// The Q-network's TD targets `r + γ·max Q'(s', ·)`, with no bootstrap at termination
/// (and, under [`Bootstrap::Terminal`], at truncation too).
fn td_targets(
    batch: &[GridTransition],
    next_max: &[f32],
    gamma: f32,
    bootstrap: Bootstrap,
) -> Vec<f32> {
    batch
        .iter()
        .zip(next_max)
        .map(|(t, &m)| {
            let done = match bootstrap {
                Bootstrap::Nonterminal => t.terminated,
                Bootstrap::Terminal => t.terminated || t.truncated,
            };
            t.reward + if done { 0.0 } else { gamma * m }
        })
        .collect()
}
