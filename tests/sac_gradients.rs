//! Finite-difference gradient checks for every piece of the SAC networks.
//!
//! Contract: each analytic gradient agrees with central differences of an f64 loss (from
//! f32 forward passes) to a relative error below 2e-2, as in `tests/nn_gradients.rs`.
//!
//! * The central differences are Richardson-extrapolated, `(4·D(ε/2) − D(ε))/3`, with
//!   ε = 4e-2. Plain `D(1e-2)` misses small gradients by a few percent on the curved
//!   LayerNorm-and-tanh trunk, and any smaller step drowns them in f32 rounding (a
//!   perturbed weight re-rounds every downstream 256-wide product).
//! * Inputs are kept away from kinks: every hidden ReLU's bias is shifted so that the unit
//!   is on (or off) with a margin of 0.1 over the whole batch. Coordinates whose
//!   perturbation still flips a ReLU, the twin minimum or the log-std clamp are skipped,
//!   and at most one in twenty may be.
//! * Losses are recomputed in f64 from the f32 network outputs, never from a returned
//!   f32 loss (which would quantise the differences).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use risc::agent::sac::gaussian::{squashed_sample, squashed_sample_backward};
use risc::agent::sac::{
    ActorCache, CriticCache, GaussianActor, HeadOutput, Mlp, MlpCache, Trunk, TrunkCache,
    TrunkPlacement, TwinCritic,
};
use risc::seed::SeedStream;
use risc::seed::fill_standard_normal;

const TOL: f64 = 2e-2;
const EPS: f32 = 4e-2;
const MARGIN: f32 = 0.1;
const IN: usize = 6;
const ACT: usize = 3;
const TRUNK: usize = 50;
const HIDDEN: [usize; 2] = [256, 256];

fn random(n: usize, scale: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n)
        .map(|_| scale * rng.random_range(-1.0f32..1.0))
        .collect()
}

fn weighted(y: &[f32], w: &[f32]) -> f64 {
    y.iter()
        .zip(w)
        .map(|(a, b)| f64::from(*a) * f64::from(*b))
        .sum()
}

/// Extrapolated central differences at up to `max_checks` coordinates, skipping those
/// where `kinks` (a signature of every piecewise choice in the forward pass) differs at
/// `p ± ε` or `p ± ε/2` from its value at `p`; asserts the contract.
fn check(
    what: &str,
    params: &mut [f32],
    analytic: &[f32],
    mut loss: impl FnMut(&[f32]) -> f64,
    mut kinks: impl FnMut(&[f32]) -> Vec<bool>,
    max_checks: usize,
) {
    assert_eq!(params.len(), analytic.len());
    let stride = (params.len() / max_checks).max(1);
    let base = kinks(params);
    let (mut worst, mut checked, mut skipped) = (0.0f64, 0usize, 0usize);
    for i in (0..params.len()).step_by(stride) {
        let orig = params[i];
        let mut diff = |h: f32, params: &mut [f32]| {
            params[i] = orig + h;
            let (up, k_up) = (loss(params), kinks(params));
            params[i] = orig - h;
            let (down, k_down) = (loss(params), kinks(params));
            params[i] = orig;
            let smooth = k_up == base && k_down == base;
            ((up - down) / (2.0 * f64::from(h)), smooth)
        };
        let (d1, ok1) = diff(EPS, params);
        let (d2, ok2) = diff(EPS / 2.0, params);
        if !(ok1 && ok2) {
            skipped += 1;
            continue;
        }
        checked += 1;
        let numeric = (4.0 * d2 - d1) / 3.0;
        let a = f64::from(analytic[i]);
        let err = (a - numeric).abs() / (a.abs() + numeric.abs()).max(1e-3);
        if err > TOL {
            println!("  coord {i}: analytic {a:.4e} numeric {numeric:.4e} d1 {d1:.4e} d2 {d2:.4e}");
        }
        worst = worst.max(err);
    }
    println!("{what}: worst {worst:.2e} over {checked} coordinates ({skipped} at kinks)");
    assert!(worst < TOL, "{what}: relative error {worst}");
    assert!(
        checked > 0 && skipped * 20 <= checked + skipped,
        "{what}: {skipped} skipped, {checked} checked"
    );
}

