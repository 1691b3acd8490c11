//! The tanh-squashed Gaussian sample of the SAC actor and its backward pass
//! (`GaussianPolicyHead` in `risc/agents/sac.py`): element-wise math shared by the agent
//! and by the training tapes of [`crate::compute`], which must compute the same bits.

/// `log √(2π)`.
pub const HALF_LOG_2PI: f32 = 0.918_938_5;

/// `log(1 + eˣ)` as `torch.nn.functional.softplus` computes it (β = 1, threshold 20).
pub fn softplus(x: f32) -> f32 {
    if x > 20.0 { x } else { x.exp().ln_1p() }
}

/// The reparameterised, tanh-squashed Gaussian sample of each row: `a = tanh(μ + σ·ε)`
/// and `log π(a)` per row.
///
/// `log N(u; μ, σ)` is evaluated as `−ε²/2 − log σ − log √(2π)`, which equals PyTorch's
/// `−(u − μ)²/(2σ²) − log σ − log √(2π)` exactly in real arithmetic.
///
/// # Shapes
/// `mean, log_std, eps, action: [batch, act_dim]`, `log_prob: [batch]`.
pub fn squashed_sample(
    mean: &[f32],
    log_std: &[f32],
    eps: &[f32],
    act_dim: usize,
    action: &mut [f32],
    log_prob: &mut [f32],
) {
    let ln2 = std::f32::consts::LN_2;
    for (b, lp) in log_prob.iter_mut().enumerate() {
        let r = b * act_dim..(b + 1) * act_dim;
        let mut sum = 0.0f64;
        for (((&m, &ls), &e), a) in mean[r.clone()]
            .iter()
            .zip(&log_std[r.clone()])
            .zip(&eps[r.clone()])
            .zip(&mut action[r])
        {
            let u = m + ls.exp() * e;
            sum += f64::from(-0.5 * e * e - ls - HALF_LOG_2PI);
            sum -= f64::from(2.0 * (ln2 - u - softplus(-2.0 * u)));
            *a = u.tanh();
        }
        *lp = sum as f32;
    }
}

/// Backward of [`squashed_sample`] through the reparameterisation: given `∂L/∂a` and
/// `∂L/∂log π`, overwrites `∂L/∂μ` and `∂L/∂log σ` (w.r.t. the clamped log-std).
///
/// With `g_u = ∂L/∂a·(1 − a²) + ∂L/∂log π · 2a` (the squashing correction has
/// `∂/∂u = −2 tanh u`; `log N` contributes nothing through `u` once `u = μ + σε`):
/// `∂L/∂μ = g_u` and `∂L/∂log σ = g_u·σε − ∂L/∂log π`.
#[allow(clippy::too_many_arguments)]
pub fn squashed_sample_backward(
    log_std: &[f32],
    eps: &[f32],
    action: &[f32],
    daction: &[f32],
    dlog_prob: &[f32],
    act_dim: usize,
    dmean: &mut [f32],
    dlog_std: &mut [f32],
) {
    for (b, &dlp) in dlog_prob.iter().enumerate() {
        for i in b * act_dim..(b + 1) * act_dim {
            let a = action[i];
            let gu = daction[i] * (1.0 - a * a) + dlp * 2.0 * a;
            dmean[i] = gu;
            dlog_std[i] = gu * log_std[i].exp() * eps[i] - dlp;
        }
    }
}
