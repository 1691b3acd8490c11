//! Contract: the local evaluation of the 4rooms conv network (background once per goal,
//! windows around the agent) equals the dense reference — outputs and parameter
//! gradients — up to float summation order, for every cell including the borders, for
//! batches with repeated inputs and several goals, and with reused backgrounds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use risc::agent::{ConvQNet, ConvQNetConfig, DenseCache, GridInput, Head, LocalCache};
use risc::env::{Cell, FourRoomsLayout};

fn assert_close(a: &[f32], b: &[f32], rel: f32, abs: f32, what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = abs + rel * x.abs().max(y.abs());
        assert!((x - y).abs() <= tol, "{what}[{i}]: local {x} vs dense {y}");
    }
}

fn check(cfg: ConvQNetConfig, head: Head, inputs: &[GridInput], seed: u64) {
    let layout = FourRoomsLayout::paper();
    let net = ConvQNet::new(&cfg, 19, layout.walls(), 4, head);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = net.init_params(&mut rng);
    let dout: Vec<f32> = (0..inputs.len() * 4)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut dc = DenseCache::default();
    let dense = net.forward_dense(&p, inputs, &mut dc).to_vec();
    let mut gd = vec![0.0; p.len()];
    net.backward_dense(&p, &mut dc, &dout, &mut gd);
    let mut lc = LocalCache::default();
    // Twice with the same version: the second call reuses the backgrounds.
    for _ in 0..2 {
        let local = net.forward_local(&p, Some(7), inputs, &mut lc).to_vec();
        // Outputs are O(0.1–1); float reordering errors are O(1e-6).
        assert_close(&local, &dense, 1e-4, 1e-5, "output");
        let mut gl = vec![0.0; p.len()];
        net.backward_local(&p, &mut lc, &dout, &mut gl);
        // Gradients sum thousands of terms; allow for reordering at 1e-4 relative.
        let scale = gd.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert_close(&gl, &gd, 1e-3, 1e-4 * scale, "gradient");
    }
}

#[test]
fn local_equals_dense_on_every_free_cell() {
    let layout = FourRoomsLayout::paper();
    let inputs: Vec<GridInput> = layout
        .free_cells()
        .iter()
        .map(|&c| GridInput {
            agent: c,
            goal: layout.goal(),
        })
        .collect();
    check(ConvQNetConfig::default(), Head::Linear, &inputs, 1);
}

#[test]
fn local_equals_dense_with_repeats_goals_and_sigmoid_head() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let layout = FourRoomsLayout::paper();
    let cells = layout.free_cells();
    let goals = [Cell::new(17, 17), Cell::new(1, 1), Cell::new(5, 12)];
    let inputs: Vec<GridInput> = (0..64)
        .map(|_| GridInput {
            agent: cells[rng.random_range(0..8)],
            goal: goals[rng.random_range(0..3)],
        })
        .chain([GridInput {
            agent: Cell::new(17, 17),
            goal: Cell::new(17, 17),
        }])
        .collect();
    check(
        ConvQNetConfig::default(),
        Head::ShiftedSigmoid(2.0),
        &inputs,
        2,
    );
    let wide = ConvQNetConfig {
        channels: vec![8, 8, 8, 8],
        mlp_layers: vec![64, 8],
        ..Default::default()
    };
    check(wide, Head::Linear, &inputs, 3);
    let one = ConvQNetConfig {
        channels: vec![5],
        mlp_layers: vec![],
        ..Default::default()
    };
    check(one, Head::Linear, &inputs, 4);
}

#[test]
fn batch_of_one_uses_the_same_numbers() {
    let layout = FourRoomsLayout::paper();
    let inputs = [GridInput {
        agent: Cell::new(18 - 1, 1),
        goal: layout.goal(),
    }];
    check(ConvQNetConfig::default(), Head::Linear, &inputs, 5);
}

#[test]
fn batch_composition_changes_outputs_only_within_float_tolerance() {
    // Evaluating all 260 cells in one call, in chunks, or one at a time agrees to float
    // tolerance (not bit for bit: the GEMM's blocking depends on the shapes, and a batch of
    // one takes the GEMV path). Runs stay deterministic because a run always evaluates the
    // same batches; `MAP_CHUNK` is part of what a result depends on.
    let layout = FourRoomsLayout::paper();
    let net = ConvQNet::new(
        &ConvQNetConfig::default(),
        19,
        layout.walls(),
        4,
        Head::Linear,
    );
    let p = net.init_params(&mut ChaCha8Rng::seed_from_u64(11));
    let inputs: Vec<GridInput> = layout
        .free_cells()
        .iter()
        .map(|&c| GridInput {
            agent: c,
            goal: layout.goal(),
        })
        .collect();
    let mut cache = LocalCache::default();
    let all = net.forward_local(&p, None, &inputs, &mut cache).to_vec();
    let again = net
        .forward_local(&p, None, &inputs, &mut LocalCache::default())
        .to_vec();
    assert!(all == again, "same batch, same bits");
    for chunk in [1usize, 7, 32, 64, 130] {
        let mut c = LocalCache::default();
        let mut got = Vec::new();
        for part in inputs.chunks(chunk) {
            got.extend_from_slice(net.forward_local(&p, Some(1), part, &mut c));
        }
        assert_close(&got, &all, 1e-5, 1e-6, "chunked output");
    }
}
