//! The SAC update of [`SacAgent`] lowered to a [`Tape`]: the same five steps in the same
//! order (Q-critic, success critic, actor, α, Polyak; see [`SacAgent`]), every network's
//! forward and backward pass written out as GEMMs and element-wise operations over one
//! state vector that holds the parameters, gradients, Adam moments, targets and
//! activations. The host draws what the CPU update draws — the batch indices from
//! `replay/<id>`, the four noise blocks from `update/<id>` — and writes them, with the
//! optimisers' step sizes, into the tape's upload region, so a tape run follows the CPU run:
//! bit for bit on [`crate::compute::CpuTape`], within float tolerance on
//! [`crate::compute::GpuTape`] (`tests/tape_parity.rs`).

use super::agent::{SacAgent, SacUpdateStats};
use super::critic::{HeadOutput, TwinCritic};
use super::gaussian::{GaussianActor, LOG_STD_MAX, LOG_STD_MIN};
use super::mlp::{Mlp, Trunk};
use crate::compute::program::Act;
use crate::compute::tape::{MapFn, Mat, ReplayRow, TapeBuilder, TapeOp};
use crate::compute::{ComputeError, SharedTape, Tape, TapeRead, TapeRunner};
use crate::error::{Error, Result};
use crate::nn::{Adam, Linear};
use crate::seed::fill_standard_normal;
use rand::Rng as _;
use std::sync::Arc;

/// The device an agent trains on: its tape, its slot of a [`SharedTape`] (the other
/// slots: the same agent of other runs, training side by side), the gradient steps taken
/// since the agent's optimisers were last brought up to date ([`SacAgent::sync_device`]),
/// and whether a submitted step has not been read back yet. A clone of the agent trains on
/// the CPU.
#[derive(Default)]
pub(super) struct DeviceSlot(pub(super) Option<Box<Device>>);

/// See [`DeviceSlot`].
pub(super) struct Device {
    tape: SacTape,
    shared: Arc<SharedTape>,
    slot: usize,
    steps: u64,
    stale: bool,
    /// A read of the hot region started by [`SacAgent::poll_device`], not yet delivered.
    read: Option<TapeRead>,
}

impl Clone for DeviceSlot {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for DeviceSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(d) => write!(f, "DeviceSlot({}, slot {})", d.shared.name(), d.slot),
            None => write!(f, "DeviceSlot(cpu)"),
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        self.shared.retire(self.slot);
    }
}

impl SacAgent {
    /// Trains on slot `slot` of `shared` (built for this agent's [`SacTape`], e.g. a
    /// [`crate::compute::GpuTape`] of `K` seeds shared by `K` runs) from now on: uploads the
    /// networks, optimisers and replay into the slot. Every later [`SacAgent::update`]
    /// submits its step there and returns at once; the step runs with the other slots' and
    /// is read back (actor, critics, α, losses) when the agent next needs its networks.
    /// Targets and optimiser moments stay on the device until [`SacAgent::sync_device`].
    ///
    /// Losses are read back with the networks, so the stats an update returns are the
    /// previous step's, and a step whose loss is not finite is reported by the next update.
    ///
    /// # Errors
    /// [`Error::Config`] for an agent the tape does not cover or a runner of another tape;
    /// [`Error::Compute`] from the device.
    pub fn train_on(&mut self, shared: Arc<SharedTape>, slot: usize) -> Result<()> {
        let tape = SacTape::new(self, shared.tape().replay_rows)?;
        if shared.tape() != &tape.tape || slot >= shared.slots() {
            return Err(Error::config(
                "device",
                shared.name(),
                "a runner of this agent's own tape, with the slot asked for",
            ));
        }
        tape.load_shared(self, &shared, slot)?;
        self.device = DeviceSlot(Some(Box::new(Device {
            tape,
            shared,
            slot,
            steps: 0,
            stale: false,
            read: None,
        })));
        Ok(())
    }

    /// Trains on `runner` alone (one seed): [`SacAgent::train_on`] with a shared tape of
    /// one slot.
    ///
    /// # Errors
    /// As [`SacAgent::train_on`].
    pub fn train_alone_on(&mut self, runner: Box<dyn TapeRunner + Send>) -> Result<()> {
        let shared = SharedTape::new(runner, std::time::Duration::ZERO)?;
        self.train_on(Arc::new(shared), 0)
    }

    /// What the agent trains on, when not the CPU.
    pub fn device_name(&self) -> Option<String> {
        self.device.0.as_ref().map(|d| d.shared.name().to_string())
    }

    /// Reads the last submitted step's networks, α and losses back, if not yet (what
    /// acting and evaluating read), waiting for the device. A device error is logged; the
    /// next update reports it.
    pub fn refresh(&mut self) {
        let Some(mut d) = self.device.0.take() else {
            return;
        };
        if d.stale {
            // A read begun by `poll_device` holds the same floats; a blocking one is simpler
            // than waiting for it.
            d.read = None;
            let (offset, len) = d.tape.layout.hot();
            let hot = d.shared.read_state(d.slot, offset, len);
            self.take_hot(&mut d, hot.map_err(Error::from));
        }
        self.device = DeviceSlot(Some(d));
    }

    /// Whether the agent's networks are those of its last submitted step, without waiting:
    /// on the first call after a step it begins reading them back, and later calls finish
    /// the read once the device has delivered it ([`SacAgent::refresh`] without blocking, for
    /// a browser, whose GPU answers between turns of its event loop). Always true on the CPU.
    pub fn poll_device(&mut self) -> bool {
        let Some(mut d) = self.device.0.take() else {
            return true;
        };
        // A read begun by this call is finished by a later one, even where the device has
        // already answered (lavapipe often has): the browser's order, whatever the device.
        if d.stale && d.read.is_none() {
            let (offset, len) = d.tape.layout.hot();
            match d.shared.begin_read(d.slot, offset, len) {
                Ok(read) => d.read = Some(read),
                Err(e) => self.take_hot(&mut d, Err(e.into())),
            }
        } else if let Some(read) = d.read.as_mut()
            && let Some(hot) = d.shared.poll_read(read)
        {
            d.read = None;
            self.take_hot(&mut d, hot.map_err(Error::from));
        }
        let fresh = !d.stale;
        self.device = DeviceSlot(Some(d));
        fresh
    }

