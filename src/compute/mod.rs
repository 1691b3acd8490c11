//! Batched network evaluation: a CPU reference (always compiled) and WGSL compute shaders
//! through wgpu (Vulkan, GL, Metal, DX12 natively; WebGPU in the browser).
//!
//! Networks are lowered to a [`Program`] — the `nn` layer descriptors plus the arena regions
//! between them — by the agents (`ConvQNet::program`, the SAC networks' `program`s). A
//! [`Job`] is a program, its parameter vectors and a batch of inputs; an evaluator runs any
//! number of jobs at once and returns one output vector per job. [`CpuEvaluator`] runs the
//! `nn` layers themselves; [`GpuEvaluator`] runs one pipeline per operation kind, uploads
//! each distinct parameter vector once (cached by content), all jobs in one submission and
//! one readback. `tests/compute_parity.rs` holds the two to stated tolerances.
//!
//! This module is a leaf: it depends on `nn` only.

mod cpu;
// Without the `gpu` feature, `GpuEvaluator` is a type with no values whose constructor says
// which feature it needs: callers compile unchanged and get that error at run time.
#[cfg(feature = "gpu")]
mod gpu;
#[cfg(not(feature = "gpu"))]
#[path = "gpu_absent.rs"]
mod gpu;
pub mod program;
pub mod shaders;
mod slice;
pub mod tape;
mod tape_cpu;
#[cfg(feature = "gpu")]
mod tape_gpu;
#[cfg(not(feature = "gpu"))]
#[path = "tape_gpu_absent.rs"]
mod tape_gpu;
mod tape_shared;

pub use cpu::CpuEvaluator;
pub use gpu::GpuEvaluator;
pub use program::{Act, InputKind, Op, Program, ProgramBuilder, Slice};
pub use slice::StateSlice;
pub use tape::{Tape, TapeBuilder, TapeOp};
pub use tape_cpu::CpuTape;
pub use tape_gpu::{GpuTape, PendingRead};
pub use tape_shared::SharedTape;

use serde::{Deserialize, Serialize};

/// Errors of the compute path.
#[derive(Debug, thiserror::Error)]
pub enum ComputeError {
    /// No adapter, no compute support, or device creation failed.
    #[error("no usable GPU: {0}")]
    Unavailable(String),
    /// The device was lost or a GPU operation failed.
    #[error("GPU error: {0}")]
    Gpu(String),
    /// A program's operations do not fit its regions or weights.
    #[error("program `{name}`: {reason}")]
    Program {
        /// The program.
        name: String,
        /// What does not fit.
        reason: String,
    },
    /// The parameter vectors do not match the program's parts.
    #[error("program `{name}`: expected parameter vectors of lengths {expected:?}, got {got:?}")]
    Weights {
        /// The program.
        name: String,
        /// [`Program::parts`].
        expected: Vec<usize>,
        /// What was passed.
        got: Vec<usize>,
    },
    /// The input does not match the program's input kind.
    #[error("program `{name}`: {reason}")]
    Input {
        /// The program.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A result was asked for before the GPU finished (the web path is asynchronous).
    #[error("the GPU result is not ready yet")]
    NotReady,
}

/// A batch of inputs for one job.
#[derive(Clone, Copy, Debug)]
pub enum Input<'a> {
    /// Gridworld samples `[agent cell, goal cell]` (cell index `y·side + x`; the agent cell
    /// may be [`shaders::NO_CELL`]).
    Grid(&'a [[u32; 2]]),
    /// Dense samples, `dim` floats each, concatenated.
    Dense(&'a [f32]),
}

impl Input<'_> {
    /// The number of samples, checked against `program`'s input kind.
    ///
    /// # Errors
    /// [`ComputeError::Input`] on a kind or size mismatch, or a cell outside the grid.
    pub fn samples(&self, program: &Program) -> Result<usize, ComputeError> {
        let bad = |reason: String| ComputeError::Input {
            name: program.name.clone(),
            reason,
        };
        match (&program.input, self) {
            (InputKind::Grid { side }, Input::Grid(cells)) => {
                let n = (side * side) as u32;
                if let Some(c) = cells
                    .iter()
                    .find(|[a, g]| *g >= n || (*a >= n && *a != shaders::NO_CELL))
                {
                    return Err(bad(format!(
                        "cell pair {c:?} outside the {side}×{side} grid"
                    )));
                }
                Ok(cells.len())
            }
            (InputKind::Dense { dim }, Input::Dense(x)) => {
                if x.len() % dim != 0 {
                    return Err(bad(format!(
                        "dense input of {} floats is not a multiple of {dim}",
                        x.len()
                    )));
                }
                Ok(x.len() / dim)
            }
            (kind, _) => Err(bad(format!("input does not match the program's {kind:?}"))),
        }
    }
}

/// One evaluation: a program, its parameter vectors (in [`Program::parts`] order) and
/// the inputs.
#[derive(Clone, Copy, Debug)]
pub struct Job<'a> {
    /// The network.
    pub program: &'a Program,
    /// Its parameter vectors.
    pub weights: &'a [&'a [f32]],
    /// The batch.
    pub input: Input<'a>,
}

