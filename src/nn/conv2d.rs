//! 2-D convolution, stride 1, no padding ("valid"), by im2col + GEMM.

use super::gemm::{MatMut, MatRef, gemm};

/// A convolution with weight `[out_c, in_c, k, k]` (PyTorch's layout) then bias `[out_c]`,
/// at `offset` in the flat parameter vector. Stride 1, no padding.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Conv2d {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Input height.
    pub in_h: usize,
    /// Input width.
    pub in_w: usize,
    /// Where the weight starts in the flat parameter vector.
    pub offset: usize,
}

impl Conv2d {
    /// Output height `in_h − k + 1`.
    pub fn out_h(&self) -> usize {
        self.in_h + 1 - self.kernel
    }

    /// Output width `in_w − k + 1`.
    pub fn out_w(&self) -> usize {
        self.in_w + 1 - self.kernel
    }

    /// Length of one im2col row / one weight row: `in_c · k · k`.
    pub fn patch_len(&self) -> usize {
        self.in_channels * self.kernel * self.kernel
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.out_channels * self.patch_len() + self.out_channels
    }

    /// Elements of one input sample (`in_c·in_h·in_w`).
    pub fn in_len(&self) -> usize {
        self.in_channels * self.in_h * self.in_w
    }

    /// Elements of one output sample (`out_c·out_h·out_w`).
    pub fn out_len(&self) -> usize {
        self.out_channels * self.out_h() * self.out_w()
    }

    /// The weight `[out_c, in_c·k·k]`.
    pub fn weight<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.offset..self.offset + self.out_channels * self.patch_len()]
    }

    /// The bias `[out_c]`.
    pub fn bias<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        let s = self.offset + self.out_channels * self.patch_len();
        &params[s..s + self.out_channels]
    }

    /// Writes the im2col row of output position `(oy, ox)` of one CHW sample into `row`
    /// (`row[c·k² + ky·k + kx] = x[c, oy+ky, ox+kx]`).
    pub fn patch_row(&self, x: &[f32], oy: usize, ox: usize, row: &mut [f32]) {
        let k = self.kernel;
        if k == 3 {
            // The 4rooms nets' kernel: three-element copies written out, which the
            // compiler keeps in registers instead of calling memcpy for each of them (a
            // tenth of a 4rooms update went to those calls).
            let plane = self.in_h * self.in_w;
            for (c, out) in row[..self.in_channels * 9].chunks_exact_mut(9).enumerate() {
                for (ky, dst) in out.chunks_exact_mut(3).enumerate() {
                    let r = c * plane + (oy + ky) * self.in_w + ox;
                    let src = &x[r..r + 3];
                    dst[0] = src[0];
                    dst[1] = src[1];
                    dst[2] = src[2];
                }
            }
            return;
        }
        let mut j = 0;
        for c in 0..self.in_channels {
            let base = c * self.in_h * self.in_w;
            for ky in 0..k {
                let r = base + (oy + ky) * self.in_w + ox;
                row[j..j + k].copy_from_slice(&x[r..r + k]);
                j += k;
            }
        }
    }

    /// im2col of one sample, transposed for the forward GEMM: `cols[patch, position]`.
    fn im2col_t(&self, x: &[f32], cols: &mut [f32]) {
        let (oh, ow, k) = (self.out_h(), self.out_w(), self.kernel);
        let npos = oh * ow;
        for c in 0..self.in_channels {
            for ky in 0..k {
                for kx in 0..k {
                    let p = (c * k + ky) * k + kx;
                    let dst = &mut cols[p * npos..(p + 1) * npos];
                    for oy in 0..oh {
                        let src = c * self.in_h * self.in_w + (oy + ky) * self.in_w + kx;
                        dst[oy * ow..(oy + 1) * ow].copy_from_slice(&x[src..src + ow]);
                    }
                }
            }
        }
    }

    /// Forward pass (pre-activation).
    ///
    /// # Shapes
    /// `x: [batch, in_c, in_h, in_w]`, `y: [batch, out_c, out_h, out_w]` (overwritten);
    /// `scratch` is resized as needed.
    pub fn forward(
        &self,
        params: &[f32],
        x: &[f32],
        batch: usize,
        y: &mut [f32],
        scratch: &mut Vec<f32>,
    ) {
        let npos = self.out_h() * self.out_w();
        let pl = self.patch_len();
        scratch.resize(pl * npos, 0.0);
        let (w, b) = (self.weight(params), self.bias(params));
        for n in 0..batch {
            let xs = &x[n * self.in_len()..(n + 1) * self.in_len()];
            let ys = &mut y[n * self.out_len()..(n + 1) * self.out_len()];
            self.im2col_t(xs, scratch);
            gemm(
                1.0,
                MatRef::row_major(w, self.out_channels, pl),
                MatRef::row_major(scratch, pl, npos),
                0.0,
                MatMut::row_major(ys, self.out_channels, npos),
            );
            for (o, bo) in b.iter().enumerate() {
                for v in &mut ys[o * npos..(o + 1) * npos] {
                    *v += bo;
                }
            }
        }
    }

    /// Backward pass: accumulates weight and bias gradients into `grads` and, if asked,
    /// overwrites `dx` with the input gradient.
    ///
    /// # Shapes
    /// `x: [batch, in_c, in_h, in_w]`, `dy: [batch, out_c, out_h, out_w]`, `dx` like `x`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dy: &[f32],
        batch: usize,
        grads: &mut [f32],
        mut dx: Option<&mut [f32]>,
        scratch: &mut Vec<f32>,
    ) {
        let (oh, ow, k) = (self.out_h(), self.out_w(), self.kernel);
        let npos = oh * ow;
        let pl = self.patch_len();
        let oc = self.out_channels;
        scratch.resize(2 * pl * npos, 0.0);
        let (cols, dcols) = scratch.split_at_mut(pl * npos);
        let w_range = self.offset..self.offset + oc * pl;
        for n in 0..batch {
            let xs = &x[n * self.in_len()..(n + 1) * self.in_len()];
            let dys = &dy[n * self.out_len()..(n + 1) * self.out_len()];
            self.im2col_t(xs, cols);
            gemm(
                1.0,
                MatRef::row_major(dys, oc, npos),
                MatRef::row_major(cols, pl, npos).t(),
                1.0,
                MatMut::row_major(&mut grads[w_range.clone()], oc, pl),
            );
            let gb = &mut grads[w_range.end..w_range.end + oc];
            for (o, g) in gb.iter_mut().enumerate() {
                *g += dys[o * npos..(o + 1) * npos].iter().sum::<f32>();
            }
            if let Some(dx) = dx.as_deref_mut() {
                gemm(
                    1.0,
                    MatRef::row_major(self.weight(params), oc, pl).t(),
                    MatRef::row_major(dys, oc, npos),
                    0.0,
                    MatMut::row_major(dcols, pl, npos),
                );
                let dxs = &mut dx[n * self.in_len()..(n + 1) * self.in_len()];
                dxs.fill(0.0);
                for c in 0..self.in_channels {
                    for ky in 0..k {
                        for kx in 0..k {
                            let p = (c * k + ky) * k + kx;
                            let src = &dcols[p * npos..(p + 1) * npos];
                            for oy in 0..oh {
                                let d = c * self.in_h * self.in_w + (oy + ky) * self.in_w + kx;
                                for (t, s) in dxs[d..d + ow].iter_mut().zip(&src[oy * ow..]) {
                                    *t += s;
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}