    /// Takes a read of the hot region into the agent (a failed one is logged and reported
    /// by the next update): the agent is fresh again.
    fn take_hot(&mut self, d: &mut Device, hot: Result<Vec<f32>>) {
        d.stale = false;
        match hot {
            Ok(hot) => self.apply_hot(&d.tape.layout, &hot),
            Err(e) => {
                tracing::error!("GPU training step failed: {e}");
                self.last_update.device_failed = true;
            }
        }
    }

    /// The actor, the critic vector, α and the losses from the hot region's floats.
    fn apply_hot(&mut self, l: &SacLayout, hot: &[f32]) {
        let [a_len, _, _, c_len] = l.lens;
        let (actor, rest) = hot.split_at(a_len);
        let (critic, rest) = rest.split_at(c_len);
        self.actor_params.copy_from_slice(actor);
        self.critic_params.copy_from_slice(critic);
        self.alpha = rest[0];
        self.last_update = SacUpdateStats {
            learned: true,
            critic_loss: rest[1],
            success_loss: rest[2],
            actor_loss: rest[3],
            alpha: rest[0],
            mean_log_prob: rest[4],
            device_failed: false,
        };
    }

    /// Reads the device's targets, optimiser moments and step counts back into the agent,
    /// so that it is whole (a checkpoint, a snapshot, a clone); nothing to do on the CPU.
    ///
    /// # Errors
    /// [`Error::Compute`] from the device.
    pub fn sync_device(&mut self) -> Result<()> {
        self.refresh();
        let Some(mut d) = self.device.0.take() else {
            return Ok(());
        };
        let r = d.tape.store_shared(&d.shared, d.slot, self, d.steps);
        if r.is_ok() {
            d.steps = 0;
        }
        self.device = DeviceSlot(Some(d));
        r
    }

    /// Writes a transition stored without an update call to the device's replay too.
    pub(super) fn device_store(&mut self, tr: &super::SacTransition) {
        if let Some(d) = self.device.0.as_ref() {
            let at = next_row(self);
            if let Err(e) = d.shared.write_replay(d.slot, at, &d.tape.encode(tr)) {
                tracing::error!("GPU replay write failed: {e}");
                self.last_update.device_failed = true;
            }
        }
    }

    /// [`SacAgent::update`] on the device: the transition into both replays and, once
    /// learning, the step submitted. Returns the last read-back step's stats (flagged failed
    /// after a device error).
    pub(super) fn update_on_device(&mut self, tr: super::SacTransition) -> SacUpdateStats {
        self.refresh();
        let Some(mut d) = self.device.0.take() else {
            return SacUpdateStats::default();
        };
        let r = self.device_submit(&mut d, tr);
        self.device = DeviceSlot(Some(d));
        match r {
            Ok(false) => SacUpdateStats {
                device_failed: self.last_update.device_failed,
                ..SacUpdateStats::default()
            },
            Ok(true) => SacUpdateStats {
                learned: true,
                ..self.last_update
            },
            Err(e) => {
                tracing::error!("GPU training step failed: {e}");
                SacUpdateStats {
                    learned: true,
                    device_failed: true,
                    ..SacUpdateStats::default()
                }
            }
        }
    }

    fn device_submit(&mut self, d: &mut Device, tr: super::SacTransition) -> Result<bool> {
        let (shared, slot) = (&d.shared, d.slot);
        let write = |row: usize, data: &[f32]| shared.write_replay(slot, row, data);
        let Some(upload) = d.tape.next_upload(self, tr, &mut d.steps, write)? else {
            return Ok(false);
        };
        d.shared.submit(d.slot, &upload)?;
        d.stale = true;
        Ok(true)
    }
}

/// Where the tape keeps what the host reads and writes (offsets into one seed's state).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SacLayout {
    /// Actor parameters, then its Adam `m` and `v` (each `actor_len`).
    pub actor: [usize; 3],
    /// The critic vector `[Q heads | trunk | success heads]`.
    pub critic: usize,
    /// The Q-critic's Adam `m` and `v` (each `q_len`).
    pub q_moments: [usize; 2],
    /// The success critic's Adam `m` and `v` (each `s_len`), if it has one.
    pub s_moments: Option<[usize; 2]>,
    /// The Q target.
    pub q_target: usize,
    /// The success target (`s_len`; 0 floats without one).
    pub s_target: usize,
    /// `log α`, its Adam `m`, `v`.
    pub log_alpha: usize,
    /// α.
    pub alpha: usize,
    /// Critic, success, actor losses, then `mean log π`.
    pub stats: usize,
    /// Batch indices (as `u32` bits).
    pub indices: usize,
    /// The four noise blocks `[batch, action]`.
    pub eps: [usize; 4],
    /// Step size and `√(1 − β₂ᵗ)` of the critic, success, actor and α optimisers.
    pub hyper: usize,
    /// Lengths: actor, Q-critic, success critic (0 without), whole critic vector.
    pub lens: [usize; 4],
}

impl SacLayout {
    /// Where the actor, the critic vector, α and the losses lie, one after the other (what
    /// acting and the switcher read back after each step): offset and length.
    pub fn hot(&self) -> (usize, usize) {
        let [a_len, _, _, c_len] = self.lens;
        (self.actor[0], a_len + c_len + 5)
    }
}

/// A [`SacAgent`]'s update as a [`Tape`], and where its state lives.
#[derive(Clone, Debug)]
pub struct SacTape {
    /// The tape.
    pub tape: Tape,
    /// Its layout.
    pub layout: SacLayout,
    /// The replay layout.
    pub row: ReplayRow,
}

/// The regions of one trunk pass.
#[derive(Clone, Copy, Debug)]
struct TrunkBufs {
    xhat: usize,
    rstd: usize,
    out: usize,
}

/// The regions of one critic forward pass.
#[derive(Clone, Debug)]
struct CriticBufs {
    trunk: TrunkBufs,
    concat: usize,
    heads: Vec<Vec<usize>>,
    pre: usize,
    values: usize,
    min: usize,
}

