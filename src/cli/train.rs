//! `risc train`: one run, written to a run directory, resumable.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use risc::compute::{DevicePref, GpuEvaluator, GpuOptions, QEvaluator};
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::metrics::{DEVICES_FILE, Outcome, RunDir, TrainingDevices};
use risc::run::Run;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

pub use risc::sweep::EXIT_BUSY;

/// Builds the run's task and agents without training (`risc train --check`): catches what
/// only construction validates (task options, demonstrations) before a long run starts.
///
/// # Errors
/// What [`start`] would fail with before its first step.
pub fn check_config(config: &ExperimentConfig) -> Result<()> {
    Run::new(config.clone())?;
    Ok(())
}

/// `risc train`'s arguments (see `risc train --help`).
#[derive(clap::Args)]
pub struct TrainArgs {
    /// Task (default: the `--config` file's, else four-rooms).
    #[arg(long, value_parser = super::env_parser())]
    pub env: Option<EnvName>,
    /// Method (default: the preset's, `risc`).
    #[arg(long, value_parser = super::method_parser())]
    pub method: Option<Method>,
    /// Master seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Training env steps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Run directory (default `runs/<env>-<method>-s<seed>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Preset name (`paper` or `tuned`; `risc presets` lists them).
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// A TOML config merged over the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Overrides `key.path=value`, applied after the config file.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Continue the run in this directory from its checkpoint.
    #[arg(long, conflicts_with_all = ["method", "seed", "steps", "out", "config", "sets"])]
    pub resume: Option<PathBuf>,
    /// Threads per gradient step (default 1, so runs side by side use one core each; 2 runs
    /// 4rooms' Q and success-critic steps concurrently and splits a SAC update's large
    /// matrix products, with identical results).
    #[arg(long, default_value_t = 1, value_parser = super::count_parser())]
    pub threads: usize,
    /// Where the lock-step evaluation episodes (and 4rooms' Figure 3 maps) run: `auto` uses
    /// a hardware GPU when one exists, `gpu` any adapter (software ones included), `cpu`
    /// the agents' own networks. With `gpu`, a continuous task's SAC agents also train
    /// there (their update as one WGSL program); `auto` and `cpu` train on the CPU.
    /// Default: `auto`, except that a resumed run whose `devices.toml` says it trained on
    /// the GPU continues there.
    #[arg(long, value_parser = super::device_parser())]
    pub device: Option<DevicePref>,
    /// Several seeds in one process (`0-7`, `0,3,5`), each its own ordinary run directory
    /// `<out>/<env>-<method>-s<seed>` (default out: `runs`), run side by side in threads;
    /// with `--device gpu` their SAC updates run batched, one dispatch per operation for
    /// all seeds. A seed whose directory holds a checkpoint resumes from it.
    #[arg(long, value_parser = super::seeds_parser(), conflicts_with_all = ["seed", "resume", "check"])]
    pub seeds: Option<super::SeedList>,
    /// Resolve and validate the config (building the task and agents too), print it as
    /// TOML and exit without training or writing anything.
    #[arg(long, conflicts_with = "resume")]
    pub check: bool,
}

