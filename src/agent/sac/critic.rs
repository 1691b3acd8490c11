//! Twin critics on one shared trunk: the SAC Q-critic and the SAC success critic
//! (`SACSuccessCriticNetwork` and `SACContinuousCriticNetwork` in `risc/agents/sac.py`).
//!
//! `obs ⊕ goal → trunk → ⊕ action → n heads`, each head an MLP with ReLUs and a final
//! `Linear(·, 1)`. The Q-critic's heads are linear; the success critic's heads end in
//! `(1 − cos x)/2 ∈ [0, 1]`.

use super::mlp::{Mlp, MlpCache, Trunk, TrunkCache, ensure};
use crate::nn::activation;
use crate::seed::Rng;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// What each critic head applies to its final linear output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeadOutput {
    /// The value itself (Q-critic).
    Linear,
    /// `(1 − cos x)/2` (success critic, `sac.py:177`).
    HalfCosine,
}

/// Where the trunk sits in the critic's parameter vector.
///
/// The agent keeps one vector `[Q heads | trunk | success heads]`; the Q-critic is the
/// slice `[Q heads | trunk]` (trunk last) and the success critic the slice
/// `[trunk | success heads]` (trunk first), so both optimisers step the one trunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrunkPlacement {
    /// `[trunk | heads]`.
    First,
    /// `[heads | trunk]`.
    Last,
}

/// `n` critic heads on one trunk, over a flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TwinCritic {
    /// The shared observation trunk.
    pub trunk: Trunk,
    /// The heads (each ends in `Linear(·, 1)`).
    pub heads: Vec<Mlp>,
    /// The heads' output nonlinearity.
    pub output: HeadOutput,
    placement: TrunkPlacement,
    act_dim: usize,
    num_params: usize,
}

/// Activations and scratch of one [`TwinCritic`] evaluation.
#[derive(Clone, Debug, Default)]
pub struct CriticCache {
    trunk: TrunkCache,
    concat: Vec<f32>,
    heads: Vec<MlpCache>,
    pre: Vec<f32>,
    values: Vec<f32>,
    dvalues: Vec<f32>,
    dpre: Vec<f32>,
    dconcat: Vec<f32>,
    dtrunk: Vec<f32>,
    dact: Vec<f32>,
    min: Vec<f32>,
}

impl TwinCritic {
    /// `n_critics` heads with hidden widths `hidden` on a `trunk_dim` trunk over `in_dim`
    /// observation-and-goal features and `act_dim` actions.
    pub fn new(
        in_dim: usize,
        act_dim: usize,
        trunk_dim: usize,
        hidden: &[usize],
        n_critics: usize,
        output: HeadOutput,
        placement: TrunkPlacement,
    ) -> Self {
        let mut sizes = hidden.to_vec();
        sizes.push(1);
        let head_len = Mlp::new(trunk_dim + act_dim, &sizes, false, 0).num_params();
        let trunk_len = Trunk::new(in_dim, trunk_dim, 0).num_params();
        let (trunk_at, heads_at) = match placement {
            TrunkPlacement::First => (0, trunk_len),
            TrunkPlacement::Last => (n_critics * head_len, 0),
        };
        let heads = (0..n_critics)
            .map(|j| Mlp::new(trunk_dim + act_dim, &sizes, false, heads_at + j * head_len))
            .collect();
        Self {
            trunk: Trunk::new(in_dim, trunk_dim, trunk_at),
            heads,
            output,
            placement,
            act_dim,
            num_params: trunk_len + n_critics * head_len,
        }
    }

    /// Parameter count (trunk and heads).
    pub fn num_params(&self) -> usize {
        self.num_params
    }

    /// Number of heads.
    pub fn n_critics(&self) -> usize {
        self.heads.len()
    }

    /// Action features.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// The trunk's parameters.
    pub fn trunk_range(&self) -> Range<usize> {
        self.trunk.linear.offset..self.trunk.end()
    }

    /// The heads' parameters (contiguous).
    pub fn heads_range(&self) -> Range<usize> {
        match self.placement {
            TrunkPlacement::First => self.trunk.end()..self.num_params,
            TrunkPlacement::Last => 0..self.trunk.linear.offset,
        }
    }