/// The regions of one actor forward pass and sample.
#[derive(Clone, Debug)]
struct ActorBufs {
    trunk: TrunkBufs,
    outs: Vec<usize>,
    raw: usize,
    mean: usize,
    log_std: usize,
    eps: usize,
    action: usize,
    log_prob: usize,
}

/// Writes operations for a batch of `rows`.
struct Lower {
    b: TapeBuilder,
    rows: usize,
}

impl Lower {
    fn alloc(&mut self, name: &str, len: usize) -> usize {
        self.b.alloc(name, len)
    }

    fn push(&mut self, op: TapeOp) {
        self.b.push(op);
    }

    fn map(&mut self, f: MapFn, rows: usize, cols: usize, a: Mat, b: Mat, dst: Mat) {
        self.push(TapeOp::Map {
            f,
            rows,
            cols,
            a,
            b,
            dst,
        });
    }

    /// `n` contiguous floats through `f` (element-wise on one row).
    fn map_flat(&mut self, f: MapFn, n: usize, a: usize, b: usize, dst: usize) {
        self.map(f, 1, n, Mat::rows(a, n), Mat::rows(b, n), Mat::rows(dst, n));
    }

    fn fill(&mut self, n: usize, dst: usize, c: f32) {
        self.map_flat(MapFn::Fill(c), n, dst, dst, dst);
    }

    /// `y = act(x·Wᵀ + b)` (`nn::Linear::forward`), `x` a `[rows, in]` view.
    fn linear(&mut self, l: &Linear, p: usize, x: Mat, y: usize, act: Act) {
        let w = p + l.offset;
        self.push(TapeOp::Gemm {
            m: self.rows,
            n: l.out_dim,
            k: l.in_dim,
            a: x,
            b: Mat::cols(w, l.in_dim),
            c: y,
            bias: Some(w + l.out_dim * l.in_dim),
            act,
            accumulate: false,
        });
    }

    /// `nn::Linear::backward`: `dW += dyᵀ·x`, `db += Σ dy`, and `dx = dy·W` if asked.
    fn linear_backward(
        &mut self,
        l: &Linear,
        (p, g): (usize, usize),
        x: Mat,
        dy: usize,
        dx: Option<usize>,
    ) {
        let (o, i, rows) = (l.out_dim, l.in_dim, self.rows);
        self.push(TapeOp::Gemm {
            m: o,
            n: i,
            k: rows,
            a: Mat::cols(dy, o),
            b: x,
            c: g + l.offset,
            bias: None,
            act: Act::None,
            accumulate: true,
        });
        self.push(TapeOp::ColSum {
            src: Mat::rows(dy, o),
            rows,
            cols: o,
            dst: g + l.offset + o * i,
        });
        if let Some(dx) = dx {
            self.push(TapeOp::Gemm {
                m: rows,
                n: i,
                k: o,
                a: Mat::rows(dy, o),
                b: Mat::rows(p + l.offset, i),
                c: dx,
                bias: None,
                act: Act::None,
                accumulate: false,
            });
        }
    }

    /// `Linear → LayerNorm → tanh` (`Trunk::forward`).
    fn trunk(&mut self, t: &Trunk, p: usize, x: Mat, name: &str) -> TrunkBufs {
        let (rows, d) = (self.rows, t.dim());
        let z = self.alloc(&format!("{name}/trunk_z"), rows * d);
        self.linear(&t.linear, p, x, z, Act::None);
        let bufs = TrunkBufs {
            xhat: self.alloc(&format!("{name}/trunk_xhat"), rows * d),
            rstd: self.alloc(&format!("{name}/trunk_rstd"), rows),
            out: self.alloc(&format!("{name}/trunk_out"), rows * d),
        };
        let norm = t.norm();
        self.push(TapeOp::LayerNorm {
            rows,
            dim: d,
            x: z,
            gamma: p + norm.offset,
            y: bufs.out,
            xhat: bufs.xhat,
            rstd: bufs.rstd,
            eps: norm.eps,
            act: Act::Tanh,
        });
        bufs
    }

    /// `Trunk::backward`; `dout` (the output gradient) is overwritten.
    fn trunk_backward(&mut self, t: &Trunk, pg: (usize, usize), x: Mat, dout: usize, b: TrunkBufs) {
        let (rows, d) = (self.rows, t.dim());
        self.map_flat(MapFn::TanhBackward, rows * d, dout, b.out, dout);
        let dz = self.alloc("trunk_dz", rows * d);
        let norm = t.norm();
        self.push(TapeOp::LayerNormBackward {
            rows,
            dim: d,
            xhat: b.xhat,
            rstd: b.rstd,
            dy: dout,
            gamma: pg.0 + norm.offset,
            dgamma: pg.1 + norm.offset,
            dx: dz,
        });
        self.linear_backward(&t.linear, pg, x, dz, None);
    }

    /// `Mlp::forward`; the last layer writes into `last` when given. Returns each layer's
    /// output.
    fn mlp(&mut self, mlp: &Mlp, p: usize, x: Mat, last: Option<usize>) -> Vec<usize> {
        let n = mlp.layers.len();
        let mut outs = Vec::with_capacity(n);
        let mut input = x;
        for (l, layer) in mlp.layers.iter().enumerate() {
            let y = match last {
                Some(dst) if l + 1 == n => dst,
                _ => self.alloc("mlp_out", self.rows * layer.out_dim),
            };
            let act = if l + 1 < n || mlp.relu_last {
                Act::Relu
            } else {
                Act::None
            };
            self.linear(layer, p, input, y, act);
            outs.push(y);
            input = Mat::rows(y, layer.out_dim);
        }
        outs
    }

