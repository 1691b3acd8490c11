//! Building blocks of the SAC networks: the observation trunk and ReLU MLPs.
//!
//! Both are descriptors over a network's flat parameter vector (see [`crate::nn`]); their
//! activations live in caller-owned caches that only grow, so repeated calls at the same
//! batch size allocate nothing.

use crate::nn::gemm::{MatMut, MatRef, gemm};
use crate::nn::init::xavier_uniform;
use crate::nn::{LayerNorm, Linear, activation};
use crate::seed::Rng;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// `&mut v[..n]`, growing `v` (zero-filled) when it is shorter. Never shrinks, so a cache
/// sized for the largest batch serves every smaller one without reallocating.
pub(crate) fn ensure(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

/// Xavier-uniform weight and zero bias for `layer` (`weight_init` in `risc/agents/sac.py`).
pub fn init_linear(layer: &Linear, params: &mut [f32], rng: &mut Rng) {
    let (o, i) = (layer.out_dim, layer.in_dim);
    let (w, b) = params[layer.offset..layer.offset + layer.num_params()].split_at_mut(o * i);
    xavier_uniform(w, b, i, o, rng);
}

/// The SAC trunk `Linear(in, dim) → LayerNorm(dim) → Tanh` (`networks.py:9-18`), used
/// on `observation ⊕ goal` by the actor and (a separate instance) by the critics.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Trunk {
    /// The input projection.
    pub linear: Linear,
    /// Where the LayerNorm's gain starts (right after the linear layer).
    pub norm_offset: usize,
}

/// Activations of one [`Trunk`] forward pass, kept for its backward pass.
#[derive(Clone, Debug, Default)]
pub struct TrunkCache {
    z: Vec<f32>,
    xhat: Vec<f32>,
    rstd: Vec<f32>,
    /// The trunk output `[batch, dim]` (after the tanh).
    pub out: Vec<f32>,
    dz: Vec<f32>,
}

impl Trunk {
    /// A trunk from `in_dim` to `dim` features whose parameters start at `offset`.
    pub fn new(in_dim: usize, dim: usize, offset: usize) -> Self {
        let linear = Linear {
            in_dim,
            out_dim: dim,
            offset,
        };
        Self {
            norm_offset: offset + linear.num_params(),
            linear,
        }
    }

    /// Input features.
    pub fn in_dim(&self) -> usize {
        self.linear.in_dim
    }

    /// Output features.
    pub fn dim(&self) -> usize {
        self.linear.out_dim
    }

    /// Parameter count (linear, then LayerNorm gain and bias).
    pub fn num_params(&self) -> usize {
        self.linear.num_params() + 2 * self.dim()
    }

    /// One past the last parameter.
    pub fn end(&self) -> usize {
        self.linear.offset + self.num_params()
    }

    /// The LayerNorm descriptor (PyTorch's ε = 1e-5).
    pub fn norm(&self) -> LayerNorm {
        LayerNorm::new(self.dim(), self.norm_offset)
    }

    /// Xavier-uniform weight, zero bias, LayerNorm gain 1 and bias 0.
    pub fn init(&self, params: &mut [f32], rng: &mut Rng) {
        init_linear(&self.linear, params, rng);
        self.norm().init(params);
    }

    /// Multiply–adds of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.in_dim() * self.dim()
    }

    /// Forward pass; the output is `cache.out[..batch · dim]`.
    ///
    /// # Shapes
    /// `x: [batch, in]`.
    pub fn forward(&self, params: &[f32], x: &[f32], batch: usize, cache: &mut TrunkCache) {
        let n = batch * self.dim();
        let z = ensure(&mut cache.z, n);
        self.linear.forward(params, x, batch, z);
        let out = ensure(&mut cache.out, n);
        self.norm().forward(
            params,
            z,
            batch,
            out,
            ensure(&mut cache.xhat, n),
            ensure(&mut cache.rstd, batch),
        );
        activation::tanh(out);
    }

    /// Backward pass of the last [`Trunk::forward`]: accumulates the parameter gradients
    /// into `grads`. `dout` (`[batch, dim]`, the gradient w.r.t. the output) is used as
    /// scratch. No input gradient: the trunk reads observations only.
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dout: &mut [f32],
        batch: usize,
        cache: &mut TrunkCache,
        grads: &mut [f32],
    ) {
        let n = batch * self.dim();
        let dout = &mut dout[..n];
        activation::tanh_backward(&cache.out[..n], dout);
        let dz = ensure(&mut cache.dz, n);
        self.norm()
            .backward(params, &cache.xhat, &cache.rstd, dout, batch, grads, dz);
        self.linear.backward(params, x, dz, batch, grads, None);
    }
}

/// A stack of linear layers with ReLU after each hidden layer, and after the last one too
/// when `relu_last` (RLHive's `MLPNetwork` body, whose output layer is added separately).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mlp {
    /// The layers, input first; consecutive in the parameter vector.
    pub layers: Vec<Linear>,
    /// Whether the last layer is followed by a ReLU too.
    pub relu_last: bool,
    in_dim: usize,
}

/// Activations of one [`Mlp`] forward pass and the backward pass's scratch.
#[derive(Clone, Debug, Default)]
pub struct MlpCache {
    outs: Vec<Vec<f32>>,
    g0: Vec<f32>,
    g1: Vec<f32>,
}

impl Mlp {
    /// Layers of widths `sizes` on `in_dim` inputs, parameters from `offset` on.
    pub fn new(in_dim: usize, sizes: &[usize], relu_last: bool, offset: usize) -> Self {
        let mut layers = Vec::with_capacity(sizes.len());
        let (mut prev, mut off) = (in_dim, offset);
        for &out_dim in sizes {
            let l = Linear {
                in_dim: prev,
                out_dim,
                offset: off,
            };
            off += l.num_params();
            prev = out_dim;
            layers.push(l);
        }
        Self {
            layers,
            relu_last,
            in_dim,
        }
    }

