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
    fn contains(&self, y: usize, x: usize) -> bool {
        (self.y0..self.y1).contains(&y) && (self.x0..self.x1).contains(&x)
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
    cols: Vec<Vec<f32>>,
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
        cache.cols.resize(nc, Vec::new());
        for l in 0..nc {
            let conv = &self.convs[l];
            let side = conv.out_h();
            let npos = side * side;
            let mut windows = std::mem::take(&mut cache.windows[l]);
            windows.clear();
            let mut rows = 0;
            for &a in &cache.agents {
                let mut w = self.window(l, a);
                w.row = rows;
                rows += w.len();
                windows.push(w);
            }
            let oc = conv.out_channels;
            let mut regions = std::mem::take(&mut cache.regions[l]);
            regions.clear();
            let mut len = 0;
            for &a in &cache.agents {
                let mut r = self.region(l, a);
                r.row = len;
                len += oc * r.len();
                regions.push(r);
            }
            let mut maps = std::mem::take(&mut cache.maps[l]);
            maps.resize(len, 0.0);
            for (i, reg) in regions.iter().enumerate() {
                let bg = &cache.backgrounds[cache.sample_bg[i]].acts[l];
                let rw = reg.x1 - reg.x0;
                for c in 0..oc {
                    for y in reg.y0..reg.y1 {
                        let dst = reg.row + (c * (reg.y1 - reg.y0) + (y - reg.y0)) * rw;
                        let src = c * npos + y * side + reg.x0;
                        maps[dst..dst + rw].copy_from_slice(&bg[src..src + rw]);
                    }
                }
            }
            let at = |reg: &Window, c: usize, y: usize, x: usize| {
                reg.row + (c * (reg.y1 - reg.y0) + (y - reg.y0)) * (reg.x1 - reg.x0) + (x - reg.x0)
            };
            if l == 0 {
                // Conv 1: background pre-activation plus the agent's single tap.
                let w = conv.weight(params);
                let pl = conv.patch_len();
                for (i, win) in windows.iter().enumerate() {
                    let bg = &cache.backgrounds[cache.sample_bg[i]];
                    let a = cache.agents[i];
                    let (ay, ax) = (usize::from(a.y), usize::from(a.x));
                    for (y, x) in win.positions() {
                        let tap = (ay - y) * 3 + (ax - x); // channel 0 (agent map)
                        for o in 0..conv.out_channels {
                            let pre = bg.pre1[o * npos + y * side + x] + w[o * pl + tap];
                            maps[at(&regions[i], o, y, x)] = pre.max(0.0);
                        }
                    }
                }
            } else {
                let pl = conv.patch_len();
                let prev = &cache.maps[l - 1];
                let cols = &mut cache.cols[l];
                cols.resize(rows * pl, 0.0);
                for (i, win) in windows.iter().enumerate() {
                    // Read the lower layer's stored region through a descriptor of its shape.
                    let reg = cache.regions[l - 1][i];
                    let view = Conv2d {
                        in_h: reg.y1 - reg.y0,
                        in_w: reg.x1 - reg.x0,
                        ..conv.clone()
                    };
                    let src = &prev[reg.row..reg.row + conv.in_channels * reg.len()];
                    for (k, (y, x)) in win.positions().enumerate() {
                        let r = win.row + k;
                        view.patch_row(
                            src,
                            y - reg.y0,
                            x - reg.x0,
                            &mut cols[r * pl..(r + 1) * pl],
                        );
                    }
                }
                cache.pre.resize(rows * oc, 0.0);
                gemm(
                    1.0,
                    MatRef::row_major(cols, rows, pl),
                    MatRef::row_major(conv.weight(params), oc, pl).t(),
                    0.0,
                    MatMut::row_major(&mut cache.pre, rows, oc),
                );
                let bias = conv.bias(params);
                for (i, win) in windows.iter().enumerate() {
                    for (k, (y, x)) in win.positions().enumerate() {
                        let r = win.row + k;
                        for o in 0..oc {
                            let v = cache.pre[r * oc + o] + bias[o];
                            maps[at(&regions[i], o, y, x)] = v.max(0.0);
                        }
                    }
                }
            }
            cache.maps[l] = maps;
            cache.regions[l] = regions;
            cache.windows[l] = windows;
        }
        let flat = std::mem::take(&mut cache.maps[nc - 1]);
        self.tail_forward(params, &flat, b, &mut cache.tail);
        cache.maps[nc - 1] = flat;
        &cache.tail.out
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
            // Δcols = cols − background cols (in place; cols are not needed afterwards).
            {
                let cols = &mut cache.cols[l];
                cache.tmp_map.resize(pl, 0.0);
                for (i, win) in cache.windows[l].iter().enumerate() {
                    let bg = &cache.backgrounds[cache.sample_bg[i]];
                    for (k, (y, x)) in win.positions().enumerate() {
                        conv.patch_row(&bg.acts[l - 1], y, x, &mut cache.tmp_map);
                        let r = win.row + k;
                        for (c, t) in cols[r * pl..(r + 1) * pl].iter_mut().zip(&cache.tmp_map) {
                            *c -= t;
                        }
                    }
                }
                gemm(
                    1.0,
                    MatRef::row_major(&cache.g_rows, rows, oc).t(),
                    MatRef::row_major(cols, rows, pl),
                    1.0,
                    MatMut::row_major(&mut grads[wrange.clone()], oc, pl),
                );
            }
            // (c) Propagate the window gradients to layer l−1.
            cache.dcols.resize(rows * pl, 0.0);
            gemm(
                1.0,
                MatRef::row_major(&cache.g_rows, rows, oc),
                MatRef::row_major(conv.weight(params), oc, pl),
                0.0,
                MatMut::row_major(&mut cache.dcols, rows, pl),
            );
            let lower = &self.convs[l - 1];
            let (lside, loc) = (lower.out_h(), lower.out_channels);
            let lnpos = lside * lside;
            let lol = lower.out_len();
            // Dense part of the summed map below: background mask ⊙ convᵀ(Σ g).
            for bgi in 0..nbg {
                let bg_act = &cache.backgrounds[bgi].acts[l - 1];
                let next = &mut cache.sum_g_next[bgi];
                activation::relu_backward(bg_act, next);
            }
            let lrows: usize = cache.windows[l - 1].iter().map(Window::len).sum();
            cache.g_rows_next.resize(lrows * loc, 0.0);
            cache.tmp_map.resize(lol, 0.0);
            for i in 0..b {
                let win = cache.windows[l][i];
                let lwin = cache.windows[l - 1][i];
                // convᵀ of this sample's window gradient, restricted to the lower window.
                let c_map = &mut cache.tmp_map;
                for (y, x) in lwin.positions() {
                    for c in 0..loc {
                        c_map[c * lnpos + y * lside + x] = 0.0;
                    }
                }
                for (k, (y, x)) in win.positions().enumerate() {
                    let drow = &cache.dcols[(win.row + k) * pl..(win.row + k + 1) * pl];
                    for c in 0..loc {
                        for ky in 0..3 {
                            let qy = y + ky;
                            for kx in 0..3 {
                                let qx = x + kx;
                                if lwin.contains(qy, qx) {
                                    c_map[c * lnpos + qy * lside + qx] += drow[c * 9 + ky * 3 + kx];
                                }
                            }
                        }
                    }
                }
                let bgi = cache.sample_bg[i];
                let reg = cache.regions[l - 1][i];
                let act = &cache.maps[l - 1];
                let bg_act = &cache.backgrounds[bgi].acts[l - 1];
                let next = &mut cache.sum_g_next[bgi];
                let (rh, rw) = (reg.y1 - reg.y0, reg.x1 - reg.x0);
                for (k, (y, x)) in lwin.positions().enumerate() {
                    for c in 0..loc {
                        let idx = c * lnpos + y * lside + x;
                        let cv = c_map[idx];
                        let m = act[reg.row + (c * rh + (y - reg.y0)) * rw + (x - reg.x0)] > 0.0;
                        let mb = bg_act[idx] > 0.0;
                        cache.g_rows_next[(lwin.row + k) * loc + c] = if m { cv } else { 0.0 };
                        match (m, mb) {
                            (true, false) => next[idx] += cv,
                            (false, true) => next[idx] -= cv,
                            _ => {}
                        }
                    }
                }
            }
            std::mem::swap(&mut cache.sum_g, &mut cache.sum_g_next);
            std::mem::swap(&mut cache.g_rows, &mut cache.g_rows_next);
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