fn no_kinks(_: &[f32]) -> Vec<bool> {
    Vec::new()
}

fn new_params(n: usize, init: impl FnOnce(&mut [f32], &mut risc::seed::Rng)) -> Vec<f32> {
    let mut p = vec![0.0; n];
    init(&mut p, &mut SeedStream::new(11).rng("init"));
    p
}

/// The widths of `mlp`'s layers and how many of them end in a ReLU.
fn relu_layers(mlp: &Mlp) -> (Vec<usize>, usize) {
    let widths: Vec<usize> = mlp.layers.iter().map(|l| l.out_dim).collect();
    let n = widths.len() - usize::from(!mlp.relu_last);
    (widths, n)
}

/// Pre-activations (`relu_last = false`) or activations of layer `l` of `mlp` on `x`.
fn layer_output(
    mlp: &Mlp,
    params: &[f32],
    x: &[f32],
    batch: usize,
    l: usize,
    relu: bool,
) -> Vec<f32> {
    let (widths, _) = relu_layers(mlp);
    let prefix = Mlp::new(mlp.in_dim(), &widths[..=l], relu, mlp.layers[0].offset);
    let mut c = MlpCache::default();
    prefix.forward(params, x, batch, &mut c);
    prefix.output(x, batch, &c).to_vec()
}

/// Which hidden ReLUs of `mlp` are active on `x`.
fn relu_pattern(mlp: &Mlp, params: &[f32], x: &[f32], batch: usize) -> Vec<bool> {
    let (_, n) = relu_layers(mlp);
    (0..n)
        .flat_map(|l| layer_output(mlp, params, x, batch, l, true))
        .map(|v| v > 0.0)
        .collect()
}

/// Shifts each hidden ReLU's bias so that the unit is on (three times in four) or off
/// over the whole batch with a margin of [`MARGIN`].
fn away_from_kinks(mlp: &Mlp, params: &mut [f32], x: &[f32], batch: usize, rng: &mut ChaCha8Rng) {
    let (_, n) = relu_layers(mlp);
    for l in 0..n {
        let z = layer_output(mlp, params, x, batch, l, false);
        let layer = &mlp.layers[l];
        let out = layer.out_dim;
        for i in 0..out {
            let col = (0..batch).map(|b| z[b * out + i]);
            let (lo, hi) = col.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            let shift = if rng.random_range(0..4) < 3 {
                (MARGIN - lo).max(0.0)
            } else {
                (-MARGIN - hi).min(0.0)
            };
            params[layer.offset + layer.in_dim * out + i] += shift;
        }
    }
}

/// `trunk(x) ⊕ a`, the heads' input.
fn concat(critic: &TwinCritic, params: &[f32], x: &[f32], a: &[f32], batch: usize) -> Vec<f32> {
    let mut tc = TrunkCache::default();
    critic.trunk.forward(params, x, batch, &mut tc);
    let t = critic.trunk.dim();
    let mut out = Vec::new();
    for b in 0..batch {
        out.extend_from_slice(&tc.out[b * t..(b + 1) * t]);
        out.extend_from_slice(&a[b * ACT..(b + 1) * ACT]);
    }
    out
}

/// ReLU patterns of every critic head plus the per-sample argmin head.
fn critic_kinks(
    critic: &TwinCritic,
    params: &[f32],
    x: &[f32],
    a: &[f32],
    batch: usize,
) -> Vec<bool> {
    let c = concat(critic, params, x, a, batch);
    let mut out: Vec<bool> = critic
        .heads
        .iter()
        .flat_map(|h| relu_pattern(h, params, &c, batch))
        .collect();
    let mut cc = CriticCache::default();
    let v = critic.forward(params, x, a, batch, &mut cc);
    out.extend((0..batch).map(|b| v[b] < v[batch + b]));
    out
}