    /// Initialises the trunk (Xavier-uniform, LayerNorm 1/0).
    pub fn init_trunk(&self, params: &mut [f32], rng: &mut Rng) {
        self.trunk.init(params, rng);
    }

    /// Initialises the heads (Xavier-uniform weights, zero biases).
    pub fn init_heads(&self, params: &mut [f32], rng: &mut Rng) {
        for h in &self.heads {
            h.init(params, rng);
        }
    }

    /// Multiply–adds of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.trunk.macs() + self.heads.iter().map(Mlp::macs).sum::<usize>()
    }

    /// Multiply–adds per sample of [`TwinCritic::action_gradient`].
    pub fn action_gradient_macs(&self) -> usize {
        self.heads
            .iter()
            .map(|h| {
                let first = &h.layers[0];
                h.macs() - first.in_dim * first.out_dim + self.act_dim * first.out_dim
            })
            .sum()
    }

    /// Multiply–adds per sample of [`TwinCritic::backward`] (weight gradients of every
    /// layer, input gradients of every head layer).
    pub fn backward_macs(&self) -> usize {
        self.trunk.macs() + 2 * self.heads.iter().map(Mlp::macs).sum::<usize>()
    }

    /// Head outputs `[n_critics, batch]` (head-major) of `Q_j(x, a)`.
    ///
    /// # Shapes
    /// `x: [batch, in]`, `a: [batch, act_dim]`.
    pub fn forward<'c>(
        &self,
        params: &[f32],
        x: &[f32],
        a: &[f32],
        batch: usize,
        cache: &'c mut CriticCache,
    ) -> &'c [f32] {
        let (t, k) = (self.trunk.dim(), self.act_dim);
        self.trunk.forward(params, x, batch, &mut cache.trunk);
        let concat = ensure(&mut cache.concat, batch * (t + k));
        for ((row, h), act) in concat
            .chunks_exact_mut(t + k)
            .zip(cache.trunk.out.chunks_exact(t))
            .zip(a.chunks_exact(k))
        {
            row[..t].copy_from_slice(h);
            row[t..].copy_from_slice(act);
        }
        let n = self.heads.len();
        if cache.heads.len() < n {
            cache.heads.resize_with(n, MlpCache::default);
        }
        let pre = ensure(&mut cache.pre, n * batch);
        for ((head, hc), p) in self
            .heads
            .iter()
            .zip(&mut cache.heads)
            .zip(pre.chunks_exact_mut(batch))
        {
            head.forward(params, concat, batch, hc);
            p.copy_from_slice(head.output(concat, batch, hc));
        }
        let values = ensure(&mut cache.values, n * batch);
        values.copy_from_slice(pre);
        if self.output == HeadOutput::HalfCosine {
            activation::half_cosine(values);
        }
        values
    }

    /// The values of the last forward pass, `[n_critics, batch]`.
    pub fn values<'c>(&self, batch: usize, cache: &'c CriticCache) -> &'c [f32] {
        &cache.values[..self.heads.len() * batch]
    }

    /// `min_j Q_j` per sample of the last forward pass.
    pub fn min_values<'c>(&self, batch: usize, cache: &'c mut CriticCache) -> &'c [f32] {
        let min = ensure(&mut cache.min, batch);
        min.fill(f32::INFINITY);
        for v in cache.values[..self.heads.len() * batch].chunks_exact(batch) {
            for (m, &x) in min.iter_mut().zip(v) {
                *m = m.min(x);
            }
        }
        min
    }

    /// Spreads `dmin` (the gradient w.r.t. `min_j Q_j`, per sample) onto the heads of the
    /// last forward pass: to the smallest head, split evenly among ties (as
    /// `torch.min(a, b)` does). Writes `dvalues: [n_critics, batch]`.
    pub fn min_backward(
        &self,
        dmin: &[f32],
        batch: usize,
        cache: &CriticCache,
        dvalues: &mut [f32],
    ) {
        let n = self.heads.len();
        let values = &cache.values[..n * batch];
        for b in 0..batch {
            let m = (0..n)
                .map(|j| values[j * batch + b])
                .fold(f32::INFINITY, f32::min);
            let ties = (0..n)
                .filter(|&j| values[j * batch + b] == m)
                .count()
                .max(1);
            for j in 0..n {
                dvalues[j * batch + b] = if values[j * batch + b] == m {
                    dmin[b] / ties as f32
                } else {
                    0.0
                };
            }
        }
    }

    /// `∂/∂(pre-activation)` of the heads from `dvalues` into `cache.dpre`.
    fn head_output_backward(&self, dvalues: &[f32], batch: usize, cache: &mut CriticCache) {
        let n = self.heads.len() * batch;
        let dpre = ensure(&mut cache.dpre, n);
        dpre.copy_from_slice(&dvalues[..n]);
        if self.output == HeadOutput::HalfCosine {
            activation::half_cosine_backward(&cache.pre[..n], dpre);
        }
    }

    /// Backward pass of the last forward on `x`: accumulates every parameter's gradient
    /// (heads and trunk) into `grads` given `dvalues = ∂L/∂Q_j`, `[n_critics, batch]`.
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dvalues: &[f32],
        batch: usize,
        cache: &mut CriticCache,
        grads: &mut [f32],
    ) {
        let (t, k) = (self.trunk.dim(), self.act_dim);
        self.head_output_backward(dvalues, batch, cache);
        let CriticCache {
            trunk,
            concat,
            heads,
            dpre,
            dconcat,
            dtrunk,
            ..
        } = cache;
        let concat = &concat[..batch * (t + k)];
        let dtrunk = ensure(dtrunk, batch * t);
        dtrunk.fill(0.0);
        let dconcat = ensure(dconcat, batch * (t + k));
        for ((head, hc), dp) in self.heads.iter().zip(heads).zip(dpre.chunks_exact(batch)) {
            head.backward(params, concat, dp, batch, hc, grads, Some(dconcat));
            for (dt, dc) in dtrunk.chunks_exact_mut(t).zip(dconcat.chunks_exact(t + k)) {
                for (a, b) in dt.iter_mut().zip(&dc[..t]) {
                    *a += b;
                }
            }
        }
        self.trunk.backward(params, x, dtrunk, batch, trunk, grads);
    }

    /// `∂L/∂a` (`[batch, act_dim]`, overwritten) of the last forward pass given
    /// `dvalues = ∂L/∂Q_j`; no parameter gradients are computed.
    pub fn action_gradient(
        &self,
        params: &[f32],
        dvalues: &[f32],
        batch: usize,
        cache: &mut CriticCache,
        da: &mut [f32],
    ) {
        let (t, k) = (self.trunk.dim(), self.act_dim);
        self.head_output_backward(dvalues, batch, cache);
        let CriticCache {
            heads, dpre, dact, ..
        } = cache;
        let da = &mut da[..batch * k];
        da.fill(0.0);
        let dact = ensure(dact, batch * k);
        for ((head, hc), dp) in self.heads.iter().zip(heads).zip(dpre.chunks_exact(batch)) {
            head.backward_input(params, dp, batch, hc, dact, t..t + k);
            for (a, b) in da.iter_mut().zip(dact.iter()) {
                *a += b;
            }
        }
    }

    /// The critic loss `weight · Σ_j mean_b (Q_j(x_b, a_b) − y_b)²` (one target for every
    /// head, `sac.py:736-757` and `:762-775`). With `grads`, also accumulates its gradient.
    #[allow(clippy::too_many_arguments)]
    pub fn mse_loss(
        &self,
        params: &[f32],
        x: &[f32],
        a: &[f32],
        y: &[f32],
        weight: f32,
        batch: usize,
        cache: &mut CriticCache,
        grads: Option<&mut [f32]>,
    ) -> f32 {
        self.forward(params, x, a, batch, cache);
        let n = self.heads.len() * batch;
        let mut dv = std::mem::take(&mut cache.dvalues);
        let dvalues = ensure(&mut dv, n);
        let mut loss = 0.0f64;
        let scale = 2.0 * weight / batch as f32;
        for (dvj, vj) in dvalues
            .chunks_exact_mut(batch)
            .zip(cache.values[..n].chunks_exact(batch))
        {
            let mut sum = 0.0f64;
            for ((d, &v), &t) in dvj.iter_mut().zip(vj).zip(y) {
                let e = v - t;
                sum += f64::from(e * e);
                *d = scale * e;
            }
            loss += sum / batch as f64;
        }
        if let Some(grads) = grads {
            self.backward(params, x, dvalues, batch, cache, grads);
        }
        cache.dvalues = dv;
        (f64::from(weight) * loss) as f32
    }
}
