//! `risc`: train, benchmark and inspect RISC runs from the command line.
//! Native only: on wasm32 (built there only because `cargo test --target wasm32…` builds
//! every binary) the crate is empty.
#![cfg_attr(target_arch = "wasm32", no_main)]
#![cfg(not(target_arch = "wasm32"))]

mod cli;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use cli::train::{Outcome, default_dir};
use risc::compute::DevicePref;
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method, PRESETS};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "risc",
    version,
    about = "Reset-free RL with an intelligently switching controller"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum EnvArg {
    FourRooms,
    Tabletop,
    TabletopPhysics,
    PointMass,
    Door,
    Peg,
    Minitaur,
}

impl From<EnvArg> for EnvName {
    fn from(e: EnvArg) -> Self {
        match e {
            EnvArg::FourRooms => EnvName::FourRooms,
            EnvArg::Tabletop => EnvName::Tabletop,
            EnvArg::TabletopPhysics => EnvName::TabletopPhysics,
            EnvArg::PointMass => EnvName::PointMass,
            EnvArg::Door => EnvName::Door,
            EnvArg::Peg => EnvName::Peg,
            EnvArg::Minitaur => EnvName::Minitaur,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ContinuousEnvArg {
    Tabletop,
    TabletopPhysics,
    PointMass,
    Door,
    Peg,
    Minitaur,
}

#[derive(Clone, Copy, ValueEnum)]
enum RewardArg {
    Sparse,
    Dense,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Risc,
    Fbrl,
    Naive,
    Rc,
    Episodic,
    RiscNoSwitching,
    RiscNoBootstrap,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Risc => Method::Risc,
            MethodArg::Fbrl => Method::Fbrl,
            MethodArg::Naive => Method::Naive,
            MethodArg::Rc => Method::Rc,
            MethodArg::Episodic => Method::Episodic,
            MethodArg::RiscNoSwitching => Method::RiscNoSwitching,
            MethodArg::RiscNoBootstrap => Method::RiscNoBootstrap,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum DeviceArg {
    Auto,
    Cpu,
    Gpu,
}

impl From<DeviceArg> for DevicePref {
    fn from(d: DeviceArg) -> Self {
        match d {
            DeviceArg::Auto => DevicePref::Auto,
            DeviceArg::Cpu => DevicePref::Cpu,
            DeviceArg::Gpu => DevicePref::Gpu,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum BenchWhat {
    All,
    Gemm,
    Env,
    Dqn,
    Sac,
    Train,
    /// Batched network evaluation, CPU against GPU (not part of `all`).
    Gpu,
}

#[derive(Subcommand)]
enum Command {
    /// Train one run and write its results into a run directory.
    Train {
        /// Task.
        #[arg(long, value_enum, default_value = "four-rooms")]
        env: EnvArg,
        /// Method (default: the preset's, `risc`).
        #[arg(long, value_enum)]
        method: Option<MethodArg>,
        /// Master seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Training env steps.
        #[arg(long)]
        steps: Option<u64>,
        /// Run directory (default `runs/<env>-<method>-s<seed>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Preset name (`paper` or `tuned`; `risc presets` lists them).
        #[arg(long, default_value = "paper")]
        preset: String,
        /// A TOML config merged over the preset.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Overrides `key.path=value`, applied after the config file.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Continue the run in this directory from its checkpoint.
        #[arg(long, conflicts_with_all = ["method", "seed", "steps", "out", "config", "sets"])]
        resume: Option<PathBuf>,
        /// Threads per gradient step (default 1, so runs side by side use one core each;
        /// 2 runs the Q and success-critic steps concurrently, with identical results).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Where the Figure 3 maps and the lock-step evaluation episodes run: `auto` uses a
        /// hardware GPU when one exists, `gpu` any adapter (software ones included), `cpu`
        /// the agents' own networks. Training itself always runs on the CPU.
        #[arg(long, value_enum, default_value = "auto")]
        device: DeviceArg,
        /// Resolve and validate the config (building the task and agents too), print it as
        /// TOML and exit without training or writing anything.
        #[arg(long, conflicts_with = "resume")]
        check: bool,
    },
    /// Step a continuous task with recorded actions; one CSV row per step
    /// (observation s' ⊕ g, reward, success).
    Rollout {
        /// Task.
        #[arg(long, value_enum)]
        env: ContinuousEnvArg,
        /// Which goal state (forward goal) the observation carries.
        #[arg(long, default_value_t = 0)]
        goal_index: usize,
        /// Start state (numbers separated by spaces; default: the task's initial state).
        #[arg(long, allow_hyphen_values = true)]
        start_state: Option<String>,
        /// Actions: one per line, numbers separated by spaces.
        #[arg(long)]
        actions: PathBuf,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
        /// Reward column.
        #[arg(long, value_enum, default_value = "sparse")]
        reward: RewardArg,
    },
    /// List every task × method × preset with its resolved settings.
    Presets {
        /// Print the full resolved TOML of each.
        #[arg(long)]
        full: bool,
    },
    /// Tables and statistics: the paper's own numbers (`--paper DIR`) or our runs.
    Report {
        /// Run directories to tabulate.
        runs: Vec<PathBuf>,
        /// Reproduce the paper's table and aggregates from its raw curves in DIR
        /// (`assets/paper`).
        #[arg(long)]
        paper: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "report")]
        out: PathBuf,
        /// Step at which to read the optimal-Q gap of 4rooms runs.
        #[arg(long, default_value_t = 50_000)]
        gap_step: u64,
        /// Score runs on their evaluations up to this step (a common window).
        #[arg(long, default_value_t = u64::MAX)]
        upto: u64,
        /// Group label that P(X > Y) compares against the others (default: the first `risc…`).
        #[arg(long)]
        base: Option<String>,
        /// Smooth each seed's learning curve with a centred rolling mean of N evaluations
        /// (the paper's Figure 5 uses 10).
        #[arg(long)]
        window: Option<usize>,
        /// Draw the paper's curves (from its data in DIR, `assets/paper`) beside ours and
        /// tabulate both where tasks and methods match.
        #[arg(long)]
        compare_paper: Option<PathBuf>,
    },
    /// Run a sweep plan (tasks × methods × seeds × settings) on worker processes.
    Sweep {
        /// The plan (TOML; `assets/sweeps/*.toml` has the paper's experiments).
        plan: PathBuf,
        /// Worker processes (default: one per core, each single-threaded).
        #[arg(long)]
        workers: Option<usize>,
        /// List the runs and their state without running anything.
        #[arg(long)]
        dry_run: bool,
    },
    /// SVG figures of run directories (eval curves, Figure 3 maps, optimal-Q gap).
    Plot {
        /// Run directories.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "figures")]
        out: PathBuf,
        /// Steps of the map columns (nearest dump is used).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "2000,10000,18000,26000,34000"
        )]
        steps: Vec<u64>,
        /// Draw the paper's curves (from its raw data in DIR, e.g. `assets/paper`) beside ours.
        #[arg(long)]
        compare_paper: Option<PathBuf>,
    },
    /// The paper's Figure 3 as PNGs, rendered through egui offscreen: the map sheet and
    /// the optimal-Q gap plot (`<out stem>_gap.png`).
    Figure3 {
        /// Two run directories with `fig3.jsonl`: RC first, then RISC.
        #[arg(long, num_args = 2, required = true)]
        runs: Vec<PathBuf>,
        /// Steps of the columns (nearest dump is used).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "2000,10000,18000,26000,34000"
        )]
        steps: Vec<u64>,
        /// Output PNG of the sheet.
        #[arg(long, default_value = "fig3.png")]
        out: PathBuf,
    },
    /// Throughput benchmarks.
    Bench {
        /// What to measure.
        #[arg(value_enum, default_value = "all")]
        what: BenchWhat,
        /// Train steps for `train`.
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        /// Preset for `train`.
        #[arg(long, default_value = "paper")]
        preset: String,
        /// Threads per gradient step for `train`.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Adapter for `gpu`: `gpu` takes any adapter (lavapipe too), `auto` hardware only.
        #[arg(long, value_enum, default_value = "gpu")]
        device: DeviceArg,
        /// Largest batch for `gpu`.
        #[arg(long, default_value_t = 65_536)]
        max_batch: usize,
        /// Seconds of repetitions per measurement for `gpu`.
        #[arg(long, default_value_t = 0.5)]
        budget: f64,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Train {
            env,
            method,
            seed,
            steps,
            out,
            preset,
            config,
            sets,
            resume,
            threads,
            device,
            check,
        } => {
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
                .context("installing the Ctrl-C handler")?;
            let outcome = if let Some(dir) = resume {
                cli::train::resume(&dir, stop, threads, device.into())?
            } else {
                let file = match &config {
                    Some(p) => Some((
                        std::fs::read_to_string(p)
                            .with_context(|| format!("reading config {}", p.display()))?,
                        p.display().to_string(),
                    )),
                    None => None,
                };
                let src = ConfigSources {
                    env: Some(env.into()),
                    preset: Some(preset),
                    file,
                    sets,
                    method: method.map(Into::into),
                    seed,
                    train_steps: steps,
                };
                let cfg = ExperimentConfig::resolve(&src)?;
                if check {
                    cli::train::check(&cfg)?;
                    print!("{}", cfg.to_toml());
                    return Ok(());
                }
                let dir = out.unwrap_or_else(|| default_dir(&cfg));
                cli::train::start(cfg, &dir, stop, threads, device.into())?
            };
            match outcome {
                Outcome::Finished((s, dir)) => {
                    let figs = dir.join("figures");
                    let steps = [2000, 10000, 18000, 26000, 34000, 50000, 100000];
                    let written =
                        cli::figures::write_all(std::slice::from_ref(&dir), &figs, &steps, None)?;
                    println!("{}", serde_json::to_string_pretty(&s)?);
                    for p in written {
                        eprintln!("wrote {}", p.display());
                    }
                    Ok(())
                }
                Outcome::Interrupted => std::process::exit(130),
            }
        }
        Command::Rollout {
            env,
            goal_index,
            start_state,
            actions,
            out,
            reward,
        } => {
            let task = match env {
                ContinuousEnvArg::Tabletop => risc::env::TaskKind::Tabletop,
                ContinuousEnvArg::TabletopPhysics => risc::env::TaskKind::TabletopPhysics,
                ContinuousEnvArg::PointMass => risc::env::TaskKind::PointMass,
                ContinuousEnvArg::Door => risc::env::TaskKind::Door,
                ContinuousEnvArg::Peg => risc::env::TaskKind::Peg,
                ContinuousEnvArg::Minitaur => risc::env::TaskKind::Minitaur,
            };
            let reward_type = match reward {
                RewardArg::Sparse => risc::env::tabletop::RewardType::Sparse,
                RewardArg::Dense => risc::env::tabletop::RewardType::Dense,
            };
            let n = cli::rollout::run(&cli::rollout::RolloutArgs {
                task,
                goal_index,
                start_state: start_state.as_deref(),
                actions: &actions,
                out: &out,
                reward_type,
            })?;
            eprintln!("wrote {} ({n} steps)", out.display());
            Ok(())
        }
        Command::Presets { full } => {
            for p in PRESETS {
                for m in Method::ALL {
                    let src = ConfigSources {
                        env: Some(p.env),
                        preset: Some(p.name.into()),
                        method: Some(m),
                        ..Default::default()
                    };
                    // Methods that do not apply to a task (e.g. rc on tabletop) are skipped.
                    let Ok(c) = ExperimentConfig::resolve(&src) else {
                        continue;
                    };
                    println!(
                        "{:<11} {:<9} {:<6} M={} beta={} m={} zeta={} ({:?}) bootstrap={:?} net={:?}/{:?} steps={}  -- {}",
                        p.env.as_str(),
                        m.as_str(),
                        p.name,
                        c.switcher.phase_step_limit,
                        c.switcher.conservative_factor,
                        c.switcher.minimum_steps,
                        c.switcher.trajectory_proportion,
                        c.switcher.zeta_gate,
                        if c.env.task_kind().is_none() {
                            c.agent.bootstrap
                        } else if m.trunc_as_terminal(c.sac.trunc_as_terminal) {
                            risc::config::Bootstrap::Terminal
                        } else {
                            risc::config::Bootstrap::Nonterminal
                        },
                        if c.env.task_kind().is_none() {
                            c.agent.representation_net.channels.clone()
                        } else {
                            vec![c.sac.trunk_dim]
                        },
                        if c.env.task_kind().is_none() {
                            c.agent.representation_net.mlp_layers.clone()
                        } else {
                            c.sac.hidden_units.clone()
                        },
                        c.train_steps,
                        p.description
                    );
                    if full {
                        println!("{}", c.to_toml());
                    }
                }
            }
            Ok(())
        }
        Command::Sweep {
            plan,
            workers,
            dry_run,
        } => {
            // Children get Ctrl-C themselves (same process group) and checkpoint; the sweep
            // stops starting new runs.
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
                .context("installing the Ctrl-C handler")?;
            cli::sweep::run(&plan, workers, dry_run, &stop)
        }
        Command::Plot {
            runs,
            out,
            steps,
            compare_paper,
        } => {
            for p in cli::figures::write_all(&runs, &out, &steps, compare_paper.as_deref())? {
                println!("{}", p.display());
            }
            Ok(())
        }
        Command::Figure3 { runs, steps, out } => {
            for p in cli::figure3::run(&runs, &steps, &out)? {
                println!("{}", p.display());
            }
            Ok(())
        }
        Command::Report {
            runs,
            paper,
            out,
            gap_step,
            upto,
            base,
            window,
            compare_paper,
        } => {
            if let Some(dir) = paper {
                cli::report::paper(&dir, &out)?;
            }
            if !runs.is_empty() {
                let opts = cli::report::RunsOptions {
                    gap_step,
                    upto,
                    base: base.as_deref(),
                    window,
                    compare_paper: compare_paper.as_deref(),
                };
                cli::report::runs(&runs, &out, &opts)?;
            }
            Ok(())
        }
        Command::Bench {
            what,
            steps,
            preset,
            threads,
            device,
            max_batch,
            budget,
        } => {
            if matches!(what, BenchWhat::Gpu) {
                return cli::bench_gpu::run(device.into(), max_batch, budget);
            }
            let needs_peak = matches!(
                what,
                BenchWhat::All | BenchWhat::Gemm | BenchWhat::Dqn | BenchWhat::Sac
            );
            let peak = if needs_peak {
                cli::bench::gemm_table()
            } else {
                0.0
            };
            if matches!(what, BenchWhat::All | BenchWhat::Env) {
                println!(
                    "## 4rooms env\n| env steps/s | {:.3e} |",
                    cli::bench::env_steps_per_second()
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
                cli::bench::paths(peak);
            }
            if matches!(what, BenchWhat::All | BenchWhat::Sac) {
                cli::bench::sac(peak)?;
            }
            if matches!(what, BenchWhat::All | BenchWhat::Train) {
                cli::bench::train(steps, Method::Risc, &preset, threads)?;
            }
            Ok(())
        }
    }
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