    /// `Mlp::backward` of the pass that wrote `outs` on `x`.
    fn mlp_backward(
        &mut self,
        mlp: &Mlp,
        pg: (usize, usize),
        x: Mat,
        dy: usize,
        outs: &[usize],
        dx: Option<usize>,
    ) {
        let rows = self.rows;
        let Some(last) = mlp.layers.last() else {
            if let Some(dx) = dx {
                let n = rows * mlp.in_dim();
                self.map_flat(MapFn::Copy, n, dy, dy, dx);
            }
            return;
        };
        let mut cur = dy;
        if mlp.relu_last {
            cur = self.alloc("mlp_g", rows * last.out_dim);
            let top = outs[outs.len() - 1];
            self.map_flat(MapFn::ReluBackward, rows * last.out_dim, dy, top, cur);
        }
        for (l, layer) in mlp.layers.iter().enumerate().rev() {
            if l == 0 {
                self.linear_backward(layer, pg, x, cur, dx);
                return;
            }
            let input = Mat::rows(outs[l - 1], layer.in_dim);
            let d = self.alloc("mlp_dx", rows * layer.in_dim);
            self.linear_backward(layer, pg, input, cur, Some(d));
            self.map_flat(MapFn::ReluBackward, rows * layer.in_dim, d, outs[l - 1], d);
            cur = d;
        }
    }

    /// `TwinCritic::forward` and `min_values` at parameters `p` on `x` and actions `a`.
    fn critic(&mut self, c: &TwinCritic, p: usize, x: Mat, a: usize, name: &str) -> CriticBufs {
        let (rows, t, k, n) = (self.rows, c.trunk.dim(), c.act_dim(), c.n_critics());
        let trunk = self.trunk(&c.trunk, p, x, name);
        let concat = self.alloc(&format!("{name}/concat"), rows * (t + k));
        let wide = |off: usize| Mat {
            off,
            rs: t + k,
            cs: 1,
        };
        self.map(
            MapFn::Copy,
            rows,
            t,
            Mat::rows(trunk.out, t),
            wide(0),
            wide(concat),
        );
        self.map(
            MapFn::Copy,
            rows,
            k,
            Mat::rows(a, k),
            wide(0),
            wide(concat + t),
        );
        let pre = self.alloc(&format!("{name}/pre"), n * rows);
        let heads = c
            .heads
            .iter()
            .enumerate()
            .map(|(j, h)| self.mlp(h, p, Mat::rows(concat, t + k), Some(pre + j * rows)))
            .collect();
        let values = match c.output {
            HeadOutput::Linear => pre,
            HeadOutput::HalfCosine => {
                let v = self.alloc(&format!("{name}/values"), n * rows);
                self.map_flat(MapFn::HalfCosine, n * rows, pre, pre, v);
                v
            }
        };
        let min = self.alloc(&format!("{name}/min"), rows);
        self.push(TapeOp::MinHeads {
            rows,
            heads: n,
            values,
            dst: min,
        });
        CriticBufs {
            trunk,
            concat,
            heads,
            pre,
            values,
            min,
        }
    }

    /// `∂/∂(pre-activation)` of the heads from `dvalues`.
    fn head_output_backward(&mut self, c: &TwinCritic, dvalues: usize, b: &CriticBufs) -> usize {
        match c.output {
            HeadOutput::Linear => dvalues,
            HeadOutput::HalfCosine => {
                let n = c.n_critics() * self.rows;
                let d = self.alloc("dpre", n);
                self.map_flat(MapFn::HalfCosineBackward, n, dvalues, b.pre, d);
                d
            }
        }
    }

    /// `TwinCritic::backward` into the gradients at `pg.1`.
    fn critic_backward(
        &mut self,
        c: &TwinCritic,
        pg: (usize, usize),
        x: Mat,
        dvalues: usize,
        b: &CriticBufs,
    ) {
        let (rows, t, k) = (self.rows, c.trunk.dim(), c.act_dim());
        let dpre = self.head_output_backward(c, dvalues, b);
        let dtrunk = self.alloc("dtrunk", rows * t);
        self.fill(rows * t, dtrunk, 0.0);
        let dconcat = self.alloc("dconcat", rows * (t + k));
        for (j, (head, outs)) in c.heads.iter().zip(&b.heads).enumerate() {
            let concat = Mat::rows(b.concat, t + k);
            self.mlp_backward(head, pg, concat, dpre + j * rows, outs, Some(dconcat));
            let dc = Mat {
                off: dconcat,
                rs: t + k,
                cs: 1,
            };
            let dt = Mat::rows(dtrunk, t);
            self.map(MapFn::Add, rows, t, dt, dc, dt);
        }
        self.trunk_backward(&c.trunk, pg, x, dtrunk, b.trunk);
    }

    /// `TwinCritic::action_gradient` at parameters `p`; returns `∂L/∂a`.
    fn action_gradient(
        &mut self,
        c: &TwinCritic,
        p: usize,
        dvalues: usize,
        b: &CriticBufs,
    ) -> usize {
        let (rows, t, k) = (self.rows, c.trunk.dim(), c.act_dim());
        let dpre = self.head_output_backward(c, dvalues, b);
        let da = self.alloc("daction", rows * k);
        self.fill(rows * k, da, 0.0);
        let dact = self.alloc("dact", rows * k);
        for (j, (head, outs)) in c.heads.iter().zip(&b.heads).enumerate() {
            let mut cur = dpre + j * rows;
            for (l, layer) in head.layers.iter().enumerate().rev() {
                let (o, i) = (layer.out_dim, layer.in_dim);
                let w = p + layer.offset;
                if l == 0 {
                    self.push(TapeOp::Gemm {
                        m: rows,
                        n: k,
                        k: o,
                        a: Mat::rows(cur, o),
                        b: Mat {
                            off: w + t,
                            rs: i,
                            cs: 1,
                        },
                        c: dact,
                        bias: None,
                        act: Act::None,
                        accumulate: false,
                    });
                    self.map_flat(MapFn::Add, rows * k, da, dact, da);
                    break;
                }
                let d = self.alloc("dhidden", rows * i);
                self.push(TapeOp::Gemm {
                    m: rows,
                    n: i,
                    k: o,
                    a: Mat::rows(cur, o),
                    b: Mat::rows(w, i),
                    c: d,
                    bias: None,
                    act: Act::None,
                    accumulate: false,
                });
                self.map_flat(MapFn::ReluBackward, rows * i, d, outs[l - 1], d);
                cur = d;
            }
        }
        da
    }

