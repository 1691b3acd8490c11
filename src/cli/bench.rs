//! `risc bench`: throughput of the hot paths and their ratio to the GEMM roofline.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use risc::agent::{DqnConfig, GridDqn, GridTransition};
use risc::env::{FourRooms, FourRoomsLayout};
use risc::nn::gemm::{Engines, MatMut, MatRef, gemm, macs_done, set_engines};
use risc::seed::SeedStream;
use std::time::Instant;

/// Measured sgemm GFLOP/s for a row-major `m×k · k×n` product with the engines in use (best
/// of several repetitions).
pub fn gemm_gflops(m: usize, k: usize, n: usize) -> f64 {
    product_gflops(m, k, n, Layout::Plain, &[risc::nn::gemm::engines()])[0]
}

/// How a benchmarked product's operands are laid out (as the layers use them).
#[derive(Clone, Copy)]
enum Layout {
    /// Both row-major (`dY·W`, the input gradient; the 512³ roofline).
    Plain,
    /// `B` is a transposed row-major matrix (`X·Wᵀ`, a forward pass).
    TransposedB,
    /// `A` is a transposed row-major matrix (`dYᵀ·X`, a weight gradient).
    TransposedA,
}

/// Measured sgemm GFLOP/s for an `m×k · k×n` product laid out as `layout`, for each of
/// `engines`: the best of 9 repetitions of ≈ 2 GFLOP each, the engines taking turns, so that
/// each sees the machine's fast and slow moments alike.
fn product_gflops(m: usize, k: usize, n: usize, layout: Layout, engines: &[Engines]) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let a: Vec<f32> = (0..m * k).map(|_| rng.random()).collect();
    let b: Vec<f32> = (0..k * n).map(|_| rng.random()).collect();
    let mut c = vec![0.0f32; m * n];
    let flops = 2.0 * (m * k * n) as f64;
    let reps = ((2e9 / flops) as usize).clamp(3, 2000);
    let (av, bv) = match layout {
        Layout::Plain => (MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n)),
        Layout::TransposedB => (MatRef::row_major(&a, m, k), MatRef::row_major(&b, n, k).t()),
        Layout::TransposedA => (MatRef::row_major(&a, k, m).t(), MatRef::row_major(&b, k, n)),
    };
    let before = risc::nn::gemm::engines();
    let mut best = vec![f64::INFINITY; engines.len()];
    for _ in 0..9 {
        for (&e, best) in engines.iter().zip(&mut best) {
            set_engines(e);
            let t = Instant::now();
            for _ in 0..reps {
                gemm(1.0, av, bv, 0.0, MatMut::row_major(&mut c, m, n));
            }
            *best = best.min(t.elapsed().as_secs_f64() / reps as f64);
        }
    }
    set_engines(before);
    best.iter().map(|t| flops / t / 1e9).collect()
}

/// Prints the GEMM table, a column per engine, and returns the large-square roofline
/// (GFLOP/s, the best engine's).
pub fn gemm_table(engines: &[Engines]) -> f64 {
    println!("## sgemm (GFLOP/s, one thread)");
    let names: Vec<&str> = engines.iter().map(|e| e.as_str()).collect();
    println!("| shape (m×k·k×n) | what | {} |", names.join(" | "));
    println!("|---|---|{}", "---|".repeat(engines.len()));
    let shapes = [
        (512, 512, 512, Layout::Plain, "roofline reference"),
        (
            256,
            256,
            256,
            Layout::TransposedB,
            "SAC hidden layer forward, X·Wᵀ",
        ),
        (
            256,
            256,
            256,
            Layout::Plain,
            "SAC hidden layer input gradient, dY·W",
        ),
        (
            256,
            256,
            256,
            Layout::TransposedA,
            "SAC hidden layer weight gradient, dYᵀ·X",
        ),
        (
            256,
            256,
            53,
            Layout::TransposedA,
            "SAC first head layer weight gradient, dYᵀ·X",
        ),
        (
            256,
            53,
            256,
            Layout::TransposedB,
            "SAC first head layer forward (trunk 50 + action 3)",
        ),
        (
            4000,
            144,
            16,
            Layout::TransposedB,
            "local conv windows (rows × patch · patchᵀ)",
        ),
        (16, 144, 225, Layout::Plain, "dense conv, one sample"),
        (
            128,
            2704,
            16,
            Layout::TransposedB,
            "flatten → MLP, batch 128",
        ),
    ];
    let mut peak: f64 = 0.0;
    for (m, k, n, layout, what) in shapes {
        let rates = product_gflops(m, k, n, layout, engines);
        if matches!(layout, Layout::Plain) && m == 512 {
            peak = rates.iter().copied().fold(0.0, f64::max);
        }
        let cells: Vec<String> = rates.iter().map(|r| format!("{r:.1}")).collect();
        println!("| {m}×{k}·{k}×{n} | {what} | {} |", cells.join(" | "));
    }
    peak
}

