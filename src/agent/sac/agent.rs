//! The goal-conditioned SAC agent with its success critic (`risc/agents/sac.py`).

use super::critic::{CriticCache, HeadOutput, TrunkPlacement, TwinCritic};
use super::gaussian::{ActorCache, GaussianActor, squashed_sample};
use super::mlp::ensure;
use crate::agent::intrinsic::Intrinsic;
use crate::agent::{NonFinite, SwitchSchedule};
use crate::error::{Error, Result};
use crate::nn::Adam;
use crate::nn::init::polyak_update;
use crate::profile::{Zone, zone};
use crate::replay::CircularReplay;
use crate::seed::fill_standard_normal;
use crate::seed::{Rng, SeedStream};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// Hyperparameters of the goal-conditioned SAC agent. Names follow `sac.py` and the EARL
/// yamls (`risc_*.yaml:35-100`, `config_generator.py:119-171`) where one exists; defaults
/// are the values those runs use.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Discount γ of the Q-critic and of the success critic (default 0.99; there is no
    /// separate γ for the success critic in `risc/agents/sac.py`).
    pub discount_rate: f32,
    /// Transitions per gradient step (default 256: hard-coded in `ReplayDataset`,
    /// `sac.py:243-250`; the yaml's `batch_size` of 256 agrees).
    pub batch_size: usize,
    /// Update calls before learning starts; acts are uniformly random until then
    /// (default 10 000; learning starts at update call 10 001).
    pub min_replay_history: u64,
    /// Replay capacity (default 10 000 000, the yaml's `capacity: 1e7`).
    pub replay_capacity: usize,
    /// Polyak fraction τ of both target networks, applied after every gradient step
    /// (default 0.005; `soft_update_fraction`, also accepted as `tau`).
    #[serde(alias = "tau")]
    pub soft_update_fraction: f32,
    /// Multiplier of the reward in the Q target only (default 10).
    pub reward_scale_factor: f32,
    /// Factor of the summed per-head MSE, for the Q-critic and the success critic
    /// (default 0.5).
    pub critic_loss_weight: f32,
    /// Critic heads on the shared trunk; the minimum over heads is used (default 2).
    pub n_critics: usize,
    /// Adam learning rate of the actor (default 3e-4, the yaml's `actor_optimizer_fn`).
    pub actor_lr: f32,
    /// Adam learning rate of the Q-critic (default 3e-4, `critic_optimizer_fn`).
    pub critic_lr: f32,
    /// Adam learning rate of the success critic (default 3e-4; the original builds it
    /// with `critic_optimizer_fn`).
    pub success_critic_lr: f32,
    /// Adam learning rate of `log α` (default 3e-4, `alpha_optimizer_fn`).
    pub alpha_lr: f32,
    /// Target entropy `H̄ = −|A|·scale` (default 0.5).
    pub target_entropy_scale: f32,
    /// Initial `log α` (default 0, so α starts at 1: `torch.zeros(1)` in `create_networks`; the
    /// `alpha: 0.2` argument is unused with `auto_alpha`).
    pub log_alpha_init: f32,
    /// Hidden widths of the actor MLP and of each critic head (default `[256, 256]`,
    /// the yaml's `hidden_units`).
    pub hidden_units: Vec<usize>,
    /// Output width of the actor and critic trunks `Linear → LayerNorm → Tanh`
    /// (default 50, `networks.py:9-18`).
    pub trunk_dim: usize,
    /// Whether truncations are terminal in the Q target (default false: RISC's
    /// timeout-nonterminal bootstrapping; true is the Fig. 6 ablation, and what the
    /// released `risc/configs/risc_*.yaml` say). The success critic always bootstraps
    /// through them.
    pub trunc_as_terminal: bool,
    /// Whether the success critic is built and trained (default true, as in every EARL
    /// yaml; `sac.py`'s own default is false).
    pub compute_success_probability: bool,
    /// Policy samples averaged by [`SacAgent::success_prob`] (default 5).
    pub num_actions_value_computation: usize,
    /// Share of every batch drawn from the demonstrations, i.e. from the transitions stored
    /// before the run's first step (the demos and, for VaPRL, their hindsight relabels);
    /// the rest is drawn uniformly over the whole replay (default 0: every row uniform over
    /// the whole replay, as in the original and in every paper we follow). `round(share ·
    /// batch_size)` rows come from the demos. A deviation to test whether a method fails
    /// because its demos are diluted (README deviation 24); it needs demos in every agent's
    /// replay and a capacity that keeps them stored.
    pub demo_batch_share: f32,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            discount_rate: 0.99,
            batch_size: 256,
            min_replay_history: 10_000,
            replay_capacity: 10_000_000,
            soft_update_fraction: 0.005,
            reward_scale_factor: 10.0,
            critic_loss_weight: 0.5,
            n_critics: 2,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            success_critic_lr: 3e-4,
            alpha_lr: 3e-4,
            target_entropy_scale: 0.5,
            log_alpha_init: 0.0,
            hidden_units: vec![256, 256],
            trunk_dim: 50,
            trunc_as_terminal: false,
            compute_success_probability: true,
            num_actions_value_computation: 5,
            demo_batch_share: 0.0,
        }
    }
}