    /// `GaussianActor::forward`, then a sample with the noise at `eps`.
    fn actor(&mut self, a: &GaussianActor, p: usize, x: Mat, eps: usize, name: &str) -> ActorBufs {
        let (rows, k) = (self.rows, a.act_dim());
        let trunk = self.trunk(&a.trunk, p, x, name);
        let outs = self.mlp(&a.mlp, p, Mat::rows(trunk.out, a.trunk.dim()), None);
        let feat = Mat::rows(outs.last().copied().unwrap_or(trunk.out), a.mlp.out_dim());
        let mean = self.alloc(&format!("{name}/mean"), rows * k);
        self.linear(&a.mean, p, feat, mean, Act::None);
        let raw = self.alloc(&format!("{name}/raw_log_std"), rows * k);
        self.linear(&a.log_std, p, feat, raw, Act::None);
        let log_std = self.alloc(&format!("{name}/log_std"), rows * k);
        self.map_flat(
            MapFn::Clamp(LOG_STD_MIN, LOG_STD_MAX),
            rows * k,
            raw,
            raw,
            log_std,
        );
        let bufs = ActorBufs {
            trunk,
            outs,
            raw,
            mean,
            log_std,
            eps,
            action: self.alloc(&format!("{name}/action"), rows * k),
            log_prob: self.alloc(&format!("{name}/log_prob"), rows),
        };
        self.sample(k, &bufs);
        bufs
    }

    fn sample(&mut self, k: usize, b: &ActorBufs) {
        self.push(TapeOp::Sample {
            rows: self.rows,
            k,
            mean: b.mean,
            log_std: b.log_std,
            eps: b.eps,
            action: b.action,
            log_prob: b.log_prob,
        });
    }

    /// `GaussianActor::backward` with `∂L/∂log π = state[alpha]·scale` for every row.
    fn actor_backward(
        &mut self,
        a: &GaussianActor,
        pg: (usize, usize),
        x: Mat,
        daction: usize,
        (alpha, scale): (usize, f32),
        b: &ActorBufs,
    ) {
        let (rows, k, f) = (self.rows, a.act_dim(), a.mlp.out_dim());
        let (dmean, dls) = (
            self.alloc("dmean", rows * k),
            self.alloc("dlog_std", rows * k),
        );
        self.push(TapeOp::SampleBackward {
            rows,
            k,
            log_std: b.log_std,
            eps: b.eps,
            action: b.action,
            daction,
            dlog_prob: alpha,
            scale,
            dmean,
            dlog_std: dls,
        });
        let clamp = MapFn::ClampBackward(LOG_STD_MIN, LOG_STD_MAX);
        self.map_flat(clamp, rows * k, dls, b.raw, dls);
        let feat = Mat::rows(b.outs.last().copied().unwrap_or(b.trunk.out), f);
        let (dfeat, dfeat2) = (
            self.alloc("dfeat", rows * f),
            self.alloc("dfeat2", rows * f),
        );
        self.linear_backward(&a.mean, pg, feat, dmean, Some(dfeat));
        self.linear_backward(&a.log_std, pg, feat, dls, Some(dfeat2));
        self.map_flat(MapFn::Add, rows * f, dfeat, dfeat2, dfeat);
        let dtrunk = self.alloc("actor_dtrunk", rows * a.trunk.dim());
        let tout = Mat::rows(b.trunk.out, a.trunk.dim());
        self.mlp_backward(&a.mlp, pg, tout, dfeat, &b.outs, Some(dtrunk));
        self.trunk_backward(&a.trunk, pg, x, dtrunk, b.trunk);
    }
}

/// The row of the replay the agent's next stored transition goes to (its storage index).
fn next_row(agent: &SacAgent) -> usize {
    (agent.replay.num_added() % agent.replay.capacity() as u64) as usize
}

/// `β₁, β₂, ε` of `adam`.
fn betas(adam: &Adam) -> [f32; 3] {
    [adam.beta1, adam.beta2, adam.eps]
}

