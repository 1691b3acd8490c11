//! A policy snapshot acts the same natively and in the browser: the committed tabletop
//! RISC seed-0 snapshot of step 150 000, loaded into a run of its `config.toml` as the
//! viewer loads it, gives at 16 fixed states (along its deployed episode, recorded in
//! `tests/golden/snapshot_actions.json`) the same deterministic actions and success-critic
//! values on every target within 1e-5, and its deployed episode reaches the goal.
//! The arithmetic is not bit-identical: the GEMM kernel differs (AVX2/AVX-512 natively,
//! simd128 in wasm) and sums in another order. Runs under `cargo test` and, through
//! `wasm-bindgen-test-runner`, in headless Chromium (`.ci/test-all`).
//! `RISC_WRITE_GOLDENS=1 cargo test --test web_snapshots` rewrites the golden natively.

use risc::config::ExperimentConfig;
use risc::env::Direction;
use risc::run::{Deployment, Run, Snapshot};
use serde::{Deserialize, Serialize};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

const CONFIG: &str = include_str!("../assets/results/tabletop/viewer/tabletop-risc-s0/config.toml");
const SNAPSHOT: &[u8] = include_bytes!(
    "../assets/results/tabletop/viewer/tabletop-risc-s0/snapshots/step-000150000.bin"
);
const GOLDEN: &str = include_str!("golden/snapshot_actions.json");
/// Largest difference allowed between targets.
const TOLERANCE: f32 = 1e-5;

/// States along the deployed episode and the policy's outputs there.
#[derive(Debug, Serialize, Deserialize)]
struct Golden {
    goal: Vec<f32>,
    states: Vec<Vec<f32>>,
    actions: Vec<f32>,
    success: Vec<f32>,
}

fn deployment() -> Deployment {
    let config = ExperimentConfig::from_toml(CONFIG, "config.toml").expect("the run's config");
    let snap = Snapshot::from_bytes(SNAPSHOT, "step-000150000.bin").expect("a snapshot");
    Deployment::new(&config, &snap, 0).expect("builds")
}

/// The policy's deterministic actions and success values at `states` towards `goal`.
fn outputs(d: &mut Deployment, states: &[Vec<f32>], goal: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let Run::Continuous(t) = d.run_mut() else {
        panic!("tabletop is continuous");
    };
    let agent = t.agent_mut(Direction::Forward);
    let n = states.len();
    let obs: Vec<f32> = states.concat();
    let goals: Vec<f32> = goal.repeat(n);
    let actions = agent.act_deterministic_batch(&obs, &goals, n);
    let x: Vec<f32> = states
        .iter()
        .flat_map(|s| s.iter().chain(goal))
        .copied()
        .collect();
    let success = agent.success_map(&x, n).expect("RISC has a success critic");
    (actions, success)
}

/// Records 16 states along episode 0 (every 12th step).
#[cfg(not(target_arch = "wasm32"))]
fn record() -> Golden {
    let mut d = deployment();
    let (env, goal) = d.continuous().expect("continuous");
    let goal = goal.to_vec();
    let mut states = vec![env.state()];
    while d.step() {
        if d.t().is_multiple_of(12) && states.len() < 16 {
            states.push(d.continuous().expect("continuous").0.state());
        }
    }
    let (actions, success) = outputs(&mut d, &states, &goal);
    Golden {
        goal,
        states,
        actions,
        success,
    }
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_snapshot_acts_the_same_on_every_target() {
    #[cfg(not(target_arch = "wasm32"))]
    if std::env::var_os("RISC_WRITE_GOLDENS").is_some() {
        let g = serde_json::to_string(&record()).expect("serialises");
        std::fs::write("tests/golden/snapshot_actions.json", g + "\n").expect("writes");
    }
    let golden: Golden = serde_json::from_str(GOLDEN).expect("the golden");
    assert_eq!(golden.states.len(), 16);
    let mut d = deployment();
    let (actions, success) = outputs(&mut d, &golden.states, &golden.goal);
    let (da, ds) = (
        max_diff(&actions, &golden.actions),
        max_diff(&success, &golden.success),
    );
    assert!(
        da <= TOLERANCE && ds <= TOLERANCE,
        "actions differ by {da}, success values by {ds}"
    );
    d.finish();
    assert!(d.reached_at().is_some(), "the 150k policy reaches the goal");
}