/// ReLU patterns of the actor MLP plus whether each raw log-std is inside the clamp.
fn actor_kinks(actor: &GaussianActor, params: &[f32], x: &[f32], batch: usize) -> Vec<bool> {
    let mut tc = TrunkCache::default();
    actor.trunk.forward(params, x, batch, &mut tc);
    let mut out = relu_pattern(&actor.mlp, params, &tc.out, batch);
    let mut mc = MlpCache::default();
    actor.mlp.forward(params, &tc.out, batch, &mut mc);
    let feat = actor.mlp.output(&tc.out, batch, &mc);
    let mut raw = vec![0.0; batch * actor.act_dim()];
    actor.log_std.forward(params, feat, batch, &mut raw);
    out.extend(raw.iter().map(|&r| (-20.0..=10.0).contains(&r)));
    out
}

#[test]
fn trunk_linear_layernorm_tanh() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let batch = 3;
    let trunk = Trunk::new(IN, TRUNK, 5);
    let mut p = new_params(trunk.end() + 3, |p, r| trunk.init(p, r));
    assert!(
        p[trunk.norm_offset..trunk.norm_offset + TRUNK]
            .iter()
            .all(|&g| g == 1.0)
    );
    assert!(
        p[trunk.norm_offset + TRUNK..trunk.end()]
            .iter()
            .all(|&b| b == 0.0)
    );
    // A non-trivial LayerNorm gain and bias.
    for v in &mut p[trunk.norm_offset..trunk.end()] {
        *v += rng.random_range(-0.3f32..0.3);
    }
    let x = random(batch * IN, 1.0, &mut rng);
    let w = random(batch * TRUNK, 1.0, &mut rng);
    let mut cache = TrunkCache::default();
    trunk.forward(&p, &x, batch, &mut cache);
    assert!(cache.out[..batch * TRUNK].iter().all(|v| v.abs() < 1.0));
    let mut g = vec![0.0; p.len()];
    let mut dout = w.clone();
    trunk.backward(&p, &x, &mut dout, batch, &mut cache, &mut g);
    assert!(g[..5].iter().chain(&g[trunk.end()..]).all(|&v| v == 0.0));
    let loss = |p: &[f32]| {
        let mut c = TrunkCache::default();
        trunk.forward(p, &x, batch, &mut c);
        weighted(&c.out[..batch * TRUNK], &w)
    };
    check("trunk", &mut p, &g, loss, no_kinks, 300);
}

#[test]
fn mlp_256_256_relu_head() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch = 3;
    let d_in = TRUNK + ACT;
    for (sizes, relu_last) in [(vec![256, 256, 1], false), (vec![256, 256], true)] {
        let mlp = Mlp::new(d_in, &sizes, relu_last, 2);
        let mut p = new_params(2 + mlp.num_params(), |p, r| mlp.init(p, r));
        let x = random(batch * d_in, 1.0, &mut rng);
        away_from_kinks(&mlp, &mut p, &x, batch, &mut rng);
        let w = random(batch * mlp.out_dim(), 1.0, &mut rng);
        let mut cache = MlpCache::default();
        mlp.forward(&p, &x, batch, &mut cache);
        let mut g = vec![0.0; p.len()];
        let mut dx = vec![0.0; batch * d_in];
        mlp.backward(&p, &x, &w, batch, &mut cache, &mut g, Some(&mut dx));
        let loss = |p: &[f32]| {
            let mut c = MlpCache::default();
            mlp.forward(p, &x, batch, &mut c);
            weighted(mlp.output(&x, batch, &c), &w)
        };
        let kinks = |p: &[f32]| relu_pattern(&mlp, p, &x, batch);
        check("mlp params", &mut p, &g, loss, kinks, 300);

        let mut xv = x.clone();
        let loss_x = |x: &[f32]| {
            let mut c = MlpCache::default();
            mlp.forward(&p, x, batch, &mut c);
            weighted(mlp.output(x, batch, &c), &w)
        };
        let kinks_x = |x: &[f32]| relu_pattern(&mlp, &p, x, batch);
        check("mlp input", &mut xv, &dx, loss_x, kinks_x, 300);

        // The input-only path agrees with the full backward on a column range.
        let mut part = vec![0.0; batch * ACT];
        mlp.backward_input(&p, &w, batch, &mut cache, &mut part, TRUNK..d_in);
        for b in 0..batch {
            for i in 0..ACT {
                let (a, e) = (part[b * ACT + i], dx[b * d_in + TRUNK + i]);
                assert!((a - e).abs() <= 1e-5 * (1.0 + e.abs()), "{a} vs {e}");
            }
        }
    }
}