impl SacConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first offending key (`sac.<field>`).
    pub fn validate(&self) -> Result<()> {
        let unit = |key: &str, v: f32| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(Error::config(key, v, "a number in [0, 1]"))
            }
        };
        unit("sac.discount_rate", self.discount_rate)?;
        unit("sac.soft_update_fraction", self.soft_update_fraction)?;
        if !(0.0..1.0).contains(&self.demo_batch_share) {
            return Err(Error::config(
                "sac.demo_batch_share",
                self.demo_batch_share,
                "a share in [0, 1)",
            ));
        }
        let positive_int = |key: &str, v: usize| {
            if v > 0 {
                Ok(())
            } else {
                Err(Error::config(key, v, "a positive integer"))
            }
        };
        positive_int("sac.batch_size", self.batch_size)?;
        positive_int("sac.replay_capacity", self.replay_capacity)?;
        positive_int("sac.n_critics", self.n_critics)?;
        positive_int("sac.trunk_dim", self.trunk_dim)?;
        positive_int(
            "sac.num_actions_value_computation",
            self.num_actions_value_computation,
        )?;
        if let Some(&w) = self.hidden_units.iter().find(|&&w| w == 0) {
            return Err(Error::config(
                "sac.hidden_units",
                w,
                "positive layer widths",
            ));
        }
        for (key, v) in [
            ("sac.actor_lr", self.actor_lr),
            ("sac.critic_lr", self.critic_lr),
            ("sac.success_critic_lr", self.success_critic_lr),
            ("sac.alpha_lr", self.alpha_lr),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::config(key, v, "a positive number"));
            }
        }
        for (key, v) in [
            ("sac.reward_scale_factor", self.reward_scale_factor),
            ("sac.critic_loss_weight", self.critic_loss_weight),
            ("sac.target_entropy_scale", self.target_entropy_scale),
            ("sac.log_alpha_init", self.log_alpha_init),
        ] {
            if !v.is_finite() {
                return Err(Error::config(key, v, "a finite number"));
            }
        }
        Ok(())
    }
}

/// One stored transition of a continuous goal-conditioned task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacTransition {
    /// Observation before the action.
    pub obs: Vec<f32>,
    /// The phase goal (used for `s` and `s'`).
    pub goal: Vec<f32>,
    /// The action, in `[−1, 1]` per dimension (the agent's scale).
    pub action: Vec<f32>,
    /// `reward_fn(s', g)` for the phase goal.
    pub reward: f32,
    /// Observation after the action.
    pub next_obs: Vec<f32>,
    /// `success(s', g)`: a true terminal state.
    pub terminated: bool,
    /// Cut by a switch, the phase limit or the env horizon.
    pub truncated: bool,
}

/// What one `update` call did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SacUpdateStats {
    /// Whether a gradient step was taken.
    pub learned: bool,
    /// Q-critic loss `0.5·Σ_j MSE`.
    pub critic_loss: f32,
    /// Success-critic loss `0.5·Σ_j MSE` (0 when disabled).
    pub success_loss: f32,
    /// Actor loss `mean(α·log π − min_j Q_j)`.
    pub actor_loss: f32,
    /// α after the step.
    pub alpha: f32,
    /// Mean `log π` of the α step's sample (the negative entropy estimate).
    pub mean_log_prob: f32,
    /// The GPU training step failed (the device's error is logged): the run stops there as
    /// on a non-finite loss, and resumes from its last checkpoint.
    #[serde(skip)]
    pub device_failed: bool,
}

impl SacUpdateStats {
    /// Whether a gradient step was taken, unless one of its losses or α is NaN or infinite:
    /// a step that gives one has left non-finite parameters behind, and every later step
    /// would too.
    ///
    /// # Errors
    /// The first of the critic loss, the success-critic loss, the actor loss and α that is
    /// not finite.
    pub fn checked(&self) -> std::result::Result<bool, NonFinite> {
        if self.device_failed {
            return Err(NonFinite(
                "GPU training step (the device failed; see the log)",
            ));
        }
        NonFinite::check(
            self.learned,
            &[
                ("critic loss", self.critic_loss),
                ("success-critic loss", self.success_loss),
                ("actor loss", self.actor_loss),
                ("alpha", self.alpha),
            ],
        )
    }
}

/// Observation, goal and action widths of the task the agent learns.
pub use crate::env::TaskDims as SacDims;

/// Per-update scratch: batch buffers, caches and gradients (never serialised).
#[derive(Clone, Debug, Default)]
struct Scratch {
    x: Vec<f32>,
    next_x: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<f32>,
    done: Vec<f32>,
    eps: Vec<f32>,
    next_mean: Vec<f32>,
    next_log_std: Vec<f32>,
    next_action: Vec<f32>,
    next_log_prob: Vec<f32>,
    y: Vec<f32>,
    actor_cache: ActorCache,
    critic_cache: CriticCache,
    critic_grads: Vec<f32>,
    success_grads: Vec<f32>,
    actor_grads: Vec<f32>,
}