/// `risc train`: a new run, a resumed one, or `--check`; the run's figures at the end.
///
/// # Errors
/// Config, I/O and checkpoint errors, with the file or key they concern.
pub fn command(args: TrainArgs) -> Result<()> {
    let TrainArgs {
        env,
        method,
        seed,
        steps,
        out,
        preset,
        config,
        sets,
        resume: resume_dir,
        threads,
        device,
        check,
        seeds,
    } = args;
    let stop = super::stop_on_signal()?;
    if let Some(super::SeedList(seeds)) = seeds {
        let src = ConfigSources {
            env,
            preset: Some(preset),
            file: read_config(config.as_deref())?,
            sets,
            method,
            seed: None,
            train_steps: steps,
        };
        return super::train_seeds::command(&src, &seeds, out, stop, threads, device);
    }
    let (outcome, dir) = if let Some(dir) = resume_dir {
        let device = resumed_device(&dir, device)?;
        (resume(&dir, stop, threads, device)?, dir)
    } else {
        let file = read_config(config.as_deref())?;
        let src = ConfigSources {
            env,
            preset: Some(preset),
            file,
            sets,
            method,
            seed,
            train_steps: steps,
        };
        let cfg = ExperimentConfig::resolve(&src)?;
        if check {
            check_config(&cfg)?;
            print!("{}", cfg.to_toml());
            return Ok(());
        }
        let dir = out.unwrap_or_else(|| default_dir(&cfg));
        let device = device.unwrap_or_default();
        (start(cfg, &dir, stop, threads, device)?, dir)
    };
    match outcome {
        Outcome::Finished(s) => {
            let figs = dir.join("figures");
            let steps = [2000, 10000, 18000, 26000, 34000, 50000, 100000];
            let written =
                risc::figures::write_all(std::slice::from_ref(&dir), &figs, &steps, None)?;
            println!("{}", serde_json::to_string_pretty(&s)?);
            for p in written {
                eprintln!("wrote {}", p.display());
            }
            Ok(())
        }
        Outcome::Interrupted(_) => std::process::exit(risc::sweep::EXIT_INTERRUPTED),
    }
}

/// The `--config` file's text and name, if one was given.
fn read_config(path: Option<&Path>) -> Result<Option<(String, String)>> {
    match path {
        Some(p) => Ok(Some((
            std::fs::read_to_string(p)
                .with_context(|| format!("reading config {}", p.display()))?,
            p.display().to_string(),
        ))),
        None => Ok(None),
    }
}

/// Starts a new run in `dir`.
pub fn start(
    config: ExperimentConfig,
    dir: &Path,
    stop: Arc<AtomicBool>,
    threads: usize,
    device: DevicePref,
) -> Result<Outcome> {
    let run_dir = busy_exits(RunDir::create(config, dir))?;
    drive(run_dir, &stop, threads, device)
}

/// Continues the run in `dir` from its checkpoint (see [`RunDir::open`]).
pub fn resume(
    dir: &Path,
    stop: Arc<AtomicBool>,
    threads: usize,
    device: DevicePref,
) -> Result<Outcome> {
    let run_dir = busy_exits(RunDir::open(dir))?;
    if run_dir.run().finished() && dir.join("summary.json").exists() {
        eprintln!("{} is already finished", dir.display());
    }
    drive(run_dir, &stop, threads, device)
}

/// The device a resumed run in `dir` continues on: `asked`, else the GPU when its
/// `devices.toml` says it was training there, else `auto` (see [`TrainingDevices`]). A run
/// that `asked` moves off the GPU is warned about, and recorded, when it starts driving.
///
/// # Errors
/// A `devices.toml` that is not a record.
pub fn resumed_device(dir: &Path, asked: Option<DevicePref>) -> Result<DevicePref> {
    if let Some(d) = asked {
        return Ok(d);
    }
    let record = TrainingDevices::read(dir)?;
    let Some(gpu) = record.last().filter(|s| s.on_gpu()) else {
        return Ok(DevicePref::Auto);
    };
    tracing::info!(
        "{}: continuing on the GPU, where it has trained since step {} ({}; {DEVICES_FILE}); \
         `--device cpu` moves it to the CPU",
        dir.display(),
        gpu.step,
        gpu.agents.join(", ")
    );
    Ok(DevicePref::Gpu)
}

/// Exits with [`EXIT_BUSY`] when another live process holds the directory (the sweep
/// workers read that status).
pub fn busy_exits(r: risc::error::Result<RunDir>) -> Result<RunDir> {
    match r {
        Err(e @ risc::error::Error::RunBusy { .. }) => {
            eprintln!("{e}");
            std::process::exit(EXIT_BUSY)
        }
        r => Ok(r?),
    }
}

