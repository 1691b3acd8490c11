//! The SAC actor: a tanh-squashed Gaussian policy (`GaussianPolicyHead` and `SACActorNetwork`
//! in `risc/agents/sac.py`).
//!
//! `obs ⊕ goal → trunk → MLP (ReLU) → (mean, log_std)` with two separate linear heads;
//! `log_std` is clamped to `[−20, 10]` (the original's maximum is 10, not the usual 2).
//! A sample is reparameterised, `u = μ + σ·ε` with `ε ~ N(0, I)`, and squashed, `a = tanh u`,
//! with the exact log-probability
//! `log π(a) = Σ log N(u; μ, σ) − Σ 2(log 2 − u − softplus(−2u))`.
//! The deterministic (evaluation) action is `tanh(μ)`.

use super::critic::{CriticCache, TwinCritic};
use super::mlp::{Mlp, MlpCache, Trunk, TrunkCache, ensure, init_linear};
use crate::nn::Linear;
pub use crate::nn::squashed::{softplus, squashed_sample, squashed_sample_backward};
use crate::seed::Rng;
use crate::seed::fill_standard_normal;
use serde::{Deserialize, Serialize};

/// Lower clamp of the policy's log-std (`MIN_LOG_STD`, `sac.py:31`).
pub const LOG_STD_MIN: f32 = -20.0;
/// Upper clamp of the policy's log-std (`MAX_LOG_STD = 10`, `sac.py:32`).
pub const LOG_STD_MAX: f32 = 10.0;

/// The actor network over a flat parameter vector `[trunk | MLP | mean | log_std]`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GaussianActor {
    /// The actor's own trunk (separate from the critics').
    pub trunk: Trunk,
    /// The hidden layers (ReLU after each).
    pub mlp: Mlp,
    /// `Linear(hidden, act_dim)` for the mean.
    pub mean: Linear,
    /// `Linear(hidden, act_dim)` for the (unclamped) log-std.
    pub log_std: Linear,
}

/// Activations, the last sample and scratch of one [`GaussianActor`] evaluation.
#[derive(Clone, Debug, Default)]
pub struct ActorCache {
    trunk: TrunkCache,
    mlp: MlpCache,
    raw_log_std: Vec<f32>,
    /// Means `[batch, act_dim]` of the last forward pass.
    pub mean: Vec<f32>,
    /// Clamped log-stds `[batch, act_dim]` of the last forward pass.
    pub log_std: Vec<f32>,
    /// Noise `ε` `[batch, act_dim]` of the last sample.
    pub eps: Vec<f32>,
    /// Actions `[batch, act_dim]` of the last sample.
    pub action: Vec<f32>,
    /// `log π(a)` `[batch]` of the last sample.
    pub log_prob: Vec<f32>,
    dmean: Vec<f32>,
    dlog_std: Vec<f32>,
    dfeat: Vec<f32>,
    dfeat2: Vec<f32>,
    dtrunk: Vec<f32>,
    daction: Vec<f32>,
    dlog_prob: Vec<f32>,
    dmin: Vec<f32>,
    dvalues: Vec<f32>,
}

impl GaussianActor {
    /// An actor on `in_dim` observation-and-goal features with a `trunk_dim` trunk, hidden
    /// widths `hidden` and `act_dim` actions.
    pub fn new(in_dim: usize, act_dim: usize, trunk_dim: usize, hidden: &[usize]) -> Self {
        let trunk = Trunk::new(in_dim, trunk_dim, 0);
        let mlp = Mlp::new(trunk_dim, hidden, true, trunk.end());
        let feat = mlp.out_dim();
        let mean = Linear {
            in_dim: feat,
            out_dim: act_dim,
            offset: trunk.end() + mlp.num_params(),
        };
        let log_std = Linear {
            in_dim: feat,
            out_dim: act_dim,
            offset: mean.offset + mean.num_params(),
        };
        Self {
            trunk,
            mlp,
            mean,
            log_std,
        }
    }

