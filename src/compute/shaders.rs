//! The WGSL sources (`shaders/*.wgsl`) and the prelude Rust generates for them, so sizes,
//! codes and the per-dispatch parameter struct are written once, here.

use super::program::Act;

/// Threads per workgroup along x in every kernel.
pub const WORKGROUP: u32 = 64;

/// Samples and outputs per workgroup of `linear.wgsl` (8 × 8 invocations, 8 × 8 each).
pub const LINEAR_TILE: u32 = 64;

/// The most samples for which a linear layer runs `linear_rows` (one output per invocation)
/// instead of the tiled `linear`, whose tiles would be mostly idle.
pub const LINEAR_ROWS_MAX: u32 = 16;

/// Output channels per workgroup of `conv2d.wgsl` (each invocation holds one position's).
pub const CONV_CHANNELS: u32 = 8;

// `linear.wgsl` lays its workgroup out as 8 × 8 invocations of 8 × 8 outputs; `conv2d.wgsl`
// holds its channels as two `vec4`s.
const _: () = assert!(WORKGROUP == 64 && LINEAR_TILE == 64 && CONV_CHANNELS == 8);

/// The agent-cell word meaning "no agent" (the background map of the local evaluation).
pub const NO_CELL: u32 = u32::MAX;

/// A shader file.
#[derive(Clone, Copy, Debug)]
pub struct ShaderFile {
    /// File name under `shaders/`.
    pub file: &'static str,
    /// Its source, without the prelude.
    pub source: &'static str,
    /// Its entry points.
    pub entry_points: &'static [&'static str],
    /// The prelude it is compiled after.
    pub prelude: Prelude,
}

/// Which generated prelude a shader file is compiled after.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prelude {
    /// The evaluator's ([`prelude`]): `struct Op`, weights, arena, inputs, outputs.
    Evaluate,
    /// The training tapes' ([`train_prelude`]): `struct TapeParams`, state, replay.
    Train,
}