/// A `[256, 256]` twin critic with Xavier heads, a perturbed LayerNorm, a batch `(x, a)`
/// and its heads' ReLUs moved away from kinks on that batch.
struct CriticCase {
    critic: TwinCritic,
    p: Vec<f32>,
    x: Vec<f32>,
    a: Vec<f32>,
    rng: ChaCha8Rng,
}

fn critic_case(
    output: HeadOutput,
    placement: TrunkPlacement,
    batch: usize,
    seed: u64,
) -> CriticCase {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let critic = TwinCritic::new(IN, ACT, TRUNK, &HIDDEN, 2, output, placement);
    let mut p = new_params(critic.num_params(), |p, r| {
        critic.init_trunk(p, r);
        critic.init_heads(p, r);
    });
    for v in &mut p[critic.trunk.norm_offset..critic.trunk.end()] {
        *v += rng.random_range(-0.3f32..0.3);
    }
    let x = random(batch * IN, 1.0, &mut rng);
    let a = random(batch * ACT, 0.9, &mut rng);
    let c = concat(&critic, &p, &x, &a, batch);
    for h in &critic.heads {
        away_from_kinks(h, &mut p, &c, batch, &mut rng);
    }
    CriticCase {
        critic,
        p,
        x,
        a,
        rng,
    }
}

#[test]
fn twin_critic_heads_share_the_trunk_after_the_action_concat() {
    let batch = 6;
    for (output, placement, seed) in [
        (HeadOutput::Linear, TrunkPlacement::Last, 3),
        (HeadOutput::HalfCosine, TrunkPlacement::First, 4),
    ] {
        let CriticCase {
            critic,
            mut p,
            x,
            a,
            mut rng,
        } = critic_case(output, placement, batch, seed);
        let (tr, hr) = (critic.trunk_range(), critic.heads_range());
        assert_eq!(tr.len() + hr.len(), critic.num_params());
        assert_eq!(tr.start == 0, placement == TrunkPlacement::First);
        let w = random(2 * batch, 1.0, &mut rng);
        let mut cache = CriticCache::default();
        let values = critic.forward(&p, &x, &a, batch, &mut cache).to_vec();
        if output == HeadOutput::HalfCosine {
            assert!(values.iter().all(|v| (0.0..=1.0).contains(v)));
        }
        let mut g = vec![0.0; p.len()];
        critic.backward(&p, &x, &w, batch, &mut cache, &mut g);
        // Both heads reach the trunk: its gradient is the sum of the two heads' gradients.
        let mut per_head = vec![vec![0.0; p.len()]; 2];
        for (j, gj) in per_head.iter_mut().enumerate() {
            let wj: Vec<f32> = (0..2 * batch)
                .map(|i| if i / batch == j { w[i] } else { 0.0 })
                .collect();
            critic.forward(&p, &x, &a, batch, &mut cache);
            critic.backward(&p, &x, &wj, batch, &mut cache, gj);
        }
        for i in tr.clone() {
            let sum = per_head[0][i] + per_head[1][i];
            assert!((g[i] - sum).abs() <= 1e-5 * (1.0 + sum.abs()));
            assert!(per_head[0][i] != 0.0 || per_head[1][i] != 0.0 || g[i] == 0.0);
        }
        let loss = |p: &[f32]| {
            let mut c = CriticCache::default();
            weighted(critic.forward(p, &x, &a, batch, &mut c), &w)
        };
        let kinks = |p: &[f32]| critic_kinks(&critic, p, &x, &a, batch);
        check("critic params", &mut p, &g, loss, kinks, 400);
        // The trunk on its own (the stride above samples few of its coordinates).
        let mut trunk_only = p[tr.clone()].to_vec();
        let loss_t = |t: &[f32]| {
            let mut q = p.clone();
            q[tr.clone()].copy_from_slice(t);
            let mut c = CriticCache::default();
            weighted(critic.forward(&q, &x, &a, batch, &mut c), &w)
        };
        let kinks_t = |t: &[f32]| {
            let mut q = p.clone();
            q[tr.clone()].copy_from_slice(t);
            critic_kinks(&critic, &q, &x, &a, batch)
        };
        check(
            "critic trunk",
            &mut trunk_only,
            &g[tr.clone()],
            loss_t,
            kinks_t,
            150,
        );

        // ∂/∂a through the concatenation.
        let mut da = vec![0.0; batch * ACT];
        critic.forward(&p, &x, &a, batch, &mut cache);
        critic.action_gradient(&p, &w, batch, &mut cache, &mut da);
        let mut av = a.clone();
        let loss_a = |a: &[f32]| {
            let mut c = CriticCache::default();
            weighted(critic.forward(&p, &x, a, batch, &mut c), &w)
        };
        let kinks_a = |a: &[f32]| critic_kinks(&critic, &p, &x, a, batch);
        check("critic action", &mut av, &da, loss_a, kinks_a, 100);
    }
}

