//! A training step as a list of operations over one flat per-seed state vector: what
//! [`CpuTape`](super::CpuTape) runs with the `nn` functions the agents train with, and what
//! [`GpuTape`](super::GpuTape) runs as WGSL (`shaders/train.wgsl`), for `K` seeds at once.
//!
//! A [`Tape`] names no networks: the agents lower their updates to it (the SAC update in
//! `agent::sac::tape`). Everything an update touches lives in the **state** (parameters,
//! gradients, optimiser moments, target networks, activations, losses) at offsets fixed when
//! the tape is built, so the GPU keeps it resident and the host writes only the
//! [`Tape::upload`] region each step (batch indices, noise, optimiser step sizes) and the new
//! replay row. Seeds are copies of the state `state_len` floats apart (and of the replay
//! `replay_len` apart): a dispatch runs one operation for every seed.

use super::ComputeError;
use super::program::Act;

/// A strided matrix in the state: element `(i, j)` at `off + i·rs + j·cs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mat {
    /// First element.
    pub off: usize,
    /// Floats between rows.
    pub rs: usize,
    /// Floats between columns.
    pub cs: usize,
}

impl Mat {
    /// A row-major matrix of `cols` columns at `off`.
    pub fn rows(off: usize, cols: usize) -> Self {
        Self {
            off,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose of a row-major matrix of `cols` columns at `off`.
    pub fn cols(off: usize, cols: usize) -> Self {
        Self {
            off,
            rs: 1,
            cs: cols,
        }
    }

    /// One past the last element of an `m × n` view.
    pub fn end(&self, m: usize, n: usize) -> usize {
        if m == 0 || n == 0 {
            self.off
        } else {
            self.off + (m - 1) * self.rs + (n - 1) * self.cs + 1
        }
    }
}

/// An element-wise function of [`TapeOp::Map`]: `dst = f(a, b)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MapFn {
    /// `a`.
    Copy,
    /// `a + b`.
    Add,
    /// `a·(1 − b²)` (the tanh backward, `b` the tanh output).
    TanhBackward,
    /// `a` where `b > 0`, else 0 (the ReLU backward, `b` the ReLU output).
    ReluBackward,
    /// `(1 − cos a)/2` (the SAC success head).
    HalfCosine,
    /// `a·sin(b)/2` (its backward, `b` the head's input).
    HalfCosineBackward,
    /// `clamp(a, lo, hi)`.
    Clamp(f32, f32),
    /// `a` where `lo ≤ b ≤ hi`, else 0 (`torch.clamp`'s backward, `b` its input).
    ClampBackward(f32, f32),
    /// The constant `c` (a and b unread).
    Fill(f32),
}

impl MapFn {
    /// The code `train.wgsl`'s `map` switches on.
    pub fn code(self) -> u32 {
        match self {
            MapFn::Copy => 0,
            MapFn::Add => 1,
            MapFn::TanhBackward => 2,
            MapFn::ReluBackward => 3,
            MapFn::HalfCosine => 4,
            MapFn::HalfCosineBackward => 5,
            MapFn::Clamp(..) => 6,
            MapFn::ClampBackward(..) => 7,
            MapFn::Fill(_) => 8,
        }
    }

    /// The constants it takes (`lo, hi` or `c, 0`).
    pub fn constants(self) -> (f32, f32) {
        match self {
            MapFn::Clamp(lo, hi) | MapFn::ClampBackward(lo, hi) => (lo, hi),
            MapFn::Fill(c) => (c, 0.0),
            _ => (0.0, 0.0),
        }
    }

    /// Whether it reads `b`.
    pub fn reads_b(self) -> bool {
        matches!(
            self,
            MapFn::Add
                | MapFn::TanhBackward
                | MapFn::ReluBackward
                | MapFn::HalfCosineBackward
                | MapFn::ClampBackward(..)
        )
    }
}

/// Where a replay row keeps each field (a row is `obs | goal | action | reward | next_obs |
/// terminated | truncated`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReplayRow {
    /// Observation floats.
    pub obs: usize,
    /// Goal floats.
    pub goal: usize,
    /// Action floats.
    pub action: usize,
}

