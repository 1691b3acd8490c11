//! `risc bench train`: what one train step costs, zone by zone ([`risc::profile`]).
//!
//! For each task × method: a fresh run of the preset steps until its first gradient step,
//! then `steps` train steps are timed with the profiler on; one evaluation and (4rooms) one
//! set of Figure 3 maps are timed after the window and charged per step at the preset's
//! `test_frequency` and `vis_frequency`, which is what a real run pays for them. The window
//! itself never evaluates, so its steps are all alike.

use anyhow::{Context, bail};
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::nn::gemm::macs_done;
use risc::profile::{Profile, Profiler, Zone};
use risc::run::Run;
use std::io::Write;
use std::path::PathBuf;
use web_time::Instant;

/// What `risc bench train` measures.
#[derive(Clone, Debug)]
pub struct TrainBench {
    /// Tasks.
    pub envs: Vec<EnvName>,
    /// Methods (the first is the ratios' reference).
    pub methods: Vec<Method>,
    /// Preset.
    pub preset: String,
    /// Timed train steps after learning begins.
    pub steps: u64,
    /// Threads per gradient step.
    pub threads: usize,
    /// Long-format CSV of every row (`env,method,zone,ms_per_step,share,calls`).
    pub csv: Option<PathBuf>,
    /// `key=value` overrides on top of the preset.
    pub sets: Vec<String>,
}

/// The cost of one task × method.
struct Breakdown {
    env: EnvName,
    method: Method,
    seed: u64,
    learning_from: u64,
    steps: u64,
    /// Rows: label, ms per step, calls (per window, or per amortised event).
    rows: Vec<(String, f64, u64)>,
    wall_ms: f64,
    cpu_ms: f64,
    update_ms: f64,
    gemm_gflop: f64,
    gemm_ms: f64,
}

impl Breakdown {
    fn total_ms(&self) -> f64 {
        self.rows.iter().map(|r| r.1).sum()
    }

    fn row_ms(&self, label: &str) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.0.starts_with(label))
            .map(|r| r.1)
            .sum()
    }
}

/// A fresh run of `env` × `method` with evaluations and maps moved out of the way, and the
/// preset's `(test_frequency, vis_frequency)`.
fn bench_run(bench: &TrainBench, env: EnvName, method: Method) -> anyhow::Result<(Run, u64, u64)> {
    let src = ConfigSources {
        env: Some(env),
        method: Some(method),
        preset: Some(bench.preset.clone()),
        sets: bench.sets.clone(),
        ..Default::default()
    };
    let mut cfg = ExperimentConfig::resolve(&src)?;
    let frequencies = (cfg.test_frequency, cfg.vis_frequency);
    cfg.test_frequency = u64::MAX / 2;
    cfg.vis_frequency = u64::MAX / 2;
    let mut run = Run::new(cfg)?;
    run.set_threads(bench.threads);
    Ok((run, frequencies.0, frequencies.1))
}

/// Steps `run` until its first gradient step; returns the step it came at.
fn warm_up(run: &mut Run, steps: u64) -> anyhow::Result<u64> {
    let limit = run.config().train_steps.saturating_sub(steps);
    while run.steps_done() < limit {
        if run.step().learned {
            return Ok(run.steps_done());
        }
    }
    bail!(
        "{} × {}: no gradient step within train_steps − steps = {limit} steps",
        run.config().env.as_str(),
        run.config().method.as_str()
    )
}

/// Rows of `profile`'s non-empty zones, `scale` ms per measured second.
fn rows_of(profile: &Profile, scale: f64, suffix: &str) -> Vec<(String, f64, u64)> {
    Zone::ALL
        .iter()
        .filter(|&&z| profile.seconds(z) > 0.0)
        .map(|&z| {
            (
                format!("{}{suffix}", z.label()),
                profile.seconds(z) * scale,
                profile.calls(z),
            )
        })
        .collect()
}

/// Times one task × method.
fn measure(bench: &TrainBench, env: EnvName, method: Method) -> anyhow::Result<Breakdown> {
    let (mut run, test_frequency, vis_frequency) = bench_run(bench, env, method)?;
    let learning_from = warm_up(&mut run, bench.steps)?;
    let seed = run.config().seed;
    let n = bench.steps as f64;
    let macs0 = macs_done();
    let cpu0 = risc::metrics::process::cpu_seconds();
    Profiler::start();
    let t = Instant::now();
    for _ in 0..bench.steps {
        run.step();
    }
    let wall = t.elapsed().as_secs_f64();
    let window = Profiler::finish();
    let cpu = risc::metrics::process::cpu_seconds() - cpu0;
    let gemm_gflop = 2.0 * (macs_done() - macs0) as f64 / 1e9 / n;
    let mut rows = rows_of(&window, 1e3 / n, "");
    rows.push((
        "bookkeeping (outside every zone)".into(),
        (wall - window.total_seconds()) * 1e3 / n,
        bench.steps,
    ));
    Profiler::start();
    run.final_eval();
    let eval = Profiler::finish();
    rows.extend(rows_of(
        &eval,
        1e3 / test_frequency as f64,
        &format!(" (÷ test_frequency {test_frequency})"),
    ));
    if run.has_fig3() {
        Profiler::start();
        if let Some(grid) = run.grid_mut() {
            grid.fig3_record();
        }
        let maps = Profiler::finish();
        rows.extend(rows_of(
            &maps,
            1e3 / vis_frequency as f64,
            &format!(" (÷ vis_frequency {vis_frequency})"),
        ));
    }
    let update_ms = Zone::ALL
        .iter()
        .filter(|z| z.is_update())
        .map(|&z| window.seconds(z))
        .sum::<f64>()
        * 1e3
        / n;
    Ok(Breakdown {
        env,
        method,
        seed,
        learning_from,
        steps: bench.steps,
        rows,
        wall_ms: wall * 1e3 / n,
        cpu_ms: cpu * 1e3 / n,
        update_ms,
        gemm_gflop,
        gemm_ms: window.gemm_seconds * 1e3 / n,
    })
}

