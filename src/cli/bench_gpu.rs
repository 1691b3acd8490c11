//! `risc bench gpu`: states per second of batched network evaluation, CPU against GPU, for
//! the 4rooms conv Q-net (paper size) and a SAC 256×256 twin critic, batch 1 … 65 536; then
//! the SAC update on the GPU for K batched seeds ([`super::bench_sac_gpu`]).
//!
//! Every GPU number includes the input upload, all dispatches and the output readback of
//! a call; parameters are uploaded once (the evaluator caches them by content, as in
//! training between updates). The CPU columns are the reference evaluator (dense layers
//! through `matrixmultiply`, one thread) and, for 4rooms, the agents' exact local path.

use anyhow::{Context, Result};
use risc::agent::sac::program::CriticOutput;
use risc::agent::sac::{HeadOutput, TrunkPlacement, TwinCritic};
use risc::agent::{ConvQNet, ConvQNetConfig, DqnConfig, GridDqn, GridInput, Head, QOutput};
use risc::compute::{
    CpuEvaluator, DevicePref, GpuEvaluator, GpuOptions, Input, Job, Program, QEvaluator,
};
use risc::env::{Cell, FourRoomsLayout};
use risc::seed::SeedStream;
use std::time::Instant;

/// Calls `f` until `budget` seconds have passed (at least twice, after one warm-up call);
/// returns seconds per call.
fn time_per_call(budget: f64, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?;
    let t = Instant::now();
    let mut n = 0u32;
    while n < 2 || t.elapsed().as_secs_f64() < budget {
        f()?;
        n += 1;
    }
    Ok(t.elapsed().as_secs_f64() / f64::from(n))
}

/// One network under test.
struct Net {
    title: &'static str,
    program: Program,
    params: Vec<Vec<f32>>,
    /// Inputs for `n` samples: grid cells or dense floats.
    cells: Vec<[u32; 2]>,
    dense: Vec<f32>,
}

const MAX_BATCH: usize = 65_536;

fn four_rooms() -> Result<(Net, GridDqn)> {
    let layout = FourRoomsLayout::paper();
    let walls = layout.walls();
    let net = ConvQNet::new(&ConvQNetConfig::default(), 19, walls, 4, Head::Linear);
    let seeds = SeedStream::new(0);
    let mut init = seeds.rng("init");
    let dqn = GridDqn::new(
        &DqnConfig::default(),
        layout.walls(),
        false,
        &mut init,
        seeds.rng("act"),
        seeds.rng("replay"),
    );
    let free = layout.free_cells();
    let cells = (0..MAX_BATCH)
        .map(|i| {
            GridInput {
                agent: free[(i * 7919) % free.len()],
                goal: free[(i * 104_729 + 3) % free.len()],
            }
            .cells()
        })
        .collect();
    Ok((
        Net {
            title: "4rooms conv Q-net (16-16-16 conv, MLP 16, 4 actions; 1.08 M MAC/state)",
            program: net.program("4rooms q", QOutput::All)?,
            params: vec![dqn.q_params().to_vec()],
            cells,
            dense: Vec::new(),
        },
        dqn,
    ))
}

fn sac_critic() -> Result<Net> {
    let (obs_goal, act) = (12, 3);
    let critic = TwinCritic::new(
        obs_goal,
        act,
        50,
        &[256, 256],
        2,
        HeadOutput::Linear,
        TrunkPlacement::First,
    );
    let mut rng = SeedStream::new(0).rng("critic");
    let mut params = vec![0.0; critic.num_params()];
    critic.init_trunk(&mut params, &mut rng);
    critic.init_heads(&mut params, &mut rng);
    let dense = (0..MAX_BATCH * (obs_goal + act))
        .map(|i| ((i * 37 % 101) as f32 - 50.0) / 25.0)
        .collect();
    Ok(Net {
        title: "SAC twin critic (trunk 50, heads 256×256, 12+3 inputs, twin-min)",
        program: critic.program("sac critic", CriticOutput::Min)?,
        params: vec![params],
        cells: Vec::new(),
        dense,
    })
}

fn job_with<'a>(net: &'a Net, weights: &'a [&'a [f32]], n: usize) -> Job<'a> {
    let input = if net.cells.is_empty() {
        let d = net.dense.len() / MAX_BATCH;
        Input::Dense(&net.dense[..n * d])
    } else {
        Input::Grid(&net.cells[..n])
    };
    Job {
        program: &net.program,
        weights,
        input,
    }
}