/// A goal-conditioned SAC agent with its success critic and replay.
///
/// # Networks and the shared trunk
/// The actor has its own trunk. The Q-critic and the success critic share **one** critic
/// trunk, as in the original, where both optimisers step it (`risc/agents/sac.py:385,391-394`).
/// This is modelled with one flat vector `[Q heads | trunk | success heads]`:
/// the Q-critic (and its Adam, with its own moments) owns the slice
/// `[Q heads | trunk]`, the success critic (and its Adam) the overlapping slice
/// `[trunk | success heads]`. Each target network is a separate copy of its slice.
/// As in the original, the success critic's initialisation re-initialises the shared
/// trunk *after* the Q target was copied, so at step 0 the Q target's trunk differs from
/// the online trunk, and the success target's trunk equals it (`sac.py:480-506`).
///
/// # One update call (per env step)
/// Add the transition; if learning (more than `min_replay_history` calls), draw
/// `batch_size` indices uniformly with replacement over the **live** replay (the
/// index stream of [`CircularReplay::sample_into`], gathered without cloning; the
/// original's CUDA `DataLoader` froze a snapshot at learning start, `sac.py:645-661`), then:
/// 1. Q-critic: `a' ~ π(s')`, `y = scale·r + γ(1−d)(min_j Q̄_j(s',a') − α log π(a'|s'))`,
///    `d = terminated` (or `terminated ∨ truncated` with `trunc_as_terminal`), one Adam
///    step on `0.5·Σ_j MSE(Q_j(s,a), y)`;
/// 2. success critic: a fresh `a' ~ π(s')`, `y = term + (1−term)·γ·min_j S̄_j(s',a')`,
///    one Adam step on `0.5·Σ_j MSE(S_j(s,a), y)`;
/// 3. actor: one Adam step on `mean(α·log π(a|s) − min_j Q_j(s,a))`, `a ~ π(s)`
///    reparameterised, α the pre-update value;
/// 4. α: a fresh `log π` sample under the updated actor, one Adam step on
///    `−mean(log α·(log π + H̄))`, then `α = exp(log α)`;
/// 5. Polyak update of both targets with τ.
///
/// Steps 1 and 2 evaluate the actor on `s'` once: they differ only in their noise.
///
/// # Random streams
/// `act/<id>` (random and stochastic actions), `replay/<id>` (batch indices),
/// `update/<id>` (the four noise draws of each update), `value/<id>`
/// ([`SacAgent::success_prob`]'s samples); `init/<id>` seeds the initial weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SacAgent {
    pub(super) config: SacConfig,
    pub(super) dims: SacDims,
    pub(super) actor: GaussianActor,
    pub(super) critic: TwinCritic,
    pub(super) success: Option<TwinCritic>,
    pub(super) actor_params: Vec<f32>,
    pub(super) critic_params: Vec<f32>,
    pub(super) critic_target: Vec<f32>,
    pub(super) success_target: Vec<f32>,
    pub(super) actor_adam: Adam,
    pub(super) critic_adam: Adam,
    pub(super) success_adam: Option<Adam>,
    pub(super) log_alpha: Vec<f32>,
    pub(super) alpha: f32,
    pub(super) alpha_adam: Adam,
    pub(super) target_entropy: f32,
    pub(super) replay: CircularReplay<SacTransition>,
    pub(super) learn: SwitchSchedule,
    act_rng: Rng,
    pub(super) replay_rng: Rng,
    pub(super) update_rng: Rng,
    value_rng: Rng,
    /// The backward reward model of MEDAL and R3L, replacing the stored reward of every
    /// sampled transition; `None`: the task's reward.
    pub(super) intrinsic: Option<Intrinsic>,
    /// Whether steps another agent acted in count towards `min_replay_history` (MEDAL's
    /// global seed frames, for the two agents of MEDAL and R3L).
    global_seed_frames: bool,
    /// Transitions stored before the first update call (demos and their relabels): the
    /// replay's first items, which `demo_batch_share` draws from.
    #[serde(default)]
    pub(super) demo_items: usize,
    /// The last gradient step's losses and α (what TensorBoard logs; `learned` false before
    /// the first).
    #[serde(default)]
    pub(super) last_update: SacUpdateStats,
    #[serde(skip)]
    scratch: Scratch,
    /// The GPU that runs the update, when training there ([`SacAgent::train_on`]).
    #[serde(skip)]
    pub(super) device: super::tape::DeviceSlot,
    /// Threads of the gradient step's matrix products (not part of the state: results do
    /// not depend on it).
    #[serde(skip)]
    threads: usize,
}

