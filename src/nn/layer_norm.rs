//! Layer normalisation over the last dimension, with learned gain and bias.

/// LayerNorm with `gamma [dim]` then `beta [dim]` at `offset` (PyTorch: ε = 1e-5,
/// biased variance, gain initialised to 1 and bias to 0).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerNorm {
    /// Normalised feature count.
    pub dim: usize,
    /// Where `gamma` starts in the flat parameter vector.
    pub offset: usize,
    /// Variance epsilon.
    pub eps: f32,
}

impl LayerNorm {
    /// A layer with PyTorch's ε.
    pub fn new(dim: usize, offset: usize) -> Self {
        Self {
            dim,
            offset,
            eps: 1e-5,
        }
    }

    /// Number of parameters (`2·dim`).
    pub fn num_params(&self) -> usize {
        2 * self.dim
    }

    /// Sets gain 1 and bias 0.
    pub fn init(&self, params: &mut [f32]) {
        params[self.offset..self.offset + self.dim].fill(1.0);
        params[self.offset + self.dim..self.offset + 2 * self.dim].fill(0.0);
    }

    /// Forward pass; `xhat` and `rstd` (per row) are kept for the backward pass.
    ///
    /// # Shapes
    /// `x, y, xhat: [batch, dim]`, `rstd: [batch]`.
    pub fn forward(
        &self,
        params: &[f32],
        x: &[f32],
        batch: usize,
        y: &mut [f32],
        xhat: &mut [f32],
        rstd: &mut [f32],
    ) {
        let d = self.dim;
        let gamma = &params[self.offset..self.offset + d];
        let beta = &params[self.offset + d..self.offset + 2 * d];
        for n in 0..batch {
            let xs = &x[n * d..(n + 1) * d];
            let mean = xs.iter().map(|&v| f64::from(v)).sum::<f64>() / d as f64;
            let var = xs
                .iter()
                .map(|&v| (f64::from(v) - mean).powi(2))
                .sum::<f64>()
                / d as f64;
            let r = (1.0 / (var + f64::from(self.eps)).sqrt()) as f32;
            rstd[n] = r;
            for j in 0..d {
                let h = (xs[j] - mean as f32) * r;
                xhat[n * d + j] = h;
                y[n * d + j] = h * gamma[j] + beta[j];
            }
        }
    }

    /// Backward pass: accumulates `dγ`, `dβ` into `grads` and overwrites `dx`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        xhat: &[f32],
        rstd: &[f32],
        dy: &[f32],
        batch: usize,
        grads: &mut [f32],
        dx: &mut [f32],
    ) {
        let d = self.dim;
        let gamma = &params[self.offset..self.offset + d];
        for n in 0..batch {
            let (h, g) = (&xhat[n * d..(n + 1) * d], &dy[n * d..(n + 1) * d]);
            let mut sum_dh = 0.0f32;
            let mut sum_dh_h = 0.0f32;
            for j in 0..d {
                let dh = g[j] * gamma[j];
                sum_dh += dh;
                sum_dh_h += dh * h[j];
                grads[self.offset + j] += g[j] * h[j];
                grads[self.offset + d + j] += g[j];
            }
            let inv = 1.0 / d as f32;
            for j in 0..d {
                let dh = g[j] * gamma[j];
                dx[n * d + j] = rstd[n] * (dh - inv * sum_dh - h[j] * inv * sum_dh_h);
            }
        }
    }
}