impl ReplayRow {
    /// Floats per row.
    pub fn width(&self) -> usize {
        2 * self.obs + self.goal + self.action + 3
    }

    /// `obs | goal | action | reward | next_obs | terminated | truncated` as one row.
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &self,
        obs: &[f32],
        goal: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
        truncated: bool,
    ) -> Vec<f32> {
        let mut row = Vec::with_capacity(self.width());
        row.extend_from_slice(&obs[..self.obs]);
        row.extend_from_slice(&goal[..self.goal]);
        row.extend_from_slice(&action[..self.action]);
        row.push(reward);
        row.extend_from_slice(&next_obs[..self.obs]);
        row.push(f32::from(u8::from(terminated)));
        row.push(f32::from(u8::from(truncated)));
        row
    }
}

/// One operation. Offsets are into one seed's state; `rows` is the batch.
#[derive(Clone, Debug, PartialEq)]
pub enum TapeOp {
    /// `C ← act(A·B + bias)` (`bias` of `n` floats added per row), or `C += A·B` when
    /// `accumulate` (then no bias and no activation). `A: m × k`, `B: k × n`, `C` row-major
    /// `m × n` at `c`. The CPU lowering is `nn::gemm::gemm` (what `nn::Linear` calls).
    Gemm {
        /// Rows of `A` and `C`.
        m: usize,
        /// Columns of `B` and `C`.
        n: usize,
        /// The inner dimension.
        k: usize,
        /// `A`.
        a: Mat,
        /// `B`.
        b: Mat,
        /// `C`'s first float.
        c: usize,
        /// A bias row, if any.
        bias: Option<usize>,
        /// Activation after the bias.
        act: Act,
        /// `C += A·B` instead.
        accumulate: bool,
    },
    /// `dst[j] += Σ_i src(i, j)` over `rows`, in row order (a bias gradient).
    ColSum {
        /// The matrix.
        src: Mat,
        /// Rows summed.
        rows: usize,
        /// Columns.
        cols: usize,
        /// The `cols` accumulators.
        dst: usize,
    },
    /// `y = act(LayerNorm(x))` for `rows` contiguous rows of `dim`, keeping `x̂` and
    /// `1/σ` for the backward pass; gain then bias at `gamma`.
    LayerNorm {
        /// Rows.
        rows: usize,
        /// Features.
        dim: usize,
        /// Input.
        x: usize,
        /// Gain, then bias.
        gamma: usize,
        /// Output.
        y: usize,
        /// `x̂`.
        xhat: usize,
        /// `1/σ` per row.
        rstd: usize,
        /// Variance ε.
        eps: f32,
        /// Activation after the affine map.
        act: Act,
    },
    /// The LayerNorm backward: `dγ += Σ dy·x̂`, `dβ += Σ dy` (in row order) and `dx`.
    LayerNormBackward {
        /// Rows.
        rows: usize,
        /// Features.
        dim: usize,
        /// `x̂` of the forward pass.
        xhat: usize,
        /// `1/σ` of the forward pass.
        rstd: usize,
        /// Gradient w.r.t. the output (before the activation).
        dy: usize,
        /// Gain (bias after it).
        gamma: usize,
        /// `dγ` then `dβ`.
        dgamma: usize,
        /// Gradient w.r.t. the input.
        dx: usize,
    },
    /// `dst(i, j) = f(a(i, j), b(i, j))` for `rows × cols`.
    Map {
        /// The function.
        f: MapFn,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// First operand.
        a: Mat,
        /// Second operand (unread unless [`MapFn::reads_b`]).
        b: Mat,
        /// Destination.
        dst: Mat,
    },
    /// The reparameterised tanh-squashed Gaussian sample (`nn::squashed::squashed_sample`)
    /// of `rows × k` means and log-stds with noise `eps` into `action` and `log_prob`.
    Sample {
        /// Rows.
        rows: usize,
        /// Action width.
        k: usize,
        /// `μ`.
        mean: usize,
        /// Clamped `log σ`.
        log_std: usize,
        /// `ε`.
        eps: usize,
        /// `tanh(μ + σε)`.
        action: usize,
        /// `log π` per row.
        log_prob: usize,
    },
    /// Its backward (`nn::squashed::squashed_sample_backward`), with `∂L/∂log π` the same
    /// `state[dlog_prob]·scale` for every row (the actor loss's `α/B`).
    SampleBackward {
        /// Rows.
        rows: usize,
        /// Action width.
        k: usize,
        /// Clamped `log σ`.
        log_std: usize,
        /// `ε`.
        eps: usize,
        /// The sample.
        action: usize,
        /// `∂L/∂a`.
        daction: usize,
        /// The scalar `∂L/∂log π` is a multiple of.
        dlog_prob: usize,
        /// Its factor.
        scale: f32,
        /// `∂L/∂μ`.
        dmean: usize,
        /// `∂L/∂log σ`.
        dlog_std: usize,
    },
    /// `dst[i] = min_j values[j·rows + i]` over `heads` head-major rows.
    MinHeads {
        /// Rows.
        rows: usize,
        /// Heads.
        heads: usize,
        /// `[heads, rows]`.
        values: usize,
        /// `[rows]`.
        dst: usize,
    },
    /// `∂/∂values` of a loss with `∂L/∂min = dmin` for every row: to the smallest head,
    /// split evenly among ties (`TwinCritic::min_backward`).
    MinBackward {
        /// Rows.
        rows: usize,
        /// Heads.
        heads: usize,
        /// `[heads, rows]`.
        values: usize,
        /// The gradient w.r.t. each row's minimum.
        dmin: f32,
        /// `[heads, rows]`.
        dvalues: usize,
    },
    /// The soft Q target `scale·r + (1 − d)·γ·(min − α·log π)`.
    QTarget {
        /// Rows.
        rows: usize,
        /// `min_j Q̄_j(s′, a′)`.
        min: usize,
        /// `log π(a′|s′)`.
        log_prob: usize,
        /// Rewards.
        reward: usize,
        /// `d`, 1 or 0.
        done: usize,
        /// The scalar α.
        alpha: usize,
        /// Reward scale.
        scale: f32,
        /// Discount γ.
        gamma: f32,
        /// The targets.
        dst: usize,
    },
    /// The success target `term + (1 − term)·γ·min`.
    SuccessTarget {
        /// Rows.
        rows: usize,
        /// `min_j S̄_j(s′, a′)`.
        min: usize,
        /// `terminated`, 1 or 0.
        term: usize,
        /// Discount γ.
        gamma: f32,
        /// The targets.
        dst: usize,
    },
    /// `loss = w·Σ_j mean_i (v_ji − y_i)²` and `dvalues = 2w/rows·(v − y)`
    /// (`TwinCritic::mse_loss`).
    Mse {
        /// Rows.
        rows: usize,
        /// Heads.
        heads: usize,
        /// `[heads, rows]`.
        values: usize,
        /// Targets `[rows]`.
        target: usize,
        /// The weight `w`.
        weight: f32,
        /// `[heads, rows]`.
        dvalues: usize,
        /// The scalar loss.
        loss: usize,
    },
    /// The actor loss `mean_i(α·log π_i − min_i)`.
    PolicyLoss {
        /// Rows.
        rows: usize,
        /// `log π`.
        log_prob: usize,
        /// `min_j Q_j`.
        min: usize,
        /// The scalar α.
        alpha: usize,
        /// The scalar loss.
        loss: usize,
    },
    /// The temperature step: `g = −mean(log π + H̄)`, one Adam step of `log α` (its step
    /// size and `√(1 − β₂ᵗ)` read from `hyper`), `α = exp(log α)`; `mean log π` stored.
    AlphaStep {
        /// Rows.
        rows: usize,
        /// `log π` of the fresh sample.
        log_prob: usize,
        /// `H̄`.
        target_entropy: f32,
        /// `log α`, then its Adam `m`, then `v`.
        log_alpha: usize,
        /// α.
        alpha: usize,
        /// The Adam step size and `√(1 − β₂ᵗ)`.
        hyper: usize,
        /// `β₁`, `β₂`, `ε`.
        betas: [f32; 3],
        /// Where `mean log π` goes.
        mean_log_prob: usize,
    },
    /// One Adam step (`nn::Adam::step`) of `n` parameters with the step size and
    /// `√(1 − β₂ᵗ)` at `hyper`.
    Adam {
        /// Parameters.
        n: usize,
        /// First parameter.
        params: usize,
        /// First gradient.
        grads: usize,
        /// First-moment vector.
        m: usize,
        /// Second-moment vector.
        v: usize,
        /// Step size, `√(1 − β₂ᵗ)`.
        hyper: usize,
        /// `β₁`, `β₂`, `ε`.
        betas: [f32; 3],
    },
    /// `target ← τ·online + (1 − τ)·target` (`nn::init::polyak_update`).
    Polyak {
        /// Floats.
        n: usize,
        /// Target network.
        target: usize,
        /// Online network.
        online: usize,
        /// τ.
        tau: f32,
    },
    /// Gathers `rows` replay rows, their indices the `u32` bits at `indices`, into
    /// `x = obs ⊕ goal`, `next_x = next_obs ⊕ goal`, actions, rewards, `terminated` and
    /// `done = terminated ∨ (trunc_as_terminal ∧ truncated)`.
    Gather {
        /// Rows.
        rows: usize,
        /// The replay layout.
        row: ReplayRow,
        /// Row indices (as `f32` bits).
        indices: usize,
        /// Whether truncations are terminal in `done`.
        trunc_as_terminal: bool,
        /// `[rows, obs + goal]`.
        x: usize,
        /// `[rows, obs + goal]`.
        next_x: usize,
        /// `[rows, action]`.
        action: usize,
        /// `[rows]`.
        reward: usize,
        /// `[rows]`.
        term: usize,
        /// `[rows]`.
        done: usize,
    },
}

