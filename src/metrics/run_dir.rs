//! [`RunDir`]: one run driven in its run directory, resumable: what `risc train` runs, and
//! what the Python package's `risc.train` runs (the same bytes in the directory).
//!
//! A run directory holds `config.toml` (the effective config, with the build that wrote
//! it), the metric files of [`RunFiles`], `checkpoint.bin` (every `checkpoint_frequency`
//! steps, on a stop request, and at the end), the policy snapshots under `snapshots/`
//! ([`crate::run::Snapshot`], every `snapshot_frequency` steps), `summary.json` once
//! finished, `devices.toml` once a GPU trained it ([`TrainingDevices`]), and `run.lock`
//! (the owner's PID) while a process drives it.

use super::process;
use super::records::{Summary, Timing};
use super::run_files::RunFiles;
use super::training_devices::{DEVICES_FILE, TrainingDevices};
use crate::config::ExperimentConfig;
use crate::error::{Error, Result};
use crate::run::{BUILD, Divergence, Run, StepReport, load_checkpoint, save_checkpoint};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// File name of the checkpoint inside a run directory.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// Where a run stands when [`RunDir::drive`] returns.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// All steps done and `summary.json` written.
    Finished(Box<Summary>),
    /// Stopped on request after writing a checkpoint, at this step.
    Interrupted(u64),
}

/// Where a run driven step by step stands ([`RunDir::start_driving`], [`RunDir::drive_step`]).
#[derive(Debug)]
pub struct Driving {
    t0: Instant,
    cpu0: f64,
    step0: u64,
    updates0: u64,
    /// Whether `devices.toml` has been brought up to date (`RunDir::note_devices`).
    devices_noted: bool,
    done: Option<Outcome>,
}

/// Writes `text` to `path` through a temporary file renamed over it.
pub(super) fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

fn dir_error(dir: &Path, reason: String) -> Error {
    Error::RunDir {
        path: dir.to_path_buf(),
        reason,
    }
}

/// `run.lock` while held; a lock left by a dead process is taken over.
struct RunLock(PathBuf);

impl RunLock {
    fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join("run.lock");
        if let Ok(text) = std::fs::read_to_string(&path) {
            let pid: u32 = text.trim().parse().unwrap_or(0);
            if pid != 0 && pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists()
            {
                return Err(Error::RunBusy {
                    path: dir.to_path_buf(),
                    pid,
                });
            }
        }
        std::fs::write(&path, std::process::id().to_string()).map_err(|e| Error::io(&path, e))?;
        Ok(Self(path))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// A run and its directory, locked while this value lives.
pub struct RunDir {
    dir: PathBuf,
    run: Run,
    files: RunFiles,
    finished: Option<Box<Summary>>,
    /// The step of the newest checkpoint in the directory (`None` before the first).
    checkpointed: Option<u64>,
    _lock: RunLock,
}

impl RunDir {
    /// A new run of `config` in `dir` (created if missing): writes `config.toml` and empty
    /// metric files.
    ///
    /// # Errors
    /// [`Error::RunDir`] if `dir` already holds a run, [`Error::RunBusy`] if another live
    /// process holds it, and what building the run or writing the files fails with.
    pub fn create(config: ExperimentConfig, dir: &Path) -> Result<Self> {
        if dir.join(CHECKPOINT).exists() || dir.join("summary.json").exists() {
            return Err(dir_error(
                dir,
                "already holds a run: continue it with `risc train --resume` (Python: \
                 `risc.train(resume=…)`) or choose another output directory"
                    .into(),
            ));
        }
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let lock = RunLock::acquire(dir)?;
        Self::begin(config, dir, lock)
    }

    fn begin(config: ExperimentConfig, dir: &Path, lock: RunLock) -> Result<Self> {
        let header =
            format!("# Config of this run ({BUILD}). `risc train --config` accepts it as is.\n");
        write_atomic(&dir.join("config.toml"), &(header + &config.to_toml()))?;
        let run = Run::new(config)?;
        let snapshots = run.config().snapshot_frequency > 0;
        let mut files = RunFiles::create(dir, &run)?;
        if snapshots {
            files.snapshot(&run.snapshot())?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            run,
            files,
            finished: None,
            checkpointed: None,
            _lock: lock,
        })
    }

