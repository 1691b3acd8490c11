//! The 4rooms conv network (`risc/configs/risc_4r.yaml`) with two exact evaluation paths.
//!
//! Architecture (from `risc_4r.yaml`): the input is `observation ⊕ desired_goal`, three
//! channels of 19×19 — agent map, wall map, goal map — divided by 255 (so 0 or 1); then
//! 3×3 valid convolutions with `channels` outputs and ReLU (19→17→15→13 for three layers),
//! a flatten in PyTorch's CHW order, an MLP `mlp_layers` with ReLU, and a linear head with
//! one output per action. The success net uses the same trunk and a `σ(x − 2)` head.
//!
//! # The two paths
//! * **Dense** ([`ConvQNet::forward_dense`]): the textbook im2col + GEMM forward and
//!   backward on the full input. It is the reference.
//! * **Local** ([`ConvQNet::forward_local`]): exact and several times cheaper. The input
//!   of every sample is a constant *background* (walls and goal) plus a one-hot agent cell.
//!   With 3×3 valid convolutions, layer ℓ's activations differ from the background's only
//!   in rows `[ay − 2ℓ, ay]` × columns `[ax − 2ℓ, ax]` around the agent. The forward pass
//!   evaluates the background once per goal and parameter version, then only that window
//!   per sample. The backward pass splits every weight gradient `Σᵢ Σₚ gᵢ(p) ⊗ patchᵢ(p)`
//!   into `Σₚ (Σᵢ gᵢ(p)) ⊗ patch_bg(p)` — one dense product with the *summed* gradient
//!   map — plus per-sample corrections inside the windows; the summed gradient map of the
//!   layer below follows by linearity (`Σᵢ mᵢ ⊙ convᵀ(gᵢ) = m_bg ⊙ convᵀ(Σᵢ gᵢ) +` window
//!   corrections). Results equal the dense path up to float summation order
//!   (`tests/qnet_local_matches_dense.rs`).

