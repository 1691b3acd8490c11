//! A GPU training tape keeps its memory: after a warm-up, hundreds of SAC updates on the
//! device grow the process by less than a few kilobytes each. Mesa 22.3's lavapipe (CI's
//! adapter) keeps memory it never returns for some loop shapes in a kernel — about 140 KB
//! per dispatch for the twin-minimum's backward as first written, so 2.5 GB after a 20 000
//! step point-mass run — and this test names which shapes `shaders/train.wgsl` must avoid.
//!
//! Its own test binary, one test: the resident set is the process's, and no other test may
//! allocate beside it. Linux only (it reads `/proc/self/status`). Needs a GPU adapter,
//! software ones included; without one it prints why and passes — unless
//! `RISC_REQUIRE_GPU=1` (the README's test command sets it after installing lavapipe), when it
//! fails.

#![cfg(target_os = "linux")]
#![allow(clippy::unwrap_used)]

#[path = "common/gpu.rs"]
mod gpu;

use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTape, SacTransition};
use risc::compute::{GpuOptions, GpuTape, TapeRunner};
use risc::seed::SeedStream;

const DIMS: SacDims = SacDims {
    obs: 5,
    goal: 3,
    action: 3,
};

/// Updates before the first reading (pipelines, allocator pools and the driver's caches
/// settle) and between the two readings.
const WARM_UP: usize = 100;
const MEASURED: usize = 300;
/// The most the process may grow per update, in bytes: the leak it guards against was 50
/// times this.
const BUDGET_PER_UPDATE: f64 = 4096.0;

fn resident_bytes() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    let kb: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    kb * 1024.0
}

fn transition(i: usize) -> SacTransition {
    let f = |k: usize, n: usize| -> Vec<f32> {
        (0..n)
            .map(|j| ((i * 31 + k * 7 + j * 13) % 17) as f32 / 8.5 - 1.0)
            .collect()
    };
    SacTransition {
        obs: f(0, DIMS.obs),
        goal: f(1, DIMS.goal),
        action: f(2, DIMS.action),
        reward: (i % 3) as f32 / 2.0,
        next_obs: f(3, DIMS.obs),
        terminated: i.is_multiple_of(7),
        truncated: i.is_multiple_of(5),
    }
}

#[test]
fn hundreds_of_gpu_updates_keep_the_process_size() {
    let config = SacConfig {
        hidden_units: vec![64, 64],
        trunk_dim: 16,
        batch_size: 64,
        min_replay_history: 0,
        replay_capacity: 256,
        ..SacConfig::default()
    };
    let mut agent = SacAgent::new(&config, DIMS, &SeedStream::new(1), "forward").unwrap();
    for i in 0..200 {
        agent.add_demo(transition(i));
    }
    let tape = SacTape::new(&agent, 256).unwrap();
    let options = GpuOptions {
        allow_software: true,
        chunk_limit: None,
    };
    let mut gpu = match pollster::block_on(GpuTape::new(tape.tape.clone(), 1, options)) {
        Ok(g) => g,
        Err(e) => {
            gpu::no_adapter("GPU memory", &e);
            return;
        }
    };
    eprintln!("adapter: {}", gpu.name());
    tape.load(&agent, &mut gpu, 0).unwrap();
    let mut steps = 0;
    let mut update = |from: usize, n: usize, gpu: &mut GpuTape| {
        for i in from..from + n {
            tape.update(&mut agent, transition(1000 + i), gpu, 0, &mut steps)
                .unwrap();
        }
        // A read waits for every step submitted so far.
        gpu.read_state(0, 0, 1).unwrap();
    };
    update(0, WARM_UP, &mut gpu);
    let before = resident_bytes();
    update(WARM_UP, MEASURED, &mut gpu);
    let grown = (resident_bytes() - before) / MEASURED as f64;
    eprintln!("{grown:.0} bytes per update over {MEASURED} updates");
    assert!(
        grown < BUDGET_PER_UPDATE,
        "the process grew {grown:.0} bytes per GPU update (budget {BUDGET_PER_UPDATE})"
    );
}
