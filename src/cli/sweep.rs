//! `risc sweep PLAN.toml`: expand a plan into runs and execute them on N worker processes.
//!
//! Each run is a `risc train` child process writing to its own stable, readable directory
//! (`<env>-<method>-<preset>[-<key>=<value>…]-s<seed>`). Finished runs (with a
//! `summary.json`) are skipped, interrupted ones (with a `checkpoint.bin`) are resumed, and
//! a failing run is recorded in `sweep_status.json` without stopping the others.
//!
//! [`run_command`] is the per-run decision (done → nothing, partial → resume, new → start)
//! that the local workers spawn and that a Slurm array task (`risc sweep-task`, see
//! [`task`] and [`super::slurm`]) executes in its own process.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
pub use risc::config::{RunSpec, SweepPlan};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What happened to each run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Status {
    /// Run name → `done`, `failed (exit N): …`, `interrupted`.
    pub runs: BTreeMap<String, String>,
}

/// `done` (a `summary.json`), `partial` (a `checkpoint.bin`) or `new`.
pub fn state_of(dir: &Path) -> &'static str {
    if dir.join("summary.json").exists() {
        "done"
    } else if dir.join("checkpoint.bin").exists() {
        "partial"
    } else {
        "new"
    }
}

/// The error message of a failed run's log (from `Error:` to the backtrace), else its tail.
pub fn tail(path: &Path, lines: usize) -> String {
    error_text(&std::fs::read_to_string(path).unwrap_or_default(), lines)
}

/// The error message in `text` (from `Error:` to the backtrace, at most `lines` + 2
/// lines), else its last `lines` lines; joined by ` | `.
pub fn error_text(text: &str, lines: usize) -> String {
    let v: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if let Some(i) = v.iter().position(|l| l.starts_with("Error:")) {
        return v[i..]
            .iter()
            .take_while(|l| !l.contains("backtrace"))
            .take(lines + 2)
            .copied()
            .collect::<Vec<_>>()
            .join(" | ");
    }
    v[v.len().saturating_sub(lines)..].join(" | ")
}

/// A plan read from its file, with its runs and output directory.
pub struct Sweep {
    /// The plan.
    pub plan: SweepPlan,
    /// Its runs, in the plan's order.
    pub runs: Vec<RunSpec>,
    /// The sweep directory (the plan's `out`, else `runs/sweeps/<name>`).
    pub out: PathBuf,
}

impl Sweep {
    /// Reads and expands the plan at `plan_path`.
    pub fn load(plan_path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(plan_path)
            .with_context(|| format!("reading {}", plan_path.display()))?;
        let plan = SweepPlan::parse(&text, &plan_path.display().to_string())?;
        let out = plan
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs/sweeps").join(&plan.name));
        let runs = plan.expand();
        Ok(Self { plan, runs, out })
    }

    /// The directory of `run`.
    pub fn dir(&self, run: &RunSpec) -> PathBuf {
        self.out.join(&run.name)
    }
}

/// The per-run step of every worker, local or Slurm: `None` when the run is done, else the
/// `risc train` command (of binary `exe`) that resumes it from its checkpoint or starts it.
pub fn run_command(exe: &Path, dir: &Path, run: &RunSpec) -> Option<Command> {
    let mut cmd = Command::new(exe);
    cmd.arg("train");
    match state_of(dir) {
        "done" => return None,
        "partial" => cmd.arg("--resume").arg(dir),
        _ => cmd.args(&run.args).arg("--out").arg(dir),
    };
    Some(cmd)
}

