//! Finite-difference gradient checks for every layer, loss and the whole conv networks.
//! Contract: each analytic gradient agrees with central differences of an f64 loss to a
//! relative error below 2e-2 (f32 forward passes with ε = 1e-2 perturbations).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use risc::agent::{ConvQNet, ConvQNetConfig, DenseCache, Evaluation, GridInput, Head};
use risc::env::{Cell, FourRoomsLayout};
use risc::nn::grad_check::max_relative_error;
use risc::nn::{Conv2d, LayerNorm, Linear, activation, loss};

const TOL: f64 = 2e-2;

fn random(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// Weighted-sum loss `Σ w·y` so that `dL/dy = w`.
fn weighted(y: &[f32], w: &[f32]) -> f64 {
    y.iter()
        .zip(w)
        .map(|(a, b)| f64::from(*a) * f64::from(*b))
        .sum()
}

#[test]
fn linear_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for batch in [1, 3] {
        let l = Linear {
            in_dim: 5,
            out_dim: 4,
            offset: 2,
        };
        let mut p = random(l.num_params() + 2, &mut rng);
        let x = random(batch * 5, &mut rng);
        let w = random(batch * 4, &mut rng);
        let mut g = vec![0.0; p.len()];
        let mut dx = vec![0.0; batch * 5];
        l.backward(&p, &x, &w, batch, &mut g, Some(&mut dx));
        let f = |p: &[f32]| {
            let mut y = vec![0.0; batch * 4];
            l.forward(p, &x, batch, &mut y);
            weighted(&y, &w)
        };
        assert!(max_relative_error(&mut p, &g, f, 1e-2, 100) < TOL);
        let mut xv = x.clone();
        let fx = |x: &[f32]| {
            let mut y = vec![0.0; batch * 4];
            l.forward(&p, x, batch, &mut y);
            weighted(&y, &w)
        };
        assert!(max_relative_error(&mut xv, &dx, fx, 1e-2, 100) < TOL);
    }
}

#[test]
fn conv2d_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let c = Conv2d {
        in_channels: 2,
        out_channels: 3,
        kernel: 3,
        in_h: 6,
        in_w: 5,
        offset: 1,
    };
    let batch = 2;
    let mut p = random(c.num_params() + 1, &mut rng);
    let x = random(batch * c.in_len(), &mut rng);
    let w = random(batch * c.out_len(), &mut rng);
    let mut g = vec![0.0; p.len()];
    let mut dx = vec![0.0; x.len()];
    let mut scratch = Vec::new();
    c.backward(&p, &x, &w, batch, &mut g, Some(&mut dx), &mut scratch);
    let f = |p: &[f32]| {
        let mut y = vec![0.0; batch * c.out_len()];
        c.forward(p, &x, batch, &mut y, &mut Vec::new());
        weighted(&y, &w)
    };
    assert!(max_relative_error(&mut p, &g, f, 1e-2, 200) < TOL);
    let mut xv = x.clone();
    let fx = |x: &[f32]| {
        let mut y = vec![0.0; batch * c.out_len()];
        c.forward(&p, x, batch, &mut y, &mut Vec::new());
        weighted(&y, &w)
    };
    assert!(max_relative_error(&mut xv, &dx, fx, 1e-2, 200) < TOL);
}

#[test]
fn layer_norm_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let ln = LayerNorm::new(7, 0);
    let batch = 3;
    let mut p = random(ln.num_params(), &mut rng);
    let x = random(batch * 7, &mut rng);
    let w = random(batch * 7, &mut rng);
    let (mut y, mut xh, mut rs) = (vec![0.0; 21], vec![0.0; 21], vec![0.0; 3]);
    ln.forward(&p, &x, batch, &mut y, &mut xh, &mut rs);
    let mut g = vec![0.0; p.len()];
    let mut dx = vec![0.0; 21];
    ln.backward(&p, &xh, &rs, &w, batch, &mut g, &mut dx);
    let f = |p: &[f32]| {
        let (mut y, mut xh, mut rs) = (vec![0.0; 21], vec![0.0; 21], vec![0.0; 3]);
        ln.forward(p, &x, batch, &mut y, &mut xh, &mut rs);
        weighted(&y, &w)
    };
    assert!(max_relative_error(&mut p, &g, f, 1e-2, 100) < TOL);
    let mut xv = x.clone();
    let fx = |x: &[f32]| {
        let (mut y, mut xh, mut rs) = (vec![0.0; 21], vec![0.0; 21], vec![0.0; 3]);
        ln.forward(&p, x, batch, &mut y, &mut xh, &mut rs);
        weighted(&y, &w)
    };
    assert!(max_relative_error(&mut xv, &dx, fx, 1e-3, 100) < TOL);
}