/// Every shader file. A test fails if `shaders/` holds a `.wgsl` file not listed here.
pub const SHADERS: &[ShaderFile] = &[
    ShaderFile {
        file: "input.wgsl",
        source: include_str!("../../shaders/input.wgsl"),
        entry_points: &["encode_grid", "load_dense"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "conv2d.wgsl",
        source: include_str!("../../shaders/conv2d.wgsl"),
        entry_points: &["conv2d"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "linear.wgsl",
        source: include_str!("../../shaders/linear.wgsl"),
        entry_points: &["linear", "linear_rows"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "layer_norm.wgsl",
        source: include_str!("../../shaders/layer_norm.wgsl"),
        entry_points: &["layer_norm"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "pointwise.wgsl",
        source: include_str!("../../shaders/pointwise.wgsl"),
        entry_points: &["map", "store"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "heads.wgsl",
        source: include_str!("../../shaders/heads.wgsl"),
        entry_points: &["row_max", "twin_min"],
        prelude: Prelude::Evaluate,
    },
    ShaderFile {
        file: "train.wgsl",
        source: include_str!("../../shaders/train.wgsl"),
        entry_points: TrainKernel::ENTRY_POINTS,
        prelude: Prelude::Train,
    },
];

/// The file of the training kernels in [`SHADERS`].
pub const TRAIN_SHADER: usize = 6;

/// One GPU pipeline per operation kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// `input.wgsl: encode_grid`.
    EncodeGrid,
    /// `input.wgsl: load_dense`.
    LoadDense,
    /// `conv2d.wgsl: conv2d`.
    Conv2d,
    /// `linear.wgsl: linear`.
    Linear,
    /// `linear.wgsl: linear_rows`.
    LinearRows,
    /// `layer_norm.wgsl: layer_norm`.
    LayerNorm,
    /// `pointwise.wgsl: map`.
    Map,
    /// `pointwise.wgsl: store`.
    Store,
    /// `heads.wgsl: row_max`.
    RowMax,
    /// `heads.wgsl: twin_min`.
    TwinMin,
}

impl Kernel {
    /// Every kernel.
    pub const ALL: [Kernel; 10] = [
        Kernel::EncodeGrid,
        Kernel::LoadDense,
        Kernel::Conv2d,
        Kernel::Linear,
        Kernel::LinearRows,
        Kernel::LayerNorm,
        Kernel::Map,
        Kernel::Store,
        Kernel::RowMax,
        Kernel::TwinMin,
    ];

    /// Its shader file and entry point.
    pub fn source(self) -> (&'static ShaderFile, &'static str) {
        let (file, entry) = match self {
            Kernel::EncodeGrid => (0, "encode_grid"),
            Kernel::LoadDense => (0, "load_dense"),
            Kernel::Conv2d => (1, "conv2d"),
            Kernel::Linear => (2, "linear"),
            Kernel::LinearRows => (2, "linear_rows"),
            Kernel::LayerNorm => (3, "layer_norm"),
            Kernel::Map => (4, "map"),
            Kernel::Store => (4, "store"),
            Kernel::RowMax => (5, "row_max"),
            Kernel::TwinMin => (5, "twin_min"),
        };
        (&SHADERS[file], entry)
    }
}

/// The parameters of one dispatch, as the shaders' `struct Op` (see [`prelude`]). Offsets
/// and strides are in floats (words for the input).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct OpParams {
    /// Source offset in the arena.
    pub src: u32,
    /// Destination offset (arena, or output buffer for `store`).
    pub dst: u32,
    /// Floats between consecutive samples in the source.
    pub src_stride: u32,
    /// Floats between consecutive samples in the destination.
    pub dst_stride: u32,
    /// Samples in this chunk.
    pub batch: u32,
    /// Index of the chunk's first sample in the job.
    pub sample0: u32,
    /// The job's first word in the input buffer (first output float for `store`).
    pub in_base: u32,
    /// Input width (features, channels or columns).
    pub in_dim: u32,
    /// Output width (features or channels).
    pub out_dim: u32,
    /// Weight offset.
    pub w_off: u32,
    /// Activation code ([`Act::code`]).
    pub act: u32,
    /// Input height (convolution).
    pub h: u32,
    /// Input width (convolution).
    pub w: u32,
    /// Kernel side (convolution).
    pub kernel: u32,
    /// Extra column offset (`store`: output column; `twin_min`: the second head).
    pub aux: u32,
    /// Extra constant (LayerNorm ε, the sigmoid's shift).
    pub f0: f32,
}

/// Field names of [`OpParams`], in order, with their WGSL types.
const OP_FIELDS: [(&str, &str); 16] = [
    ("src", "u32"),
    ("dst", "u32"),
    ("src_stride", "u32"),
    ("dst_stride", "u32"),
    ("batch", "u32"),
    ("sample0", "u32"),
    ("in_base", "u32"),
    ("in_dim", "u32"),
    ("out_dim", "u32"),
    ("w_off", "u32"),
    ("act", "u32"),
    ("h", "u32"),
    ("w", "u32"),
    ("kernel", "u32"),
    ("aux", "u32"),
    ("f0", "f32"),
];

const _: () = assert!(std::mem::size_of::<OpParams>() == 4 * OP_FIELDS.len());

/// The WGSL every shader file is compiled after: constants (workgroup and tile sizes), `struct Op`, the five bindings
/// and `activate`.
pub fn prelude() -> String {
    let fields: String = OP_FIELDS
        .iter()
        .map(|(n, t)| format!("    {n}: {t},\n"))
        .collect();
    let act = |a: Act| a.code();
    format!(
        "// Generated by risc::compute::shaders::prelude.\n\
         const WG: u32 = {WORKGROUP}u;\n\
         const LIN_TILE: u32 = {LINEAR_TILE}u;\n\
         const CONV_OUT: u32 = {CONV_CHANNELS}u;\n\
         const NO_CELL: u32 = {NO_CELL}u;\n\
         struct Op {{\n{fields}}}\n\
         @group(0) @binding(0) var<storage, read> weights: array<f32>;\n\
         @group(0) @binding(1) var<storage, read_write> arena: array<f32>;\n\
         @group(0) @binding(2) var<uniform> op: Op;\n\
         @group(0) @binding(3) var<storage, read> inputs: array<u32>;\n\
         @group(0) @binding(4) var<storage, read_write> outputs: array<f32>;\n\
         {MATH}{TILE_MATH}\
         fn activate(x: f32, act: u32) -> f32 {{\n\
         \x20   switch act {{\n\
         \x20       case {relu}u: {{ return max(x, 0.0); }}\n\
         \x20       case {tanh}u: {{ return tanh_accurate(x); }}\n\
         \x20       case {sig}u: {{ return 1.0 / (1.0 + exp(-(x - op.f0))); }}\n\
         \x20       case {cos}u: {{ return half_cosine(x); }}\n\
         \x20       default: {{ return x; }}\n\
         \x20   }}\n\
         }}\n",
        relu = act(Act::Relu),
        tanh = act(Act::Tanh),
        sig = act(Act::ShiftedSigmoid(0.0)),
        cos = act(Act::HalfCosine),
    )
}

/// Accurate replacements for WGSL built-ins whose required precision is too loose for
/// parity with the CPU: `cos` needs only an absolute error of 2⁻¹¹ on [−π, π] (SwiftShader
/// uses that freedom, 1 % off at the small values the success head produces), and `tanh`
/// is specified through `sinh`/`cosh`.
///
/// `half_cosine(x) = (1 − cos x)/2 = sin²(x/2)`: reduce `x/2` by the nearest multiple of π
/// (two-part Cody–Waite constant; the square removes the sign), then an odd degree-11
/// Taylor polynomial on [−π/2, π/2] (truncation below 6·10⁻⁸). `tanh_accurate` uses
/// `exp(−2|x|)`, and `x − x³/3` below 2⁻⁸ where that form would cancel.
const MATH: &str = "fn half_cosine(x: f32) -> f32 {
    let y = 0.5 * x;
    let k = round(y * 0.31830988618379067);
    let r = (y - k * 3.140625) - k * 9.676535897932e-4;
    let r2 = r * r;
    let s = r * (1.0 + r2 * (-1.6666666666666666e-1 + r2 * (8.333333333333333e-3
        + r2 * (-1.984126984126984e-4 + r2 * (2.7557319223985893e-6
        + r2 * -2.505210838544172e-8)))));
    return s * s;
}
fn tanh_accurate(x: f32) -> f32 {
    let a = abs(x);
    if (a < 0.00390625) {
        return x - x * x * x / 3.0;
    }
    let e = exp(-2.0 * min(a, 20.0));
    return sign(x) * (1.0 - e) / (1.0 + e);
}
";

/// The outer product `a ⊗ b` as a matrix whose column `i` is `a[i]·b`: the register tiles of
/// `linear.wgsl` and `train.wgsl` keep their 8 × 8 accumulators as four of these and add one
/// per k step. Every element is `a[i]·b[j]` added to its accumulator, as the scalar loops
/// it replaced computed it; named matrices rather than an indexed array let the compilers
/// keep the accumulators in registers (twice the speed on lavapipe).
const TILE_MATH: &str = "fn outer(a: vec4<f32>, b: vec4<f32>) -> mat4x4<f32> {
    return mat4x4(a.x * b, a.y * b, a.z * b, a.w * b);
}
";

/// The prelude followed by `file`'s source: what is compiled.
pub fn full_source(file: &ShaderFile) -> String {
    let mut s = match file.prelude {
        Prelude::Evaluate => prelude(),
        Prelude::Train => train_prelude(),
    };
    s.push_str(file.source);
    s
}

/// One pipeline per training operation kind (`train.wgsl`'s entry points).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TrainKernel {
    /// `gemm`.
    Gemm,
    /// `col_sum`.
    ColSum,
    /// `layer_norm`.
    LayerNorm,
    /// `layer_norm_dx`.
    LayerNormDx,
    /// `layer_norm_dparams`.
    LayerNormDparams,
    /// `map`.
    Map,
    /// `sample`.
    Sample,
    /// `sample_backward`.
    SampleBackward,
    /// `min_heads`.
    MinHeads,
    /// `min_backward`.
    MinBackward,
    /// `q_target`.
    QTarget,
    /// `success_target`.
    SuccessTarget,
    /// `mse`.
    Mse,
    /// `policy_loss`.
    PolicyLoss,
    /// `alpha_step`.
    AlphaStep,
    /// `adam`.
    Adam,
    /// `polyak`.
    Polyak,
    /// `gather`.
    Gather,
}

