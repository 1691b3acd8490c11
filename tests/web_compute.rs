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
