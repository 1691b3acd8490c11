//! The CPU lowering of a [`Tape`]: every operation with the `nn` function the agents train
//! with (`nn::gemm::gemm`, `nn::LayerNorm`, `nn::squashed`, `nn::adam_update`, …) and
//! the same element-wise expressions, so a tape lowered from an agent's update computes that
//! update's bits. The reference [`GpuTape`](super::GpuTape) is tested against.

use super::program::Act;
use super::tape::{MapFn, Mat, Tape, TapeOp};
use super::{ComputeError, TapeRunner};
use crate::nn::gemm::{MatMut, MatRef, gemm};
use crate::nn::{LayerNorm, activation, adam_update, init::polyak_update, squashed};

/// Runs a [`Tape`] on the CPU for `K` seeds, one after another.
#[derive(Clone, Debug)]
pub struct CpuTape {
    tape: Tape,
    states: Vec<Vec<f32>>,
    replays: Vec<Vec<f32>>,
}

impl CpuTape {
    /// `seeds` zeroed states and replays for `tape`.
    ///
    /// # Errors
    /// [`ComputeError::Program`] if the tape does not validate.
    pub fn new(tape: Tape, seeds: usize) -> Result<Self, ComputeError> {
        tape.validate()?;
        Ok(Self {
            states: vec![vec![0.0; tape.state_len]; seeds],
            replays: vec![vec![0.0; tape.replay_len()]; seeds],
            tape,
        })
    }

    /// One seed's whole state.
    pub fn state(&self, seed: usize) -> &[f32] {
        &self.states[seed]
    }
}

impl TapeRunner for CpuTape {
    fn name(&self) -> String {
        "cpu (tape reference, 1 thread)".into()
    }

    fn tape(&self) -> &Tape {
        &self.tape
    }

    fn seeds(&self) -> usize {
        self.states.len()
    }

    fn write_state(&mut self, seed: usize, offset: usize, data: &[f32]) {
        self.states[seed][offset..offset + data.len()].copy_from_slice(data);
    }

    fn write_replay(&mut self, seed: usize, row: usize, data: &[f32]) {
        let w = self.tape.row.width();
        self.replays[seed][row * w..row * w + data.len()].copy_from_slice(data);
    }

    fn step(&mut self) -> Result<(), ComputeError> {
        for (state, replay) in self.states.iter_mut().zip(&self.replays) {
            if self.tape.active.is_some_and(|a| state[a] == 0.0) {
                continue;
            }
            for op in &self.tape.ops {
                run(op, state, replay, self.tape.row.width());
            }
        }
        Ok(())
    }

    fn read_state(
        &mut self,
        seed: usize,
        offset: usize,
        len: usize,
    ) -> Result<Vec<f32>, ComputeError> {
        Ok(self.states[seed][offset..offset + len].to_vec())
    }
}