#[test]
fn critic_mse_loss() {
    let batch = 3;
    for (output, placement, seed) in [
        (HeadOutput::Linear, TrunkPlacement::Last, 5),
        (HeadOutput::HalfCosine, TrunkPlacement::First, 6),
    ] {
        let CriticCase {
            critic,
            mut p,
            x,
            a,
            mut rng,
        } = critic_case(output, placement, batch, seed);
        let y = random(batch, 1.0, &mut rng);
        let mut cache = CriticCache::default();
        let mut g = vec![0.0; p.len()];
        let l = critic.mse_loss(&p, &x, &a, &y, 0.5, batch, &mut cache, Some(&mut g));
        // In f64 from the f32 head outputs.
        let loss = |p: &[f32]| {
            let mut c = CriticCache::default();
            let v = critic.forward(p, &x, &a, batch, &mut c);
            let sq: f64 = (0..2 * batch)
                .map(|i| (f64::from(v[i]) - f64::from(y[i % batch])).powi(2))
                .sum();
            0.5 * sq / batch as f64
        };
        let by_hand = loss(&p);
        assert!(
            (f64::from(l) - by_hand).abs() < 1e-5 * (1.0 + by_hand),
            "{l} vs {by_hand}"
        );
        let kinks = |p: &[f32]| critic_kinks(&critic, p, &x, &a, batch);
        check("critic mse", &mut p, &g, loss, kinks, 300);
    }
}

#[test]
fn success_head_half_cosine_with_twin_min() {
    let batch = 3;
    let CriticCase {
        critic,
        mut p,
        x,
        a,
        mut rng,
    } = critic_case(HeadOutput::HalfCosine, TrunkPlacement::First, batch, 7);
    // Larger pre-activations so that the cosine is exercised beyond its quadratic region.
    for h in &critic.heads {
        let last = &h.layers[h.layers.len() - 1];
        for v in &mut p[last.offset..last.offset + last.in_dim] {
            *v *= 8.0;
        }
    }
    let w = random(batch, 1.0, &mut rng);
    let mut cache = CriticCache::default();
    let v = critic.forward(&p, &x, &a, batch, &mut cache).to_vec();
    assert!(v.iter().all(|s| (0.0..=1.0).contains(s)));
    let min = critic.min_values(batch, &mut cache).to_vec();
    for b in 0..batch {
        assert_eq!(min[b], v[b].min(v[batch + b]));
    }
    let mut dv = vec![0.0; 2 * batch];
    critic.min_backward(&w, batch, &cache, &mut dv);
    for b in 0..batch {
        // Only the smaller head of each sample receives the gradient.
        let j = usize::from(v[batch + b] < v[b]);
        assert_eq!(dv[j * batch + b], w[b]);
        assert_eq!(dv[(1 - j) * batch + b], 0.0);
    }
    let mut g = vec![0.0; p.len()];
    critic.backward(&p, &x, &dv, batch, &mut cache, &mut g);
    let loss = |p: &[f32]| {
        let mut c = CriticCache::default();
        critic.forward(p, &x, &a, batch, &mut c);
        weighted(critic.min_values(batch, &mut c), &w)
    };
    let kinks = |p: &[f32]| critic_kinks(&critic, p, &x, &a, batch);
    check("success min", &mut p, &g, loss, kinks, 400);
}

