//! The CPU reference evaluator: runs a [`Program`] with the crate's own `nn` layers (the
//! code the agents train with), chunk by chunk.

use super::program::{Act, InputKind, Op, Program};
use super::shaders::NO_CELL;
use super::{ComputeError, Input, Job, QEvaluator};
use crate::nn::activation;

/// Samples per chunk: bounds the arena (the 4rooms conv net needs ~48 KB per sample).
const CHUNK: usize = 1024;

/// Runs programs on the CPU, single-threaded. Always available; the reference the GPU
/// evaluator is tested against.
#[derive(Debug, Default)]
pub struct CpuEvaluator {
    arena: Vec<f32>,
    scratch: Vec<f32>,
    tmp: Vec<f32>,
    gathered: Vec<f32>,
    xhat: Vec<f32>,
    rstd: Vec<f32>,
    ready: Option<Result<Vec<Vec<f32>>, ComputeError>>,
}

impl CpuEvaluator {
    /// A new evaluator (buffers grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates one job; returns `[n, out_width]`.
    ///
    /// # Errors
    /// A [`ComputeError`] if the weights or the input do not match the program.
    pub fn run(&mut self, job: &Job<'_>) -> Result<Vec<f32>, ComputeError> {
        let p = job.program;
        let weights = p.weights(job.weights)?;
        let n = job.input.samples(p)?;
        let mut out = vec![0.0; n * p.out_width];
        for start in (0..n).step_by(CHUNK) {
            let b = CHUNK.min(n - start);
            self.arena.clear();
            self.arena.resize(p.arena_per_sample() * b, 0.0);
            for op in &p.ops {
                self.op(p, op, &weights, &job.input, start, b, &mut out);
            }
        }
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn op(
        &mut self,
        p: &Program,
        op: &Op,
        w: &[f32],
        input: &Input<'_>,
        start: usize,
        b: usize,
        out: &mut [f32],
    ) {
        let base = |r: usize| p.region_base(r, b);
        let width = |r: usize| p.regions[r];
        match op {
            Op::EncodeGrid { dst, walls } => {
                let (InputKind::Grid { side }, Input::Grid(cells)) = (&p.input, input) else {
                    unreachable!("validated by Input::samples")
                };
                let cells_n = side * side;
                let wall = &w[*walls..walls + cells_n];
                let region = &mut self.arena[base(*dst)..base(*dst) + b * width(*dst)];
                for (x, &[agent, goal]) in region.chunks_exact_mut(3 * cells_n).zip(&cells[start..])
                {
                    x.fill(0.0);
                    if agent != NO_CELL {
                        x[agent as usize] = 1.0;
                    }
                    x[cells_n..2 * cells_n].copy_from_slice(wall);
                    x[2 * cells_n + goal as usize] = 1.0;
                }
            }
            Op::LoadDense { dst } => {
                let Input::Dense(x) = input else {
                    unreachable!("validated by Input::samples")
                };
                let d = width(*dst);
                self.arena[base(*dst)..base(*dst) + b * d]
                    .copy_from_slice(&x[start * d..(start + b) * d]);
            }
            Op::Conv2d {
                src,
                dst,
                layer,
                act,
            } => {
                let (lo, hi) = self.arena.split_at_mut(base(*dst));
                let x = &lo[base(*src)..base(*src) + b * width(*src)];
                let y = &mut hi[..b * width(*dst)];
                layer.forward(w, x, b, y, &mut self.scratch);
                apply(y, *act);
            }
            Op::Linear {
                src,
                dst,
                layer,
                act,
            } => {
                let (s0, sw) = p.locate(*src, b);
                let x = if sw == layer.in_dim {
                    &self.arena[s0..s0 + b * sw]
                } else {
                    gather(&mut self.gathered, &self.arena[s0..], sw, layer.in_dim, b)
                };
                self.tmp.resize(b * layer.out_dim, 0.0);
                layer.forward(w, x, b, &mut self.tmp);
                apply(&mut self.tmp, *act);
                let (d0, dw) = p.locate(*dst, b);
                for (i, row) in self.tmp.chunks_exact(layer.out_dim).enumerate() {
                    self.arena[d0 + i * dw..d0 + i * dw + layer.out_dim].copy_from_slice(row);
                }
            }
            Op::LayerNorm {
                src,
                dst,
                layer,
                act,
            } => {
                let d = layer.dim;
                self.xhat.resize(b * d, 0.0);
                self.rstd.resize(b, 0.0);
                self.tmp.resize(b * d, 0.0);
                let x = &self.arena[base(*src)..base(*src) + b * d];
                layer.forward(w, x, b, &mut self.tmp, &mut self.xhat, &mut self.rstd);
                apply(&mut self.tmp, *act);
                let (d0, dw) = p.locate(*dst, b);
                for (i, row) in self.tmp.chunks_exact(d).enumerate() {
                    self.arena[d0 + i * dw..d0 + i * dw + d].copy_from_slice(row);
                }
            }
            Op::Map {
                src,
                dst,
                width: n,
                act,
            } => {
                let (s0, sw) = p.locate(*src, b);
                let (d0, dw) = p.locate(*dst, b);
                for i in 0..b {
                    self.tmp.clear();
                    self.tmp
                        .extend_from_slice(&self.arena[s0 + i * sw..s0 + i * sw + n]);
                    apply(&mut self.tmp, *act);
                    self.arena[d0 + i * dw..d0 + i * dw + n].copy_from_slice(&self.tmp);
                }
            }
            Op::RowMax { src, dst } => {
                let (s0, sw) = (base(*src), width(*src));
                let (d0, dw) = p.locate(*dst, b);
                for i in 0..b {
                    let row = &self.arena[s0 + i * sw..s0 + (i + 1) * sw];
                    let m = row.iter().copied().fold(row[0], f32::max);
                    self.arena[d0 + i * dw] = m;
                }
            }
            Op::TwinMin {
                src,
                second,
                dst,
                width: n,
            } => {
                let (s0, sw) = p.locate(*src, b);
                let (d0, dw) = p.locate(*dst, b);
                for i in 0..b {
                    for j in 0..*n {
                        let a = self.arena[s0 + i * sw + j];
                        let c = self.arena[s0 + i * sw + j + second];
                        self.arena[d0 + i * dw + j] = a.min(c);
                    }
                }
            }
            Op::Store {
                src,
                width: n,
                out_col,
            } => {
                let (s0, sw) = p.locate(*src, b);
                let ow = p.out_width;
                for i in 0..b {
                    let row = (start + i) * ow + out_col;
                    out[row..row + n].copy_from_slice(&self.arena[s0 + i * sw..s0 + i * sw + n]);
                }
            }
        }
    }
}

/// The first `cols` columns of `b` rows `stride` apart, made contiguous in `buf`.
fn gather<'a>(buf: &'a mut Vec<f32>, x: &[f32], stride: usize, cols: usize, b: usize) -> &'a [f32] {
    buf.clear();
    for i in 0..b {
        buf.extend_from_slice(&x[i * stride..i * stride + cols]);
    }
    buf
}

/// Applies `act` in place with the `nn` activation functions.
fn apply(x: &mut [f32], act: Act) {
    match act {
        Act::None => {}
        Act::Relu => activation::relu(x),
        Act::Tanh => activation::tanh(x),
        Act::ShiftedSigmoid(c) => activation::shifted_sigmoid(x, c),
        Act::HalfCosine => activation::half_cosine(x),
    }
}

impl QEvaluator for CpuEvaluator {
    fn name(&self) -> String {
        "cpu (reference, 1 thread)".to_string()
    }

    fn evaluate(&mut self, jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError> {
        jobs.iter().map(|j| self.run(j)).collect()
    }

    fn submit(&mut self, jobs: &[Job<'_>]) -> Result<(), ComputeError> {
        if self.ready.is_some() {
            return Err(ComputeError::NotReady);
        }
        let out = self.evaluate(jobs);
        self.ready = Some(out);
        Ok(())
    }

    fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>> {
        self.ready.take()
    }
}
