//! The GPU evaluator through the browser's WebGPU matches the CPU reference (headless
//! Chromium with `--enable-unsafe-webgpu`, SwiftShader; flags in `tests/webdriver.json`).
//! In the browser the readback is asynchronous: the test submits, then yields to the
//! event loop until `try_collect` has the result. A missing WebGPU adapter fails the test.
//!
//! Run: `WASM_BINDGEN_TEST_WEBDRIVER_JSON=tests/webdriver.json
//! CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner
//! cargo test --target wasm32-unknown-unknown --test web_compute`.

#![cfg(target_arch = "wasm32")]
#![allow(clippy::unwrap_used)]

use risc::agent::sac::program::{CriticOutput, policy_value_program};
use risc::agent::sac::{GaussianActor, HeadOutput, TrunkPlacement, TwinCritic};
use risc::agent::{ConvQNet, ConvQNetConfig, GridInput, Head, QOutput};
use risc::compute::{CpuEvaluator, GpuEvaluator, GpuOptions, Input, Job, QEvaluator};
use risc::env::FourRoomsLayout;
use risc::seed::SeedStream;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

const REL: f32 = 2e-5;
const ABS: f32 = 2e-5;

/// Resolves after `ms` milliseconds (yields to the browser's event loop).
async fn sleep(ms: i32) {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        let window = web_sys::window().unwrap();
        window
            .set_timeout_with_callback_and_timeout_and_arguments_0(resolve.unchecked_ref(), ms)
            .unwrap();
    });
    wasm_bindgen_futures::JsFuture::from(promise).await.unwrap();
}

async fn evaluate(gpu: &mut GpuEvaluator, jobs: &[Job<'_>]) -> Vec<Vec<f32>> {
    gpu.submit(jobs).unwrap();
    for _ in 0..3000 {
        if let Some(r) = gpu.try_collect() {
            return r.unwrap();
        }
        sleep(5).await;
    }
    panic!("no WebGPU result after 15 s");
}

#[wasm_bindgen_test]
async fn webgpu_matches_the_cpu_reference() {
    let mut gpu = GpuEvaluator::new(GpuOptions {
        allow_software: true,
        chunk_limit: Some(100),
    })
    .await
    .expect("a WebGPU adapter (Chromium needs --enable-unsafe-webgpu)");
    web_sys::console::log_1(&format!("adapter: {:?}", gpu.adapter_info()).into());

    let layout = FourRoomsLayout::paper();
    let walls = layout.walls();
    let mut rng = SeedStream::new(7).rng("web");
    let q_net = ConvQNet::new(&ConvQNetConfig::default(), 19, walls, 4, Head::Linear);
    let s_net = ConvQNet::new(
        &ConvQNetConfig::default(),
        19,
        walls,
        4,
        Head::ShiftedSigmoid(2.0),
    );
    let qp = q_net.init_params(&mut rng);
    let sp = s_net.init_params(&mut rng);
    let q_prog = q_net.program("q", QOutput::AllAndMax).unwrap();
    let s_prog = s_net.program("success", QOutput::Max).unwrap();
    let cells: Vec<[u32; 2]> = layout
        .free_cells()
        .iter()
        .map(|&c| {
            GridInput {
                agent: c,
                goal: layout.goal(),
            }
            .cells()
        })
        .collect();

    let (og, act) = (12, 3);
    let critic = TwinCritic::new(
        og,
        act,
        50,
        &[64, 64],
        2,
        HeadOutput::HalfCosine,
        TrunkPlacement::First,
    );
    let actor = GaussianActor::new(og, act, 50, &[64, 64]);
    let mut cp = vec![0.0; critic.num_params()];
    critic.init_trunk(&mut cp, &mut rng);
    critic.init_heads(&mut cp, &mut rng);
    let mut ap = vec![0.0; actor.num_params()];
    actor.init(&mut ap, &mut rng);
    let chain = policy_value_program("success at pi", &actor, &critic, CriticOutput::Min).unwrap();
    let x: Vec<f32> = (0..130 * og)
        .map(|i| ((i * 29 % 41) as f32 - 20.0) / 10.0)
        .collect();

    let jobs = [
        Job {
            program: &q_prog,
            weights: &[&qp],
            input: Input::Grid(&cells),
        },
        Job {
            program: &s_prog,
            weights: &[&sp],
            input: Input::Grid(&cells),
        },
        Job {
            program: &chain,
            weights: &[&ap, &cp],
            input: Input::Dense(&x),
        },
        // Three samples: the linear layers take the one-output-per-invocation kernel.
        Job {
            program: &chain,
            weights: &[&ap, &cp],
            input: Input::Dense(&x[..3 * og]),
        },
    ];
    let want = CpuEvaluator::new().evaluate(&jobs).unwrap();
    let got = evaluate(&mut gpu, &jobs).await;
    for (j, (g, c)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g.len(), c.len());
        for (i, (a, b)) in g.iter().zip(c).enumerate() {
            assert!(
                (a - b).abs() <= ABS + REL * b.abs(),
                "job {j}[{i}]: webgpu {a} vs cpu {b}"
            );
        }
    }
}