impl SacTape {
    /// The update of `agent` as a tape over a replay of `replay_rows` rows.
    ///
    /// # Errors
    /// [`Error::Config`] for an agent the tape does not cover (a reward model: MEDAL's and
    /// R3L's backward agents); [`Error::Compute`] if the tape does not validate.
    pub fn new(agent: &SacAgent, replay_rows: usize) -> Result<Self> {
        if agent.intrinsic.is_some() {
            return Err(Error::config(
                "device",
                "gpu",
                "an agent without a learned reward model (MEDAL's and R3L's backward agents \
                 train on the CPU)",
            ));
        }
        let cfg = &agent.config;
        let d = agent.dims;
        let (rows, k, w) = (cfg.batch_size, d.action, d.obs + d.goal);
        let row = ReplayRow {
            obs: d.obs,
            goal: d.goal,
            action: k,
        };
        let mut lw = Lower {
            b: TapeBuilder::new("sac update", row, replay_rows),
            rows,
        };
        let (actor_len, q_len) = (agent.actor_params.len(), agent.critic.num_params());
        let crit_len = agent.critic_params.len();
        let s_len = agent.success.as_ref().map_or(0, TwinCritic::num_params);
        let heads_len = agent.critic.heads_range().len();
        // What the host reads after every step, contiguous: actor, critic, α, losses.
        let actor0 = lw.alloc("actor", actor_len);
        let critic = lw.alloc("critic", crit_len);
        let alpha = lw.alloc("alpha", 1);
        let stats = lw.alloc("stats", 4);
        let actor = [
            actor0,
            lw.alloc("actor_m", actor_len),
            lw.alloc("actor_v", actor_len),
        ];
        let actor_grads = lw.alloc("actor_grads", actor_len);
        let q_moments = [lw.alloc("q_m", q_len), lw.alloc("q_v", q_len)];
        let q_grads = lw.alloc("q_grads", q_len);
        let s_moments = agent
            .success
            .as_ref()
            .map(|_| [lw.alloc("s_m", s_len), lw.alloc("s_v", s_len)]);
        let s_grads = lw.alloc("s_grads", s_len);
        let q_target = lw.alloc("q_target", q_len);
        let s_target = lw.alloc("s_target", s_len);
        let log_alpha = lw.alloc("log_alpha", 3);
        let batch = [
            lw.alloc("x", rows * w),
            lw.alloc("next_x", rows * w),
            lw.alloc("action", rows * k),
            lw.alloc("reward", rows),
            lw.alloc("terminated", rows),
            lw.alloc("done", rows),
        ];
        let up = lw.b.upload(&[
            ("active", 1),
            ("indices", rows),
            ("eps1", rows * k),
            ("eps2", rows * k),
            ("eps3", rows * k),
            ("eps4", rows * k),
            ("hyper", 8),
        ]);
        let layout = SacLayout {
            actor,
            critic,
            q_moments,
            s_moments,
            q_target,
            s_target,
            log_alpha,
            alpha,
            stats,
            indices: up[1],
            eps: [up[2], up[3], up[4], up[5]],
            hyper: up[6],
            lens: [actor_len, q_len, s_len, crit_len],
        };
        lw.b.active_flag(up[0]);
        let [x, nx, act, reward, term, done] = batch;
        lw.push(TapeOp::Gather {
            rows,
            row,
            indices: layout.indices,
            trunc_as_terminal: cfg.trunc_as_terminal,
            x,
            next_x: nx,
            action: act,
            reward,
            term,
            done,
        });
        let (xm, nxm) = (Mat::rows(x, w), Mat::rows(nx, w));
        let inv = 1.0 / rows as f32;
        let (y, ys) = (lw.alloc("q_y", rows), lw.alloc("s_y", rows));
        // Scratch from here on: each pass's activations are released once read.
        let scratch = lw.b.mark();
        // 1. The Q-critic.
        let next = lw.actor(&agent.actor, actor[0], nxm, layout.eps[0], "actor_next");
        let after_next = lw.b.mark();
        let qt = lw.critic(&agent.critic, q_target, nxm, next.action, "q_target");
        lw.push(TapeOp::QTarget {
            rows,
            min: qt.min,
            log_prob: next.log_prob,
            reward,
            done,
            alpha,
            scale: cfg.reward_scale_factor,
            gamma: cfg.discount_rate,
            dst: y,
        });
        lw.b.release(after_next);
        lw.fill(q_len, q_grads, 0.0);
        let qo = lw.critic(&agent.critic, critic, xm, act, "q_online");
        let dq = lw.alloc("q_dvalues", agent.critic.n_critics() * rows);
        lw.push(TapeOp::Mse {
            rows,
            heads: agent.critic.n_critics(),
            values: qo.values,
            target: y,
            weight: cfg.critic_loss_weight,
            dvalues: dq,
            loss: stats,
        });
        lw.critic_backward(&agent.critic, (critic, q_grads), xm, dq, &qo);
        lw.push(TapeOp::Adam {
            n: q_len,
            params: critic,
            grads: q_grads,
            m: q_moments[0],
            v: q_moments[1],
            hyper: layout.hyper,
            betas: betas(&agent.critic_adam),
        });
        lw.b.release(after_next);
        // 2. The success critic, on the trunk just stepped.
        if let (Some(s), Some(adam), Some(sm)) = (&agent.success, &agent.success_adam, s_moments) {
            let second = ActorBufs {
                eps: layout.eps[1],
                action: lw.alloc("actor_next2/action", rows * k),
                log_prob: lw.alloc("actor_next2/log_prob", rows),
                ..next.clone()
            };
            lw.sample(k, &second);
            let st = lw.critic(s, s_target, nxm, second.action, "s_target");
            lw.push(TapeOp::SuccessTarget {
                rows,
                min: st.min,
                term,
                gamma: cfg.discount_rate,
                dst: ys,
            });
            lw.b.release(scratch);
            lw.fill(s_len, s_grads, 0.0);
            let view = critic + heads_len;
            let so = lw.critic(s, view, xm, act, "s_online");
            let ds = lw.alloc("s_dvalues", s.n_critics() * rows);
            lw.push(TapeOp::Mse {
                rows,
                heads: s.n_critics(),
                values: so.values,
                target: ys,
                weight: cfg.critic_loss_weight,
                dvalues: ds,
                loss: stats + 1,
            });
            lw.critic_backward(s, (view, s_grads), xm, ds, &so);
            lw.push(TapeOp::Adam {
                n: s_len,
                params: view,
                grads: s_grads,
                m: sm[0],
                v: sm[1],
                hyper: layout.hyper + 2,
                betas: betas(adam),
            });
        }
        lw.b.release(scratch);
        // 3. The actor, through the stepped Q-critic, with the pre-update α.
        let pi = lw.actor(&agent.actor, actor[0], xm, layout.eps[2], "actor_pi");
        let qa = lw.critic(&agent.critic, critic, xm, pi.action, "q_actor");
        lw.push(TapeOp::PolicyLoss {
            rows,
            log_prob: pi.log_prob,
            min: qa.min,
            alpha,
            loss: stats + 2,
        });
        let dv = lw.alloc("actor_dvalues", agent.critic.n_critics() * rows);
        lw.push(TapeOp::MinBackward {
            rows,
            heads: agent.critic.n_critics(),
            values: qa.values,
            dmin: -inv,
            dvalues: dv,
        });
        let da = lw.action_gradient(&agent.critic, critic, dv, &qa);
        lw.fill(actor_len, actor_grads, 0.0);
        lw.actor_backward(
            &agent.actor,
            (actor[0], actor_grads),
            xm,
            da,
            (alpha, inv),
            &pi,
        );
        lw.push(TapeOp::Adam {
            n: actor_len,
            params: actor[0],
            grads: actor_grads,
            m: actor[1],
            v: actor[2],
            hyper: layout.hyper + 4,
            betas: betas(&agent.actor_adam),
        });
        lw.b.release(scratch);
        // 4. α, on a fresh sample of the updated actor.
        let al = lw.actor(&agent.actor, actor[0], xm, layout.eps[3], "actor_alpha");
        lw.push(TapeOp::AlphaStep {
            rows,
            log_prob: al.log_prob,
            target_entropy: agent.target_entropy,
            log_alpha,
            alpha,
            hyper: layout.hyper + 6,
            betas: betas(&agent.alpha_adam),
            mean_log_prob: stats + 3,
        });
        // 5. Polyak averaging of both targets.
        let tau = cfg.soft_update_fraction;
        lw.push(TapeOp::Polyak {
            n: q_len,
            target: q_target,
            online: critic,
            tau,
        });
        if s_len > 0 {
            lw.push(TapeOp::Polyak {
                n: s_len,
                target: s_target,
                online: critic + heads_len,
                tau,
            });
        }
        Ok(Self {
            tape: lw.b.finish()?,
            layout,
            row,
        })
    }

