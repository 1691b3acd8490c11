//! Finite-difference gradient checking, used by the tests of every layer and loss.

/// Compares an analytic gradient with central differences of `loss` (evaluated in f64 from
/// f32 parameters) at up to `max_checks` coordinates spread over the vector.
///
/// Returns the worst relative error `|a − n| / max(|a| + |n|, floor)`.
pub fn max_relative_error(
    params: &mut [f32],
    analytic: &[f32],
    mut loss: impl FnMut(&[f32]) -> f64,
    eps: f32,
    max_checks: usize,
) -> f64 {
    assert_eq!(params.len(), analytic.len(), "gradient length");
    let stride = (params.len() / max_checks.max(1)).max(1);
    let mut worst = 0.0f64;
    for i in (0..params.len()).step_by(stride) {
        let orig = params[i];
        params[i] = orig + eps;
        let up = loss(params);
        params[i] = orig - eps;
        let down = loss(params);
        params[i] = orig;
        let numeric = (up - down) / (2.0 * f64::from(eps));
        let a = f64::from(analytic[i]);
        let err = (a - numeric).abs() / (a.abs() + numeric.abs()).max(1e-3);
        worst = worst.max(err);
    }
    worst
}