/// The SAC update as a training tape (`agent::sac::tape`) on the browser's WebGPU: one update
/// equals `SacAgent::update` within the tolerance `tests/tape_parity.rs` states for lavapipe
/// (1e-4 relative above a 1e-3 floor), for every parameter, target, Adam moment and loss.
#[wasm_bindgen_test]
async fn a_sac_update_on_webgpu_matches_the_cpu_update() {
    use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTape, SacTransition};
    use risc::compute::{CpuTape, GpuTape, TapeRunner};
    let dims = SacDims {
        obs: 5,
        goal: 3,
        action: 3,
    };
    let config = SacConfig {
        hidden_units: vec![80, 70],
        trunk_dim: 20,
        batch_size: 96,
        min_replay_history: 0,
        replay_capacity: 400,
        ..SacConfig::default()
    };
    let mut cpu = SacAgent::new(&config, dims, &SeedStream::new(3), "forward").unwrap();
    let mut x = 7u64;
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    };
    let mut transition = |i: usize| SacTransition {
        obs: (0..5).map(|_| next()).collect(),
        goal: (0..3).map(|_| next()).collect(),
        action: (0..3).map(|_| next()).collect(),
        reward: next().max(0.0),
        next_obs: (0..5).map(|_| next()).collect(),
        terminated: i.is_multiple_of(7),
        truncated: i.is_multiple_of(5),
    };
    for i in 0..300 {
        cpu.add_demo(transition(i));
    }
    let mut dev = cpu.clone();
    let tape = SacTape::new(&dev, 400).unwrap();
    let mut gpu = GpuTape::new(
        tape.tape.clone(),
        1,
        GpuOptions {
            allow_software: true,
            chunk_limit: None,
        },
    )
    .await
    .expect("a WebGPU adapter (Chromium needs --enable-unsafe-webgpu)");
    web_sys::console::log_1(&format!("tape adapter: {}", gpu.name()).into());
    tape.load(&dev, &mut gpu, 0).unwrap();
    let tr = transition(1000);
    cpu.update(tr.clone());
    let mut steps = 0;
    tape.update(&mut dev, tr, &mut gpu, 0, &mut steps).unwrap();
    // Read the whole state back asynchronously, then hand it to the agent through a CPU tape.
    let read = gpu.start_read(0, 0, tape.tape.state_len);
    let mut state = None;
    for _ in 0..3000 {
        if let Some(r) = gpu.try_finish(&read) {
            state = Some(r.unwrap());
            break;
        }
        sleep(5).await;
    }
    let state = state.expect("no WebGPU readback after 15 s");
    let mut holder = CpuTape::new(tape.tape.clone(), 1).unwrap();
    holder.write_state(0, 0, &state);
    tape.store(&mut holder, 0, &mut dev, steps).unwrap();
    let pairs = [
        (
            "actor",
            cpu.actor_params().to_vec(),
            dev.actor_params().to_vec(),
        ),
        (
            "critic",
            cpu.critic_params().to_vec(),
            dev.critic_params().to_vec(),
        ),
        (
            "q target",
            cpu.q_target_params().to_vec(),
            dev.q_target_params().to_vec(),
        ),
        ("moments", cpu.optimiser_moments(), dev.optimiser_moments()),
        ("alpha", vec![cpu.alpha()], vec![dev.alpha()]),
    ];
    for (name, want, got) in pairs {
        assert_eq!(want.len(), got.len(), "{name}");
        let rel = want
            .iter()
            .zip(&got)
            .map(|(a, b)| (a - b).abs() / (1e-3 + a.abs()))
            .fold(0.0, f32::max);
        web_sys::console::log_1(&format!("{name}: max relative difference {rel:.3e}").into());
        assert!(rel < 1e-4, "{name}: max relative difference {rel}");
    }
}
