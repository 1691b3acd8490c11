//! `risc train`: one run, written to a run directory, resumable.

use super::sys;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use risc::compute::{DevicePref, GpuEvaluator, GpuOptions, QEvaluator};
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::metrics::{RunFiles, Summary, Timing};
use risc::run::{BUILD, Run, load_checkpoint, save_checkpoint};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// File name of the checkpoint inside a run directory.
pub const CHECKPOINT: &str = "checkpoint.bin";

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// Exit status of `risc train` when another live process holds the run directory.
pub const EXIT_BUSY: i32 = 75;

/// Holds `run.lock` (the owner's PID) while a process drives a run directory; a lock left by
/// a dead process is taken over.
pub struct RunLock(PathBuf);

impl RunLock {
    /// Takes the lock of `dir`.
    pub fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join("run.lock");
        if let Ok(text) = std::fs::read_to_string(&path) {
            let pid: u32 = text.trim().parse().unwrap_or(0);
            if pid != 0 && pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists()
            {
                eprintln!("{} is in use by process {pid}", dir.display());
                std::process::exit(EXIT_BUSY);
            }
        }
        std::fs::write(&path, std::process::id().to_string())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self(path))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Where a run stands when `run` returns.
pub enum Outcome {
    /// All steps done and the summary written.
    Finished((Box<Summary>, PathBuf)),
    /// Stopped by SIGINT (Ctrl-C), SIGTERM or SIGHUP after writing a checkpoint.
    Interrupted,
}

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
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Where the lock-step evaluation episodes (and 4rooms' Figure 3 maps) run: `auto` uses
    /// a hardware GPU when one exists, `gpu` any adapter (software ones included), `cpu`
    /// the agents' own networks. Training itself always runs on the CPU.
    #[arg(long, value_parser = super::device_parser(), default_value = "auto")]
    pub device: DevicePref,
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
    } = args;
    let stop = super::stop_on_signal()?;
    let outcome = if let Some(dir) = resume_dir {
        resume(&dir, stop, threads, device)?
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
        start(cfg, &dir, stop, threads, device)?
    };
    match outcome {
        Outcome::Finished((s, dir)) => {
            let figs = dir.join("figures");
            let steps = [2000, 10000, 18000, 26000, 34000, 50000, 100000];
            let written =
                super::figures::write_all(std::slice::from_ref(&dir), &figs, &steps, None)?;
            println!("{}", serde_json::to_string_pretty(&s)?);
            for p in written {
                eprintln!("wrote {}", p.display());
            }
            Ok(())
        }
        Outcome::Interrupted => std::process::exit(130),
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
    if dir.join(CHECKPOINT).exists() || dir.join("summary.json").exists() {
        bail!(
            "{} already holds a run; continue it with `risc train --resume {}` or choose another --out",
            dir.display(),
            dir.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let _lock = RunLock::acquire(dir)?;
    begin(config, dir, stop, threads, device)
}

/// Writes the config and fresh metric files into `dir` (whose lock the caller holds) and
/// trains from step 0.
fn begin(
    config: ExperimentConfig,
    dir: &Path,
    stop: Arc<AtomicBool>,
    threads: usize,
    device: DevicePref,
) -> Result<Outcome> {
    let header =
        format!("# Config of this run ({BUILD}). `risc train --config` accepts it as is.\n");
    write_atomic(&dir.join("config.toml"), &(header + &config.to_toml()))?;
    let mut run = Run::new(config)?;
    let files = RunFiles::create(dir, run.has_fig3())?;
    prepare(&mut run, threads, device)?;
    drive(run, files, dir, stop)
}

/// Continues the run in `dir` from its checkpoint; a run stopped before its first
/// checkpoint starts again from step 0 (runs are deterministic, so the outputs are the
/// same).
pub fn resume(
    dir: &Path,
    stop: Arc<AtomicBool>,
    threads: usize,
    device: DevicePref,
) -> Result<Outcome> {
    let path = dir.join(CHECKPOINT);
    if !dir.is_dir() {
        anyhow::bail!("{}: no such run directory", dir.display());
    }
    let _lock = RunLock::acquire(dir)?;
    if !path.exists() {
        let config_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&config_path).with_context(|| {
            format!(
                "{}: neither a checkpoint nor a config.toml to restart from",
                dir.display()
            )
        })?;
        let config = ExperimentConfig::from_toml(&text, &config_path.display().to_string())?;
        eprintln!(
            "{} has no checkpoint yet: it stopped before its first one, so it starts again \
             from step 0 (the same outputs)",
            dir.display()
        );
        return begin(config, dir, stop, threads, device);
    }
    // The checkpoint says which kind of run it holds.
    let mut ckpt = load_checkpoint(&path)?;
    prepare(&mut ckpt.trainer, threads, device)?;
    if ckpt.trainer.finished() && dir.join("summary.json").exists() {
        eprintln!("{} is already finished", dir.display());
        let text = std::fs::read_to_string(dir.join("summary.json"))?;
        return Ok(Outcome::Finished((
            Box::new(serde_json::from_str(&text)?),
            dir.to_path_buf(),
        )));
    }
    let files = RunFiles::resume(dir, ckpt.offsets, ckpt.trainer.has_fig3())?;
    tracing::info!(
        step = ckpt.trainer.steps_done(),
        kind = ckpt.kind,
        "resuming"
    );
    drive(ckpt.trainer, files, dir, stop)
}

/// Threads per gradient step, and the evaluator `device` asks for; on the SAC tasks,
/// which have neither yet, more than one thread or `--device gpu` is an error rather than
/// a setting the run would ignore.
fn prepare(run: &mut Run, threads: usize, device: DevicePref) -> Result<()> {
    run.set_threads(threads);
    let Some(gpu) = gpu_for(device)? else {
        return Ok(());
    };
    tracing::info!("maps and evaluation on {}", QEvaluator::name(&gpu));
    match run {
        Run::Grid(grid) => grid.set_evaluator(Some(Box::new(gpu))),
        Run::Continuous(sac) => sac.set_evaluator(Some(Box::new(gpu))),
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

fn checkpoint(run: &Run, files: &mut RunFiles, dir: &Path) -> Result<()> {
    files.sync()?;
    save_checkpoint(&dir.join(CHECKPOINT), run, files.offsets())?;
    Ok(())
}

fn drive(
    mut trainer: Run,
    mut files: RunFiles,
    dir: &Path,
    stop: Arc<AtomicBool>,
) -> Result<Outcome> {
    let cfg = trainer.config().clone();
    let total = cfg.train_steps;
    let bar = ProgressBar::new(total).with_position(trainer.steps_done());
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!(
        "{} {} seed {}",
        cfg.env.as_str(),
        cfg.method.as_str(),
        cfg.seed
    ));
    let t0 = Instant::now();
    let cpu0 = sys::cpu_seconds();
    let (step0, updates0) = (trainer.steps_done(), trainer.counters().updates);
    while !trainer.finished() {
        if stop.load(Ordering::SeqCst) {
            checkpoint(&trainer, &mut files, dir)?;
            bar.abandon_with_message("interrupted; checkpoint written");
            eprintln!(
                "interrupted at step {}; continue with `risc train --resume {}`",
                trainer.steps_done(),
                dir.display()
            );
            return Ok(Outcome::Interrupted);
        }
        let report = trainer.step();
        if let Some(p) = &report.phase_end {
            files.phase(p)?;
        }
        if let Some(e) = &report.eval {
            files.eval(e)?;
            bar.set_message(format!("eval success {:.1}", e.success));
            tracing::debug!(step = e.step, success = e.success, ret = e.ret, "eval");
        }
        if let Some(f) = &report.fig3 {
            files.fig3(f)?;
        }
        let s = trainer.steps_done();
        if s.is_multiple_of(100) {
            bar.set_position(s);
        }
        if cfg.checkpoint_frequency > 0 && s.is_multiple_of(cfg.checkpoint_frequency) && s < total {
            checkpoint(&trainer, &mut files, dir)?;
        }
    }
    let final_eval = trainer.final_eval();
    files.eval(&final_eval)?;
    bar.finish_with_message(format!("final eval success {:.1}", final_eval.success));
    let wall = t0.elapsed().as_secs_f64();
    let cpu = sys::cpu_seconds() - cpu0;
    let steps = (trainer.steps_done() - step0) as f64;
    let updates = (trainer.counters().updates - updates0) as f64;
    let summary = summarise(
        &trainer,
        Timing {
            wall_seconds: wall,
            cpu_seconds: cpu,
            env_steps_per_second: steps / wall.max(1e-9),
            updates_per_second: updates / wall.max(1e-9),
            cpu_ms_per_step: 1000.0 * cpu / steps.max(1.0),
            peak_rss_mb: sys::peak_rss_mb(),
        },
    );
    checkpoint(&trainer, &mut files, dir)?;
    write_atomic(
        &dir.join("summary.json"),
        &(serde_json::to_string_pretty(&summary)? + "\n"),
    )?;
    Ok(Outcome::Finished((Box::new(summary), dir.to_path_buf())))
}

/// The run's summary from its evaluations and counters.
pub fn summarise(trainer: &Run, timing: Timing) -> Summary {
    let cfg = trainer.config();
    let evals = trainer.evals();
    let last = evals.last().copied().unwrap_or((0, 0.0, 0.0));
    let tail = &evals[evals.len().saturating_sub(5)..];
    let mean = |f: fn(&(u64, f64, f64)) -> f64| {
        if tail.is_empty() {
            0.0
        } else {
            tail.iter().map(f).sum::<f64>() / tail.len() as f64
        }
    };
    let auc = if evals.len() >= 2 {
        let area: f64 = evals
            .windows(2)
            .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0) as f64)
            .sum();
        area / (last.0 - evals[0].0).max(1) as f64
    } else {
        last.1
    };
    let c = trainer.counters();
    Summary {
        env: cfg.env.as_str().into(),
        method: cfg.method.as_str().into(),
        seed: cfg.seed,
        steps: trainer.steps_done(),
        final_eval_success: last.1,
        final_eval_return: last.2,
        last5_eval_success: mean(|e| e.1),
        last5_eval_return: mean(|e| e.2),
        eval_success_auc: auc,
        phases: c.phases,
        switches: c.switches,
        forward_successes: c.forward_successes,
        backward_successes: c.backward_successes,
        resets: c.resets,
        num_interventions: trainer.num_interventions(),
        updates: c.updates,
        walker: trainer.walker(),
        baseline: trainer.baseline(),
        timing,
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