/// A training step: its operations, the per-seed state they address and the region the host
/// writes before each step. Build one with [`TapeBuilder`].
#[derive(Clone, Debug, PartialEq)]
pub struct Tape {
    /// A short name for logs and benchmarks.
    pub name: String,
    /// Floats of one seed's state.
    pub state_len: usize,
    /// The replay layout.
    pub row: ReplayRow,
    /// Replay rows per seed.
    pub replay_rows: usize,
    /// The operations, in order.
    pub ops: Vec<TapeOp>,
    /// The region the host writes before each step (`start..end` of the state).
    pub upload: std::ops::Range<usize>,
    /// A float, in the upload region, that must be nonzero for a seed to run a step (the
    /// tape's last operation zeroes it): the seeds of one runner then step only when their
    /// host wrote an upload. `None`: every seed runs every step.
    pub active: Option<usize>,
    /// Named regions (for tests and for reading results back): name, offset, length.
    pub regions: Vec<(String, usize, usize)>,
}

impl Tape {
    /// Floats of one seed's replay.
    pub fn replay_len(&self) -> usize {
        self.replay_rows * self.row.width()
    }

    /// The offset and length of the region called `name`.
    pub fn region(&self, name: &str) -> Option<(usize, usize)> {
        self.regions
            .iter()
            .find(|(n, ..)| n == name)
            .map(|&(_, off, len)| (off, len))
    }