    /// [`SacTape::load`] into slot `slot` of `shared`.
    ///
    /// # Errors
    /// As [`SacTape::load`], and device errors.
    pub fn load_shared(&self, agent: &SacAgent, shared: &SharedTape, slot: usize) -> Result<()> {
        let err = std::cell::RefCell::new(None);
        let keep = |r: std::result::Result<(), ComputeError>| {
            if let Err(e) = r {
                err.borrow_mut().get_or_insert(e);
            }
        };
        self.load_with(
            agent,
            &mut |off, data| keep(shared.write_state(slot, off, data)),
            &mut |row, data| keep(shared.write_replay(slot, row, data)),
        )?;
        err.into_inner().map_or(Ok(()), |e| Err(e.into()))
    }

    /// [`SacTape::store`] from slot `slot` of `shared`.
    ///
    /// # Errors
    /// [`Error::Compute`] from the device.
    pub fn store_shared(
        &self,
        shared: &SharedTape,
        slot: usize,
        agent: &mut SacAgent,
        steps: u64,
    ) -> Result<()> {
        self.store_with(
            &mut |off, len| shared.read_state(slot, off, len),
            agent,
            steps,
        )
    }

    /// Writes `agent`'s networks, targets, optimiser moments, `log α`, α and every stored
    /// transition into seed `seed` of `runner`.
    ///
    /// # Errors
    /// [`Error::Config`] if the replay holds more rows than the tape's.
    pub fn load(&self, agent: &SacAgent, runner: &mut dyn TapeRunner, seed: usize) -> Result<()> {
        let runner = std::cell::RefCell::new(runner);
        self.load_with(
            agent,
            &mut |off, data| runner.borrow_mut().write_state(seed, off, data),
            &mut |row, data| runner.borrow_mut().write_replay(seed, row, data),
        )
    }

    /// [`SacTape::load`] through two writers: state (offset, floats), replay (row, floats).
    fn load_with(
        &self,
        agent: &SacAgent,
        state: &mut dyn FnMut(usize, &[f32]),
        replay: &mut dyn FnMut(usize, &[f32]),
    ) -> Result<()> {
        let l = &self.layout;
        if agent.replay.len() > self.tape.replay_rows {
            return Err(Error::config(
                "replay_rows",
                self.tape.replay_rows,
                &format!(
                    "at least the agent's {} stored transitions",
                    agent.replay.len()
                ),
            ));
        }
        let (am, av) = agent.actor_adam.moments();
        state(l.actor[0], &agent.actor_params);
        state(l.actor[1], am);
        state(l.actor[2], av);
        state(l.critic, &agent.critic_params);
        let (qm, qv) = agent.critic_adam.moments();
        state(l.q_moments[0], qm);
        state(l.q_moments[1], qv);
        if let (Some(adam), Some(sm)) = (&agent.success_adam, l.s_moments) {
            let (m, v) = adam.moments();
            state(sm[0], m);
            state(sm[1], v);
        }
        state(l.q_target, &agent.critic_target);
        state(l.s_target, &agent.success_target);
        let (m, v) = agent.alpha_adam.moments();
        state(l.log_alpha, &[agent.log_alpha[0], m[0], v[0]]);
        state(l.alpha, &[agent.alpha]);
        for (i, tr) in agent.replay.items().iter().enumerate() {
            replay(i, &self.encode(tr));
        }
        Ok(())
    }

    pub(super) fn encode(&self, tr: &super::SacTransition) -> Vec<f32> {
        self.row.encode(
            &tr.obs,
            &tr.goal,
            &tr.action,
            tr.reward,
            &tr.next_obs,
            tr.terminated,
            tr.truncated,
        )
    }

    /// Reads seed `seed`'s networks, targets, moments, α and last losses back into
    /// `agent` (whose optimisers count `steps` more steps than at [`SacTape::load`]).
    ///
    /// # Errors
    /// [`Error::Compute`] from the device.
    pub fn store(
        &self,
        runner: &mut dyn TapeRunner,
        seed: usize,
        agent: &mut SacAgent,
        steps: u64,
    ) -> Result<()> {
        self.store_with(
            &mut |off, len| runner.read_state(seed, off, len),
            agent,
            steps,
        )
    }

    /// [`SacTape::store`] through a reader (offset, floats).
    fn store_with(
        &self,
        read: &mut dyn FnMut(usize, usize) -> std::result::Result<Vec<f32>, ComputeError>,
        agent: &mut SacAgent,
        steps: u64,
    ) -> Result<()> {
        let l = &self.layout;
        let [a_len, q_len, s_len, c_len] = l.lens;
        agent.actor_params = read(l.actor[0], a_len)?;
        let (m, v) = (read(l.actor[1], a_len)?, read(l.actor[2], a_len)?);
        let t = agent.actor_adam.steps() + steps;
        agent.actor_adam.set_state(&m, &v, t);
        agent.critic_params = read(l.critic, c_len)?;
        let (m, v) = (read(l.q_moments[0], q_len)?, read(l.q_moments[1], q_len)?);
        let t = agent.critic_adam.steps() + steps;
        agent.critic_adam.set_state(&m, &v, t);
        if let (Some(adam), Some(sm)) = (agent.success_adam.as_mut(), l.s_moments) {
            let (m, v) = (read(sm[0], s_len)?, read(sm[1], s_len)?);
            let t = adam.steps() + steps;
            adam.set_state(&m, &v, t);
        }
        agent.critic_target = read(l.q_target, q_len)?;
        agent.success_target = read(l.s_target, s_len)?;
        let la = read(l.log_alpha, 3)?;
        agent.log_alpha[0] = la[0];
        let t = agent.alpha_adam.steps() + steps;
        agent.alpha_adam.set_state(&la[1..2], &la[2..3], t);
        agent.alpha = read(l.alpha, 1)?[0];
        let st = read(l.stats, 4)?;
        if steps > 0 {
            agent.last_update = SacUpdateStats {
                learned: true,
                critic_loss: st[0],
                success_loss: st[1],
                actor_loss: st[2],
                alpha: agent.alpha,
                mean_log_prob: st[3],
                device_failed: false,
            };
        }
        Ok(())
    }