/// Prints one breakdown as a markdown table.
fn print(b: &Breakdown, bench: &TrainBench, peak: f64) {
    let total = b.total_ms();
    println!(
        "## train step: {} on {} (preset {}{}, seed {}, {} thread(s)); {} steps timed after the first gradient step at step {}",
        b.method.as_str(),
        b.env.as_str(),
        bench.preset,
        bench
            .sets
            .iter()
            .map(|s| format!(", {s}"))
            .collect::<String>(),
        b.seed,
        bench.threads,
        b.steps,
        b.learning_from
    );
    println!("| zone | ms per step | share | calls |");
    println!("|---|---|---|---|");
    for (label, ms, calls) in &b.rows {
        println!(
            "| {label} | {ms:.3} | {:.1} % | {calls} |",
            100.0 * ms / total
        );
    }
    println!("| **total (window + amortised evaluation)** | **{total:.3}** | 100 % | |");
    println!(
        "\n| window | value |\n|---|---|\n| wall ms per step | {:.3} |\n| CPU ms per step (process) | {:.3} |",
        b.wall_ms, b.cpu_ms
    );
    println!("| update ms per step | {:.3} |", b.update_ms);
    println!("| GEMM GFLOP per step | {:.4} |", b.gemm_gflop);
    println!(
        "| ms per step inside GEMM | {:.3} ({:.0} % of the step) |",
        b.gemm_ms,
        100.0 * b.gemm_ms / b.wall_ms
    );
    if b.gemm_ms > 0.0 {
        let inside = b.gemm_gflop / (b.gemm_ms / 1e3);
        println!(
            "| GEMM GFLOP/s inside GEMM | {inside:.1} ({:.0} % of the {peak:.1} GFLOP/s roofline) |",
            100.0 * inside / peak
        );
    }
    if b.update_ms > 0.0 {
        let over = b.gemm_gflop / (b.update_ms / 1e3);
        println!(
            "| GEMM GFLOP/s over the update's time | {over:.1} ({:.0} % of the roofline) |",
            100.0 * over / peak
        );
    }
    println!();
}

/// Prints the comparison of every measured task × method.
fn print_summary(all: &[Breakdown]) {
    println!(
        "## summary (ms per step; ratios to the first method on the same task: of the time, and of the GEMM FLOPs, which is what the method's networks make inherent)"
    );
    println!(
        "| task | method | total | ratio | GEMM GFLOP | FLOP ratio | update | switch rule | reward model | act | env step | evaluation |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for b in all {
        let reference = all.iter().find(|r| r.env == b.env);
        let ms = reference.map_or(f64::NAN, Breakdown::total_ms);
        let flop = reference.map_or(f64::NAN, |r| r.gemm_gflop);
        println!(
            "| {} | {} | {:.2} | {:.2} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            b.env.as_str(),
            b.method.as_str(),
            b.total_ms(),
            b.total_ms() / ms,
            b.gemm_gflop,
            b.gemm_gflop / flop,
            b.update_ms,
            b.row_ms(Zone::SwitchRule.label()),
            b.row_ms(Zone::RewardModel.label()),
            b.row_ms(Zone::Act.label()),
            b.row_ms(Zone::EnvStep.label()),
            b.row_ms("evaluation"),
        );
    }
}

/// Writes every row in long format.
fn write_csv(mut file: std::fs::File, all: &[Breakdown]) -> std::io::Result<()> {
    let mut out = String::from("env,method,zone,ms_per_step,share,calls\n");
    for b in all {
        let total = b.total_ms();
        for (label, ms, calls) in &b.rows {
            out.push_str(&format!(
                "{},{},\"{label}\",{ms:.6},{:.6},{calls}\n",
                b.env.as_str(),
                b.method.as_str(),
                ms / total
            ));
        }
    }
    file.write_all(out.as_bytes())
}

/// Runs the benchmark and prints one table per task × method and the summary.
///
/// # Errors
/// A preset or method the task does not have, a run that never learns, an unwritable CSV.
pub fn run(bench: &TrainBench) -> anyhow::Result<()> {
    // Open the CSV first: a bad path fails before minutes of measuring, not after.
    let csv = match &bench.csv {
        Some(path) => Some(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        ),
        None => None,
    };
    // The roofline: the best of two measurements, the first also warming the core up.
    let peak =
        super::bench::gemm_gflops(512, 512, 512).max(super::bench::gemm_gflops(512, 512, 512));
    let mut all = Vec::new();
    for &env in &bench.envs {
        for &method in &bench.methods {
            tracing::info!(env = env.as_str(), method = method.as_str(), "bench train");
            let b = measure(bench, env, method)?;
            print(&b, bench, peak);
            all.push(b);
        }
    }
    print_summary(&all);
    if let (Some(file), Some(path)) = (csv, &bench.csv) {
        write_csv(file, &all).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