    /// Parameter count.
    pub fn num_params(&self) -> usize {
        self.log_std.offset + self.log_std.num_params()
    }

    /// Action features.
    pub fn act_dim(&self) -> usize {
        self.mean.out_dim
    }

    /// Xavier-uniform weights, zero biases, LayerNorm 1/0.
    pub fn init(&self, params: &mut [f32], rng: &mut Rng) {
        self.trunk.init(params, rng);
        self.mlp.init(params, rng);
        init_linear(&self.mean, params, rng);
        init_linear(&self.log_std, params, rng);
    }

    /// Multiply–adds of one forward pass per sample.
    pub fn macs(&self) -> usize {
        let heads = 2 * self.mean.in_dim * self.mean.out_dim;
        self.trunk.macs() + self.mlp.macs() + heads
    }

    /// Multiply–adds per sample of [`GaussianActor::backward`] (weight gradients of every
    /// layer, input gradients of all but the trunk's).
    pub fn backward_macs(&self) -> usize {
        2 * self.macs() - self.trunk.macs()
    }

    /// Forward pass: fills `cache.mean` and `cache.log_std` (clamped).
    ///
    /// # Shapes
    /// `x: [batch, in]`.
    pub fn forward(&self, params: &[f32], x: &[f32], batch: usize, cache: &mut ActorCache) {
        let n = batch * self.act_dim();
        self.trunk.forward(params, x, batch, &mut cache.trunk);
        self.mlp
            .forward(params, &cache.trunk.out, batch, &mut cache.mlp);
        let feat = self.mlp.output(&cache.trunk.out, batch, &cache.mlp);
        self.mean
            .forward(params, feat, batch, ensure(&mut cache.mean, n));
        let raw = ensure(&mut cache.raw_log_std, n);
        self.log_std.forward(params, feat, batch, raw);
        for (c, &r) in ensure(&mut cache.log_std, n).iter_mut().zip(raw.iter()) {
            *c = r.clamp(LOG_STD_MIN, LOG_STD_MAX);
        }
    }

    /// Draws `ε` from `rng` and samples from the last forward pass.
    pub fn sample(&self, batch: usize, cache: &mut ActorCache, rng: &mut Rng) {
        fill_standard_normal(rng, ensure(&mut cache.eps, batch * self.act_dim()));
        self.sample_eps(batch, cache);
    }

    /// Samples from the last forward pass with the given noise `eps: [batch, act_dim]`.
    pub fn sample_with_noise(&self, batch: usize, cache: &mut ActorCache, eps: &[f32]) {
        let n = batch * self.act_dim();
        ensure(&mut cache.eps, n).copy_from_slice(&eps[..n]);
        self.sample_eps(batch, cache);
    }

    fn sample_eps(&self, batch: usize, cache: &mut ActorCache) {
        let n = batch * self.act_dim();
        squashed_sample(
            &cache.mean[..n],
            &cache.log_std[..n],
            &cache.eps[..n],
            self.act_dim(),
            ensure(&mut cache.action, n),
            ensure(&mut cache.log_prob, batch),
        );
    }

    /// The deterministic action `tanh(μ)` of the last forward pass into `out`.
    pub fn deterministic(&self, batch: usize, cache: &ActorCache, out: &mut [f32]) {
        let n = batch * self.act_dim();
        for (o, &m) in out[..n].iter_mut().zip(&cache.mean[..n]) {
            *o = m.tanh();
        }
    }