    /// Multiply–adds of one step (its GEMMs).
    pub fn macs(&self) -> u64 {
        self.ops
            .iter()
            .map(|op| match op {
                TapeOp::Gemm { m, n, k, .. } => (m * n * k) as u64,
                _ => 0,
            })
            .sum()
    }

    /// Checks that every operation stays inside the state.
    ///
    /// # Errors
    /// [`ComputeError::Program`] naming the first operation that reaches past the state.
    pub fn validate(&self) -> Result<(), ComputeError> {
        for (i, op) in self.ops.iter().enumerate() {
            let end = op_extent(op);
            if end > self.state_len {
                return Err(ComputeError::Program {
                    name: self.name.clone(),
                    reason: format!(
                        "op {i} ({op:?}) reaches float {end} of a {}-float state",
                        self.state_len
                    ),
                });
            }
            if let TapeOp::Gemm {
                accumulate: true,
                bias,
                act,
                ..
            } = op
                && (bias.is_some() || *act != Act::None)
            {
                return Err(ComputeError::Program {
                    name: self.name.clone(),
                    reason: format!("op {i}: an accumulating GEMM takes no bias or activation"),
                });
            }
        }
        Ok(())
    }
}

/// One past the last state float `op` touches.
fn op_extent(op: &TapeOp) -> usize {
    match *op {
        TapeOp::Gemm {
            m,
            n,
            k,
            a,
            b,
            c,
            bias,
            ..
        } => a
            .end(m, k)
            .max(b.end(k, n))
            .max(c + m * n)
            .max(bias.map_or(0, |o| o + n)),
        TapeOp::ColSum {
            src,
            rows,
            cols,
            dst,
        } => src.end(rows, cols).max(dst + cols),
        TapeOp::LayerNorm {
            rows,
            dim,
            x,
            gamma,
            y,
            xhat,
            rstd,
            ..
        } => [x, y, xhat]
            .map(|o| o + rows * dim)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(gamma + 2 * dim)
            .max(rstd + rows),
        TapeOp::LayerNormBackward {
            rows,
            dim,
            xhat,
            rstd,
            dy,
            gamma,
            dgamma,
            dx,
        } => [xhat, dy, dx]
            .map(|o| o + rows * dim)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(gamma + 2 * dim)
            .max(dgamma + 2 * dim)
            .max(rstd + rows),
        TapeOp::Map {
            rows,
            cols,
            a,
            b,
            dst,
            ..
        } => a
            .end(rows, cols)
            .max(b.end(rows, cols))
            .max(dst.end(rows, cols)),
        TapeOp::Sample {
            rows,
            k,
            mean,
            log_std,
            eps,
            action,
            log_prob,
        } => [mean, log_std, eps, action]
            .map(|o| o + rows * k)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(log_prob + rows),
        TapeOp::SampleBackward {
            rows,
            k,
            log_std,
            eps,
            action,
            daction,
            dlog_prob,
            dmean,
            dlog_std,
            ..
        } => [log_std, eps, action, daction, dmean, dlog_std]
            .map(|o| o + rows * k)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(dlog_prob + 1),
        TapeOp::MinHeads {
            rows,
            heads,
            values,
            dst,
        } => (values + rows * heads).max(dst + rows),
        TapeOp::MinBackward {
            rows,
            heads,
            values,
            dvalues,
            ..
        } => (values + rows * heads).max(dvalues + rows * heads),
        TapeOp::QTarget {
            rows,
            min,
            log_prob,
            reward,
            done,
            alpha,
            dst,
            ..
        } => [min, log_prob, reward, done, dst]
            .map(|o| o + rows)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(alpha + 1),
        TapeOp::SuccessTarget {
            rows,
            min,
            term,
            dst,
            ..
        } => [min, term, dst]
            .map(|o| o + rows)
            .into_iter()
            .max()
            .unwrap_or(0),
        TapeOp::Mse {
            rows,
            heads,
            values,
            target,
            dvalues,
            loss,
            ..
        } => (values + rows * heads)
            .max(dvalues + rows * heads)
            .max(target + rows)
            .max(loss + 1),
        TapeOp::PolicyLoss {
            rows,
            log_prob,
            min,
            alpha,
            loss,
        } => (log_prob + rows)
            .max(min + rows)
            .max(alpha + 1)
            .max(loss + 1),
        TapeOp::AlphaStep {
            rows,
            log_prob,
            log_alpha,
            alpha,
            hyper,
            mean_log_prob,
            ..
        } => (log_prob + rows)
            .max(log_alpha + 3)
            .max(alpha + 1)
            .max(hyper + 2)
            .max(mean_log_prob + 1),
        TapeOp::Adam {
            n,
            params,
            grads,
            m,
            v,
            hyper,
            ..
        } => [params, grads, m, v]
            .map(|o| o + n)
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(hyper + 2),
        TapeOp::Polyak {
            n, target, online, ..
        } => (target + n).max(online + n),
        TapeOp::Gather {
            rows,
            row,
            indices,
            x,
            next_x,
            action,
            reward,
            term,
            done,
            ..
        } => {
            let w = row.obs + row.goal;
            [x + rows * w, next_x + rows * w, action + rows * row.action]
                .into_iter()
                .chain([reward, term, done, indices].map(|o| o + rows))
                .max()
                .unwrap_or(0)
        }
    }
}

