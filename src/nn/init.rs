//! Weight initialisation schemes.

use rand::Rng;

/// PyTorch's default for `Linear` and `Conv2d` (kaiming-uniform with a = √5): weights and
/// biases both `U(−1/√fan_in, 1/√fan_in)`.
pub fn pytorch_default(weight: &mut [f32], bias: &mut [f32], fan_in: usize, rng: &mut impl Rng) {
    let bound = 1.0 / (fan_in as f32).sqrt();
    for w in weight.iter_mut().chain(bias.iter_mut()) {
        *w = rng.random_range(-bound..bound);
    }
}

/// Xavier-uniform weights `U(±√(6/(fan_in+fan_out)))` and zero biases (SAC's `weight_init`).
pub fn xavier_uniform(
    weight: &mut [f32],
    bias: &mut [f32],
    fan_in: usize,
    fan_out: usize,
    rng: &mut impl Rng,
) {
    let bound = (6.0 / (fan_in + fan_out) as f32).sqrt();
    for w in weight.iter_mut() {
        *w = rng.random_range(-bound..bound);
    }
    bias.fill(0.0);
}

/// `target ← source` (hard target-network copy).
pub fn hard_update(target: &mut [f32], source: &[f32]) {
    target.copy_from_slice(source);
}

/// `target ← τ·source + (1 − τ)·target` (Polyak averaging).
pub fn polyak_update(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t = tau * s + (1.0 - tau) * *t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn bounds_are_respected_and_used() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut w = vec![0.0; 4000];
        let mut b = vec![0.0; 10];
        pytorch_default(&mut w, &mut b, 16, &mut rng);
        let max = w.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(max <= 0.25 && max > 0.24, "{max}");
        xavier_uniform(&mut w, &mut b, 30, 70, &mut rng);
        let max = w.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let bound = (6.0f32 / 100.0).sqrt();
        assert!(max <= bound && max > 0.97 * bound);
        assert!(b.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn polyak_interpolates() {
        let mut t = vec![0.0, 10.0];
        polyak_update(&mut t, &[1.0, 0.0], 0.25);
        assert_eq!(t, vec![0.25, 7.5]);
        hard_update(&mut t, &[3.0, 4.0]);
        assert_eq!(t, vec![3.0, 4.0]);
    }
}