/// Prints the table for one network; returns the crossover batch (first batch size at
/// which the GPU beats the reference CPU evaluator), if any.
fn table(
    net: &Net,
    gpu: &mut GpuEvaluator,
    mut local: Option<&mut GridDqn>,
    max_batch: usize,
    budget: f64,
) -> Result<Option<usize>> {
    let weights: Vec<&[f32]> = net.params.iter().map(Vec::as_slice).collect();
    let macs = net.program.macs_per_sample() as f64;
    println!("\n## {}", net.title);
    let local_col = if local.is_some() {
        " CPU local path states/s |"
    } else {
        ""
    };
    println!(
        "| batch | CPU reference states/s |{local_col} GPU states/s | GPU GFLOP/s | GPU / CPU |"
    );
    println!(
        "|---|---|{}---|---|---|",
        if local.is_some() { "---|" } else { "" }
    );
    let mut cpu = CpuEvaluator::new();
    let mut crossover = None;
    let mut batch = 1;
    while batch <= max_batch.min(MAX_BATCH) {
        let job = job_with(net, &weights, batch);
        let cpu_s = time_per_call(budget, || {
            cpu.evaluate(&[job]).map(|_| ()).map_err(Into::into)
        })?;
        let gpu_s = time_per_call(budget, || {
            gpu.evaluate(&[job]).map(|_| ()).map_err(Into::into)
        })?;
        let local_txt = match local.as_deref_mut() {
            Some(dqn) => {
                let inputs: Vec<GridInput> = net.cells[..batch]
                    .iter()
                    .map(|&[a, g]| GridInput {
                        agent: Cell::from_index(a as usize),
                        goal: Cell::from_index(g as usize),
                    })
                    .collect();
                let s = time_per_call(budget, || {
                    dqn.q_values(&inputs);
                    Ok(())
                })?;
                format!(" {:.3e} |", batch as f64 / s)
            }
            None => String::new(),
        };
        let (c, g) = (batch as f64 / cpu_s, batch as f64 / gpu_s);
        if crossover.is_none() && g > c {
            crossover = Some(batch);
        }
        println!(
            "| {batch} | {c:.3e} |{local_txt} {g:.3e} | {:.2} | {:.2} |",
            2.0 * macs * g / 1e9,
            g / c
        );
        // Stop before a step that would take far too long on a slow (software) adapter.
        if 4.0 * cpu_s.max(gpu_s) > 20.0 {
            println!("| … | stopped: the next batch would take over 20 s per call | | | |");
            break;
        }
        batch *= 4;
    }
    match crossover {
        Some(b) => println!("\ncrossover (GPU faster than the CPU reference): batch {b}"),
        None => println!("\nno crossover up to the largest batch measured"),
    }
    Ok(crossover)
}

/// Runs the benchmark on the adapter `device` selects: `auto` hardware adapters only (a
/// machine without one fails, naming what it found), `gpu` software ones too.
pub fn run(device: DevicePref, max_batch: usize, budget: f64, max_seeds: usize) -> Result<()> {
    let allow_software = match device {
        DevicePref::Auto => false,
        DevicePref::Gpu => true,
        DevicePref::Cpu => anyhow::bail!(
            "`risc bench gpu --device cpu` has no GPU to measure: use --device auto (hardware \
             adapters) or --device gpu (software ones too)"
        ),
    };
    let mut gpu = pollster::block_on(GpuEvaluator::new(GpuOptions {
        allow_software,
        chunk_limit: None,
    }))
    .with_context(|| {
        format!(
            "--device {}: no usable GPU adapter",
            if allow_software { "gpu" } else { "auto" }
        )
    })?;
    println!("## Batched network evaluation, CPU vs GPU");
    println!("adapter: {}", QEvaluator::name(&gpu));
    println!("GPU times include the input upload and the readback; parameters are cached.");
    let (rooms, mut dqn) = four_rooms()?;
    table(&rooms, &mut gpu, Some(&mut dqn), max_batch, budget)?;
    let sac = sac_critic()?;
    table(&sac, &mut gpu, None, max_batch, budget)?;
    super::bench_sac_gpu::table(allow_software, budget, max_seeds)
}