impl TrainKernel {
    /// Every training kernel.
    pub const ALL: [TrainKernel; 18] = [
        TrainKernel::Gemm,
        TrainKernel::ColSum,
        TrainKernel::LayerNorm,
        TrainKernel::LayerNormDx,
        TrainKernel::LayerNormDparams,
        TrainKernel::Map,
        TrainKernel::Sample,
        TrainKernel::SampleBackward,
        TrainKernel::MinHeads,
        TrainKernel::MinBackward,
        TrainKernel::QTarget,
        TrainKernel::SuccessTarget,
        TrainKernel::Mse,
        TrainKernel::PolicyLoss,
        TrainKernel::AlphaStep,
        TrainKernel::Adam,
        TrainKernel::Polyak,
        TrainKernel::Gather,
    ];

    /// The entry points, in [`TrainKernel::ALL`]'s order.
    pub const ENTRY_POINTS: &'static [&'static str] = &[
        "gemm",
        "col_sum",
        "layer_norm",
        "layer_norm_dx",
        "layer_norm_dparams",
        "map",
        "sample",
        "sample_backward",
        "min_heads",
        "min_backward",
        "q_target",
        "success_target",
        "mse",
        "policy_loss",
        "alpha_step",
        "adam",
        "polyak",
        "gather",
    ];

    /// Its entry point.
    pub fn entry_point(self) -> &'static str {
        let i = Self::ALL.iter().position(|&k| k == self).unwrap_or(0);
        Self::ENTRY_POINTS[i]
    }
}

