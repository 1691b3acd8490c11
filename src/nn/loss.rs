//! Losses.

/// Mean squared error `mean((pred − target)²)` and its gradient `2(pred − target)/n`.
pub fn mse(pred: &[f32], target: &[f32], grad: &mut [f32]) -> f32 {
    assert_eq!(pred.len(), target.len(), "mse: lengths differ");
    let n = pred.len() as f32;
    let mut loss = 0.0f64;
    for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(target) {
        let e = p - t;
        loss += f64::from(e * e);
        *g = 2.0 * e / n;
    }
    (loss / f64::from(n)) as f32
}
