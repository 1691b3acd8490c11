//! `risc`: train, benchmark and inspect RISC runs from the command line.
//! Native only: on wasm32 (built there only because `cargo test --target wasm32…` builds
//! every binary) the crate is empty.
#![cfg_attr(target_arch = "wasm32", no_main)]
#![cfg(not(target_arch = "wasm32"))]

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use cli::bench::BenchWhat;
use risc::compute::DevicePref;
use risc::config::EnvName;
use risc::env::RewardType;
use std::path::PathBuf;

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

#[derive(Subcommand)]
enum Command {
    /// Train one run and write its results into a run directory.
    Train(cli::train::TrainArgs),
    /// Step a continuous task with recorded actions; one CSV row per step
    /// (observation s' ⊕ g, reward, success).
    Rollout {
        /// Task (a continuous one).
        #[arg(long, value_parser = cli::env_parser())]
        env: EnvName,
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
        #[arg(long, value_parser = cli::reward_parser(), default_value = "sparse")]
        reward: RewardType,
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
    /// Run a sweep plan (tasks × methods × seeds × settings) on worker processes, or submit
    /// it to Slurm as one job array.
    Sweep {
        /// The plan (TOML; `assets/sweeps/*.toml` has the paper's experiments).
        plan: PathBuf,
        /// Worker processes (default: one per core, each single-threaded).
        #[arg(long, conflicts_with = "slurm", value_parser = cli::count_parser())]
        workers: Option<usize>,
        /// List the runs and their state without running anything (with `--slurm`: also
        /// the job array that would be submitted, and its script).
        #[arg(long)]
        dry_run: bool,
        /// Submit the runs that are neither done nor queued to Slurm as one job array
        /// (`sbatch`; settings from the plan's `[slurm]` table) and return.
        #[arg(long)]
        slurm: bool,
        /// Print every run's state (done, running, queued, failed, partial, new) from the
        /// run directories and, where Slurm is reachable, `squeue`; recorded in
        /// `sweep_status.json`.
        #[arg(long, conflicts_with_all = ["workers", "dry_run", "slurm"])]
        status: bool,
    },
    /// One run of a plan, as a Slurm array task runs it: nothing when it is done, else
    /// `risc train` (resuming from its checkpoint if it has one) in place of this process.
    #[command(hide = true)]
    SweepTask {
        /// The plan.
        plan: PathBuf,
        /// The run's name (its directory in the sweep directory).
        #[arg(long)]
        run: String,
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
    /// Prints whether a hardware GPU adapter works (`hardware: NAME`, or why not) and
    /// exits; `risc train --device auto` asks it in a child process, so that loading a
    /// GPU driver costs the run neither memory nor error lines.
    #[command(hide = true)]
    GpuProbe,
    /// Throughput benchmarks.
    Bench {
        /// What to measure.
        #[arg(value_enum, default_value = "all")]
        what: BenchWhat,
        /// Tasks for `train` (repeat the flag or separate with commas).
        #[arg(long = "env", value_parser = cli::env_parser(), value_delimiter = ',', default_value = "four-rooms")]
        envs: Vec<EnvName>,
        /// Methods for `train` (the first is the summary's reference).
        #[arg(long = "method", value_parser = cli::method_parser(), value_delimiter = ',', default_value = "risc")]
        methods: Vec<risc::config::Method>,
        /// Train steps timed by `train` after the first gradient step.
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        /// Preset for `train`.
        #[arg(long, default_value = "paper")]
        preset: String,
        /// Threads per gradient step for `train`.
        #[arg(long, default_value_t = 1, value_parser = cli::count_parser())]
        threads: usize,
        /// `train`: also write every row to this CSV (`env,method,zone,ms_per_step,share,calls`).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// `train`: config overrides `key.path=value` on top of the preset.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Adapter for `gpu`: `gpu` takes any adapter (lavapipe too), `auto` hardware only.
        #[arg(long, value_parser = cli::device_parser(), default_value = "gpu")]
        device: DevicePref,
        /// Largest batch for `gpu`.
        #[arg(long, default_value_t = 65_536)]
        max_batch: usize,
        /// Seconds of repetitions per measurement for `gpu`.
        #[arg(long, default_value_t = 0.5)]
        budget: f64,
        /// Most seeds batched in the SAC-update table of `gpu` (K = 1, 8, 64 up to it).
        #[arg(long, default_value_t = 64, value_parser = cli::count_parser())]
        max_seeds: usize,
        /// sgemm engines: `auto` (per product the faster of rten-gemm and matrixmultiply)
        /// or `matrixmultiply` alone. `sac` compares several, e.g. `--gemm
        /// auto,matrixmultiply`; the others take one.
        #[arg(long = "gemm", value_parser = cli::gemm_parser(), value_delimiter = ',', default_value = "auto")]
        gemm_engines: Vec<risc::nn::gemm::Engines>,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                // egui_wgpu warns of a software rasterizer, which `risc figure3` names in
                // its own line.
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,egui_wgpu=error")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Train(args) => cli::train::command(args),
        Command::Rollout {
            env,
            goal_index,
            start_state,
            actions,
            out,
            reward,
        } => cli::rollout::command(
            env,
            goal_index,
            start_state.as_deref(),
            &actions,
            &out,
            reward,
        ),
        Command::Presets { full } => {
            cli::presets::print(full);
            Ok(())
        }
        Command::GpuProbe => {
            cli::train::print_gpu_probe();
            Ok(())
        }
        Command::Sweep {
            plan,
            workers,
            dry_run,
            slurm,
            status,
        } => {
            if status {
                return cli::slurm::status(&plan);
            }
            if slurm {
                return cli::slurm::submit(&plan, dry_run);
            }
            // Children get Ctrl-C themselves (same process group) and checkpoint; the sweep
            // stops starting new runs.
            let stop = cli::stop_on_signal()?;
            cli::sweep::run(&plan, workers, dry_run, &stop)
        }
        Command::SweepTask { plan, run } => cli::sweep::task(&plan, &run),
        Command::Plot {
            runs,
            out,
            steps,
            compare_paper,
        } => {
            for p in risc::figures::write_all(&runs, &out, &steps, compare_paper.as_deref())? {
                println!("{}", p.display());
            }
            Ok(())
        }
        Command::Figure3 { runs, steps, out } => {
            if let Some(code) = cli::figure3::in_quiet_child()? {
                std::process::exit(code);
            }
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
                println!("{}", risc::figures::write_paper_report(&dir, &out)?);
                eprintln!("wrote {}/paper.md and paper_numbers.csv", out.display());
            }
            if !runs.is_empty() {
                let opts = risc::figures::RunsOptions {
                    gap_step,
                    upto,
                    base: base.as_deref(),
                    window,
                    compare_paper: compare_paper.as_deref(),
                };
                let report = risc::figures::write_runs_report(&runs, &out, &opts)?;
                println!("{}", report.markdown);
                eprintln!(
                    "wrote {}/runs.md, runs_long.csv and {} figure files",
                    out.display(),
                    report.files.len() - 2
                );
            }
            Ok(())
        }
        Command::Bench {
            what,
            envs,
            methods,
            steps,
            preset,
            threads,
            csv,
            sets,
            device,
            max_batch,
            budget,
            max_seeds,
            gemm_engines,
        } => {
            let train = cli::bench_train::TrainBench {
                envs,
                methods,
                preset,
                steps,
                threads,
                csv,
                sets,
            };
            cli::bench::command(
                what,
                &train,
                (device, max_batch, budget, max_seeds),
                &gemm_engines,
            )
        }
    }
}