/// Elements per row of the 2-D grid `adam` and `polyak` are dispatched over (vectors longer
/// than the 65 535 workgroups of one dimension).
pub const GRID_X: u32 = WORKGROUP * 1024;

/// The parameters of one training dispatch, as `train.wgsl`'s `struct TapeParams`. Offsets
/// are floats into one seed's state; each kernel's comment says what a field means there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TapeParams {
    /// Rows.
    pub m: u32,
    /// Columns.
    pub n: u32,
    /// Inner dimension.
    pub k: u32,
    /// Operand `a`.
    pub a: u32,
    /// Its row stride.
    pub a_rs: u32,
    /// Its column stride.
    pub a_cs: u32,
    /// Operand `b`.
    pub b: u32,
    /// Its row stride.
    pub b_rs: u32,
    /// Its column stride.
    pub b_cs: u32,
    /// Operand `c`.
    pub c: u32,
    /// Operand `d`.
    pub d: u32,
    /// Operand `e`.
    pub e: u32,
    /// Operand `f`.
    pub f: u32,
    /// Operand `g`.
    pub g: u32,
    /// A function or activation code.
    pub code: u32,
    /// Flag bits.
    pub flags: u32,
    /// Constants.
    pub f0: f32,
    /// Constants.
    pub f1: f32,
    /// Constants.
    pub f2: f32,
    /// Constants.
    pub f3: f32,
    /// Floats between seeds' states.
    pub seed_stride: u32,
    /// Floats between seeds' replays.
    pub replay_stride: u32,
    /// One past the active flag's offset (0: every seed is active).
    pub active_at: u32,
    /// Padding.
    pub pad1: u32,
}

/// Field names of [`TapeParams`], in order, with their WGSL types.
const TAPE_FIELDS: [(&str, &str); 24] = [
    ("m", "u32"),
    ("n", "u32"),
    ("k", "u32"),
    ("a", "u32"),
    ("a_rs", "u32"),
    ("a_cs", "u32"),
    ("b", "u32"),
    ("b_rs", "u32"),
    ("b_cs", "u32"),
    ("c", "u32"),
    ("d", "u32"),
    ("e", "u32"),
    ("f", "u32"),
    ("g", "u32"),
    ("code", "u32"),
    ("flags", "u32"),
    ("f0", "f32"),
    ("f1", "f32"),
    ("f2", "f32"),
    ("f3", "f32"),
    ("seed_stride", "u32"),
    ("replay_stride", "u32"),
    ("active_at", "u32"),
    ("pad1", "u32"),
];

