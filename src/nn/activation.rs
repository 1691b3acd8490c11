//! Element-wise activations. Backward passes take the *output* of the forward pass.

/// `x ← max(x, 0)` in place.
pub fn relu(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

/// `dx = dy · [y > 0]` in place on `dy` (PyTorch's convention: the derivative at 0 is 0).
///
/// Every element is stored, selected rather than branched on: a store only where `y ≤ 0`
/// compiles to a branch per element (mispredicted half the time on ReLU outputs) instead of
/// a vector blend, and was 9 % of a SAC update.
pub fn relu_backward(y: &[f32], dy: &mut [f32]) {
    for (d, &v) in dy.iter_mut().zip(y) {
        *d = if v <= 0.0 { 0.0 } else { *d };
    }
}

/// `x ← tanh(x)` in place, vectorised (`rten-vecmath`, within 3 ulp of `f32::tanh`; the
/// scalar libm call was 10 % of a SAC update, for the trunks' `batch × 50` outputs).
pub fn tanh(x: &mut [f32]) {
    use rten_simd::SimdUnaryOp;
    rten_vecmath::Tanh {}.map_mut(x);
}

/// `dx = dy · (1 − y²)` in place on `dy`.
pub fn tanh_backward(y: &[f32], dy: &mut [f32]) {
    for (d, &v) in dy.iter_mut().zip(y) {
        *d *= 1.0 - v * v;
    }
}

/// The DQN success head `σ(x − c)` (`SuccessNet` in `risc/agents/dqn.py`, `correction = 2`),
/// in place.
pub fn shifted_sigmoid(x: &mut [f32], correction: f32) {
    for v in x {
        *v = 1.0 / (1.0 + (-(*v - correction)).exp());
    }
}

/// Backward of [`shifted_sigmoid`]: `dx = dy · y(1 − y)`, in place on `dy`.
pub fn shifted_sigmoid_backward(y: &[f32], dy: &mut [f32]) {
    for (d, &v) in dy.iter_mut().zip(y) {
        *d *= v * (1.0 - v);
    }
}

/// The SAC success head `(1 − cos x)/2 ∈ [0, 1]` (`SACSuccessCriticNetwork` in
/// `risc/agents/sac.py`), in place.
pub fn half_cosine(x: &mut [f32]) {
    for v in x {
        *v = 0.5 * (1.0 - v.cos());
    }
}

/// Backward of [`half_cosine`] given the *input* `x`: `dx = dy · sin(x)/2`, in place on `dy`.
pub fn half_cosine_backward(x: &[f32], dy: &mut [f32]) {
    for (d, &v) in dy.iter_mut().zip(x) {
        *d *= 0.5 * v.sin();
    }
}