#[test]
fn twin_min_splits_ties_evenly() {
    let critic = TwinCritic::new(
        IN,
        ACT,
        TRUNK,
        &[4],
        2,
        HeadOutput::HalfCosine,
        TrunkPlacement::First,
    );
    let p = vec![0.0; critic.num_params()]; // every head outputs (1 − cos 0)/2 = 0
    let mut cache = CriticCache::default();
    critic.forward(&p, &[0.5; IN], &[0.1; ACT], 1, &mut cache);
    let mut dv = [0.0; 2];
    critic.min_backward(&[1.0], 1, &cache, &mut dv);
    assert_eq!(dv, [0.5, 0.5]);
}

#[test]
fn tanh_gaussian_log_prob_and_reparameterised_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let batch = 4;
    let n = batch * ACT;
    let mean = random(n, 1.5, &mut rng);
    let log_std = random(n, 1.0, &mut rng);
    let mut eps = vec![0.0; n];
    fill_standard_normal(&mut SeedStream::new(1).rng("noise"), &mut eps);
    let (mut a, mut lp) = (vec![0.0; n], vec![0.0; batch]);
    squashed_sample(&mean, &log_std, &eps, ACT, &mut a, &mut lp);
    // The change-of-variables density in f64: log N(u; μ, σ) − Σ log(1 − tanh² u).
    for (b, &lp_b) in lp.iter().enumerate() {
        let mut e = 0.0f64;
        for i in b * ACT..(b + 1) * ACT {
            let (m, s) = (f64::from(mean[i]), f64::from(log_std[i]).exp());
            let u = m + s * f64::from(eps[i]);
            e += -0.5 * ((u - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
            e -= (1.0 - u.tanh().powi(2)).ln();
            assert!((f64::from(a[i]) - u.tanh()).abs() < 1e-6);
        }
        let err = (f64::from(lp_b) - e).abs();
        assert!(err < 1e-4 * (1.0 + e.abs()), "{lp_b} vs {e}");
    }
    // L = Σ w_a·a + Σ w_l·log π, through u = μ + σε.
    let wa = random(n, 1.0, &mut rng);
    let wl = random(batch, 1.0, &mut rng);
    let (mut dm, mut ds) = (vec![0.0; n], vec![0.0; n]);
    squashed_sample_backward(&log_std, &eps, &a, &wa, &wl, ACT, &mut dm, &mut ds);
    let loss = |mean: &[f32], log_std: &[f32]| {
        let (mut a, mut lp) = (vec![0.0; n], vec![0.0; batch]);
        squashed_sample(mean, log_std, &eps, ACT, &mut a, &mut lp);
        weighted(&a, &wa) + weighted(&lp, &wl)
    };
    let mut mv = mean.clone();
    check(
        "d/dmean",
        &mut mv,
        &dm,
        |m| loss(m, &log_std),
        no_kinks,
        100,
    );
    let mut sv = log_std.clone();
    check(
        "d/dlog_std",
        &mut sv,
        &ds,
        |s| loss(&mean, s),
        no_kinks,
        100,
    );
}

#[test]
fn standard_normal_draws_have_unit_moments() {
    let mut v = vec![0.0f32; 20_001];
    fill_standard_normal(&mut SeedStream::new(2).rng("noise"), &mut v);
    let n = v.len() as f64;
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = v
        .iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / n;
    assert!(
        mean.abs() < 0.03 && (var - 1.0).abs() < 0.04,
        "{mean} {var}"
    );
}

fn actor_loss_case(log_std_bias: f32, alpha: f32, seed: u64) {
    let batch = 3;
    let actor = GaussianActor::new(IN, ACT, TRUNK, &HIDDEN);
    let mut p = new_params(actor.num_params(), |p, r| actor.init(p, r));
    let ls = &actor.log_std;
    let bias = ls.offset + ls.in_dim * ls.out_dim;
    p[bias..bias + ACT].fill(log_std_bias);
    let CriticCase {
        critic,
        p: mut cp,
        x,
        mut rng,
        ..
    } = critic_case(HeadOutput::Linear, TrunkPlacement::Last, batch, seed + 100);
    let mut tc = TrunkCache::default();
    actor.trunk.forward(&p, &x, batch, &mut tc);
    away_from_kinks(&actor.mlp, &mut p, &tc.out, batch, &mut rng);
    let mut eps = vec![0.0; batch * ACT];
    fill_standard_normal(&mut SeedStream::new(seed).rng("noise"), &mut eps);
    let (mut ac, mut cc) = (ActorCache::default(), CriticCache::default());
    actor.forward(&p, &x, batch, &mut ac);
    actor.sample_with_noise(batch, &mut ac, &eps);
    let c = concat(&critic, &cp, &x, &ac.action, batch);
    for h in &critic.heads {
        away_from_kinks(h, &mut cp, &c, batch, &mut rng);
    }

    let mut g = vec![0.0; p.len()];
    let l = actor.policy_loss(
        &p,
        &critic,
        &cp,
        &x,
        &eps,
        alpha,
        batch,
        &mut ac,
        &mut cc,
        Some(&mut g),
    );
    // In f64 from the sample and the critic values left in the caches.
    let loss_from = |ac: &ActorCache, cc: &CriticCache| {
        let v = critic.values(batch, cc);
        (0..batch)
            .map(|b| {
                let q = f64::from(v[b].min(v[batch + b]));
                f64::from(alpha) * f64::from(ac.log_prob[b]) - q
            })
            .sum::<f64>()
            / batch as f64
    };
    let by_hand = loss_from(&ac, &cc);
    assert!((f64::from(l) - by_hand).abs() < 1e-5 * (1.0 + by_hand.abs()));
    if !(-20.0..=10.0).contains(&log_std_bias) {
        // The log-std head gets no gradient through the clamp.
        assert!(
            g[ls.offset..ls.offset + ls.num_params()]
                .iter()
                .all(|&v| v == 0.0)
        );
        assert!(g.iter().any(|&v| v != 0.0));
    }
    if log_std_bias > 10.0 {
        // σ = e¹⁰ puts u in the thousands, where f32 differences are meaningless.
        return;
    }
    let loss = |p: &[f32]| {
        let (mut ac, mut cc) = (ActorCache::default(), CriticCache::default());
        actor.policy_loss(
            p, &critic, &cp, &x, &eps, alpha, batch, &mut ac, &mut cc, None,
        );
        loss_from(&ac, &cc)
    };
    let kinks = |p: &[f32]| {
        let mut k = actor_kinks(&actor, p, &x, batch);
        let mut ac = ActorCache::default();
        actor.forward(p, &x, batch, &mut ac);
        actor.sample_with_noise(batch, &mut ac, &eps);
        k.extend(critic_kinks(&critic, &cp, &x, &ac.action, batch));
        k
    };
    check("actor loss", &mut p, &g, loss, kinks, 400);
}

#[test]
fn actor_loss_through_the_reparameterisation() {
    actor_loss_case(-0.5, 0.7, 9);
}

#[test]
fn actor_loss_with_the_log_std_clamped() {
    // log σ = −20 adds 20 per dimension to log π: a small α keeps the loss, and so its
    // f32 rounding, small.
    actor_loss_case(-25.0, 0.05, 10);
    actor_loss_case(12.0, 0.7, 11);
}