/// The `m × n` view `mat` of `s` copied out, and the same view relative to the copy.
fn view(s: &[f32], mat: Mat, m: usize, n: usize) -> (Vec<f32>, Mat) {
    let copy = s[mat.off..mat.end(m, n)].to_vec();
    (copy, Mat { off: 0, ..mat })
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

/// Runs one operation on one seed's state.
fn run(op: &TapeOp, s: &mut [f32], replay: &[f32], width: usize) {
    match *op {
        TapeOp::Gemm {
            m,
            n,
            k,
            a,
            b,
            c,
            bias,
            act,
            accumulate,
        } => {
            let (ad, av) = view(s, a, m, k);
            let (bd, bv) = view(s, b, k, n);
            let bias: Option<Vec<f32>> = bias.map(|o| s[o..o + n].to_vec());
            let out = &mut s[c..c + m * n];
            gemm(
                1.0,
                MatRef::strided(&ad, m, k, av.rs, av.cs),
                MatRef::strided(&bd, k, n, bv.rs, bv.cs),
                if accumulate { 1.0 } else { 0.0 },
                MatMut::row_major(out, m, n),
            );
            if let Some(bias) = bias {
                for row in out.chunks_exact_mut(n) {
                    for (v, bb) in row.iter_mut().zip(&bias) {
                        *v += bb;
                    }
                }
            }
            apply(out, act);
        }
        TapeOp::ColSum {
            src,
            rows,
            cols,
            dst,
        } => {
            for i in 0..rows {
                for j in 0..cols {
                    let v = s[src.off + i * src.rs + j * src.cs];
                    s[dst + j] += v;
                }
            }
        }
        TapeOp::LayerNorm {
            rows,
            dim,
            x,
            gamma,
            y,
            xhat,
            rstd,
            eps,
            act,
        } => {
            let params = s[gamma..gamma + 2 * dim].to_vec();
            let input = s[x..x + rows * dim].to_vec();
            let (mut out, mut h, mut r) = (
                vec![0.0; rows * dim],
                vec![0.0; rows * dim],
                vec![0.0; rows],
            );
            let norm = LayerNorm {
                dim,
                offset: 0,
                eps,
            };
            norm.forward(&params, &input, rows, &mut out, &mut h, &mut r);
            apply(&mut out, act);
            s[y..y + rows * dim].copy_from_slice(&out);
            s[xhat..xhat + rows * dim].copy_from_slice(&h);
            s[rstd..rstd + rows].copy_from_slice(&r);
        }
        TapeOp::LayerNormBackward {
            rows,
            dim,
            xhat,
            rstd,
            dy,
            gamma,
            dgamma,
            dx,
        } => {
            let params = s[gamma..gamma + 2 * dim].to_vec();
            let h = s[xhat..xhat + rows * dim].to_vec();
            let r = s[rstd..rstd + rows].to_vec();
            let g = s[dy..dy + rows * dim].to_vec();
            let mut grads = s[dgamma..dgamma + 2 * dim].to_vec();
            let mut d = vec![0.0; rows * dim];
            let norm = LayerNorm {
                dim,
                offset: 0,
                eps: 0.0,
            };
            norm.backward(&params, &h, &r, &g, rows, &mut grads, &mut d);
            s[dgamma..dgamma + 2 * dim].copy_from_slice(&grads);
            s[dx..dx + rows * dim].copy_from_slice(&d);
        }
        TapeOp::Map {
            f,
            rows,
            cols,
            a,
            b,
            dst,
        } => {
            for i in 0..rows {
                for j in 0..cols {
                    let x = s[a.off + i * a.rs + j * a.cs];
                    let y = if f.reads_b() {
                        s[b.off + i * b.rs + j * b.cs]
                    } else {
                        0.0
                    };
                    s[dst.off + i * dst.rs + j * dst.cs] = map(f, x, y);
                }
            }
        }
        TapeOp::Sample {
            rows,
            k,
            mean,
            log_std,
            eps,
            action,
            log_prob,
        } => {
            let n = rows * k;
            let (mu, ls, e) = (
                s[mean..mean + n].to_vec(),
                s[log_std..log_std + n].to_vec(),
                s[eps..eps + n].to_vec(),
            );
            let (mut a, mut lp) = (vec![0.0; n], vec![0.0; rows]);
            squashed::squashed_sample(&mu, &ls, &e, k, &mut a, &mut lp);
            s[action..action + n].copy_from_slice(&a);
            s[log_prob..log_prob + rows].copy_from_slice(&lp);
        }
        TapeOp::SampleBackward {
            rows,
            k,
            log_std,
            eps,
            action,
            daction,
            dlog_prob,
            scale,
            dmean,
            dlog_std,
        } => {
            let n = rows * k;
            let dlp = vec![s[dlog_prob] * scale; rows];
            let (mut dm, mut dls) = (vec![0.0; n], vec![0.0; n]);
            squashed::squashed_sample_backward(
                &s[log_std..log_std + n],
                &s[eps..eps + n],
                &s[action..action + n],
                &s[daction..daction + n],
                &dlp,
                k,
                &mut dm,
                &mut dls,
            );
            s[dmean..dmean + n].copy_from_slice(&dm);
            s[dlog_std..dlog_std + n].copy_from_slice(&dls);
        }
        TapeOp::MinHeads {
            rows,
            heads,
            values,
            dst,
        } => {
            for i in 0..rows {
                let mut m = f32::INFINITY;
                for j in 0..heads {
                    m = m.min(s[values + j * rows + i]);
                }
                s[dst + i] = m;
            }
        }
        TapeOp::MinBackward {
            rows,
            heads,
            values,
            dmin,
            dvalues,
        } => {
            for i in 0..rows {
                let v = |j: usize| s[values + j * rows + i];
                let m = (0..heads).map(v).fold(f32::INFINITY, f32::min);
                let ties = (0..heads).filter(|&j| v(j) == m).count().max(1);
                for j in 0..heads {
                    s[dvalues + j * rows + i] = if s[values + j * rows + i] == m {
                        dmin / ties as f32
                    } else {
                        0.0
                    };
                }
            }
        }
        TapeOp::QTarget {
            rows,
            min,
            log_prob,
            reward,
            done,
            alpha,
            scale,
            gamma,
            dst,
        } => {
            let alpha = s[alpha];
            for i in 0..rows {
                let soft = s[min + i] - alpha * s[log_prob + i];
                s[dst + i] = scale * s[reward + i] + (1.0 - s[done + i]) * gamma * soft;
            }
        }
        TapeOp::SuccessTarget {
            rows,
            min,
            term,
            gamma,
            dst,
        } => {
            for i in 0..rows {
                let t = s[term + i];
                s[dst + i] = t + (1.0 - t) * gamma * s[min + i];
            }
        }
        TapeOp::Mse {
            rows,
            heads,
            values,
            target,
            weight,
            dvalues,
            loss,
        } => {
            let mut total = 0.0f64;
            let scale = 2.0 * weight / rows as f32;
            for j in 0..heads {
                let mut sum = 0.0f64;
                for i in 0..rows {
                    let e = s[values + j * rows + i] - s[target + i];
                    sum += f64::from(e * e);
                    s[dvalues + j * rows + i] = scale * e;
                }
                total += sum / rows as f64;
            }
            s[loss] = (f64::from(weight) * total) as f32;
        }
        TapeOp::PolicyLoss {
            rows,
            log_prob,
            min,
            alpha,
            loss,
        } => {
            let a = f64::from(s[alpha]);
            let sum: f64 = (0..rows)
                .map(|i| a * f64::from(s[log_prob + i]) - f64::from(s[min + i]))
                .sum();
            s[loss] = (sum / rows as f64) as f32;
        }
        TapeOp::AlphaStep {
            rows,
            log_prob,
            target_entropy,
            log_alpha,
            alpha,
            hyper,
            betas,
            mean_log_prob,
        } => {
            let lp = &s[log_prob..log_prob + rows];
            let mean = (lp.iter().map(|&v| f64::from(v)).sum::<f64>() / rows as f64) as f32;
            let g = -(lp
                .iter()
                .map(|&v| f64::from(v + target_entropy))
                .sum::<f64>()
                / rows as f64) as f32;
            let (mut p, mut m, mut v) = ([s[log_alpha]], [s[log_alpha + 1]], [s[log_alpha + 2]]);
            adam_update(&mut p, &[g], &mut m, &mut v, s[hyper], s[hyper + 1], betas);
            s[log_alpha..log_alpha + 3].copy_from_slice(&[p[0], m[0], v[0]]);
            s[alpha] = p[0].exp();
            s[mean_log_prob] = mean;
        }
        TapeOp::Adam {
            n,
            params,
            grads,
            m,
            v,
            hyper,
            betas,
        } => {
            let g = s[grads..grads + n].to_vec();
            let (mut mm, mut vv) = (s[m..m + n].to_vec(), s[v..v + n].to_vec());
            let (step, bc2) = (s[hyper], s[hyper + 1]);
            adam_update(
                &mut s[params..params + n],
                &g,
                &mut mm,
                &mut vv,
                step,
                bc2,
                betas,
            );
            s[m..m + n].copy_from_slice(&mm);
            s[v..v + n].copy_from_slice(&vv);
        }
        TapeOp::Polyak {
            n,
            target,
            online,
            tau,
        } => {
            let src = s[online..online + n].to_vec();
            polyak_update(&mut s[target..target + n], &src, tau);
        }
        TapeOp::Gather {
            rows,
            row,
            indices,
            trunc_as_terminal,
            x,
            next_x,
            action,
            reward,
            term,
            done,
        } => {
            let (o, g, k) = (row.obs, row.goal, row.action);
            let w = o + g;
            for i in 0..rows {
                let r = &replay[s[indices + i].to_bits() as usize * width..][..width];
                let (obs, rest) = r.split_at(o);
                let (goal, rest) = rest.split_at(g);
                let (act, rest) = rest.split_at(k);
                let (rew, rest) = rest.split_at(1);
                let (next, flags) = rest.split_at(o);
                s[x + i * w..x + i * w + o].copy_from_slice(obs);
                s[x + i * w + o..x + (i + 1) * w].copy_from_slice(goal);
                s[next_x + i * w..next_x + i * w + o].copy_from_slice(next);
                s[next_x + i * w + o..next_x + (i + 1) * w].copy_from_slice(goal);
                s[action + i * k..action + (i + 1) * k].copy_from_slice(act);
                s[reward + i] = rew[0];
                let (t, tr) = (flags[0] != 0.0, flags[1] != 0.0);
                s[term + i] = f32::from(u8::from(t));
                s[done + i] = f32::from(u8::from(t || (trunc_as_terminal && tr)));
            }
        }
    }
}

/// [`MapFn`] on one element, in the `nn` functions' expressions.
fn map(f: MapFn, a: f32, b: f32) -> f32 {
    match f {
        MapFn::Copy => a,
        MapFn::Add => a + b,
        MapFn::TanhBackward => a * (1.0 - b * b),
        MapFn::ReluBackward => {
            if b <= 0.0 {
                0.0
            } else {
                a
            }
        }
        MapFn::HalfCosine => 0.5 * (1.0 - a.cos()),
        MapFn::HalfCosineBackward => a * (0.5 * b.sin()),
        MapFn::Clamp(lo, hi) => a.clamp(lo, hi),
        MapFn::ClampBackward(lo, hi) => {
            if (lo..=hi).contains(&b) {
                a
            } else {
                0.0
            }
        }
        MapFn::Fill(c) => c,
    }
}