#[test]
fn activation_and_head_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // Keep inputs away from ReLU's kink so central differences are valid.
    let mut x: Vec<f32> = random(40, &mut rng)
        .into_iter()
        .map(|v| if v.abs() < 0.05 { v + 0.2 } else { v } * 3.0)
        .collect();
    let w = random(40, &mut rng);
    type Act = (fn(&mut [f32]), fn(&[f32], &[f32], &mut [f32]));
    let acts: [(&str, Act); 4] = [
        (
            "relu",
            (activation::relu, |_x, y, d| activation::relu_backward(y, d)),
        ),
        (
            "tanh",
            (activation::tanh, |_x, y, d| activation::tanh_backward(y, d)),
        ),
        (
            "sigmoid(x-2)",
            (
                |v| activation::shifted_sigmoid(v, 2.0),
                |_x, y, d| activation::shifted_sigmoid_backward(y, d),
            ),
        ),
        (
            "(1-cos x)/2",
            (activation::half_cosine, |x, _y, d| {
                activation::half_cosine_backward(x, d)
            }),
        ),
    ];
    for (name, (fwd, bwd)) in acts {
        let mut y = x.clone();
        fwd(&mut y);
        let mut d = w.clone();
        bwd(&x, &y, &mut d);
        let f = |x: &[f32]| {
            let mut y = x.to_vec();
            fwd(&mut y);
            weighted(&y, &w)
        };
        let err = max_relative_error(&mut x, &d, f, 1e-3, 40);
        assert!(err < TOL, "{name}: {err}");
    }
}

#[test]
fn mse_gradient() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut pred = random(9, &mut rng);
    let target = random(9, &mut rng);
    let mut g = vec![0.0; 9];
    let l = loss::mse(&pred, &target, &mut g);
    assert!(l > 0.0);
    let f = |p: &[f32]| {
        let mut g = vec![0.0; 9];
        f64::from(loss::mse(p, &target, &mut g))
    };
    assert!(max_relative_error(&mut pred, &g, f, 1e-3, 9) < TOL);
}

fn small_net(head: Head) -> ConvQNet {
    let cfg = ConvQNetConfig {
        channels: vec![3, 4],
        mlp_layers: vec![6],
        evaluation: Evaluation::Dense,
    };
    ConvQNet::new(&cfg, 19, FourRoomsLayout::paper().walls(), 4, head)
}

#[test]
fn whole_conv_network_gradients() {
    for head in [Head::Linear, Head::ShiftedSigmoid(2.0)] {
        let net = small_net(head);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut p = net.init_params(&mut rng);
        let inputs = [
            GridInput {
                agent: Cell::new(1, 1),
                goal: Cell::new(17, 17),
            },
            GridInput {
                agent: Cell::new(9, 7),
                goal: Cell::new(17, 17),
            },
            GridInput {
                agent: Cell::new(16, 17),
                goal: Cell::new(1, 1),
            },
        ];
        let w = random(inputs.len() * 4, &mut rng);
        let mut cache = DenseCache::default();
        net.forward_dense(&p, &inputs, &mut cache);
        let mut g = vec![0.0; p.len()];
        net.backward_dense(&p, &mut cache, &w, &mut g);
        let f = |p: &[f32]| {
            let mut c = DenseCache::default();
            weighted(net.forward_dense(p, &inputs, &mut c), &w)
        };
        let err = max_relative_error(&mut p, &g, f, 2e-3, 300);
        assert!(err < TOL, "{head:?}: {err}");
    }
}
