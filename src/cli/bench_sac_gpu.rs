//! The SAC-update table of `risc bench gpu`: updates per second of the paper-size SAC update
//! (batch 256, [256, 256] networks, trunk 50, tabletop's 6 + 6 → 3) as a training tape on
//! the GPU for K = 1, 8, 64 seeds batched in every dispatch, beside the CPU agent's own
//! update on one core and on every core (one agent per thread, all updating at once).
//!
//! A GPU step is what training does each env step: every seed's new transition and upload
//! region (batch indices, noise, step sizes) written, then one submission of the whole
//! update for all seeds; the timing ends with a readback, so it covers the device's work.

use anyhow::Result;
use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTape, SacTransition};
use risc::compute::{GpuOptions, GpuTape, TapeRunner};
use risc::seed::SeedStream;
use std::time::Instant;

const DIMS: SacDims = SacDims {
    obs: 6,
    goal: 6,
    action: 3,
};

/// Replay rows of the benchmark's agents (learning starts after the first 1 000).
const ROWS: usize = 4_096;

/// A paper-size agent with 1 000 stored transitions, learning from its next update.
fn agent(seed: u64) -> Result<(SacAgent, Transitions)> {
    let config = SacConfig {
        min_replay_history: 0,
        replay_capacity: ROWS,
        ..SacConfig::default()
    };
    let mut a = SacAgent::new(&config, DIMS, &SeedStream::new(seed), "bench")?;
    let mut trs = Transitions(seed.wrapping_mul(0x9e37_79b9) + 1);
    for _ in 0..1_000 {
        a.add_demo(trs.next());
    }
    Ok((a, trs))
}

/// Uniform random transitions from a small generator.
struct Transitions(u64);

impl Transitions {
    fn uniform(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    fn next(&mut self) -> SacTransition {
        let mut v = |n: usize| (0..n).map(|_| self.uniform()).collect::<Vec<f32>>();
        SacTransition {
            obs: v(6),
            goal: v(6),
            action: v(3),
            reward: 0.0,
            next_obs: v(6),
            terminated: false,
            truncated: false,
        }
    }
}

/// CPU updates per second of one agent on one thread, over about `budget` seconds.
fn cpu_rate(budget: f64) -> Result<f64> {
    let (mut a, mut trs) = agent(0)?;
    a.update(trs.next());
    let t = Instant::now();
    let mut n = 0u32;
    while n < 2 || t.elapsed().as_secs_f64() < budget {
        a.update(trs.next());
        n += 1;
    }
    Ok(f64::from(n) / t.elapsed().as_secs_f64())
}

/// CPU updates per second of `threads` agents updating side by side, one per thread.
fn cpu_rate_all(threads: usize, budget: f64) -> Result<f64> {
    let rates: Vec<Result<f64>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(|| cpu_rate(budget))).collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a bench thread panicked")))
            })
            .collect()
    });
    rates.into_iter().sum()
}

/// GPU updates per second (all seeds together) of `k` batched seeds; seconds per step.
fn gpu_rate(k: usize, allow_software: bool, budget: f64) -> Result<(f64, f64, String)> {
    let (base, _) = agent(0)?;
    let tape = SacTape::new(&base, ROWS)?;
    let mut gpu = pollster::block_on(GpuTape::new(
        tape.tape.clone(),
        k,
        GpuOptions {
            allow_software,
            chunk_limit: None,
        },
    ))?;
    let mut seeds = Vec::with_capacity(k);
    for s in 0..k {
        let (a, trs) = agent(s as u64)?;
        tape.load(&a, &mut gpu, s)?;
        seeds.push((a, trs, 0u64));
    }
    let mut step = |gpu: &mut GpuTape| -> Result<()> {
        for (s, (a, trs, steps)) in seeds.iter_mut().enumerate() {
            tape.update_deferred(a, trs.next(), gpu, s, steps)?;
        }
        gpu.step()?;
        Ok(())
    };
    step(&mut gpu)?;
    gpu.read_state(0, tape.layout.stats, 1)?;
    let t = Instant::now();
    let mut n = 0u32;
    while n < 2 || t.elapsed().as_secs_f64() < budget {
        step(&mut gpu)?;
        n += 1;
    }
    gpu.read_state(0, tape.layout.stats, 1)?;
    let secs = t.elapsed().as_secs_f64() / f64::from(n);
    Ok((k as f64 / secs, secs, gpu.name()))
}

/// Prints the table: K = 1, 8, 64 up to `max_seeds` (stopping early on a slow, software
/// adapter).
pub fn table(allow_software: bool, budget: f64, max_seeds: usize) -> Result<()> {
    let (base, _) = agent(0)?;
    let gflop = 2.0 * base.macs_per_update() as f64 / 1e9;
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let one = cpu_rate(budget.max(0.5))?;
    let all = cpu_rate_all(cores, budget.max(0.5))?;
    println!(
        "\n## SAC update as a training tape (batch 256, [256, 256], 6+6 → 3), K seeds batched"
    );
    println!(
        "GFLOP per update {gflop:.3}; CPU agent: {one:.1} updates/s on 1 core, {all:.1} on \
         all {cores} cores (one agent per thread)"
    );
    println!(
        "| seeds K | GPU updates/s (all seeds) | ms per step | GFLOP/s | × 1 core | × {cores} cores |"
    );
    println!("|---|---|---|---|---|---|");
    let mut adapter = String::new();
    for k in [1, 8, 64].into_iter().filter(|&k| k <= max_seeds) {
        let (rate, secs, name) = gpu_rate(k, allow_software, budget)?;
        adapter = name;
        println!(
            "| {k} | {rate:.1} | {:.2} | {:.1} | {:.2} | {:.2} |",
            1e3 * secs,
            rate * gflop,
            rate / one,
            rate / all
        );
        if 8.0 * secs > 10.0 {
            println!("| … | stopped: the next K would take over 10 s per step | | | | |");
            break;
        }
    }
    println!("tape adapter: {adapter}");
    Ok(())
}