    /// The run in `dir`, from its checkpoint; a run stopped before its first checkpoint
    /// starts again from step 0 (runs are deterministic: the same outputs).
    ///
    /// # Errors
    /// [`Error::RunDir`] if `dir` holds neither a checkpoint nor a `config.toml`, and what
    /// loading the checkpoint or the config fails with.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(dir_error(dir, "no such run directory".into()));
        }
        let lock = RunLock::acquire(dir)?;
        let path = dir.join(CHECKPOINT);
        if !path.exists() {
            if !dir.join("config.toml").exists() {
                return Err(dir_error(
                    dir,
                    "neither a checkpoint nor a config.toml to restart from".into(),
                ));
            }
            let config = ExperimentConfig::from_run_dir(dir)?;
            tracing::warn!(
                dir = %dir.display(),
                "no checkpoint yet: it stopped before its first one, so it starts again from \
                 step 0 (the same outputs)"
            );
            return Self::begin(config, dir, lock);
        }
        let ckpt = load_checkpoint(&path)?;
        let summary_path = dir.join("summary.json");
        let finished = if ckpt.trainer.finished() && summary_path.exists() {
            let text =
                std::fs::read_to_string(&summary_path).map_err(|e| Error::io(&summary_path, e))?;
            let s: Summary = serde_json::from_str(&text)
                .map_err(|e| dir_error(dir, format!("summary.json: {e}")))?;
            Some(Box::new(s))
        } else {
            None
        };
        let files = RunFiles::resume(dir, ckpt.offsets, &ckpt.trainer)?;
        tracing::info!(
            step = ckpt.trainer.steps_done(),
            kind = ckpt.kind,
            "resuming"
        );
        Ok(Self {
            dir: dir.to_path_buf(),
            checkpointed: Some(ckpt.trainer.steps_done()),
            run: ckpt.trainer,
            files,
            finished,
            _lock: lock,
        })
    }

    /// The run (to set threads or an evaluator before driving it).
    pub fn run_mut(&mut self) -> &mut Run {
        &mut self.run
    }

    /// The run.
    pub fn run(&self) -> &Run {
        &self.run
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn checkpoint(&mut self) -> Result<()> {
        self.run.before_save()?;
        self.files.sync()?;
        save_checkpoint(&self.dir.join(CHECKPOINT), &self.run, self.files.offsets())?;
        self.checkpointed = Some(self.run.steps_done());
        Ok(())
    }

    /// Flushes the metric files through the diverged step and names what is kept.
    fn diverged(&mut self, d: Divergence) -> Result<Error> {
        self.files.sync()?;
        let kept = match self.checkpointed {
            Some(step) => format!(
                "the metric files hold every step through it, and checkpoint.bin is of step \
                 {step} (resuming from it diverges again at step {}: runs are deterministic)",
                d.step
            ),
            None => {
                "the metric files hold every step through it; no checkpoint was written yet".into()
            }
        };
        Ok(Error::Diverged {
            path: self.dir.clone(),
            step: d.step,
            message: d.to_string(),
            kept,
        })
    }

    /// Trains to the end, appending every record and checkpointing every
    /// `checkpoint_frequency` steps; `stop` requests a checkpoint and an early return;
    /// `progress` sees every step's report. A run found finished returns its summary.
    ///
    /// # Errors
    /// I/O and checkpoint errors, with the file they concern; [`Error::Diverged`] at the
    /// first step whose gradient step gives a NaN or infinite loss (nothing after it is
    /// run or checkpointed).
    pub fn drive(
        &mut self,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(&Run, &StepReport),
    ) -> Result<Outcome> {
        let mut driving = self.start_driving();
        loop {
            if let Some(outcome) = self.drive_step(&mut driving, stop, progress)? {
                return Ok(outcome);
            }
        }
    }

    /// Starts driving the run step by step ([`RunDir::drive_step`]): what
    /// [`RunDir::drive`] does, for a caller that interleaves several runs.
    pub fn start_driving(&self) -> Driving {
        Driving {
            t0: Instant::now(),
            cpu0: process::cpu_seconds(),
            step0: self.run.steps_done(),
            updates0: self.run.counters().updates,
            devices_noted: false,
            done: None,
        }
    }

    /// One step of [`RunDir::drive`] (a stop request, a train step and what follows it, or
    /// the end of the run); `Some` once the run is over or interrupted, and on every later
    /// call.
    ///
    /// # Errors
    /// As [`RunDir::drive`].
    pub fn drive_step(
        &mut self,
        driving: &mut Driving,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(&Run, &StepReport),
    ) -> Result<Option<Outcome>> {
        if let Some(done) = &driving.done {
            return Ok(Some(done.clone()));
        }
        if let Some(s) = &self.finished {
            driving.done = Some(Outcome::Finished(s.clone()));
            return Ok(driving.done.clone());
        }
        if self.run.finished() {
            let outcome = self.finish(driving)?;
            driving.done = Some(outcome);
            return Ok(driving.done.clone());
        }
        if !driving.devices_noted {
            self.note_devices()?;
            driving.devices_noted = true;
        }
        if stop.load(Ordering::SeqCst) {
            self.checkpoint()?;
            driving.done = Some(Outcome::Interrupted(self.run.steps_done()));
            return Ok(driving.done.clone());
        }
        let cfg = self.run.config();
        let (tb, tb_every, snap_every, ckpt_every, total) = (
            cfg.tensorboard,
            cfg.tensorboard_frequency,
            cfg.snapshot_frequency,
            cfg.checkpoint_frequency,
            cfg.train_steps,
        );
        let report = self.run.step();
        self.record(&report)?;
        if let Some(d) = report.diverged {
            return Err(self.diverged(d)?);
        }
        progress(&self.run, &report);
        let s = self.run.steps_done();
        if tb && s.is_multiple_of(tb_every) {
            self.run.before_save()?;
            self.files.periodic(s, &self.run)?;
        }
        if snap_every > 0 && (s.is_multiple_of(snap_every) || s == total) {
            self.run.before_save()?;
            self.files.snapshot(&self.run.snapshot())?;
        }
        if ckpt_every > 0 && s.is_multiple_of(ckpt_every) && s < total {
            self.checkpoint()?;
        }
        Ok(None)
    }

    /// Brings `devices.toml` up to date with what the agents train on from this step on
    /// ([`TrainingDevices`]); a run leaving the GPU for the CPU is warned about.
    fn note_devices(&mut self) -> Result<()> {
        let mut record = TrainingDevices::read(&self.dir)?;
        let was_on_gpu = record.last().is_some_and(|s| s.on_gpu());
        let step = self.run.steps_done();
        if !record.note(step, self.run.trains_on()) {
            return Ok(());
        }
        if was_on_gpu && !record.last().is_some_and(|s| s.on_gpu()) {
            tracing::warn!(
                dir = %self.dir.display(),
                "its gradient steps ran on the GPU until now; from step {step} they run on \
                 the CPU (recorded in {DEVICES_FILE})"
            );
        }
        record.write(&self.dir)
    }

    /// The end of a run: the final evaluation, the summary, the last checkpoint.
    fn finish(&mut self, d: &Driving) -> Result<Outcome> {
        let final_eval = self.run.final_eval();
        self.files.eval(&final_eval)?;
        let wall = d.t0.elapsed().as_secs_f64();
        let cpu = process::cpu_seconds() - d.cpu0;
        let steps = (self.run.steps_done() - d.step0) as f64;
        let updates = (self.run.counters().updates - d.updates0) as f64;
        let summary = Summary::of(
            &self.run,
            Timing {
                wall_seconds: wall,
                cpu_seconds: cpu,
                env_steps_per_second: steps / wall.max(1e-9),
                updates_per_second: updates / wall.max(1e-9),
                cpu_ms_per_step: 1000.0 * cpu / steps.max(1.0),
                peak_rss_mb: process::peak_rss_mb(),
                tensorboard_seconds: self.files.tensorboard_seconds(),
            },
        );
        self.checkpoint()?;
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| dir_error(&self.dir, format!("summary.json: {e}")))?;
        write_atomic(&self.dir.join("summary.json"), &(text + "\n"))?;
        Ok(Outcome::Finished(Box::new(summary)))
    }

    fn record(&mut self, report: &StepReport) -> Result<()> {
        if let Some(p) = &report.phase_end {
            self.files.phase(p)?;
        }
        if let Some(e) = &report.eval {
            self.files.eval(e)?;
            tracing::debug!(step = e.step, success = e.success, ret = e.ret, "eval");
        }
        if let Some(f) = &report.fig3 {
            self.files.fig3(f)?;
        }
        Ok(())
    }
}

impl Summary {
    /// The summary of `run` from its evaluations and counters.
    pub fn of(run: &Run, timing: Timing) -> Summary {
        let cfg = run.config();
        let evals = run.evals();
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
        let c = run.counters();
        Summary {
            env: cfg.env.as_str().into(),
            method: cfg.method.as_str().into(),
            seed: cfg.seed,
            steps: run.steps_done(),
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
            num_interventions: run.num_interventions(),
            updates: c.updates,
            walker: run.walker(),
            baseline: run.baseline(),
            timing,
        }
    }
}