    /// Input features.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }

    /// Output features (the input width when there are no layers).
    pub fn out_dim(&self) -> usize {
        self.layers.last().map_or(self.in_dim, |l| l.out_dim)
    }

    /// Parameter count.
    pub fn num_params(&self) -> usize {
        self.layers.iter().map(Linear::num_params).sum()
    }

    /// Multiply–adds of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.layers.iter().map(|l| l.in_dim * l.out_dim).sum()
    }

    /// Xavier-uniform weights and zero biases.
    pub fn init(&self, params: &mut [f32], rng: &mut Rng) {
        for l in &self.layers {
            init_linear(l, params, rng);
        }
    }

    /// Forward pass; read the result with [`Mlp::output`].
    ///
    /// # Shapes
    /// `x: [batch, in]`.
    pub fn forward(&self, params: &[f32], x: &[f32], batch: usize, cache: &mut MlpCache) {
        let n = self.layers.len();
        if cache.outs.len() < n {
            cache.outs.resize_with(n, Vec::new);
        }
        for (l, layer) in self.layers.iter().enumerate() {
            let (prev, rest) = cache.outs.split_at_mut(l);
            let input = if l == 0 { x } else { &prev[l - 1][..] };
            let y = ensure(&mut rest[0], batch * layer.out_dim);
            layer.forward(params, input, batch, y);
            if l + 1 < n || self.relu_last {
                activation::relu(y);
            }
        }
    }

    /// The output `[batch, out]` of the last forward pass on `x`.
    pub fn output<'a>(&self, x: &'a [f32], batch: usize, cache: &'a MlpCache) -> &'a [f32] {
        match self.layers.len() {
            0 => &x[..batch * self.in_dim],
            n => &cache.outs[n - 1][..batch * self.out_dim()],
        }
    }

    /// Seeds the backward pass: `dy` into scratch, masked by the last ReLU if any.
    fn seed<'c>(&self, dy: &[f32], batch: usize, cache: &'c mut MlpCache) -> &'c mut [f32] {
        let n = batch * self.out_dim();
        let g = ensure(&mut cache.g0, n);
        g.copy_from_slice(&dy[..n]);
        if self.relu_last
            && let Some(out) = cache.outs.get(self.layers.len().wrapping_sub(1))
        {
            activation::relu_backward(&out[..n], g);
        }
        g
    }

    /// Backward pass of the last forward on `x`: accumulates parameter gradients into
    /// `grads` and, if asked, overwrites `dx` (`[batch, in]`).
    ///
    /// # Shapes
    /// `dy: [batch, out]`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dy: &[f32],
        batch: usize,
        cache: &mut MlpCache,
        grads: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        if self.layers.is_empty() {
            if let Some(dx) = dx {
                dx[..batch * self.in_dim].copy_from_slice(&dy[..batch * self.in_dim]);
            }
            return;
        }
        self.seed(dy, batch, cache);
        let MlpCache { outs, g0, g1 } = cache;
        let (mut cur, mut nxt) = (g0, g1);
        for (l, layer) in self.layers.iter().enumerate().rev() {
            let dy_l = &cur[..batch * layer.out_dim];
            if l == 0 {
                layer.backward(params, x, dy_l, batch, grads, dx);
                return;
            }
            let input = &outs[l - 1][..batch * layer.in_dim];
            let d = ensure(nxt, batch * layer.in_dim);
            layer.backward(params, input, dy_l, batch, grads, Some(d));
            activation::relu_backward(input, d);
            std::mem::swap(&mut cur, &mut nxt);
        }
    }

    /// Input gradient only (no parameter gradients), restricted to the input columns
    /// `cols`: overwrites `dx: [batch, cols.len()]` with `(dy·J)[:, cols]`. Used for the
    /// actor loss, which needs `∂Q/∂a` but not the critic's parameter gradients.
    ///
    /// # Panics
    /// If the MLP has no layers or `cols` exceeds the input width.
    pub fn backward_input(
        &self,
        params: &[f32],
        dy: &[f32],
        batch: usize,
        cache: &mut MlpCache,
        dx: &mut [f32],
        cols: Range<usize>,
    ) {
        assert!(!self.layers.is_empty(), "backward_input needs a layer");
        assert!(
            cols.end <= self.in_dim,
            "backward_input: columns out of range"
        );
        self.seed(dy, batch, cache);
        let MlpCache { outs, g0, g1 } = cache;
        let (mut cur, mut nxt) = (g0, g1);
        for (l, layer) in self.layers.iter().enumerate().rev() {
            let (o, i) = (layer.out_dim, layer.in_dim);
            let dy_l = MatRef::row_major(&cur[..batch * o], batch, o);
            let w = layer.weight(params);
            if l == 0 {
                let k = cols.len();
                gemm(
                    1.0,
                    dy_l,
                    MatRef::strided(&w[cols.start..], o, k, i, 1),
                    0.0,
                    MatMut::row_major(&mut dx[..batch * k], batch, k),
                );
                return;
            }
            let d = ensure(nxt, batch * i);
            gemm(
                1.0,
                dy_l,
                MatRef::row_major(w, o, i),
                0.0,
                MatMut::row_major(d, batch, i),
            );
            activation::relu_backward(&outs[l - 1][..batch * i], d);
            std::mem::swap(&mut cur, &mut nxt);
        }
    }
}