impl SacAgent {
    /// A fresh agent for a task of widths `dims`, with random streams derived from `seeds`
    /// under the name `id` (e.g. `"forward"`).
    ///
    /// # Errors
    /// [`Error::Config`] if `config` is out of range or a width is zero.
    pub fn new(config: &SacConfig, dims: SacDims, seeds: &SeedStream, id: &str) -> Result<Self> {
        config.validate()?;
        if dims.obs + dims.goal == 0 || dims.action == 0 {
            return Err(Error::config(
                "sac.dims",
                format!("{dims:?}"),
                "observation-and-goal and action widths above 0",
            ));
        }
        let in_dim = dims.obs + dims.goal;
        let (k, t, hidden) = (dims.action, config.trunk_dim, &config.hidden_units);
        let mut init = seeds.rng(&format!("init/{id}"));
        let actor = GaussianActor::new(in_dim, k, t, hidden);
        let mut actor_params = vec![0.0; actor.num_params()];
        actor.init(&mut actor_params, &mut init);

        let critic = TwinCritic::new(
            in_dim,
            k,
            t,
            hidden,
            config.n_critics,
            HeadOutput::Linear,
            TrunkPlacement::Last,
        );
        let q_len = critic.num_params();
        let heads_len = critic.heads_range().len();
        let success = config.compute_success_probability.then(|| {
            TwinCritic::new(
                in_dim,
                k,
                t,
                hidden,
                config.n_critics,
                HeadOutput::HalfCosine,
                TrunkPlacement::First,
            )
        });
        let total = q_len + success.as_ref().map_or(0, |s| s.heads_range().len());
        let mut critic_params = vec![0.0; total];
        critic.init_trunk(&mut critic_params[..q_len], &mut init);
        critic.init_heads(&mut critic_params[..q_len], &mut init);
        let critic_target = critic_params[..q_len].to_vec();
        let mut success_target = Vec::new();
        if let Some(s) = &success {
            // `success_critic.apply(weight_init)` re-initialises the shared trunk.
            let view = &mut critic_params[heads_len..];
            s.init_trunk(view, &mut init);
            s.init_heads(view, &mut init);
            success_target = view.to_vec();
        }
        let log_alpha = vec![config.log_alpha_init];
        Ok(Self {
            actor_adam: Adam::new(config.actor_lr, actor_params.len()),
            critic_adam: Adam::new(config.critic_lr, q_len),
            success_adam: success
                .as_ref()
                .map(|s| Adam::new(config.success_critic_lr, s.num_params())),
            alpha: config.log_alpha_init.exp(),
            alpha_adam: Adam::new(config.alpha_lr, 1),
            log_alpha,
            target_entropy: -(k as f32) * config.target_entropy_scale,
            replay: CircularReplay::new(config.replay_capacity),
            learn: SwitchSchedule::new(config.min_replay_history),
            act_rng: seeds.rng(&format!("act/{id}")),
            replay_rng: seeds.rng(&format!("replay/{id}")),
            update_rng: seeds.rng(&format!("update/{id}")),
            value_rng: seeds.rng(&format!("value/{id}")),
            intrinsic: None,
            global_seed_frames: false,
            demo_items: 0,
            last_update: SacUpdateStats::default(),
            scratch: Scratch::default(),
            device: super::tape::DeviceSlot::default(),
            threads: 1,
            config: config.clone(),
            dims,
            actor,
            critic,
            success,
            actor_params,
            critic_params,
            critic_target,
            success_target,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.config
    }

    /// The task widths.
    pub fn dims(&self) -> SacDims {
        self.dims
    }

    /// The replay buffer.
    pub fn replay(&self) -> &CircularReplay<SacTransition> {
        &self.replay
    }

    /// Update calls so far.
    pub fn update_calls(&self) -> u64 {
        self.learn.calls()
    }

    /// Whether learning has started (more than `min_replay_history` update calls).
    pub fn is_learning(&self) -> bool {
        self.learn.is_on()
    }

    /// The current entropy temperature α.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The target entropy `H̄ = −|A|·target_entropy_scale`.
    pub fn target_entropy(&self) -> f32 {
        self.target_entropy
    }

    /// The actor network's shapes.
    pub fn actor(&self) -> &GaussianActor {
        &self.actor
    }

    /// The Q-critic's shapes (over [`SacAgent::q_critic_params`]).
    pub fn q_critic(&self) -> &TwinCritic {
        &self.critic
    }

    /// The success critic's shapes (over [`SacAgent::success_critic_params`]), if built.
    pub fn success_critic(&self) -> Option<&TwinCritic> {
        self.success.as_ref()
    }

    /// Actor parameters.
    pub fn actor_params(&self) -> &[f32] {
        &self.actor_params
    }

    /// Replaces the actor's parameters (a viewer loading a snapshot).
    ///
    /// # Panics
    /// If `params` is not [`GaussianActor::num_params`] long.
    pub fn set_actor_params(&mut self, params: &[f32]) {
        self.actor_params.copy_from_slice(params);
    }

    /// Replaces the success critic's online parameters `[trunk | success heads]` (the
    /// trunk is the Q-critic's too).
    ///
    /// # Panics
    /// If `params` is not [`SacAgent::success_critic_params`]' length.
    pub fn set_success_critic_params(&mut self, params: &[f32]) {
        let start = self.critic.heads_range().len();
        self.critic_params[start..].copy_from_slice(params);
    }

    /// All critic parameters, `[Q heads | shared trunk | success heads]`.
    pub fn critic_params(&self) -> &[f32] {
        &self.critic_params
    }

    /// The Q-critic's parameters `[Q heads | trunk]` (a prefix of the critic vector).
    pub fn q_critic_params(&self) -> &[f32] {
        &self.critic_params[..self.critic.num_params()]
    }

    /// The success critic's parameters `[trunk | success heads]` (a suffix of the critic
    /// vector; empty when disabled).
    pub fn success_critic_params(&self) -> &[f32] {
        match &self.success {
            Some(_) => &self.critic_params[self.critic.heads_range().len()..],
            None => &[],
        }
    }

    /// Every optimiser's state, concatenated: the actor's, the Q-critic's and the success
    /// critic's Adam `m` then `v`, then `log α` and its `m` and `v` (what a training tape
    /// must hand back exactly).
    pub fn optimiser_moments(&self) -> Vec<f32> {
        let mut out = Vec::new();
        let adams = [
            Some(&self.actor_adam),
            Some(&self.critic_adam),
            self.success_adam.as_ref(),
        ];
        for adam in adams.into_iter().flatten() {
            let (m, v) = adam.moments();
            out.extend_from_slice(m);
            out.extend_from_slice(v);
        }
        let (m, v) = self.alpha_adam.moments();
        out.extend_from_slice(&[self.log_alpha[0], m[0], v[0]]);
        out
    }

    /// The Q target `[Q heads | trunk]`.
    pub fn q_target_params(&self) -> &[f32] {
        &self.critic_target
    }

    /// The success target `[trunk | success heads]` (empty when disabled).
    pub fn success_target_params(&self) -> &[f32] {
        &self.success_target
    }

    /// Writes `obs ⊕ goal` into `out`.
    fn input_into(&self, obs: &[f32], goal: &[f32], out: &mut [f32]) {
        let (o, g) = (self.dims.obs, self.dims.goal);
        out[..o].copy_from_slice(&obs[..o]);
        out[o..o + g].copy_from_slice(&goal[..g]);
    }

    /// Training action in `[−1, 1]^|A|`: uniformly random while learning is off (the
    /// first `min_replay_history + 1` acts, `action_space.sample()`), then a stochastic
    /// policy sample.
    ///
    /// # Panics
    /// If `obs` or `goal` is shorter than its width.
    pub fn act(&mut self, obs: &[f32], goal: &[f32]) -> Vec<f32> {
        self.refresh();
        let k = self.dims.action;
        if !self.learn.is_on() {
            return (0..k)
                .map(|_| self.act_rng.random_range(-1.0f32..1.0))
                .collect();
        }
        let mut sc = std::mem::take(&mut self.scratch);
        let x = ensure(&mut sc.x, self.dims.obs + self.dims.goal);
        self.input_into(obs, goal, x);
        self.actor
            .forward(&self.actor_params, x, 1, &mut sc.actor_cache);
        self.actor.sample(1, &mut sc.actor_cache, &mut self.act_rng);
        let a = sc.actor_cache.action[..k].to_vec();
        self.scratch = sc;
        a
    }

    /// Evaluation action `tanh(μ(s ⊕ g))` (`greedy_actor`); no randomness.
    pub fn act_deterministic(&mut self, obs: &[f32], goal: &[f32]) -> Vec<f32> {
        self.act_deterministic_batch(obs, goal, 1)
    }

    /// Evaluation actions `[batch, |A|]` for `batch` observations `[batch, obs]` and goals
    /// `[batch, goal]`, in one batched forward pass.
    pub fn act_deterministic_batch(
        &mut self,
        obs: &[f32],
        goals: &[f32],
        batch: usize,
    ) -> Vec<f32> {
        self.refresh();
        let (o, g, k) = (self.dims.obs, self.dims.goal, self.dims.action);
        let mut sc = std::mem::take(&mut self.scratch);
        let x = ensure(&mut sc.x, batch * (o + g));
        for (b, row) in x.chunks_exact_mut(o + g).enumerate() {
            self.input_into(&obs[b * o..], &goals[b * g..], row);
        }
        self.actor
            .forward(&self.actor_params, x, batch, &mut sc.actor_cache);
        let mut out = vec![0.0; batch * k];
        self.actor.deterministic(batch, &sc.actor_cache, &mut out);
        self.scratch = sc;
        out
    }

    /// The success critic's competence estimate
    /// `p(s, g) = mean_i min_j S_j(s ⊕ g, a_i)`, `a_i ~ π(s ⊕ g)` stochastic, over
    /// `num_actions_value_computation` samples with the online networks (`sac.py:919-932`).
    /// `None` when the success critic is disabled.
    pub fn success_prob(&mut self, obs: &[f32], goal: &[f32]) -> Option<f32> {
        self.refresh();
        let s = self.success.as_ref()?;
        let n = self.config.num_actions_value_computation;
        let w = self.dims.obs + self.dims.goal;
        let mut sc = std::mem::take(&mut self.scratch);
        let x = ensure(&mut sc.x, n * w);
        for row in x.chunks_exact_mut(w) {
            self.input_into(obs, goal, row);
        }
        self.actor
            .forward(&self.actor_params, x, n, &mut sc.actor_cache);
        self.actor
            .sample(n, &mut sc.actor_cache, &mut self.value_rng);
        let view = &self.critic_params[self.critic.heads_range().len()..];
        s.forward(view, x, &sc.actor_cache.action, n, &mut sc.critic_cache);
        let p = s.min_values(n, &mut sc.critic_cache).iter().sum::<f32>() / n as f32;
        self.scratch = sc;
        Some(p)
    }

    /// The success critic at the deterministic policy's action, `min_j S_j(x, tanh(μ(x)))`,
    /// for `batch` dense inputs `x = observation ⊕ goal` (e.g. a [`StateSlice`] over the
    /// object's position), in one batched pass; no randomness is drawn, so maps never
    /// change training. `None` when the success critic is disabled.
    ///
    /// [`StateSlice`]: crate::compute::StateSlice
    pub fn success_map(&mut self, inputs: &[f32], batch: usize) -> Option<Vec<f32>> {
        self.refresh();
        let s = self.success.as_ref()?;
        let w = self.dims.obs + self.dims.goal;
        let mut sc = std::mem::take(&mut self.scratch);
        let x = ensure(&mut sc.x, batch * w);
        x.copy_from_slice(&inputs[..batch * w]);
        self.actor
            .forward(&self.actor_params, x, batch, &mut sc.actor_cache);
        let mut action = vec![0.0; batch * self.dims.action];
        self.actor
            .deterministic(batch, &sc.actor_cache, &mut action);
        let view = &self.critic_params[self.critic.heads_range().len()..];
        s.forward(view, x, &action, batch, &mut sc.critic_cache);
        let p = s.min_values(batch, &mut sc.critic_cache).to_vec();
        self.scratch = sc;
        Some(p)
    }

    /// Writes a demonstration transition into the replay without counting it as an update
    /// call (demos do not advance `min_replay_history`, which counts update calls, as in
    /// the original's `load_demos`).
    pub fn add_demo(&mut self, tr: SacTransition) {
        self.add_stored(tr);
    }

    /// Writes a relabelled transition (hindsight goals) into the replay without counting it
    /// as an update call.
    pub fn add_relabelled(&mut self, tr: SacTransition) {
        self.add_stored(tr);
    }

    /// Adds a transition that is not an update call; before the first update call it is
    /// one of the demonstrations' (see [`SacAgent::demo_items`]).
    fn add_stored(&mut self, tr: SacTransition) {
        if self.replay.num_added() == self.demo_items as u64 {
            self.demo_items += 1;
        }
        self.device_store(&tr);
        self.replay.add(tr);
    }

    /// Transitions stored before the first update call: the demonstrations and their
    /// hindsight relabels, the replay's first items.
    pub fn demo_items(&self) -> usize {
        self.demo_items
    }

    /// Rows of every batch drawn from the demonstrations (`sac.demo_batch_share`).
    pub(super) fn demo_rows(&self) -> usize {
        if self.demo_items == 0 {
            return 0;
        }
        (self.config.demo_batch_share * self.config.batch_size as f32).round() as usize
    }

    /// Gives this agent its own reward model (MEDAL's discriminator, R3L's novelty): every
    /// sampled transition's reward is recomputed from it, and nothing it stores is
    /// terminal (it has no goal to reach).
    pub fn set_intrinsic(&mut self, intrinsic: Intrinsic) {
        self.intrinsic = Some(intrinsic);
    }

    /// Counts the env steps other agents act in towards `min_replay_history` too, so that
    /// learning (and the end of uniform random actions) starts at the run's step
    /// `min_replay_history + 1` whichever agent acts (MEDAL's `num_seed_frames`, which
    /// counts global steps).
    pub fn count_global_seed_frames(&mut self) {
        self.global_seed_frames = true;
    }

    /// The reward model, if any.
    pub fn intrinsic(&self) -> Option<&Intrinsic> {
        self.intrinsic.as_ref()
    }

    /// After env step `step` (counted over the whole run) reached `state`; `acting` says
    /// whether this agent acted. Counts the step towards the seed frames when another
    /// agent acted and [`SacAgent::count_global_seed_frames`] was asked for; feeds and
    /// trains the reward model, if any, once `step` is past `min_replay_history`.
    pub fn after_env_step(&mut self, step: u64, state: &[f32], acting: bool) {
        if !acting && self.global_seed_frames && !self.learn.is_on() {
            self.learn.update();
        }
        let learning = step > self.config.min_replay_history;
        if let Some(i) = self.intrinsic.as_mut() {
            i.after_env_step(step, state, acting, learning);
        }
    }

    /// Adds a transition and, once learning, takes one gradient step of every network (see
    /// the type's docs for the exact order).
    ///
    /// # Panics
    /// If a vector of `tr` is shorter than its width.
    pub fn update(&mut self, tr: SacTransition) -> SacUpdateStats {
        if self.device.0.is_some() {
            return self.update_on_device(tr);
        }
        {
            let _z = zone(Zone::Replay);
            self.replay.add(tr);
        }
        if self.learn.update() && !self.replay.is_empty() {
            let stats = crate::nn::gemm::with_threads(self.threads, || self.learn_step());
            self.last_update = stats;
            stats
        } else {
            SacUpdateStats::default()
        }
    }

    /// The last gradient step's losses and α (`learned` false before the first).
    pub fn last_update(&self) -> SacUpdateStats {
        self.last_update
    }

    /// Threads of the gradient step: its matrix products split their output rows over up
    /// to 2 threads ([`crate::nn::gemm::with_threads`]), so the results are bit for bit
    /// those of one thread.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Gathers a batch from the live replay into the scratch buffers.
    fn gather(&mut self, sc: &mut Scratch) {
        let (o, g, k) = (self.dims.obs, self.dims.goal, self.dims.action);
        let bsz = self.config.batch_size;
        let w = o + g;
        let x = ensure(&mut sc.x, bsz * w);
        let nx = ensure(&mut sc.next_x, bsz * w);
        let act = ensure(&mut sc.action, bsz * k);
        let rew = ensure(&mut sc.reward, bsz);
        let term = ensure(&mut sc.terminated, bsz);
        let done = ensure(&mut sc.done, bsz);
        let items = self.replay.items();
        let demo_rows = self.demo_rows();
        for b in 0..bsz {
            let pool = if b < demo_rows {
                self.demo_items
            } else {
                items.len()
            };
            let t = &items[self.replay_rng.random_range(0..pool)];
            self.input_into(&t.obs, &t.goal, &mut x[b * w..(b + 1) * w]);
            self.input_into(&t.next_obs, &t.goal, &mut nx[b * w..(b + 1) * w]);
            act[b * k..(b + 1) * k].copy_from_slice(&t.action[..k]);
            rew[b] = t.reward;
            let terminated = t.terminated && self.intrinsic.is_none();
            term[b] = f32::from(u8::from(terminated));
            let d = terminated || (self.config.trunc_as_terminal && t.truncated);
            done[b] = f32::from(u8::from(d));
        }
        if let Some(intrinsic) = self.intrinsic.as_mut() {
            let _z = zone(Zone::RewardModel);
            let mut states = Vec::with_capacity(bsz * o);
            for row in nx.chunks_exact(w) {
                states.extend_from_slice(&row[..o]);
            }
            intrinsic.rewards(&states, bsz, rew);
        }
    }

    /// One gradient step in `sac.py`'s order: Q-critic, success critic, actor (with the
    /// pre-update α), α, Polyak targets.
    fn learn_step(&mut self) -> SacUpdateStats {
        let mut sc = std::mem::take(&mut self.scratch);
        {
            let _z = zone(Zone::Replay);
            self.gather(&mut sc);
        }
        let critic_loss = self.critic_step(&mut sc);
        let success_loss = self.success_step(&mut sc);
        let actor_loss = self.actor_step(&mut sc);
        let mean_log_prob = self.alpha_step(&mut sc);
        self.polyak_targets();
        self.scratch = sc;
        SacUpdateStats {
            learned: true,
            critic_loss,
            success_loss,
            actor_loss,
            alpha: self.alpha,
            mean_log_prob,
            device_failed: false,
        }
    }

    /// Step 1, the Q-critic, on the soft TD target of the target critic at `a' ~ π(s')`;
    /// returns its loss. Leaves `π(s')`'s mean and log-std in the scratch for step 2.
    fn critic_step(&mut self, sc: &mut Scratch) -> f32 {
        let _z = zone(Zone::Critic);
        let (bsz, k) = (self.config.batch_size, self.dims.action);
        let gamma = self.config.discount_rate;
        let q_len = self.critic.num_params();
        // The actor on s' (its parameters do not change before step 3).
        self.actor
            .forward(&self.actor_params, &sc.next_x, bsz, &mut sc.actor_cache);
        ensure(&mut sc.next_mean, bsz * k).copy_from_slice(&sc.actor_cache.mean[..bsz * k]);
        ensure(&mut sc.next_log_std, bsz * k).copy_from_slice(&sc.actor_cache.log_std[..bsz * k]);
        sample_next(&mut self.update_rng, sc, bsz, k);
        self.critic.forward(
            &self.critic_target,
            &sc.next_x,
            &sc.next_action,
            bsz,
            &mut sc.critic_cache,
        );
        let min = self.critic.min_values(bsz, &mut sc.critic_cache);
        let y = ensure(&mut sc.y, bsz);
        for b in 0..bsz {
            let soft = min[b] - self.alpha * sc.next_log_prob[b];
            y[b] =
                self.config.reward_scale_factor * sc.reward[b] + (1.0 - sc.done[b]) * gamma * soft;
        }
        let grads = ensure(&mut sc.critic_grads, q_len);
        grads.fill(0.0);
        let loss = self.critic.mse_loss(
            &self.critic_params[..q_len],
            &sc.x,
            &sc.action,
            y,
            self.config.critic_loss_weight,
            bsz,
            &mut sc.critic_cache,
            Some(grads),
        );
        self.critic_adam
            .step(&mut self.critic_params[..q_len], grads);
        loss
    }

    /// Step 2, the success critic (on the trunk just stepped) on `term + (1 − term)·γ·min S'`
    /// at a fresh `a' ~ π(s')`; returns its loss, 0 without one.
    fn success_step(&mut self, sc: &mut Scratch) -> f32 {
        let _z = zone(Zone::SuccessCritic);
        let (Some(s), Some(adam)) = (&self.success, &mut self.success_adam) else {
            return 0.0;
        };
        let (bsz, k) = (self.config.batch_size, self.dims.action);
        let gamma = self.config.discount_rate;
        sample_next(&mut self.update_rng, sc, bsz, k);
        s.forward(
            &self.success_target,
            &sc.next_x,
            &sc.next_action,
            bsz,
            &mut sc.critic_cache,
        );
        let min = s.min_values(bsz, &mut sc.critic_cache);
        let y = ensure(&mut sc.y, bsz);
        for b in 0..bsz {
            let term = sc.terminated[b];
            y[b] = term + (1.0 - term) * gamma * min[b];
        }
        let grads = ensure(&mut sc.success_grads, s.num_params());
        grads.fill(0.0);
        let view = &mut self.critic_params[self.critic.heads_range().len()..];
        let loss = s.mse_loss(
            &*view,
            &sc.x,
            &sc.action,
            y,
            self.config.critic_loss_weight,
            bsz,
            &mut sc.critic_cache,
            Some(grads),
        );
        adam.step(view, grads);
        loss
    }

    /// Step 3, the actor, on `α·log π − min Q` through the stepped critic, with the
    /// pre-update α; returns its loss.
    fn actor_step(&mut self, sc: &mut Scratch) -> f32 {
        let _z = zone(Zone::Actor);
        let bsz = self.config.batch_size;
        let eps = ensure(&mut sc.eps, bsz * self.dims.action);
        fill_standard_normal(&mut self.update_rng, eps);
        let grads = ensure(&mut sc.actor_grads, self.actor_params.len());
        grads.fill(0.0);
        let loss = self.actor.policy_loss(
            &self.actor_params,
            &self.critic,
            &self.critic_params[..self.critic.num_params()],
            &sc.x,
            eps,
            self.alpha,
            bsz,
            &mut sc.actor_cache,
            &mut sc.critic_cache,
            Some(grads),
        );
        self.actor_adam.step(&mut self.actor_params, grads);
        loss
    }

    /// Step 4, α, on a fresh sample of the updated actor; returns that sample's mean log π.
    fn alpha_step(&mut self, sc: &mut Scratch) -> f32 {
        let _z = zone(Zone::Alpha);
        let bsz = self.config.batch_size;
        self.actor
            .forward(&self.actor_params, &sc.x, bsz, &mut sc.actor_cache);
        self.actor
            .sample(bsz, &mut sc.actor_cache, &mut self.update_rng);
        let lp = &sc.actor_cache.log_prob[..bsz];
        let mean_log_prob = (lp.iter().map(|&v| f64::from(v)).sum::<f64>() / bsz as f64) as f32;
        let g = -(lp
            .iter()
            .map(|&v| f64::from(v + self.target_entropy))
            .sum::<f64>()
            / bsz as f64) as f32;
        self.alpha_adam.step(&mut self.log_alpha, &[g]);
        self.alpha = self.log_alpha[0].exp();
        mean_log_prob
    }

    /// Step 5, Polyak averaging of the Q and success targets.
    fn polyak_targets(&mut self) {
        let _z = zone(Zone::Target);
        let tau = self.config.soft_update_fraction;
        let q_len = self.critic.num_params();
        polyak_update(&mut self.critic_target, &self.critic_params[..q_len], tau);
        if self.success.is_some() {
            let heads_len = self.critic.heads_range().len();
            polyak_update(
                &mut self.success_target,
                &self.critic_params[heads_len..],
                tau,
            );
        }
    }

    /// Multiply–adds of one gradient step (every matrix product of [`SacAgent::update`]
    /// once learning; element-wise work excluded). Equals what `nn::gemm::macs_done`
    /// counts for a batch of two or more.
    pub fn macs_per_update(&self) -> u64 {
        let b = self.config.batch_size;
        let (a, c) = (&self.actor, &self.critic);
        let mut per_sample = 3 * a.macs() // on s', on s (actor loss), on s (α)
            + a.backward_macs()
            + 2 * c.macs() + c.backward_macs() // Q target, Q online, Q backward
            + c.macs() + c.action_gradient_macs(); // Q in the actor loss
        if let Some(s) = &self.success {
            per_sample += 2 * s.macs() + s.backward_macs();
        }
        (b * per_sample) as u64
    }
}

/// Draws a fresh `a' ~ π(s')` from the cached next-state mean and log-std.
fn sample_next(rng: &mut Rng, sc: &mut Scratch, batch: usize, act_dim: usize) {
    let eps = ensure(&mut sc.eps, batch * act_dim);
    fill_standard_normal(rng, eps);
    squashed_sample(
        &sc.next_mean,
        &sc.next_log_std,
        eps,
        act_dim,
        ensure(&mut sc.next_action, batch * act_dim),
        ensure(&mut sc.next_log_prob, batch),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agent(share: f32) -> SacAgent {
        let cfg = SacConfig {
            hidden_units: vec![8],
            trunk_dim: 4,
            batch_size: 64,
            min_replay_history: 0,
            demo_batch_share: share,
            ..SacConfig::default()
        };
        let dims = SacDims {
            obs: 1,
            goal: 1,
            action: 1,
        };
        SacAgent::new(&cfg, dims, &SeedStream::new(3), "forward").expect("an agent")
    }

    /// A transition whose reward marks where it came from.
    fn marked(reward: f32) -> SacTransition {
        SacTransition {
            obs: vec![0.0],
            goal: vec![0.0],
            action: vec![0.0],
            reward,
            next_obs: vec![0.0],
            terminated: false,
            truncated: false,
        }
    }

    /// The rewards of one gathered batch, after 10 demo transitions (reward 1, their
    /// relabels among them) and 990 online ones (reward 0).
    fn batch_rewards(share: f32) -> (SacAgent, Vec<f32>) {
        let mut a = agent(share);
        for i in 0..10 {
            if i % 2 == 0 {
                a.add_demo(marked(1.0));
            } else {
                a.add_relabelled(marked(1.0));
            }
        }
        for _ in 0..990 {
            a.replay.add(marked(0.0));
        }
        a.add_relabelled(marked(0.0));
        let mut sc = Scratch::default();
        a.gather(&mut sc);
        (a, sc.reward.clone())
    }

    /// `demo_batch_share` draws its rows from the transitions stored before the first
    /// update (demos and relabels alike, and no later relabel), and the rest uniformly:
    /// with 1 % of the replay being demos, a uniform batch of 64 holds almost none.
    #[test]
    fn a_demo_share_draws_its_rows_from_the_demonstrations() {
        let (a, rewards) = batch_rewards(0.25);
        assert_eq!(a.demo_items(), 10, "the later relabel is not a demo");
        assert_eq!(a.demo_rows(), 16);
        assert!(rewards[..16].iter().all(|&r| r == 1.0), "{rewards:?}");
        let rest: f32 = rewards[16..].iter().sum();
        assert!(rest <= 5.0, "the other rows are uniform: {rest} demos");
        let (_, uniform) = batch_rewards(0.0);
        assert!(uniform.iter().sum::<f32>() <= 5.0, "{uniform:?}");
    }
}