/// 4rooms env steps per second with random actions.
pub fn env_steps_per_second() -> f64 {
    let mut env = FourRooms::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let n = 20_000_000u64;
    let t = Instant::now();
    let mut acc = 0usize;
    for _ in 0..n {
        let (c, _) = env.step(rng.random_range(0..4));
        acc += c.index();
    }
    let dt = t.elapsed().as_secs_f64();
    std::hint::black_box(acc);
    n as f64 / dt
}

/// Benchmarks DQN updates (Q step + success step, batch 128) on a replay filled by a
/// random walk; prints updates/s, GEMM FLOPs per update and the roofline ratio.
pub fn dqn(peak: f64, config: &DqnConfig) {
    let layout = FourRoomsLayout::paper();
    let seeds = SeedStream::new(0);
    // Fill the replay with a 5 000-step random walk before learning starts.
    let warmup = DqnConfig {
        min_replay_history: 5_000,
        ..config.clone()
    };
    let mut agent = GridDqn::new(
        &warmup,
        layout.walls(),
        true,
        &mut seeds.rng("init"),
        seeds.rng("act"),
        seeds.rng("replay"),
    );
    let mut env = FourRooms::new(layout.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let goal = layout.goal();
    let mut add = |agent: &mut GridDqn, rng: &mut ChaCha8Rng| {
        let s = env.agent();
        let a = rng.random_range(0..4usize);
        let (s2, _) = env.step(a);
        agent.update(GridTransition {
            obs: s,
            action: a as u8,
            reward: FourRooms::reward(s2, goal),
            next_obs: s2,
            goal,
            terminated: s2 == goal,
            truncated: false,
        })
    };
    for _ in 0..5_000 {
        add(&mut agent, &mut rng);
    }
    let n = 300;
    let macs0 = macs_done();
    let cpu0 = risc::metrics::process::cpu_seconds();
    let t = Instant::now();
    let mut unique = 0;
    for _ in 0..n {
        unique += add(&mut agent, &mut rng).unique_inputs;
    }
    let dt = t.elapsed().as_secs_f64();
    let cpu = risc::metrics::process::cpu_seconds() - cpu0;
    let flops = 2.0 * (macs_done() - macs0) as f64 / n as f64;
    let dense =
        2.0 * 3.0 * 2.0 * agent.q_net().dense_forward_macs() as f64 * config.batch_size as f64;
    let ups = n as f64 / dt;
    println!(
        "## DQN update (Q step + success step on the same batch of {})",
        config.batch_size
    );
    println!("| quantity | value |");
    println!("|---|---|");
    println!(
        "| evaluation path | {:?} |",
        config.representation_net.evaluation
    );
    println!("| updates/s | {ups:.1} |");
    println!("| CPU ms per update | {:.2} |", 1000.0 * cpu / n as f64);
    println!(
        "| distinct inputs per batch | {:.1} |",
        unique as f64 / n as f64
    );
    println!("| GEMM GFLOP per update (done) | {:.4} |", flops / 1e9);
    println!("| GEMM GFLOP/s achieved | {:.1} |", flops * ups / 1e9);
    println!(
        "| ratio to the sgemm roofline ({peak:.1} GFLOP/s) | {:.0}% |",
        100.0 * flops * ups / 1e9 / peak
    );
    println!(
        "| dense-equivalent GFLOP per update (fwd + 2×bwd, both nets, no dedup) | {:.3} |",
        dense / 1e9
    );
    println!("| dense-equivalent GFLOP/s | {:.1} |", dense * ups / 1e9);
}

/// Compares the local and dense evaluation paths on the same batch (speed only; their
/// equality is a test).
pub fn paths(peak: f64) {
    for evaluation in [
        risc::agent::Evaluation::Local,
        risc::agent::Evaluation::Dense,
    ] {
        let mut cfg = DqnConfig::default();
        cfg.representation_net.evaluation = evaluation;
        dqn(peak, &cfg);
    }
}

/// SAC updates per second at the paper's size ([256, 256] nets, trunk 50, batch 256) for
/// tabletop's dimensions (6 + 6 → 3), with the FLOPs per update and the roofline ratio, for
/// each of `engines`. The machine's speed drifts between seconds, so the updates are timed in
/// rounds that alternate the engines, each engine's block of updates beside its own roofline
/// (the faster of the engines' 512³ products, measured just before it); the table gives the
/// medians over rounds, and the best block against the best roofline (both from the
/// machine's fastest moments).
pub fn sac(engines: &[Engines]) -> anyhow::Result<()> {
    use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTransition};
    let dims = SacDims {
        obs: 6,
        goal: 6,
        action: 3,
    };
    let config = SacConfig {
        min_replay_history: 1_000,
        ..SacConfig::default()
    };
    let mut agent = SacAgent::new(&config, dims, &SeedStream::new(0), "bench")?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut v = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect() };
    let mut transition = || SacTransition {
        obs: v(6),
        goal: v(6),
        action: v(3),
        reward: 0.0,
        next_obs: v(6),
        terminated: false,
        truncated: false,
    };
    for _ in 0..1_010 {
        agent.update(transition());
    }
    let flops = 2.0 * agent.macs_per_update() as f64;
    let (rounds, per_round) = (12, 25);
    // Per engine: (seconds per update, ratio to the block's roofline) of every round. Wall
    // time, as the roofline's: the process is one thread (CPU time here counts in 10 ms ticks).
    let mut rows: Vec<Vec<(f64, f64)>> = vec![Vec::new(); engines.len()];
    let mut peaks = Vec::new();
    for _ in 0..rounds {
        for (e, row) in engines.iter().zip(&mut rows) {
            let peak = roofline(engines);
            peaks.push(peak);
            set_engines(*e);
            let trs: Vec<SacTransition> = (0..per_round).map(|_| transition()).collect();
            let t = Instant::now();
            for tr in trs {
                agent.update(tr);
            }
            let secs = t.elapsed().as_secs_f64() / per_round as f64;
            row.push((secs, flops / secs / 1e9 / peak));
        }
    }
    println!(
        "## SAC update (critic → success critic → actor → α → Polyak), batch 256, [256, 256], 6+6 → 3"
    );
    println!(
        "{rounds} rounds of {per_round} updates per engine, engines alternating; GFLOP per update {:.3}; \
         roofline per block (best 512³ sgemm of the engines) median {:.1} GFLOP/s, range {:.1}–{:.1}",
        flops / 1e9,
        median(&peaks),
        peaks.iter().copied().fold(f64::INFINITY, f64::min),
        peaks.iter().copied().fold(0.0, f64::max),
    );
    println!(
        "| engines | ms per update (median) | best block | updates/s | GFLOP/s | ratio to the roofline (median of blocks) | range | best block / best roofline |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let best_peak = peaks.iter().copied().fold(0.0, f64::max);
    for (e, row) in engines.iter().zip(&rows) {
        let ms = median(&row.iter().map(|r| r.0).collect::<Vec<_>>()) * 1000.0;
        let best = row.iter().map(|r| r.0).fold(f64::INFINITY, f64::min) * 1000.0;
        let ratios: Vec<f64> = row.iter().map(|r| r.1).collect();
        println!(
            "| {} | {ms:.2} | {best:.2} | {:.1} | {:.1} | {:.0} % | {:.0}–{:.0} % | {:.0} % |",
            e.as_str(),
            1000.0 / ms,
            flops / ms / 1e6,
            100.0 * median(&ratios),
            100.0 * ratios.iter().copied().fold(f64::INFINITY, f64::min),
            100.0 * ratios.iter().copied().fold(0.0, f64::max),
            100.0 * flops / best / 1e6 / best_peak,
        );
    }
    set_engines(engines[0]);
    Ok(())
}