/// Builds a [`Tape`]: allocate regions, mark the upload region, push operations.
#[derive(Debug)]
pub struct TapeBuilder {
    tape: Tape,
    /// The next free float (allocations after a [`TapeBuilder::release`] reuse floats).
    top: usize,
}

impl TapeBuilder {
    /// An empty tape over a replay of `replay_rows` rows laid out as `row`.
    pub fn new(name: impl Into<String>, row: ReplayRow, replay_rows: usize) -> Self {
        Self {
            tape: Tape {
                name: name.into(),
                state_len: 0,
                row,
                replay_rows,
                ops: Vec::new(),
                upload: 0..0,
                active: None,
                regions: Vec::new(),
            },
            top: 0,
        }
    }

    /// A new named region of `len` floats; returns its offset.
    pub fn alloc(&mut self, name: impl Into<String>, len: usize) -> usize {
        let off = self.top;
        self.top += len;
        self.tape.state_len = self.tape.state_len.max(self.top);
        self.tape.regions.push((name.into(), off, len));
        off
    }

    /// Where the next allocation goes: pass it to [`TapeBuilder::release`] to reuse the
    /// floats allocated after it.
    pub fn mark(&self) -> usize {
        self.top
    }

    /// Frees every region allocated since `mark`: later allocations overlap them, so the
    /// operations pushed from now on must not read what they held (operations run in order,
    /// and each scratch region is written before it is read).
    pub fn release(&mut self, mark: usize) {
        self.top = mark.min(self.top);
    }