/// Anything that evaluates jobs: [`CpuEvaluator`] or [`GpuEvaluator`].
pub trait QEvaluator {
    /// What runs the jobs (for logs and benchmark tables), e.g. the adapter's name.
    fn name(&self) -> String;

    /// Evaluates `jobs`; returns `[samples, out_width]` per job. On the GPU this waits for
    /// the result (natively; in the browser use [`GpuEvaluator::submit`] and
    /// [`GpuEvaluator::try_collect`] instead).
    ///
    /// # Errors
    /// A [`ComputeError`] on mismatched inputs or a failed device.
    fn evaluate(&mut self, jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError>;

    /// Starts evaluating `jobs` without waiting (inputs and weights are copied before it
    /// returns); fetch the result with [`QEvaluator::try_collect`]. The CPU computes at
    /// once; the GPU returns after submitting, which is what a browser frame needs.
    ///
    /// # Errors
    /// [`ComputeError::NotReady`] while an earlier result is pending; mismatched inputs.
    fn submit(&mut self, jobs: &[Job<'_>]) -> Result<(), ComputeError>;

    /// The result of the last [`QEvaluator::submit`], if it is ready; never blocks.
    fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>>;
}

/// Anything that runs a [`Tape`] for `K` seeds: [`CpuTape`] or [`GpuTape`]. Write each
/// seed's state and replay rows, then [`TapeRunner::step`]; writes issued between steps take
/// effect before the next step, in order.
pub trait TapeRunner {
    /// What runs the tape, e.g. the adapter's name.
    fn name(&self) -> String;

    /// The tape.
    fn tape(&self) -> &Tape;

    /// Seeds run side by side.
    fn seeds(&self) -> usize;

    /// Writes `data` into seed `seed`'s state at `offset`.
    ///
    /// # Panics
    /// If it reaches past the state or `seed` is out of range.
    fn write_state(&mut self, seed: usize, offset: usize, data: &[f32]);

    /// Writes replay row `row` of seed `seed` (`data` at most one row).
    ///
    /// # Panics
    /// If it reaches past the replay or `seed` is out of range.
    fn write_replay(&mut self, seed: usize, row: usize, data: &[f32]);

    /// Runs every operation once for every seed.
    ///
    /// # Errors
    /// A [`ComputeError`] from the device.
    fn step(&mut self) -> Result<(), ComputeError>;

    /// Reads `len` floats of seed `seed`'s state from `offset` (waits for the device).
    ///
    /// # Errors
    /// A [`ComputeError`] from the device.
    fn read_state(
        &mut self,
        seed: usize,
        offset: usize,
        len: usize,
    ) -> Result<Vec<f32>, ComputeError>;

    /// Starts reading `len` floats of seed `seed`'s state from `offset`, after every step so
    /// far, without waiting; finish it with [`TapeRunner::poll_read`] (what a browser needs,
    /// whose GPU answers only between turns of its event loop). The default reads at once.
    ///
    /// # Panics
    /// As [`TapeRunner::read_state`] where the range leaves the state.
    fn begin_read(&mut self, seed: usize, offset: usize, len: usize) -> TapeRead {
        TapeRead::ready(self.read_state(seed, offset, len))
    }

    /// The floats of `read`, once the device has delivered them; never blocks, and gives a
    /// read's result once.
    fn poll_read(&mut self, read: &mut TapeRead) -> Option<Result<Vec<f32>, ComputeError>> {
        read.take_ready()
    }
}

/// A read of a tape's state started by [`TapeRunner::begin_read`]: its result, or what the
/// runner that started it needs to finish it.
pub struct TapeRead {
    ready: Option<Result<Vec<f32>, ComputeError>>,
    pending: Option<Box<dyn std::any::Any + Send>>,
}

impl std::fmt::Debug for TapeRead {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.ready, &self.pending) {
            (Some(_), _) => write!(f, "TapeRead(ready)"),
            (None, Some(_)) => write!(f, "TapeRead(pending)"),
            (None, None) => write!(f, "TapeRead(taken)"),
        }
    }
}

impl TapeRead {
    /// A read whose result is known.
    pub fn ready(result: Result<Vec<f32>, ComputeError>) -> Self {
        Self {
            ready: Some(result),
            pending: None,
        }
    }