use super::super::env::Cell;
use super::super::nn::gemm::{MatMut, MatRef, gemm};
use super::super::nn::{Conv2d, Linear, activation, init};
use crate::compute::program::{self, Act, InputKind, Op, ProgramBuilder, Slice};
use crate::compute::{ComputeError, Program};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Architecture of the 4rooms networks (`representation_net` in `risc_4r.yaml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConvQNetConfig {
    /// Output channels of each 3×3 stride-1 valid convolution (default `[16, 16, 16]`,
    /// `risc_4r.yaml`).
    pub channels: Vec<usize>,
    /// Hidden widths of the MLP after the flatten (default `[16]` as in `risc_4r.yaml`;
    /// the config generator uses `[64]`).
    pub mlp_layers: Vec<usize>,
    /// Which exact evaluation path to use (default `local`).
    pub evaluation: Evaluation,
}

impl Default for ConvQNetConfig {
    fn default() -> Self {
        Self {
            channels: vec![16, 16, 16],
            mlp_layers: vec![16],
            evaluation: Evaluation::Local,
        }
    }
}

/// Evaluation path of the conv network (both exact; see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Evaluation {
    /// Background once per goal, windows around the agent per sample.
    Local,
    /// Full im2col + GEMM per sample (the reference).
    Dense,
}

/// Output transform of the head.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Head {
    /// Q-values: identity.
    Linear,
    /// Success probabilities: `σ(x − correction)` (`risc/agents/dqn.py`, correction 2).
    ShiftedSigmoid(f32),
}

/// What a [`ConvQNet::program`] outputs per sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QOutput {
    /// Every head output (`n_actions` values).
    All,
    /// `max_a` of the head outputs (one value).
    Max,
    /// Every head output, then their maximum.
    AllAndMax,
}

impl GridInput {
    /// The `[agent cell, goal cell]` pair of [`crate::compute::Input::Grid`].
    pub fn cells(&self) -> [u32; 2] {
        [self.agent.index() as u32, self.goal.index() as u32]
    }
}

/// One network input: the agent's cell and the goal cell (the goal map's one-hot).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct GridInput {
    /// Where the agent is (channel 0).
    pub agent: Cell,
    /// The desired goal (channel 2).
    pub goal: Cell,
}

/// The network's shapes and parameter layout (parameters live in a separate `Vec<f32>`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvQNet {
    size: usize,
    walls: Vec<f32>,
    convs: Vec<Conv2d>,
    mlp: Vec<Linear>,
    head: Linear,
    head_act: Head,
    num_params: usize,
}

/// Activations of the MLP tail kept for the backward pass.
#[derive(Clone, Debug, Default)]
struct TailCache {
    hidden: Vec<Vec<f32>>,
    out: Vec<f32>,
    dbuf: Vec<f32>,
    dbuf2: Vec<f32>,
}

/// Scratch and activations of [`ConvQNet::forward_dense`].
#[derive(Clone, Debug, Default)]
pub struct DenseCache {
    batch: usize,
    x: Vec<f32>,
    acts: Vec<Vec<f32>>,
    grads: Vec<Vec<f32>>,
    scratch: Vec<f32>,
    tail: TailCache,
}

#[derive(Clone, Debug)]
struct Background {
    goal: Cell,
    input: Vec<f32>,
    pre1: Vec<f32>,
    acts: Vec<Vec<f32>>,
}

#[derive(Clone, Copy, Debug)]
struct Window {
    y0: usize,
    y1: usize,
    x0: usize,
    x1: usize,
    row: usize,
}

impl Window {
    fn len(&self) -> usize {
        (self.y1 - self.y0) * (self.x1 - self.x0)
    }
    /// Index of `(c, y, x)` in a stored region laid out `[c][y − y0][x − x0]` from `row`.
    fn at(&self, c: usize, y: usize, x: usize) -> usize {
        self.row + (c * (self.y1 - self.y0) + (y - self.y0)) * (self.x1 - self.x0) + (x - self.x0)
    }
    /// The taps `(ky, kx)` of a 3×3 kernel at output `(y, x)` of the layer above that land
    /// inside this window: `ky` with `y + ky` in `[y0, y1)`, `kx` likewise.
    fn taps_inside(&self, y: usize, x: usize) -> (Range<usize>, Range<usize>) {
        let ky = self.y0.saturating_sub(y)..self.y1.saturating_sub(y).min(3);
        let kx = self.x0.saturating_sub(x)..self.x1.saturating_sub(x).min(3);
        (ky, kx)
    }
    fn positions(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (y, x)))
    }
}

/// Scratch and activations of [`ConvQNet::forward_local`], including the per-goal
/// backgrounds, which are reused while the parameter version stays the same.
#[derive(Clone, Debug, Default)]
pub struct LocalCache {
    version: Option<u64>,
    backgrounds: Vec<Background>,
    batch: usize,
    agents: Vec<Cell>,
    sample_bg: Vec<usize>,
    /// Per layer, per sample: activations over `regions` only (the top layer: full maps).
    maps: Vec<Vec<f32>>,
    /// Per layer, per sample: the stored region (`row` = its offset into `maps`).
    regions: Vec<Vec<Window>>,
    windows: Vec<Vec<Window>>,
    /// im2col rows of one chunk of windows (forward), or of every window less the
    /// background's (backward).
    cols: Vec<f32>,
    pre: Vec<f32>,
    scratch: Vec<f32>,
    tail: TailCache,
    g_dense: Vec<f32>,
    g_rows: Vec<f32>,
    g_rows_next: Vec<f32>,
    dcols: Vec<f32>,
    sum_g: Vec<Vec<f32>>,
    sum_g_next: Vec<Vec<f32>>,
    tmp_map: Vec<f32>,
    /// The current layer's weight in tap-major column order (see `propagate_windows`).
    w_taps: Vec<f32>,
}

impl ConvQNet {
    /// Shapes for a `size × size` grid with the given walls (row-major, `true` = wall),
    /// `n_actions` outputs and head transform `head`.
    ///
    /// # Panics
    /// If `channels` is empty or the grid is too small for the convolutions (configs are
    /// validated before this is reached).
    pub fn new(
        config: &ConvQNetConfig,
        size: usize,
        walls: &[bool],
        n_actions: usize,
        head: Head,
    ) -> Self {
        assert!(!config.channels.is_empty(), "at least one conv layer");
        assert!(size > 2 * config.channels.len(), "grid too small");
        let mut offset = 0;
        let mut convs = Vec::new();
        let (mut c_in, mut side) = (3, size);
        for &c in &config.channels {
            let conv = Conv2d {
                in_channels: c_in,
                out_channels: c,
                kernel: 3,
                in_h: side,
                in_w: side,
                offset,
            };
            offset += conv.num_params();
            side = conv.out_h();
            c_in = c;
            convs.push(conv);
        }
        let mut width = c_in * side * side;
        let mut mlp = Vec::new();
        for &h in &config.mlp_layers {
            let l = Linear {
                in_dim: width,
                out_dim: h,
                offset,
            };
            offset += l.num_params();
            width = h;
            mlp.push(l);
        }
        let head_layer = Linear {
            in_dim: width,
            out_dim: n_actions,
            offset,
        };
        offset += head_layer.num_params();
        Self {
            size,
            walls: walls.iter().map(|&w| if w { 1.0 } else { 0.0 }).collect(),
            convs,
            mlp,
            head: head_layer,
            head_act: head,
            num_params: offset,
        }
    }

    /// The network as a [`Program`] for [`crate::compute`] evaluators: the dense path's
    /// layers, reading `[agent cell, goal cell]` pairs, one parameter vector (this net's).
    ///
    /// # Errors
    /// Never for a network built by [`ConvQNet::new`] (the program is validated).
    pub fn program(&self, name: &str, output: QOutput) -> Result<Program, ComputeError> {
        let cells = self.size * self.size;
        let mut b = ProgramBuilder::new(name, InputKind::Grid { side: self.size });
        let base = b.part(self.num_params);
        let walls = b.constants(&self.walls);
        let mut x = b.region(3 * cells);
        b.push(Op::EncodeGrid { dst: x, walls });
        for conv in &self.convs {
            let y = b.region(conv.out_len());
            b.push(Op::Conv2d {
                src: x,
                dst: y,
                layer: program::shifted_conv(conv, base),
                act: Act::Relu,
            });
            x = y;
        }
        for l in &self.mlp {
            let y = b.region(l.out_dim);
            b.push(Op::Linear {
                src: Slice::all(x),
                dst: Slice::all(y),
                layer: program::shifted_linear(l, base),
                act: Act::Relu,
            });
            x = y;
        }
        let n = self.head.out_dim;
        let q = b.region(n);
        let act = match self.head_act {
            Head::Linear => Act::None,
            Head::ShiftedSigmoid(c) => Act::ShiftedSigmoid(c),
        };
        b.push(Op::Linear {
            src: Slice::all(x),
            dst: Slice::all(q),
            layer: program::shifted_linear(&self.head, base),
            act,
        });
        let store_all = Op::Store {
            src: Slice::all(q),
            width: n,
            out_col: 0,
        };
        match output {
            QOutput::All => {
                b.push(store_all);
                b.finish(n)
            }
            QOutput::Max | QOutput::AllAndMax => {
                let m = b.region(1);
                b.push(Op::RowMax {
                    src: q,
                    dst: Slice::all(m),
                });
                let max_col = if output == QOutput::Max { 0 } else { n };
                if output == QOutput::AllAndMax {
                    b.push(store_all);
                }
                b.push(Op::Store {
                    src: Slice::all(m),
                    width: 1,
                    out_col: max_col,
                });
                b.finish(max_col + 1)
            }
        }
    }

    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.num_params
    }

    /// Number of outputs (actions).
    pub fn n_outputs(&self) -> usize {
        self.head.out_dim
    }

    /// Fresh parameters with PyTorch's default initialisation (the original DQN's
    /// `init_fn` is None).
    pub fn init_params(&self, rng: &mut impl Rng) -> Vec<f32> {
        let mut p = vec![0.0; self.num_params];
        for c in &self.convs {
            let w = c.out_channels * c.patch_len();
            let (wp, bp) = p[c.offset..c.offset + c.num_params()].split_at_mut(w);
            init::pytorch_default(wp, bp, c.patch_len(), rng);
        }
        for l in self.mlp.iter().chain(std::iter::once(&self.head)) {
            let w = l.out_dim * l.in_dim;
            let (wp, bp) = p[l.offset..l.offset + l.num_params()].split_at_mut(w);
            init::pytorch_default(wp, bp, l.in_dim, rng);
        }
        p
    }

    /// Multiply–adds of one dense forward pass of one sample (for FLOP accounting).
    pub fn dense_forward_macs(&self) -> usize {
        let conv: usize = self.convs.iter().map(|c| c.out_len() * c.patch_len()).sum();
        let lin: usize = self
            .mlp
            .iter()
            .chain(std::iter::once(&self.head))
            .map(|l| l.in_dim * l.out_dim)
            .sum();
        conv + lin
    }

    fn in_len(&self) -> usize {
        3 * self.size * self.size
    }

    /// Writes the network input of `inp` (CHW, values in {0, 1}, i.e. the uint8 maps / 255).
    pub fn encode_one(&self, inp: Option<Cell>, goal: Cell, x: &mut [f32]) {
        let n = self.size * self.size;
        x[..n].fill(0.0);
        if let Some(a) = inp {
            x[a.index()] = 1.0;
        }
        x[n..2 * n].copy_from_slice(&self.walls);
        x[2 * n..3 * n].fill(0.0);
        x[2 * n + goal.index()] = 1.0;
    }

    fn tail_forward(&self, params: &[f32], flat: &[f32], batch: usize, tail: &mut TailCache) {
        tail.hidden.resize(self.mlp.len(), Vec::new());
        for (i, l) in self.mlp.iter().enumerate() {
            let (before, rest) = tail.hidden.split_at_mut(i);
            let input: &[f32] = if i == 0 { flat } else { &before[i - 1] };
            let out = &mut rest[0];
            out.resize(batch * l.out_dim, 0.0);
            l.forward(params, input, batch, out);
            activation::relu(out);
        }
        let input: &[f32] = self
            .mlp
            .last()
            .map_or(flat, |_| &tail.hidden[self.mlp.len() - 1]);
        tail.out.resize(batch * self.head.out_dim, 0.0);
        self.head.forward(params, input, batch, &mut tail.out);
        if let Head::ShiftedSigmoid(c) = self.head_act {
            activation::shifted_sigmoid(&mut tail.out, c);
        }
    }

    /// Backward through the MLP tail; writes the gradient w.r.t. the flat features.
    #[allow(clippy::too_many_arguments)]
    fn tail_backward(
        &self,
        params: &[f32],
        flat: &[f32],
        batch: usize,
        dout: &[f32],
        grads: &mut [f32],
        tail: &mut TailCache,
        dflat: &mut [f32],
    ) {
        let mut d = dout[..batch * self.head.out_dim].to_vec();
        if let Head::ShiftedSigmoid(_) = self.head_act {
            activation::shifted_sigmoid_backward(&tail.out, &mut d);
        }
        let nl = self.mlp.len();
        let head_in: &[f32] = if nl == 0 { flat } else { &tail.hidden[nl - 1] };
        if nl == 0 {
            self.head
                .backward(params, head_in, &d, batch, grads, Some(dflat));
            return;
        }
        tail.dbuf.resize(batch * self.head.in_dim, 0.0);
        self.head
            .backward(params, head_in, &d, batch, grads, Some(&mut tail.dbuf));
        for i in (0..nl).rev() {
            let l = &self.mlp[i];
            activation::relu_backward(&tail.hidden[i], &mut tail.dbuf);
            let input: &[f32] = if i == 0 { flat } else { &tail.hidden[i - 1] };
            if i == 0 {
                l.backward(params, input, &tail.dbuf, batch, grads, Some(dflat));
            } else {
                tail.dbuf2.resize(batch * l.in_dim, 0.0);
                l.backward(
                    params,
                    input,
                    &tail.dbuf,
                    batch,
                    grads,
                    Some(&mut tail.dbuf2),
                );
                std::mem::swap(&mut tail.dbuf, &mut tail.dbuf2);
            }
        }
    }

    // ------------------------------------------------------------------------------------
    // Dense path
    // ------------------------------------------------------------------------------------

    /// Dense forward pass; returns the outputs `[batch, n_actions]`.
    pub fn forward_dense<'c>(
        &self,
        params: &[f32],
        inputs: &[GridInput],
        cache: &'c mut DenseCache,
    ) -> &'c [f32] {
        let b = inputs.len();
        cache.batch = b;
        let il = self.in_len();
        cache.x.resize(b * il, 0.0);
        for (i, inp) in inputs.iter().enumerate() {
            self.encode_one(
                Some(inp.agent),
                inp.goal,
                &mut cache.x[i * il..(i + 1) * il],
            );
        }
        cache.acts.resize(self.convs.len(), Vec::new());
        for (l, conv) in self.convs.iter().enumerate() {
            let (before, rest) = cache.acts.split_at_mut(l);
            let input: &[f32] = if l == 0 { &cache.x } else { &before[l - 1] };
            let out = &mut rest[0];
            out.resize(b * conv.out_len(), 0.0);
            conv.forward(params, input, b, out, &mut cache.scratch);
            activation::relu(out);
        }
        let flat = &cache.acts[self.convs.len() - 1];
        self.tail_forward(params, flat, b, &mut cache.tail);
        &cache.tail.out
    }

    /// Dense backward pass: accumulates the parameter gradient of `Σ dout · out` into
    /// `grads` (outputs after the head transform).
    pub fn backward_dense(
        &self,
        params: &[f32],
        cache: &mut DenseCache,
        dout: &[f32],
        grads: &mut [f32],
    ) {
        let b = cache.batch;
        let nc = self.convs.len();
        cache.grads.resize(nc, Vec::new());
        for (l, conv) in self.convs.iter().enumerate() {
            cache.grads[l].resize(b * conv.out_len(), 0.0);
        }
        let mut dflat = std::mem::take(&mut cache.grads[nc - 1]);
        self.tail_backward(
            params,
            &cache.acts[nc - 1],
            b,
            dout,
            grads,
            &mut cache.tail,
            &mut dflat,
        );
        cache.grads[nc - 1] = dflat;
        for l in (0..nc).rev() {
            activation::relu_backward(&cache.acts[l], &mut cache.grads[l]);
            let conv = &self.convs[l];
            let input: &[f32] = if l == 0 { &cache.x } else { &cache.acts[l - 1] };
            let (lower, upper) = cache.grads.split_at_mut(l);
            let dy = &upper[0];
            let dx = if l == 0 {
                None
            } else {
                Some(&mut lower[l - 1][..])
            };
            conv.backward(params, input, dy, b, grads, dx, &mut cache.scratch);
        }
    }

    // ------------------------------------------------------------------------------------
    // Local path
    // ------------------------------------------------------------------------------------

    /// Output window of conv layer `l` (0-based) that an agent at `a` changes.
    fn window(&self, l: usize, a: Cell) -> Window {
        let reach = 2 * (l + 1);
        let side = self.convs[l].out_h();
        let (ay, ax) = (usize::from(a.y), usize::from(a.x));
        Window {
            y0: ay.saturating_sub(reach),
            y1: (ay + 1).min(side),
            x0: ax.saturating_sub(reach),
            x1: (ax + 1).min(side),
            row: 0,
        }
    }

    /// The part of conv layer `l`'s output map that is stored per sample: everything the
    /// next layer's windows read (rows `[ay − 2(l+2), ay + 3)`, likewise columns), or the
    /// whole map for the top layer (the MLP reads all of it).
    fn region(&self, l: usize, a: Cell) -> Window {
        let side = self.convs[l].out_h();
        if l + 1 == self.convs.len() {
            return Window {
                y0: 0,
                y1: side,
                x0: 0,
                x1: side,
                row: 0,
            };
        }
        let reach = 2 * (l + 2);
        let (ay, ax) = (usize::from(a.y), usize::from(a.x));
        Window {
            y0: ay.saturating_sub(reach),
            y1: (ay + 3).min(side),
            x0: ax.saturating_sub(reach),
            x1: (ax + 3).min(side),
            row: 0,
        }
    }

    fn background(&self, params: &[f32], goal: Cell, scratch: &mut Vec<f32>) -> Background {
        let mut input = vec![0.0; self.in_len()];
        self.encode_one(None, goal, &mut input);
        let mut acts: Vec<Vec<f32>> = Vec::with_capacity(self.convs.len());
        let mut pre1 = Vec::new();
        for (l, conv) in self.convs.iter().enumerate() {
            let mut out = vec![0.0; conv.out_len()];
            let src: &[f32] = if l == 0 { &input } else { &acts[l - 1] };
            conv.forward(params, src, 1, &mut out, scratch);
            if l == 0 {
                pre1 = out.clone();
            }
            activation::relu(&mut out);
            acts.push(out);
        }
        Background {
            goal,
            input,
            pre1,
            acts,
        }
    }

    /// Exact local forward pass (see the module docs); returns `[batch, n_actions]`.
    ///
    /// `version` identifies the parameter values: while it is `Some(v)` and unchanged, the
    /// per-goal backgrounds of the previous call are reused. Pass `None` to recompute.
    pub fn forward_local<'c>(
        &self,
        params: &[f32],
        version: Option<u64>,
        inputs: &[GridInput],
        cache: &'c mut LocalCache,
    ) -> &'c [f32] {
        if version.is_none() || cache.version != version {
            cache.backgrounds.clear();
            cache.version = version;
        }
        let b = inputs.len();
        cache.batch = b;
        cache.agents.clear();
        cache.sample_bg.clear();
        for inp in inputs {
            let idx = match cache.backgrounds.iter().position(|bg| bg.goal == inp.goal) {
                Some(i) => i,
                None => {
                    let bg = self.background(params, inp.goal, &mut cache.scratch);
                    cache.backgrounds.push(bg);
                    cache.backgrounds.len() - 1
                }
            };
            cache.sample_bg.push(idx);
            cache.agents.push(inp.agent);
        }
        let nc = self.convs.len();
        cache.maps.resize(nc, Vec::new());
        cache.regions.resize(nc, Vec::new());
        cache.windows.resize(nc, Vec::new());
        for l in 0..nc {
            self.lay_out_windows(l, cache);
            let mut maps = std::mem::take(&mut cache.maps[l]);
            self.copy_backgrounds(l, cache, &mut maps);
            if l == 0 {
                self.first_layer_windows(params, cache, &mut maps);
            } else {
                self.window_conv(params, l, cache, &mut maps);
            }
            cache.maps[l] = maps;
        }
        let flat = std::mem::take(&mut cache.maps[nc - 1]);
        self.tail_forward(params, &flat, b, &mut cache.tail);
        cache.maps[nc - 1] = flat;
        &cache.tail.out
    }

    /// Layer `l`'s output windows and stored regions of every sample, with their row
    /// offsets (windows: into the per-row buffers; regions: into `maps[l]`).
    fn lay_out_windows(&self, l: usize, cache: &mut LocalCache) {
        let oc = self.convs[l].out_channels;
        let (mut rows, mut len) = (0, 0);
        cache.windows[l].clear();
        cache.regions[l].clear();
        for &a in &cache.agents {
            let mut w = self.window(l, a);
            w.row = rows;
            rows += w.len();
            cache.windows[l].push(w);
            let mut r = self.region(l, a);
            r.row = len;
            len += oc * r.len();
            cache.regions[l].push(r);
        }
    }

    /// Fills every sample's stored region of layer `l` with its background's activations.
    fn copy_backgrounds(&self, l: usize, cache: &LocalCache, maps: &mut Vec<f32>) {
        let conv = &self.convs[l];
        let side = conv.out_h();
        let npos = side * side;
        let regions = &cache.regions[l];
        let len = regions
            .last()
            .map_or(0, |r| r.row + conv.out_channels * r.len());
        maps.resize(len, 0.0);
        for (i, reg) in regions.iter().enumerate() {
            let bg = &cache.backgrounds[cache.sample_bg[i]].acts[l];
            let rw = reg.x1 - reg.x0;
            for c in 0..conv.out_channels {
                for y in reg.y0..reg.y1 {
                    let dst = reg.at(c, y, reg.x0);
                    let src = c * npos + y * side + reg.x0;
                    maps[dst..dst + rw].copy_from_slice(&bg[src..src + rw]);
                }
            }
        }
    }

    /// Conv 1 inside the windows: the background's pre-activation plus the agent's single
    /// tap (the agent map is one-hot), through the ReLU.
    fn first_layer_windows(&self, params: &[f32], cache: &LocalCache, maps: &mut [f32]) {
        let conv = &self.convs[0];
        let side = conv.out_h();
        let npos = side * side;
        let w = conv.weight(params);
        let pl = conv.patch_len();
        for (i, win) in cache.windows[0].iter().enumerate() {
            let bg = &cache.backgrounds[cache.sample_bg[i]];
            let reg = &cache.regions[0][i];
            let a = cache.agents[i];
            let (ay, ax) = (usize::from(a.y), usize::from(a.x));
            for (y, x) in win.positions() {
                let tap = (ay - y) * 3 + (ax - x); // channel 0 (agent map)
                for o in 0..conv.out_channels {
                    let pre = bg.pre1[o * npos + y * side + x] + w[o * pl + tap];
                    maps[reg.at(o, y, x)] = pre.max(0.0);
                }
            }
        }
    }

    /// Conv layer `l ≥ 1` inside the windows: im2col of the lower layer's stored regions,
    /// one GEMM with the weight, bias and ReLU, written into the stored regions of `maps`.
    ///
    /// The im2col rows are built and multiplied a few samples at a time
    /// ([`WINDOW_CHUNK_ROWS`]), so they stay in cache; every output row is its own dot
    /// products, so the chunking leaves each value as one GEMM over all rows gives it.
    fn window_conv(&self, params: &[f32], l: usize, cache: &mut LocalCache, maps: &mut [f32]) {
        let conv = &self.convs[l];
        let (oc, pl) = (conv.out_channels, conv.patch_len());
        let bias = conv.bias(params);
        let (mut cols, mut pre) = (
            std::mem::take(&mut cache.cols),
            std::mem::take(&mut cache.pre),
        );
        let windows = &cache.windows[l];
        for (samples, span) in window_chunks(windows) {
            let (row0, rows) = (span.start, span.len());
            cols.resize(rows * pl, 0.0);
            for i in samples.clone() {
                let win = &windows[i];
                let (view, src, reg) = self.lower_region(l, cache, i);
                for (k, (y, x)) in win.positions().enumerate() {
                    let r = win.row - row0 + k;
                    let row = &mut cols[r * pl..(r + 1) * pl];
                    view.patch_row(src, y - reg.y0, x - reg.x0, row);
                }
            }
            pre.resize(rows * oc, 0.0);
            gemm(
                1.0,
                MatRef::row_major(&cols, rows, pl),
                MatRef::row_major(conv.weight(params), oc, pl).t(),
                0.0,
                MatMut::row_major(&mut pre, rows, oc),
            );
            for i in samples {
                let (win, reg) = (&windows[i], &cache.regions[l][i]);
                for (k, (y, x)) in win.positions().enumerate() {
                    let r = win.row - row0 + k;
                    for o in 0..oc {
                        maps[reg.at(o, y, x)] = (pre[r * oc + o] + bias[o]).max(0.0);
                    }
                }
            }
        }
        cache.cols = cols;
        cache.pre = pre;
    }

    /// The im2col row of conv layer `l ≥ 1` at output `(y, x)` of sample `i` less the
    /// background's: `s − b` at the taps inside the sample's lower window, and `0` at the
    /// others, where the sample's stored activations are copies of the background's (so
    /// `s − b` is `+0.0` there too).
    fn delta_patch(&self, l: usize, c: &LocalCache, i: usize, y: usize, x: usize, row: &mut [f32]) {
        let lower = &self.convs[l - 1];
        let side = lower.out_h();
        let npos = side * side;
        let (lwin, reg) = (c.windows[l - 1][i], c.regions[l - 1][i]);
        let (act, bg) = (&c.maps[l - 1], &c.backgrounds[c.sample_bg[i]].acts[l - 1]);
        row.fill(0.0);
        let (kys, kxs) = lwin.taps_inside(y, x);
        for (ch, taps) in row.chunks_exact_mut(9).enumerate() {
            for ky in kys.clone() {
                for kx in kxs.clone() {
                    let (qy, qx) = (y + ky, x + kx);
                    taps[ky * 3 + kx] = act[reg.at(ch, qy, qx)] - bg[ch * npos + qy * side + qx];
                }
            }
        }
    }

    /// What conv layer `l ≥ 1` reads of sample `i`: a descriptor of the conv over the
    /// sample's stored region of layer `l − 1` (its shape as the input), that region's
    /// activations, and the region (im2col row `(y, x)` is the view's `(y − y0, x − x0)`).
    fn lower_region<'c>(
        &self,
        l: usize,
        c: &'c LocalCache,
        i: usize,
    ) -> (Conv2d, &'c [f32], Window) {
        let conv = &self.convs[l];
        let reg = c.regions[l - 1][i];
        let view = Conv2d {
            in_h: reg.y1 - reg.y0,
            in_w: reg.x1 - reg.x0,
            ..conv.clone()
        };
        let src = &c.maps[l - 1][reg.row..reg.row + conv.in_channels * reg.len()];
        (view, src, reg)
    }

    /// Exact local backward pass: accumulates the parameter gradient of `Σ dout · out`
    /// into `grads`. Must follow [`ConvQNet::forward_local`] on the same cache.
    pub fn backward_local(
        &self,
        params: &[f32],
        cache: &mut LocalCache,
        dout: &[f32],
        grads: &mut [f32],
    ) {
        let b = cache.batch;
        let nc = self.convs.len();
        let nbg = cache.backgrounds.len();
        let top = &self.convs[nc - 1];
        let tol = top.out_len();
        cache.g_dense.resize(b * tol, 0.0);
        let mut g_dense = std::mem::take(&mut cache.g_dense);
        self.tail_backward(
            params,
            &cache.maps[nc - 1],
            b,
            dout,
            grads,
            &mut cache.tail,
            &mut g_dense,
        );
        activation::relu_backward(&cache.maps[nc - 1], &mut g_dense);
        // Summed gradient maps per background, and window rows of the top layer.
        cache.sum_g.resize(nbg, Vec::new());
        for s in cache.sum_g.iter_mut() {
            s.clear();
            s.resize(tol, 0.0);
        }
        for i in 0..b {
            let s = &mut cache.sum_g[cache.sample_bg[i]];
            for (t, v) in s.iter_mut().zip(&g_dense[i * tol..(i + 1) * tol]) {
                *t += v;
            }
        }
        {
            let side = top.out_h();
            let npos = side * side;
            let oc = top.out_channels;
            let wins = &cache.windows[nc - 1];
            let rows: usize = wins.iter().map(Window::len).sum();
            cache.g_rows.resize(rows * oc, 0.0);
            for (i, win) in wins.iter().enumerate() {
                for (k, (y, x)) in win.positions().enumerate() {
                    for o in 0..oc {
                        cache.g_rows[(win.row + k) * oc + o] =
                            g_dense[i * tol + o * npos + y * side + x];
                    }
                }
            }
        }
        cache.g_dense = g_dense;

        for l in (0..nc).rev() {
            let conv = &self.convs[l];
            let oc = conv.out_channels;
            let pl = conv.patch_len();
            let rows: usize = cache.windows[l].iter().map(Window::len).sum();
            // (a) Dense part with the summed gradient map; also convᵀ of it for layer l−1.
            cache.sum_g_next.resize(nbg, Vec::new());
            for bgi in 0..nbg {
                let bg = &cache.backgrounds[bgi];
                let input: &[f32] = if l == 0 { &bg.input } else { &bg.acts[l - 1] };
                let dx = if l == 0 {
                    None
                } else {
                    let next = &mut cache.sum_g_next[bgi];
                    next.resize(self.convs[l - 1].out_len(), 0.0);
                    Some(&mut next[..])
                };
                conv.backward(
                    params,
                    input,
                    &cache.sum_g[bgi],
                    1,
                    grads,
                    dx,
                    &mut cache.scratch,
                );
            }
            // (b) Window corrections to the weight gradient.
            let wrange = conv.offset..conv.offset + oc * pl;
            if l == 0 {
                for (i, win) in cache.windows[0].iter().enumerate() {
                    let a = cache.agents[i];
                    let (ay, ax) = (usize::from(a.y), usize::from(a.x));
                    for (k, (y, x)) in win.positions().enumerate() {
                        let tap = (ay - y) * 3 + (ax - x);
                        for o in 0..oc {
                            grads[wrange.start + o * pl + tap] +=
                                cache.g_rows[(win.row + k) * oc + o];
                        }
                    }
                }
                break;
            }
            // Δcols = the windows' im2col rows less the background's at the same places.
            {
                let mut cols = std::mem::take(&mut cache.cols);
                cols.resize(rows * pl, 0.0);
                for (i, win) in cache.windows[l].iter().enumerate() {
                    for (k, (y, x)) in win.positions().enumerate() {
                        let row = &mut cols[(win.row + k) * pl..(win.row + k + 1) * pl];
                        self.delta_patch(l, cache, i, y, x, row);
                    }
                }
                gemm(
                    1.0,
                    MatRef::row_major(&cache.g_rows, rows, oc).t(),
                    MatRef::row_major(&cols, rows, pl),
                    1.0,
                    MatMut::row_major(&mut grads[wrange.clone()], oc, pl),
                );
                cache.cols = cols;
            }
            // (c) Propagate the window gradients to layer l−1.
            self.propagate_windows(params, l, cache);
            std::mem::swap(&mut cache.sum_g, &mut cache.sum_g_next);
            std::mem::swap(&mut cache.g_rows, &mut cache.g_rows_next);
        }
    }

    /// Step (c) of [`ConvQNet::backward_local`] for conv layer `l ≥ 1`: each sample's
    /// window gradient rows (`g_rows`) through convᵀ into the lower layer's window, masked
    /// by that sample's ReLU there (`g_rows_next`), and the background mask's corrections
    /// added to the summed map below (`sum_g_next`, whose dense part is already in place).
    ///
    /// `dcols = g_rows · W` is computed with W's columns in tap-major order (`tap · C + c`
    /// rather than PyTorch's `c · 9 + tap`): a permutation of the product's columns, each
    /// element summed in the same order, so the values are those of the channel-major
    /// product; it lets the scatter below add 16 contiguous channels at a time into a
    /// channel-last map of the lower window. `dcols` is built a chunk of windows at a time,
    /// as the forward's im2col is.
    fn propagate_windows(&self, params: &[f32], l: usize, cache: &mut LocalCache) {
        let conv = &self.convs[l];
        let (oc, pl) = (conv.out_channels, conv.patch_len());
        let loc = self.convs[l - 1].out_channels;
        tap_major(conv.weight(params), oc, loc, &mut cache.w_taps);
        // Dense part of the summed map below: background mask ⊙ convᵀ(Σ g).
        for (bg, next) in cache.backgrounds.iter().zip(&mut cache.sum_g_next) {
            activation::relu_backward(&bg.acts[l - 1], next);
        }
        let lrows: usize = cache.windows[l - 1].iter().map(Window::len).sum();
        cache.g_rows_next.resize(lrows * loc, 0.0);
        let mut dcols = std::mem::take(&mut cache.dcols);
        for (samples, span) in window_chunks(&cache.windows[l]) {
            let (row0, rows) = (span.start, span.len());
            dcols.resize(rows * pl, 0.0);
            gemm(
                1.0,
                MatRef::row_major(&cache.g_rows[span.start * oc..span.end * oc], rows, oc),
                MatRef::row_major(&cache.w_taps, oc, pl),
                0.0,
                MatMut::row_major(&mut dcols, rows, pl),
            );
            for i in samples {
                let win = cache.windows[l][i];
                let drows = &dcols[(win.row - row0) * pl..(win.row - row0 + win.len()) * pl];
                self.window_to_lower(l, i, drows, cache);
            }
        }
        cache.dcols = dcols;
    }

    /// One sample's part of [`ConvQNet::propagate_windows`]: `drows` (its window's rows of
    /// `dcols`) through convᵀ into the lower window, masked by its ReLU into `g_rows_next`,
    /// and where its mask differs from the background's, into the summed map below.
    fn window_to_lower(&self, l: usize, i: usize, drows: &[f32], cache: &mut LocalCache) {
        let lower = &self.convs[l - 1];
        let (lside, loc) = (lower.out_h(), lower.out_channels);
        let lnpos = lside * lside;
        let lwin = cache.windows[l - 1][i];
        let c_map = &mut cache.tmp_map;
        scatter_taps(&cache.windows[l][i], drows, &lwin, loc, c_map);
        let reg = cache.regions[l - 1][i];
        let act = &cache.maps[l - 1];
        let bgi = cache.sample_bg[i];
        let bg_act = &cache.backgrounds[bgi].acts[l - 1];
        let next = &mut cache.sum_g_next[bgi];
        for (k, (y, x)) in lwin.positions().enumerate() {
            let cm = &c_map[k * loc..(k + 1) * loc];
            let g = &mut cache.g_rows_next[(lwin.row + k) * loc..(lwin.row + k + 1) * loc];
            for (c, (&cv, g)) in cm.iter().zip(g).enumerate() {
                let idx = c * lnpos + y * lside + x;
                let m = act[reg.at(c, y, x)] > 0.0;
                let mb = bg_act[idx] > 0.0;
                *g = if m { cv } else { 0.0 };
                match (m, mb) {
                    (true, false) => next[idx] += cv,
                    (false, true) => next[idx] -= cv,
                    _ => {}
                }
            }
        }
    }

    /// Forward with the configured path, dispatching to the dense or local cache.
    pub fn forward<'c>(
        &self,
        params: &[f32],
        version: Option<u64>,
        inputs: &[GridInput],
        cache: &'c mut NetCache,
    ) -> &'c [f32] {
        match cache {
            NetCache::Local(c) => self.forward_local(params, version, inputs, c),
            NetCache::Dense(c) => self.forward_dense(params, inputs, c),
        }
    }

    /// Backward matching [`ConvQNet::forward`].
    pub fn backward(&self, params: &[f32], cache: &mut NetCache, dout: &[f32], grads: &mut [f32]) {
        match cache {
            NetCache::Local(c) => self.backward_local(params, c, dout, grads),
            NetCache::Dense(c) => self.backward_dense(params, c, dout, grads),
        }
    }
}

/// The cache of whichever evaluation path a network uses.
#[derive(Clone, Debug)]
pub enum NetCache {
    /// For [`ConvQNet::forward_local`].
    Local(Box<LocalCache>),
    /// For [`ConvQNet::forward_dense`].
    Dense(Box<DenseCache>),
}

impl Default for NetCache {
    fn default() -> Self {
        NetCache::Local(Box::default())
    }
}

impl NetCache {
    /// An empty cache for `evaluation`.
    pub fn new(evaluation: Evaluation) -> Self {
        match evaluation {
            Evaluation::Local => NetCache::Local(Box::default()),
            Evaluation::Dense => NetCache::Dense(Box::default()),
        }
    }
}

/// Rows of im2col (and of its gradient) the local path builds per GEMM: about 300 KB of
/// `f32` at 144 taps, which stays in L2 between being written and being packed.
const WINDOW_CHUNK_ROWS: usize = 512;

/// The windows in chunks of about [`WINDOW_CHUNK_ROWS`] rows: each chunk's windows (at
/// least one) and the rows they cover.
fn window_chunks(windows: &[Window]) -> Vec<(Range<usize>, Range<usize>)> {
    let mut chunks = Vec::new();
    let mut first = 0;
    while first < windows.len() {
        let row0 = windows[first].row;
        let mut end = first + 1;
        while end < windows.len() && windows[end].row - row0 < WINDOW_CHUNK_ROWS {
            end += 1;
        }
        let last = &windows[end - 1];
        chunks.push((first..end, row0..last.row + last.len()));
        first = end;
    }
    chunks
}

/// A 3×3 conv weight `[out, in · 9]` (PyTorch's `c · 9 + tap` columns) with its columns
/// reordered to `tap · in + c`, into `out`.
fn tap_major(w: &[f32], n_out: usize, n_in: usize, out: &mut Vec<f32>) {
    out.resize(n_out * n_in * 9, 0.0);
    for (src, dst) in w.chunks_exact(n_in * 9).zip(out.chunks_exact_mut(n_in * 9)) {
        for c in 0..n_in {
            for tap in 0..9 {
                dst[tap * n_in + c] = src[c * 9 + tap];
            }
        }
    }
}

/// convᵀ of one sample's window gradient, restricted to the lower window: `drows` holds
/// `win`'s rows of `dcols` (tap-major columns, `n_in` channels), and `c_map` receives
/// `[y − lwin.y0][x − lwin.x0][c]`. Each element sums its contributions in the order of
/// `win`'s positions, as a channel-major scatter would.
fn scatter_taps(win: &Window, drows: &[f32], lwin: &Window, n_in: usize, c_map: &mut Vec<f32>) {
    let lw = lwin.x1 - lwin.x0;
    c_map.clear();
    c_map.resize(lwin.len() * n_in, 0.0);
    let pl = 9 * n_in;
    for (k, (y, x)) in win.positions().enumerate() {
        let drow = &drows[k * pl..(k + 1) * pl];
        let (kys, kxs) = lwin.taps_inside(y, x);
        for ky in kys {
            let qy = y + ky - lwin.y0;
            for kx in kxs.clone() {
                let at = (qy * lw + x + kx - lwin.x0) * n_in;
                let src = &drow[(ky * 3 + kx) * n_in..(ky * 3 + kx + 1) * n_in];
                for (d, s) in c_map[at..at + n_in].iter_mut().zip(src) {
                    *d += s;
                }
            }
        }
    }
}