    /// The update call of [`SacAgent::update`] on `runner`'s seed `seed`: stores `tr` in the
    /// agent's replay and the device's, and, once learning, draws the step's batch indices
    /// and noise from the agent's streams and runs the tape's step. `steps` counts the
    /// gradient steps taken since [`SacTape::load`] (the optimisers' `t` on the device).
    /// Returns whether a gradient step was taken. The agent's networks are not updated:
    /// read them back with [`SacTape::store`].
    ///
    /// # Errors
    /// [`Error::Compute`] from the device.
    pub fn update(
        &self,
        agent: &mut SacAgent,
        tr: super::SacTransition,
        runner: &mut dyn TapeRunner,
        seed: usize,
        steps: &mut u64,
    ) -> Result<bool> {
        let learned = self.update_deferred(agent, tr, runner, seed, steps)?;
        if learned {
            runner.step()?;
        }
        Ok(learned)
    }

    /// [`SacTape::update`] without the step: writes the transition and, once learning, the
    /// step's upload region, and returns whether a step is due. Seeds batched in one runner
    /// each write theirs, then one [`TapeRunner::step`] runs them all.
    ///
    /// # Errors
    /// None yet; the device's errors surface at the step.
    pub fn update_deferred(
        &self,
        agent: &mut SacAgent,
        tr: super::SacTransition,
        runner: &mut dyn TapeRunner,
        seed: usize,
        steps: &mut u64,
    ) -> Result<bool> {
        let write = |row: usize, data: &[f32]| {
            runner.write_replay(seed, row, data);
            Ok(())
        };
        let Some(upload) = self.next_upload(agent, tr, steps, write)? else {
            return Ok(false);
        };
        runner.write_state(seed, self.tape.upload.start, &upload);
        Ok(true)
    }

    /// An update call's host side: `tr` into the device's replay (through `write_row`, at
    /// the row the agent's replay stores it in) and the agent's; once learning, the upload
    /// region of gradient step `*steps + 1`, counted in `steps`.
    fn next_upload(
        &self,
        agent: &mut SacAgent,
        tr: super::SacTransition,
        steps: &mut u64,
        write_row: impl FnOnce(usize, &[f32]) -> std::result::Result<(), ComputeError>,
    ) -> Result<Option<Vec<f32>>> {
        write_row(next_row(agent), &self.encode(&tr))?;
        agent.replay.add(tr);
        if !agent.learn.update() || agent.replay.is_empty() {
            return Ok(None);
        }
        *steps += 1;
        Ok(Some(self.step_inputs(agent, *steps)))
    }

    /// The upload region of gradient step `steps` (from 1 after [`SacTape::load`]): indices,
    /// noise, step sizes, drawn from `agent`'s streams in the CPU update's order.
    pub(super) fn step_inputs(&self, agent: &mut SacAgent, steps: u64) -> Vec<f32> {
        let rows = agent.config.batch_size;
        let k = agent.dims.action;
        let mut up = Vec::with_capacity(self.tape.upload.len());
        up.push(1.0);
        let (items, demo_rows) = (agent.replay.len(), agent.demo_rows());
        for b in 0..rows {
            let pool = if b < demo_rows {
                agent.demo_items
            } else {
                items
            };
            let i = agent.replay_rng.random_range(0..pool) as u32;
            up.push(f32::from_bits(i));
        }
        let mut eps = vec![0.0; rows * k];
        let blocks = if agent.success.is_some() { 4 } else { 3 };
        for block in 0..4 {
            if block == 1 && blocks == 3 {
                up.extend(std::iter::repeat_n(0.0, rows * k));
                continue;
            }
            fill_standard_normal(&mut agent.update_rng, &mut eps);
            up.extend_from_slice(&eps);
        }
        let hyper = |adam: &Adam| adam.hyper(adam.steps() + steps);
        let h = [
            hyper(&agent.critic_adam),
            agent.success_adam.as_ref().map_or((0.0, 1.0), hyper),
            hyper(&agent.actor_adam),
            hyper(&agent.alpha_adam),
        ];
        for (s, b) in h {
            up.extend_from_slice(&[s, b]);
        }
        up
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::sac::{SacConfig, SacDims};
    use crate::seed::SeedStream;

    /// The paper-size update (batch 256, [256, 256], tabletop's 6 + 6 → 3): its state is
    /// the three stepped networks' parameters, moments and gradients plus the largest pass's
    /// scratch, so 8 seeds fit the 128 MiB storage binding many adapters (lavapipe) offer.
    #[test]
    fn the_paper_size_tape_fits_eight_seeds_in_128_mib() {
        let dims = SacDims {
            obs: 6,
            goal: 6,
            action: 3,
        };
        let agent =
            SacAgent::new(&SacConfig::default(), dims, &SeedStream::new(0), "f").expect("an agent");
        let tape = SacTape::new(&agent, 1).expect("a tape");
        let [a, q, s, c] = tape.layout.lens;
        let networks = 4 * a + c + 3 * q + 3 * s + q + s;
        let scratch = tape.tape.state_len - networks;
        eprintln!(
            "state {} floats: networks, moments, gradients and targets {networks}, the rest {scratch}",
            tape.tape.state_len
        );
        assert!(
            8 * 4 * tape.tape.state_len <= 128 << 20,
            "{}",
            tape.tape.state_len
        );
        assert!(scratch < networks, "scratch {scratch} against {networks}");
    }
}
