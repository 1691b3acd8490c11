//! The CPU evaluator runs a network's program to the same numbers as the network itself:
//! the 4rooms conv nets (dense path) and the SAC critic, actor and their chain.

#![allow(clippy::unwrap_used)]

use risc::agent::sac::program::{CriticOutput, policy_value_program};
use risc::agent::sac::{
    ActorCache, CriticCache, GaussianActor, HeadOutput, TrunkPlacement, TwinCritic,
};
use risc::agent::{ConvQNet, ConvQNetConfig, DenseCache, GridInput, Head, QOutput};
use risc::compute::program::Op;
use risc::compute::{CpuEvaluator, Input, Job, Program};
use risc::env::FourRoomsLayout;
use risc::seed::SeedStream;

fn close(a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * (1.0 + y.abs()), "[{i}]: {x} vs {y}");
    }
}

fn grid_inputs(layout: &FourRoomsLayout, n: usize) -> Vec<GridInput> {
    let free = layout.free_cells();
    (0..n)
        .map(|i| GridInput {
            agent: free[(i * 37) % free.len()],
            goal: free[(i * 11 + 5) % free.len()],
        })
        .collect()
}

#[test]
fn conv_qnet_program_matches_the_dense_path() {
    let layout = FourRoomsLayout::paper();
    let walls = layout.walls();
    let mut rng = SeedStream::new(3).rng("net");
    for (config, head) in [
        (ConvQNetConfig::default(), Head::Linear),
        (ConvQNetConfig::default(), Head::ShiftedSigmoid(2.0)),
        (
            ConvQNetConfig {
                channels: vec![8],
                mlp_layers: vec![32, 16],
                ..Default::default()
            },
            Head::Linear,
        ),
    ] {
        let net = ConvQNet::new(&config, 19, walls, 4, head);
        let params = net.init_params(&mut rng);
        let inputs = grid_inputs(&layout, 70);
        let mut cache = DenseCache::default();
        let want = net.forward_dense(&params, &inputs, &mut cache).to_vec();
        let cells: Vec<[u32; 2]> = inputs.iter().map(GridInput::cells).collect();
        let program = net.program("q", QOutput::AllAndMax).unwrap();
        let got = CpuEvaluator::new()
            .run(&Job {
                program: &program,
                weights: &[&params],
                input: Input::Grid(&cells),
            })
            .unwrap();
        for (row, w) in got.chunks_exact(5).zip(want.chunks_exact(4)) {
            close(&row[..4], w, 1e-6);
            assert_eq!(row[4], w.iter().copied().fold(f32::MIN, f32::max));
        }
    }
}

#[test]
fn sac_programs_match_the_networks() {
    let mut rng = SeedStream::new(4).rng("sac");
    let (obs_goal, act, n) = (15, 3, 33);
    for output in [HeadOutput::Linear, HeadOutput::HalfCosine] {
        let critic = TwinCritic::new(
            obs_goal,
            act,
            50,
            &[64, 64],
            2,
            output,
            TrunkPlacement::First,
        );
        let mut params = vec![0.0; critic.num_params()];
        critic.init_trunk(&mut params, &mut rng);
        critic.init_heads(&mut params, &mut rng);
        // Non-trivial LayerNorm and biases.
        for (i, p) in params.iter_mut().enumerate() {
            *p += 0.01 * ((i % 7) as f32 - 3.0);
        }
        let x: Vec<f32> = (0..n * obs_goal)
            .map(|i| ((i * 13 % 17) as f32 - 8.0) / 4.0)
            .collect();
        let a: Vec<f32> = (0..n * act)
            .map(|i| ((i * 5 % 11) as f32 - 5.0) / 5.0)
            .collect();
        let mut cache = CriticCache::default();
        let heads = critic.forward(&params, &x, &a, n, &mut cache).to_vec();
        let min = critic.min_values(n, &mut cache).to_vec();
        let mut dense = Vec::new();
        for i in 0..n {
            dense.extend_from_slice(&x[i * obs_goal..(i + 1) * obs_goal]);
            dense.extend_from_slice(&a[i * act..(i + 1) * act]);
        }
        let mut cpu = CpuEvaluator::new();
        let p_heads = critic.program("c", CriticOutput::Heads).unwrap();
        let got = cpu
            .run(&Job {
                program: &p_heads,
                weights: &[&params],
                input: Input::Dense(&dense),
            })
            .unwrap();
        // Network: head-major [2, n]; program: sample-major [n, 2].
        let want: Vec<f32> = (0..n).flat_map(|i| [heads[i], heads[n + i]]).collect();
        close(&got, &want, 1e-6);
        let p_min = critic.program("c", CriticOutput::Min).unwrap();
        let got = cpu
            .run(&Job {
                program: &p_min,
                weights: &[&params],
                input: Input::Dense(&dense),
            })
            .unwrap();
        close(&got, &min, 1e-6);

        let actor = GaussianActor::new(obs_goal, act, 50, &[64, 64]);
        let mut ap = vec![0.0; actor.num_params()];
        actor.init(&mut ap, &mut rng);
        let mut ac = ActorCache::default();
        actor.forward(&ap, &x, n, &mut ac);
        let mean: Vec<f32> = ac.mean[..n * act].iter().map(|m| m.tanh()).collect();
        let pa = actor.program("pi").unwrap();
        let got = cpu
            .run(&Job {
                program: &pa,
                weights: &[&ap],
                input: Input::Dense(&x),
            })
            .unwrap();
        close(&got, &mean, 1e-6);

        let chain = policy_value_program("v", &actor, &critic, CriticOutput::Min).unwrap();
        let got = cpu
            .run(&Job {
                program: &chain,
                weights: &[&ap, &params],
                input: Input::Dense(&x),
            })
            .unwrap();
        let mut cache = CriticCache::default();
        critic.forward(&params, &x, &mean, n, &mut cache);
        close(&got, critic.min_values(n, &mut cache), 1e-6);

        // One operation (one GPU dispatch) per layer and per unavoidable copy: the trunks
        // read their input in place and write into the heads' input, and the chain's policy
        // writes its action there too, so the critic copies only its action and the chain
        // copies nothing. Critic: load, action copy, trunk linear + norm, 2 heads × 3 linear,
        // twin-min, store; the chain adds the actor's trunk (2) and its 3 linear layers.
        let copies = |p: &Program| p.ops.iter().filter(|o| matches!(o, Op::Map { .. })).count();
        assert_eq!((p_min.ops.len(), copies(&p_min)), (12, 1));
        assert_eq!((chain.ops.len(), copies(&chain)), (16, 0));
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let critic = TwinCritic::new(4, 2, 8, &[8], 2, HeadOutput::Linear, TrunkPlacement::First);
    let p = critic.program("c", CriticOutput::Min).unwrap();
    let params = vec![0.0; critic.num_params()];
    let mut cpu = CpuEvaluator::new();
    let short = vec![0.0; 5];
    let e = cpu.run(&Job {
        program: &p,
        weights: &[&params],
        input: Input::Dense(&short),
    });
    assert!(e.unwrap_err().to_string().contains("not a multiple of 6"));
    let e = cpu.run(&Job {
        program: &p,
        weights: &[&params[1..]],
        input: Input::Dense(&[0.0; 6]),
    });
    assert!(
        e.unwrap_err()
            .to_string()
            .contains("expected parameter vectors")
    );
    let e = cpu.run(&Job {
        program: &p,
        weights: &[&params],
        input: Input::Grid(&[[0, 0]]),
    });
    assert!(e.unwrap_err().to_string().contains("does not match"));
}