    /// A read the runner finishes later from `pending` (its own kind of handle).
    pub fn pending(pending: Box<dyn std::any::Any + Send>) -> Self {
        Self {
            ready: None,
            pending: Some(pending),
        }
    }

    /// The result, if known (once).
    pub fn take_ready(&mut self) -> Option<Result<Vec<f32>, ComputeError>> {
        self.ready.take()
    }

    /// The runner's handle, if the read is still pending.
    pub fn pending_handle(&self) -> Option<&(dyn std::any::Any + Send)> {
        self.pending.as_deref()
    }
}

/// How [`GpuEvaluator::new`] picks an adapter.
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// Accept a software adapter (lavapipe, llvmpipe, SwiftShader, WARP).
    pub allow_software: bool,
    /// Most samples per chunk, below what the binding limit allows (tests use it to cross
    /// chunk boundaries with small batches); `None` for the limit alone.
    pub chunk_limit: Option<usize>,
}

/// Which evaluator to use (`--device`, the playground's toggle).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DevicePref {
    /// A hardware GPU if one exists, else the CPU (the reason is logged).
    #[default]
    Auto,
    /// The CPU reference.
    Cpu,
    /// A GPU adapter, software ones (lavapipe, SwiftShader) included; an error if none.
    Gpu,
}

impl std::fmt::Display for DevicePref {
    /// The name `--device` takes.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Cpu => "cpu",
            Self::Gpu => "gpu",
        })
    }
}

impl std::str::FromStr for DevicePref {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "cpu" => Ok(Self::Cpu),
            "gpu" => Ok(Self::Gpu),
            other => Err(format!(
                "unknown device `{other}`: expected auto, cpu or gpu"
            )),
        }
    }
}

/// The GPU evaluator `pref` asks for: `None` for [`DevicePref::Cpu`], and for
/// [`DevicePref::Auto`] when no hardware adapter works (the reason is logged at `info`).
///
/// # Errors
/// [`ComputeError::Unavailable`] when `pref` is [`DevicePref::Gpu`] and no adapter works.
pub async fn gpu_for(pref: DevicePref) -> Result<Option<GpuEvaluator>, ComputeError> {
    match pref {
        DevicePref::Cpu => Ok(None),
        DevicePref::Gpu => GpuEvaluator::new(GpuOptions {
            allow_software: true,
            chunk_limit: None,
        })
        .await
        .map(Some),
        DevicePref::Auto => match GpuEvaluator::new(GpuOptions {
            allow_software: false,
            chunk_limit: None,
        })
        .await
        {
            Ok(gpu) => Ok(Some(gpu)),
            Err(e) => {
                tracing::info!("device auto: using the CPU ({e})");
                Ok(None)
            }
        },
    }
}