/// `risc sweep-task PLAN --run NAME` (what a Slurm array task runs): replaces this process
/// by the run's [`run_command`], so that signals reach `risc train` itself; a done run
/// returns at once.
///
/// # Errors
/// An unreadable plan, a name the plan does not have, or a binary that cannot be executed.
pub fn task(plan_path: &Path, name: &str) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let sweep = Sweep::load(plan_path)?;
    let run = sweep
        .runs
        .iter()
        .find(|r| r.name == name)
        .with_context(|| format!("{}: no run named `{name}`", plan_path.display()))?;
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let dir = sweep.dir(run);
    match run_command(&exe, &dir, run) {
        None => {
            println!("{} is done; nothing to do", dir.display());
            Ok(())
        }
        Some(mut cmd) => {
            eprintln!("{}: risc train {}", run.name, describe(&cmd));
            Err(cmd.exec()).with_context(|| format!("executing {}", exe.display()))
        }
    }
}

/// The arguments of `cmd` after `train`, for a log line.
fn describe(cmd: &Command) -> String {
    cmd.get_args()
        .skip(1)
        .map(|a| a.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}

/// `--dry-run`: prints every run with its state, checking its arguments through
/// `risc train --check` (a bad key, value or task option fails here rather than hours into
/// a sweep); the number of invalid runs.
///
/// # Errors
/// If the binary cannot be run.
pub fn list(sweep: &Sweep) -> Result<usize> {
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let mut invalid = 0;
    for r in &sweep.runs {
        let checked = Command::new(&exe)
            .arg("train")
            .args(&r.args)
            .arg("--check")
            .output()
            .with_context(|| format!("checking {}", r.name))?;
        let state = if checked.status.success() {
            state_of(&sweep.dir(r))
        } else {
            invalid += 1;
            "invalid"
        };
        println!("{state:<8} {}  risc train {}", r.name, r.args.join(" "));
        if !checked.status.success() {
            println!(
                "         {}",
                error_text(&String::from_utf8_lossy(&checked.stderr), 4)
            );
        }
    }
    println!("{} runs in {}", sweep.runs.len(), sweep.out.display());
    Ok(invalid)
}

/// Reads `sweep_status.json` of `out` (empty when there is none).
pub fn read_status(out: &Path) -> Status {
    std::fs::read_to_string(out.join("sweep_status.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// Writes `sweep_status.json` of `out` (atomically).
///
/// # Errors
/// I/O errors, naming the file.
pub fn write_status(out: &Path, status: &Status) -> Result<()> {
    let path = out.join("sweep_status.json");
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(status)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Runs (or lists, with `dry_run`) the plan. When `stop` is raised (Ctrl-C, which the
/// children receive too and answer with a checkpoint), no further run is started; the sweep
/// waits for the running ones and returns, and a rerun continues where it stopped.
pub fn run(
    plan_path: &Path,
    workers: Option<usize>,
    dry_run: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let sweep = Sweep::load(plan_path)?;
    if dry_run {
        let invalid = list(&sweep)?;
        if invalid > 0 {
            bail!("{invalid} of the plan's runs have an invalid config (above)");
        }
        return Ok(());
    }
    let out = &sweep.out;
    std::fs::create_dir_all(out.join("logs"))
        .with_context(|| format!("creating {}", out.display()))?;
    let workers = workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
        .max(1);
    let mut status = read_status(out);
    let mut queue: Vec<&RunSpec> = Vec::new();
    for r in &sweep.runs {
        if state_of(&out.join(&r.name)) == "done" {
            status.runs.insert(r.name.clone(), "done".into());
        } else {
            queue.push(r);
        }
    }
    let total = sweep.runs.len() as u64;
    let bar = progress_bar(&sweep.plan.name, total, total - queue.len() as u64);
    queue.reverse();
    let failed = work_through(&sweep, &mut queue, workers, stop, &mut status, &bar)?;
    write_status(out, &status)?;
    bar.finish();
    finish(&sweep, &status, failed, queue.len(), stop)
}

/// The sweep's progress bar over its runs, `done` of them already finished.
fn progress_bar(name: &str, total: u64, done: u64) -> ProgressBar {
    let bar = ProgressBar::new(total).with_position(done);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} runs (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(name.to_string());
    bar
}

/// Keeps up to `workers` runs of `queue` (popped from its end) going until it is empty or
/// `stop` is raised and the running ones have ended, recording each end in `status`;
/// returns the number of failed runs.
fn work_through(
    sweep: &Sweep,
    queue: &mut Vec<&RunSpec>,
    workers: usize,
    stop: &std::sync::atomic::AtomicBool,
    status: &mut Status,
    bar: &ProgressBar,
) -> Result<usize> {
    let out = &sweep.out;
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let mut running: Vec<(&RunSpec, Child, Instant)> = Vec::new();
    let mut failed = 0usize;
    loop {
        while running.len() < workers && !stop.load(std::sync::atomic::Ordering::SeqCst) {
            let Some(r) = queue.pop() else { break };
            // Done runs were left out of the queue; one finished meanwhile by another
            // process is skipped here.
            match spawn(&exe, out, r)? {
                Some(child) => running.push((r, child, Instant::now())),
                None => {
                    status.runs.insert(r.name.clone(), "done".into());
                    bar.inc(1);
                }
            }
        }
        if running.is_empty() {
            return Ok(failed);
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            let Some(exit) = running[i].1.try_wait()? else {
                i += 1;
                continue;
            };
            let (r, _, t0) = running.swap_remove(i);
            let (text, ok) = end_text(exit, t0, &out.join("logs").join(format!("{}.log", r.name)));
            failed += usize::from(!ok);
            status.runs.insert(r.name.clone(), text);
            write_status(out, status)?;
            bar.inc(1);
        }
        bar.set_message(format!(
            "{} running, {} queued, {failed} failed",
            running.len(),
            queue.len()
        ));
    }
}

/// Starts run `r` with its stderr in `logs/<name>.log`; `None` if it is already done.
fn spawn(exe: &Path, out: &Path, r: &RunSpec) -> Result<Option<Child>> {
    let Some(mut cmd) = run_command(exe, &out.join(&r.name), r) else {
        return Ok(None);
    };
    let log = std::fs::File::create(out.join("logs").join(format!("{}.log", r.name)))?;
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(log))
        .spawn()
        .with_context(|| format!("starting {}", r.name))?;
    Ok(Some(child))
}

/// The status text of a run that exited (started at `t0`), and whether it did not fail
/// (done, interrupted, or busy in another process).
fn end_text(exit: std::process::ExitStatus, t0: Instant, log: &Path) -> (String, bool) {
    if exit.success() {
        (format!("done ({:.0} s)", t0.elapsed().as_secs_f64()), true)
    } else if exit.code() == Some(130) {
        ("interrupted".to_string(), true)
    } else if exit.code() == Some(super::train::EXIT_BUSY) {
        ("busy: another process is running it".to_string(), true)
    } else {
        (
            format!("failed (exit {:?}): {}", exit.code(), tail(log, 3)),
            false,
        )
    }
}

/// Says how the sweep ended: exits 130 when it was stopped (`not_started` runs left),
/// an error when runs failed.
fn finish(
    sweep: &Sweep,
    status: &Status,
    failed: usize,
    not_started: usize,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let status_path = sweep.out.join("sweep_status.json");
    if stop.load(std::sync::atomic::Ordering::SeqCst) {
        println!(
            "interrupted: {not_started} runs not started; rerun the sweep to continue ({})",
            status_path.display()
        );
        std::process::exit(130);
    }
    let interrupted = status
        .runs
        .values()
        .filter(|v| v.as_str() == "interrupted")
        .count();
    println!(
        "{} runs in {}: {} failed, {} interrupted (rerun the sweep to continue); status in {}",
        sweep.runs.len(),
        sweep.out.display(),
        failed,
        interrupted,
        status_path.display()
    );
    if failed > 0 {
        bail!("{failed} run(s) failed; see {}", status_path.display());
    }
    Ok(())
}