/// The best 512³ sgemm rate any of `engines` reaches now (GFLOP/s).
fn roofline(engines: &[Engines]) -> f64 {
    product_gflops(512, 512, 512, Layout::Plain, engines)
        .into_iter()
        .fold(0.0, f64::max)
}

/// The median of `xs` (the mean of the middle two for an even count; 0 for none).
fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// What `risc bench` measures.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum BenchWhat {
    All,
    Gemm,
    Env,
    Dqn,
    Sac,
    /// What a train step costs, zone by zone (`--env`, `--method`, `--steps`, `--csv`).
    Train,
    /// Batched network evaluation, CPU against GPU (not part of `all`).
    Gpu,
}

/// `risc bench WHAT`: prints the chosen tables.
///
/// # Errors
/// What the chosen benchmark fails with (a bad preset, no GPU adapter for `gpu`).
pub fn command(
    what: BenchWhat,
    train: &super::bench_train::TrainBench,
    gpu: (risc::compute::DevicePref, usize, f64, usize),
    gemm_engines: &[Engines],
) -> anyhow::Result<()> {
    let (device, max_batch, budget, max_seeds) = gpu;
    match (what, gemm_engines) {
        (_, []) => anyhow::bail!("--gemm: expected at least one engine"),
        (BenchWhat::Sac | BenchWhat::Gemm, _) | (_, [_]) => {}
        _ => anyhow::bail!(
            "--gemm: several engines are compared by `risc bench sac` and `risc bench gemm` only; give `{}` one",
            clap::ValueEnum::to_possible_value(&what)
                .map(|v| v.get_name().to_owned())
                .unwrap_or_default()
        ),
    }
    set_engines(gemm_engines[0]);
    if matches!(what, BenchWhat::Gpu) {
        return super::bench_gpu::run(device, max_batch, budget, max_seeds);
    }
    let needs_peak = matches!(what, BenchWhat::All | BenchWhat::Gemm | BenchWhat::Dqn);
    let peak = if needs_peak {
        gemm_table(gemm_engines)
    } else {
        0.0
    };
    if matches!(what, BenchWhat::All | BenchWhat::Env) {
        println!(
            "## 4rooms env\n| env steps/s | {:.3e} |",
            env_steps_per_second()
        );
        println!(
            "## door env (rapier2d)\n| env steps/s | {:.3e} |",
            door_steps_per_second()
        );
        println!(
            "## peg env (rapier2d)\n| env steps/s | {:.3e} |",
            peg_steps_per_second()
        );
        println!(
            "## minitaur env (rapier2d)\n| env steps/s | {:.3e} |",
            minitaur_steps_per_second()
        );
    }
    if matches!(what, BenchWhat::All | BenchWhat::Dqn) {
        paths(peak);
    }
    if matches!(what, BenchWhat::All | BenchWhat::Sac) {
        sac(gemm_engines)?;
    }
    if matches!(what, BenchWhat::All | BenchWhat::Train) {
        super::bench_train::run(train)?;
    }
    Ok(())
}

