//! Fully connected layer `y = x·Wᵀ + b` on a flat parameter vector.

use super::gemm::{MatMut, MatRef, gemm, gemv_bias};

/// A linear layer: weight `[out, in]` (row-major, PyTorch's layout) then bias `[out]`,
/// stored at `offset` in the network's flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Linear {
    /// Input features.
    pub in_dim: usize,
    /// Output features.
    pub out_dim: usize,
    /// Where the weight starts in the flat parameter vector.
    pub offset: usize,
}

impl Linear {
    /// Number of parameters (`out·in + out`).
    pub fn num_params(&self) -> usize {
        self.out_dim * self.in_dim + self.out_dim
    }

    /// The weight `[out, in]`.
    pub fn weight<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.offset..self.offset + self.out_dim * self.in_dim]
    }

    /// The bias `[out]`.
    pub fn bias<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        let start = self.offset + self.out_dim * self.in_dim;
        &params[start..start + self.out_dim]
    }

    /// Forward pass.
    ///
    /// # Shapes
    /// `x: [batch, in]`, `y: [batch, out]` (overwritten).
    pub fn forward(&self, params: &[f32], x: &[f32], batch: usize, y: &mut [f32]) {
        let (w, b) = (self.weight(params), self.bias(params));
        let (x, y) = (&x[..batch * self.in_dim], &mut y[..batch * self.out_dim]);
        if batch == 1 {
            gemv_bias(w, x, b, y);
            return;
        }
        gemm(
            1.0,
            MatRef::row_major(x, batch, self.in_dim),
            MatRef::row_major(w, self.out_dim, self.in_dim).t(),
            0.0,
            MatMut::row_major(y, batch, self.out_dim),
        );
        for row in y.chunks_exact_mut(self.out_dim) {
            for (v, bb) in row.iter_mut().zip(b) {
                *v += bb;
            }
        }
    }

    /// Backward pass: accumulates `dW += dyᵀ·x`, `db += Σ dy` into `grads` (same layout as
    /// the parameters) and, if asked, overwrites `dx = dy·W`.
    ///
    /// # Shapes
    /// `x: [batch, in]`, `dy: [batch, out]`, `dx: [batch, in]`.
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dy: &[f32],
        batch: usize,
        grads: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        let (o, i) = (self.out_dim, self.in_dim);
        let x = &x[..batch * i];
        let dy = &dy[..batch * o];
        {
            let gw = &mut grads[self.offset..self.offset + o * i];
            gemm(
                1.0,
                MatRef::row_major(dy, batch, o).t(),
                MatRef::row_major(x, batch, i),
                1.0,
                MatMut::row_major(gw, o, i),
            );
        }
        let gb = &mut grads[self.offset + o * i..self.offset + o * i + o];
        for row in dy.chunks_exact(o) {
            for (g, d) in gb.iter_mut().zip(row) {
                *g += d;
            }
        }
        if let Some(dx) = dx {
            gemm(
                1.0,
                MatRef::row_major(dy, batch, o),
                MatRef::row_major(self.weight(params), o, i),
                0.0,
                MatMut::row_major(&mut dx[..batch * i], batch, i),
            );
        }
    }
}