    /// Allocates the upload region: `parts` (name, length) in order, contiguous; returns
    /// their offsets. Call once.
    pub fn upload(&mut self, parts: &[(&str, usize)]) -> Vec<usize> {
        let start = self.top;
        let offs = parts.iter().map(|&(n, len)| self.alloc(n, len)).collect();
        self.tape.upload = start..self.top;
        offs
    }

    /// Appends an operation.
    pub fn push(&mut self, op: TapeOp) {
        self.tape.ops.push(op);
    }

    /// Makes the float at `flag` (one of the upload region's) the tape's active flag; the
    /// operation that zeroes it is appended by [`TapeBuilder::finish`].
    pub fn active_flag(&mut self, flag: usize) {
        self.tape.active = Some(flag);
    }

    /// The finished tape.
    ///
    /// # Errors
    /// [`ComputeError::Program`] if an operation leaves the state (see [`Tape::validate`]).
    pub fn finish(mut self) -> Result<Tape, ComputeError> {
        if let Some(flag) = self.tape.active {
            if !self.tape.upload.contains(&flag) {
                return Err(ComputeError::Program {
                    name: self.tape.name,
                    reason: format!("the active flag {flag} is not in the upload region"),
                });
            }
            let one = Mat::rows(flag, 1);
            self.push(TapeOp::Map {
                f: MapFn::Fill(0.0),
                rows: 1,
                cols: 1,
                a: one,
                b: one,
                dst: one,
            });
        }
        self.tape.validate()?;
        Ok(self.tape)
    }
}