const _: () = assert!(std::mem::size_of::<TapeParams>() == 4 * TAPE_FIELDS.len());

/// Accurate `sin`, `log1p` and `softplus` for the training kernels (WGSL's `sin` needs only
/// an absolute error of 2⁻¹¹; `log(1 + y)` loses `y`'s low bits): `sin` by the reduction and
/// polynomial of `half_cosine`; `log1p` by the `log(u)·y/(u − 1)` correction.
const TRAIN_MATH: &str = "fn sin_poly(r: f32) -> f32 {
    let r2 = r * r;
    return r * (1.0 + r2 * (-1.6666666666666666e-1 + r2 * (8.333333333333333e-3
        + r2 * (-1.984126984126984e-4 + r2 * (2.7557319223985893e-6
        + r2 * -2.505210838544172e-8)))));
}
fn sin_accurate(x: f32) -> f32 {
    let k = round(x * 0.31830988618379067);
    let r = (x - k * 3.140625) - k * 9.676535897932e-4;
    return select(1.0, -1.0, (i32(k) & 1) != 0) * sin_poly(r);
}
fn log1p_accurate(y: f32) -> f32 {
    let u = 1.0 + y;
    if (u == 1.0) {
        return y;
    }
    return log(u) * y / (u - 1.0);
}
fn softplus(x: f32) -> f32 {
    if (x > 20.0) {
        return x;
    }
    return log1p_accurate(exp(x));
}
";

/// The WGSL `train.wgsl` is compiled after: constants, `struct TapeParams`, the three
/// bindings (state, replay, parameters), the accurate math and `activate`.
pub fn train_prelude() -> String {
    let fields: String = TAPE_FIELDS
        .iter()
        .map(|(n, t)| format!("    {n}: {t},\n"))
        .collect();
    let act = |a: Act| a.code();
    format!(
        "// Generated by risc::compute::shaders::train_prelude.\n\
         const WG: u32 = {WORKGROUP}u;\n\
         const TILE: u32 = {LINEAR_TILE}u;\n\
         const GRID_X: u32 = {GRID_X}u;\n\
         const HALF_LOG_2PI: f32 = {half_log_2pi:?};\n\
         const LN_2: f32 = {ln2:?};\n\
         const MIN_POSITIVE: f32 = {min_positive:e};\n\
         struct TapeParams {{\n{fields}}}\n\
         @group(0) @binding(0) var<storage, read_write> state: array<f32>;\n\
         @group(0) @binding(1) var<storage, read> replay: array<f32>;\n\
         @group(0) @binding(2) var<uniform> p: TapeParams;\n\
         {MATH}{TILE_MATH}{TRAIN_MATH}\
         fn inactive(s: u32) -> bool {{\n\
         \x20   return p.active_at != 0u && state[s + p.active_at - 1u] == 0.0;\n\
         }}\n\
         fn activate(x: f32, act: u32) -> f32 {{\n\
         \x20   switch act {{\n\
         \x20       case {relu}u: {{ return max(x, 0.0); }}\n\
         \x20       case {tanh}u: {{ return tanh_accurate(x); }}\n\
         \x20       case {sig}u: {{ return 1.0 / (1.0 + exp(-(x - p.f3))); }}\n\
         \x20       case {cos}u: {{ return half_cosine(x); }}\n\
         \x20       default: {{ return x; }}\n\
         \x20   }}\n\
         }}\n",
        half_log_2pi = crate::nn::squashed::HALF_LOG_2PI,
        ln2 = std::f32::consts::LN_2,
        min_positive = f32::MIN_POSITIVE,
        relu = act(Act::Relu),
        tanh = act(Act::Tanh),
        sig = act(Act::ShiftedSigmoid(0.0)),
        cos = act(Act::HalfCosine),
    )
}