/// Minitaur2D control steps per second (5 rapier substeps each: body, 8 links, the motor
/// model) under the scripted trot, with an intervention (randomizer, spawn, 100 settling
/// substeps) every 1000 steps.
fn minitaur_steps_per_second() -> f64 {
    use risc::env::minitaur::{CONTROL_DT, Minitaur, trot_action};
    let mut env = Minitaur::default();
    let n = 10_000u32;
    let t = std::time::Instant::now();
    for k in 0..n {
        if k % 1000 == 0 {
            env.reset_random();
        }
        let time = (k % 1000) as f32 * CONTROL_DT;
        std::hint::black_box(env.step(&trot_action(time, 1.0)));
    }
    f64::from(n) / t.elapsed().as_secs_f64()
}

/// Door2D control steps per second (5 rapier substeps each) under a sweeping open-loop
/// action that keeps the hand in contact with the door part of the time.
fn door_steps_per_second() -> f64 {
    let mut env = risc::env::door::Door::default();
    let n = 20_000u32;
    let t = std::time::Instant::now();
    for k in 0..n {
        if k % 300 == 0 {
            env.reset_random();
        }
        let phase = (k % 40) as f32 / 40.0;
        let a = [
            1.0 - 2.0 * phase,
            if k % 300 < 150 { 1.0 } else { -1.0 },
            0.5,
        ];
        std::hint::black_box(env.step(&a));
    }
    f64::from(n) / t.elapsed().as_secs_f64()
}

/// Peg2D control steps per second (5 rapier substeps each, palm, two fingers and the peg)
/// under an open-loop action that sweeps the hand down onto the table and across the peg
/// while opening and closing the gripper, so contacts (and at times the weld) are active.
fn peg_steps_per_second() -> f64 {
    let mut env = risc::env::peg::Peg::default();
    let n = 20_000u32;
    let t = std::time::Instant::now();
    for k in 0..n {
        if k % 200 == 0 {
            env.reset_random();
        }
        let phase = (k % 40) as f32 / 40.0;
        let a = [
            1.0 - 2.0 * phase,
            if k % 80 < 40 { -1.0 } else { 0.5 },
            if k % 20 < 10 { 1.0 } else { -1.0 },
        ];
        std::hint::black_box(env.step(&a));
    }
    f64::from(n) / t.elapsed().as_secs_f64()
}