/// Threads per gradient step, and the evaluator `device` asks for. `--device gpu` on a
/// continuous task also trains its SAC agents there (`auto` evaluates there only, so that a
/// machine's hardware does not silently change a run's training numbers).
pub fn prepare(run: &mut Run, threads: usize, device: DevicePref) -> Result<()> {
    run.set_threads(threads);
    let Some(gpu) = gpu_for(device)? else {
        return Ok(());
    };
    tracing::info!("maps and evaluation on {}", QEvaluator::name(&gpu));
    match run {
        Run::Grid(grid) => grid.set_evaluator(Some(Box::new(gpu))),
        Run::Continuous(sac) => {
            sac.set_evaluator(Some(Box::new(gpu)));
            if device == DevicePref::Gpu {
                let options = GpuOptions {
                    allow_software: true,
                    chunk_limit: None,
                };
                let names = pollster::block_on(sac.train_on_gpu(options))
                    .context("--device gpu: training on the GPU")?;
                for (agent, name) in ["forward", "backward"].iter().zip(&names) {
                    tracing::info!("the {agent} agent trains on {name}");
                }
            }
        }
    }
    Ok(())
}

/// The GPU evaluator `device` asks for. `auto` first asks a child process
/// ([`print_gpu_probe`]) whether a hardware adapter works, so that a machine without one
/// pays no driver memory and sees one info line.
fn gpu_for(device: DevicePref) -> Result<Option<GpuEvaluator>> {
    if device == DevicePref::Auto && !hardware_gpu_probed() {
        return Ok(None);
    }
    pollster::block_on(risc::compute::gpu_for(device))
        .context("--device gpu: no usable GPU adapter")
}

/// Whether `risc gpu-probe` in a child process finds a hardware adapter (the reason is
/// logged at `info` when it does not).
fn hardware_gpu_probed() -> bool {
    let answer = std::env::current_exe().and_then(|exe| {
        std::process::Command::new(exe)
            .arg("gpu-probe")
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .output()
    });
    let text = match answer {
        Ok(out) => String::from_utf8_lossy(&out.stdout).trim().to_string(),
        Err(e) => format!("the probe did not run ({e})"),
    };
    let found = text.starts_with("hardware: ");
    if !found {
        tracing::info!("device auto: {text}; maps and evaluation on the CPU");
    }
    found
}

/// `risc gpu-probe`: one line, `hardware: NAME` or why there is no hardware adapter.
pub fn print_gpu_probe() {
    let options = GpuOptions {
        allow_software: false,
        chunk_limit: None,
    };
    match pollster::block_on(GpuEvaluator::new(options)) {
        Ok(gpu) => println!("hardware: {}", QEvaluator::name(&gpu)),
        Err(e) => println!("no hardware GPU adapter ({e})"),
    }
}

/// Drives the run with a progress bar; a stop request writes a checkpoint and says how to
/// continue.
fn drive(
    mut run_dir: RunDir,
    stop: &AtomicBool,
    threads: usize,
    device: DevicePref,
) -> Result<Outcome> {
    prepare(run_dir.run_mut(), threads, device)?;
    let bar = ProgressBar::new(0);
    drive_with_bar(run_dir, stop, bar)
}

/// Drives a prepared run, showing its progress on `bar`.
pub fn drive_with_bar(mut run_dir: RunDir, stop: &AtomicBool, bar: ProgressBar) -> Result<Outcome> {
    let mut shown = Shown::new(&run_dir, bar);
    let outcome = run_dir.drive(stop, &mut |run, report| shown.observe(run, report))?;
    shown.end(&outcome, run_dir.dir());
    Ok(outcome)
}

/// A run's progress bar: its name, steps, pace and last evaluation.
pub struct Shown {
    bar: ProgressBar,
    name: String,
    pace: Pace,
    eval: String,
    total: u64,
}