    /// Backward pass of the last forward and sample: given `∂L/∂a` and `∂L/∂log π` of
    /// that sample, accumulates the parameter gradients into `grads`. The log-std clamp
    /// passes gradient only inside `[−20, 10]` (`torch.clamp`).
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        daction: &[f32],
        dlog_prob: &[f32],
        batch: usize,
        cache: &mut ActorCache,
        grads: &mut [f32],
    ) {
        let k = self.act_dim();
        let n = batch * k;
        let dmean = ensure(&mut cache.dmean, n);
        let dlog_std = ensure(&mut cache.dlog_std, n);
        squashed_sample_backward(
            &cache.log_std[..n],
            &cache.eps[..n],
            &cache.action[..n],
            daction,
            &dlog_prob[..batch],
            k,
            dmean,
            dlog_std,
        );
        for (d, &r) in dlog_std.iter_mut().zip(&cache.raw_log_std[..n]) {
            if !(LOG_STD_MIN..=LOG_STD_MAX).contains(&r) {
                *d = 0.0;
            }
        }
        let feat = self.mlp.output(&cache.trunk.out, batch, &cache.mlp);
        let f = batch * self.mlp.out_dim();
        let dfeat = ensure(&mut cache.dfeat, f);
        let dfeat2 = ensure(&mut cache.dfeat2, f);
        self.mean
            .backward(params, feat, dmean, batch, grads, Some(dfeat));
        self.log_std
            .backward(params, feat, dlog_std, batch, grads, Some(dfeat2));
        for (a, b) in dfeat.iter_mut().zip(dfeat2.iter()) {
            *a += b;
        }
        let dtrunk = ensure(&mut cache.dtrunk, batch * self.trunk.dim());
        self.mlp.backward(
            params,
            &cache.trunk.out,
            dfeat,
            batch,
            &mut cache.mlp,
            grads,
            Some(dtrunk),
        );
        self.trunk
            .backward(params, x, dtrunk, batch, &mut cache.trunk, grads);
    }

    /// The SAC actor loss `mean_b(α·log π(a_b|x_b) − min_j Q_j(x_b, a_b))` with
    /// `a_b = tanh(μ + σ·ε_b)` (`_update_actor`), evaluated with the critic's current
    /// parameters. With `grads`, accumulates its gradient w.r.t. the actor's parameters
    /// only (through the reparameterised sample; the critic is not differentiated w.r.t.
    /// its own parameters). Returns the loss; the sample stays in `cache`. The minimum runs
    /// over every head (the original's `torch.min(q[0], q[1])` reads the first two: the
    /// same for `n_critics = 2`).
    #[allow(clippy::too_many_arguments)]
    pub fn policy_loss(
        &self,
        params: &[f32],
        critic: &TwinCritic,
        critic_params: &[f32],
        x: &[f32],
        eps: &[f32],
        alpha: f32,
        batch: usize,
        cache: &mut ActorCache,
        critic_cache: &mut CriticCache,
        grads: Option<&mut [f32]>,
    ) -> f32 {
        self.forward(params, x, batch, cache);
        self.sample_with_noise(batch, cache, eps);
        critic.forward(critic_params, x, &cache.action, batch, critic_cache);
        let min = critic.min_values(batch, critic_cache);
        let loss = cache.log_prob[..batch]
            .iter()
            .zip(min)
            .map(|(&lp, &q)| f64::from(alpha) * f64::from(lp) - f64::from(q))
            .sum::<f64>()
            / batch as f64;
        if let Some(grads) = grads {
            let inv = 1.0 / batch as f32;
            let dmin = ensure(&mut cache.dmin, batch);
            dmin.fill(-inv);
            let dvalues = ensure(&mut cache.dvalues, critic.n_critics() * batch);
            critic.min_backward(dmin, batch, critic_cache, dvalues);
            let mut daction = std::mem::take(&mut cache.daction);
            let mut dlog_prob = std::mem::take(&mut cache.dlog_prob);
            let da = ensure(&mut daction, batch * self.act_dim());
            critic.action_gradient(critic_params, dvalues, batch, critic_cache, da);
            ensure(&mut dlog_prob, batch).fill(alpha * inv);
            self.backward(params, x, da, &dlog_prob, batch, cache, grads);
            cache.daction = daction;
            cache.dlog_prob = dlog_prob;
        }
        loss as f32
    }
}
