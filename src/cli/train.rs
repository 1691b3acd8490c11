//! `risc train`: one run, written to a run directory, resumable.

use super::sys;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use risc::compute::{DevicePref, QEvaluator};
use risc::config::ExperimentConfig;
use risc::metrics::{RunFiles, Summary, Timing};
use risc::run::{ContinuousTrainer, RunTrainer, Trainer, load_checkpoint_as, save_checkpoint};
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
    /// Stopped by Ctrl-C after writing a checkpoint.
    Interrupted,
}

/// Builds the run's task and agents without training (`risc train --check`): catches what
/// only construction validates (task options, demonstrations) before a long run starts.
///
/// # Errors
/// What [`start`] would fail with before its first step.
pub fn check(config: &ExperimentConfig) -> Result<()> {
    if config.env.task_kind().is_some() {
        ContinuousTrainer::new(config.clone())?;
    } else {
        let _ = Trainer::new(config.clone());
    }
    Ok(())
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
    let header = format!(
        "# Resolved config of this run (risc {}). `risc train --config` accepts it as is.\n",
        env!("CARGO_PKG_VERSION")
    );
    write_atomic(&dir.join("config.toml"), &(header + &config.to_toml()))?;
    let files = RunFiles::create(dir)?;
    if config.env.task_kind().is_some() {
        let mut trainer = ContinuousTrainer::new(config)?;
        trainer.set_threads(threads);
        return run(trainer, files, dir, stop);
    }
    let mut trainer = Trainer::new(config);
    trainer.set_threads(threads);
    attach_device(&mut trainer, device)?;
    run(trainer, files, dir, stop)
}

/// Continues the run in `dir` from its checkpoint.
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
    // The run's config.toml says which trainer its checkpoint holds.
    let continuous = std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|t| ExperimentConfig::from_toml(&t, "config.toml").ok())
        .is_some_and(|c| c.env.task_kind().is_some());
    if continuous {
        // The continuous tasks' maps do not go through an evaluator yet.
        resume_as::<ContinuousTrainer>(dir, &path, stop, threads, |_| Ok(()))
    } else {
        resume_as::<Trainer>(dir, &path, stop, threads, |t| attach_device(t, device))
    }
}

fn resume_as<T: RunTrainer>(
    dir: &Path,
    path: &Path,
    stop: Arc<AtomicBool>,
    threads: usize,
    attach: impl FnOnce(&mut T) -> Result<()>,
) -> Result<Outcome> {
    let mut ckpt = load_checkpoint_as::<T>(path)?;
    ckpt.trainer.set_threads(threads);
    attach(&mut ckpt.trainer)?;
    if ckpt.trainer.finished() && dir.join("summary.json").exists() {
        eprintln!("{} is already finished", dir.display());
        let text = std::fs::read_to_string(dir.join("summary.json"))?;
        return Ok(Outcome::Finished((
            Box::new(serde_json::from_str(&text)?),
            dir.to_path_buf(),
        )));
    }
    let files = RunFiles::resume(dir, ckpt.offsets)?;
    tracing::info!(step = ckpt.trainer.steps_done(), "resuming");
    run(ckpt.trainer, files, dir, stop)
}

/// Evaluates the maps and the lock-step evaluation on a GPU when `device` asks for one.
fn attach_device(trainer: &mut Trainer, device: DevicePref) -> Result<()> {
    let gpu = pollster::block_on(risc::compute::gpu_for(device))
        .context("--device gpu: no usable GPU adapter")?;
    if let Some(gpu) = gpu {
        tracing::info!("maps and evaluation on {}", QEvaluator::name(&gpu));
        trainer.set_evaluator(Some(Box::new(gpu)));
    }
    Ok(())
}

fn checkpoint<T: RunTrainer>(trainer: &T, files: &mut RunFiles, dir: &Path) -> Result<()> {
    files.sync()?;
    save_checkpoint(&dir.join(CHECKPOINT), trainer, files.offsets())?;
    Ok(())
}

fn run<T: RunTrainer>(
    mut trainer: T,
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
pub fn summarise<T: RunTrainer>(trainer: &T, timing: Timing) -> Summary {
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