impl Shown {
    /// Sets `bar` up for `run_dir`'s run.
    pub fn new(run_dir: &RunDir, bar: ProgressBar) -> Self {
        let cfg = run_dir.run().config();
        bar.set_length(cfg.train_steps);
        bar.set_position(run_dir.run().steps_done());
        // Never wider than the terminal: the message takes what is left of its width and
        // is cut there (the longest task and method names leave it 10 of 80 columns).
        bar.set_style(
            ProgressStyle::with_template("{prefix} {bar:16} {pos}/{len} {wide_msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let name = format!("{} {} s{}", cfg.env.as_str(), cfg.method.as_str(), cfg.seed);
        bar.set_prefix(name.clone());
        Self {
            bar,
            name,
            pace: Pace::default(),
            eval: String::new(),
            total: cfg.train_steps,
        }
    }

    /// After each step.
    pub fn observe(&mut self, run: &Run, report: &risc::run::StepReport) {
        if let Some(e) = &report.eval {
            self.eval = format!(", eval {:.1}", e.success);
        }
        let s = run.steps_done();
        self.pace.observe(s, report.learned);
        if s.is_multiple_of(100) {
            self.bar.set_position(s);
            let msg = format!("{}{}", self.pace.describe(s, self.total), self.eval);
            self.bar.set_message(msg);
        }
    }

    /// Clears the bar and says how the run ended.
    pub fn end(&self, outcome: &Outcome, dir: &Path) {
        let elapsed = format_duration(self.bar.elapsed().as_secs());
        self.bar.finish_and_clear();
        let name = &self.name;
        match outcome {
            Outcome::Finished(s) => eprintln!(
                "{name}: {} steps in {elapsed}, final eval success {:.2}",
                self.total, s.final_eval_success
            ),
            Outcome::Interrupted(step) => eprintln!(
                "{name}: interrupted at step {step}, checkpoint written; continue with \
                 `risc train --resume {}`",
                dir.display()
            ),
        }
    }
}

/// The progress bar's rate and time left, measured from the first gradient step on: the
/// steps before it only fill the replay and run many times faster, so an estimate that
/// counts them promises minutes for what takes hours.
#[derive(Default)]
struct Pace {
    /// When and at which step the first gradient step of this process was taken.
    learning_since: Option<(std::time::Instant, u64)>,
}

impl Pace {
    /// Notes step `step`, at which a gradient step was taken if `learned`.
    fn observe(&mut self, step: u64, learned: bool) {
        if learned && self.learning_since.is_none() {
            self.learning_since = Some((std::time::Instant::now(), step));
        }
    }

    /// `412 steps/s, eta 2m05s`, or what is happening while there is no rate to read yet.
    fn describe(&self, step: u64, total: u64) -> String {
        let Some((since, first)) = self.learning_since else {
            return "filling the replay".into();
        };
        let seconds = since.elapsed().as_secs_f64();
        if step <= first || seconds < 1.0 {
            return "learning".into();
        }
        let rate = (step - first) as f64 / seconds;
        let left = (total.saturating_sub(step) as f64 / rate).round() as u64;
        format!("{rate:.0} steps/s, eta {}", format_duration(left))
    }
}

/// `45s`, `2m05s`, `1h07m`.
fn format_duration(seconds: u64) -> String {
    match seconds {
        s if s < 60 => format!("{s}s"),
        s if s < 3600 => format!("{}m{:02}s", s / 60, s % 60),
        s => format!("{}h{:02}m", s / 3600, (s % 3600) / 60),
    }
}

/// The default run directory `runs/<env>-<method>-s<seed>`.
pub fn default_dir(cfg: &ExperimentConfig) -> PathBuf {
    PathBuf::from("runs").join(format!(
        "{}-{}-s{}",
        cfg.env.as_str(),
        cfg.method.as_str(),
        cfg.seed
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_seconds_minutes_or_hours() {
        assert_eq!(format_duration(45), "45s");
        assert_eq!(format_duration(125), "2m05s");
        assert_eq!(format_duration(4020), "1h07m");
    }

    #[test]
    fn pace_has_no_estimate_before_learning_starts() {
        let mut pace = Pace::default();
        pace.observe(100, false);
        assert_eq!(pace.describe(100, 1000), "filling the replay");
        pace.observe(101, true);
        assert_eq!(pace.describe(101, 1000), "learning");
    }
}
