//! Adam, exactly as `torch.optim.Adam` computes it (no weight decay, no amsgrad).

use serde::{Deserialize, Serialize};

/// Adam state for one flat parameter vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Learning rate (default 1e-3).
    pub lr: f32,
    /// First-moment decay β₁ (0.9).
    pub beta1: f32,
    /// Second-moment decay β₂ (0.999).
    pub beta2: f32,
    /// Denominator ε (1e-8).
    pub eps: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

impl Adam {
    /// PyTorch's defaults with learning rate `lr`, for `n` parameters.
    pub fn new(lr: f32, n: usize) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// The first- and second-moment vectors.
    pub fn moments(&self) -> (&[f32], &[f32]) {
        (&self.m, &self.v)
    }

    /// Replaces the moments and the step count (a training tape handing its state back).
    ///
    /// # Panics
    /// If a moment vector's length is not the parameter count.
    pub fn set_state(&mut self, m: &[f32], v: &[f32], steps: u64) {
        self.m.copy_from_slice(m);
        self.v.copy_from_slice(v);
        self.t = steps;
    }

    /// The step size `lr/(1 − β₁ᵗ)` and `√(1 − β₂ᵗ)` of step `t` (from 1), computed in
    /// `f64` as [`Adam::step`] does.
    pub fn hyper(&self, t: u64) -> (f32, f32) {
        let t = t as i32;
        let bc1 = 1.0 - f64::from(self.beta1).powi(t);
        let bc2 = 1.0 - f64::from(self.beta2).powi(t);
        ((f64::from(self.lr) / bc1) as f32, bc2.sqrt() as f32)
    }

    /// One update: `p ← p − lr/(1−β₁ᵗ) · m / (√v/√(1−β₂ᵗ) + ε)`, with subnormal moments
    /// flushed to zero.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len(), "adam: parameter count changed");
        assert_eq!(grads.len(), self.m.len(), "adam: gradient count differs");
        self.t += 1;
        let (step_size, bc2_sqrt) = self.hyper(self.t);
        let betas = [self.beta1, self.beta2, self.eps];
        adam_update(
            params,
            grads,
            &mut self.m,
            &mut self.v,
            step_size,
            bc2_sqrt,
            betas,
        );
    }
}

/// The element-wise Adam update of [`Adam::step`] with its step size and `√(1 − β₂ᵗ)`
/// given (`betas` = `β₁, β₂, ε`): what the training tapes run.
pub fn adam_update(
    params: &mut [f32],
    grads: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    step_size: f32,
    bc2_sqrt: f32,
    betas: [f32; 3],
) {
    let [b1, b2, eps] = betas;
    let n = params.len();
    let (p, g, m, v) = (&mut params[..n], &grads[..n], &mut m[..n], &mut v[..n]);
    // Index loop over equal-length slices with branch-free selects: vectorises.
    for i in 0..n {
        let gi = g[i];
        let mi = b1 * m[i] + (1.0 - b1) * gi;
        let vi = b2 * v[i] + (1.0 - b2) * gi * gi;
        // Flush subnormal moments to zero. The moments of units whose gradient is zero
        // decay geometrically into the subnormal range, where x86 arithmetic is ~100×
        // slower; their contribution to the step (< 1e-30) is nil.
        let mi = if mi.abs() < f32::MIN_POSITIVE {
            0.0
        } else {
            mi
        };
        let vi = if vi < f32::MIN_POSITIVE { 0.0 } else { vi };
        m[i] = mi;
        v[i] = vi;
        p[i] -= step_size * mi / (vi.sqrt() / bc2_sqrt + eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
        // With bias correction, step 1 is lr · g/(|g| + ε') ≈ lr · sign(g).
        let mut p = vec![1.0, -2.0, 0.5];
        let mut adam = Adam::new(0.1, 3);
        adam.step(&mut p, &[3.0, -0.5, 0.0]);
        assert!((p[0] - 0.9).abs() < 1e-6);
        assert!((p[1] + 1.9).abs() < 1e-6);
        assert_eq!(p[2], 0.5);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut p = vec![5.0f32, -3.0];
        let mut adam = Adam::new(0.05, 2);
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 1.0), 2.0 * (p[1] + 1.0)];
            adam.step(&mut p, &g);
        }
        assert!(
            (p[0] - 1.0).abs() < 1e-2 && (p[1] + 1.0).abs() < 1e-2,
            "{p:?}"
        );
    }
}
