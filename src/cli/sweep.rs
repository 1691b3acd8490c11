//! `risc sweep PLAN.toml`: a plan's runs on N worker processes ([`risc::sweep`]), with a
//! progress bar, and `risc sweep-task` (one run of a Slurm array, [`task`]).

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use risc::config::ExperimentConfig;
use risc::config::RunSpec;
use risc::sweep::{EXIT_INTERRUPTED, Launcher, Sweep, run_sweep};
use std::path::Path;

/// `risc sweep-task PLAN --run NAME` (what a Slurm array task runs): replaces this process
/// by the run's `risc train` ([`Launcher::command`]), so that signals reach it itself; a
/// done run returns at once.
///
/// # Errors
/// An unreadable plan, a name the plan does not have, or a binary that cannot be executed.
pub fn task(plan_path: &Path, name: &str) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let sweep = Sweep::load(plan_path)?;
    let run = sweep
        .run_named(name)
        .with_context(|| format!("{}: no run named `{name}`", plan_path.display()))?;
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let dir = sweep.dir(run);
    match Launcher::command(&exe, &dir, run) {
        None => {
            println!("{} is done; nothing to do", dir.display());
            Ok(())
        }
        Some(mut cmd) => {
            let args: Vec<String> = cmd
                .get_args()
                .skip(1)
                .map(|a| a.to_string_lossy().into_owned())
                .collect();
            eprintln!("{}: risc train {}", run.name, args.join(" "));
            Err(cmd.exec()).with_context(|| format!("executing {}", exe.display()))
        }
    }
}

/// Whether `run`'s config resolves and its task and agents build (what `risc train
/// --check` checks): a bad key, value or task option fails here rather than hours into a
/// sweep.
fn check(run: &RunSpec) -> std::result::Result<(), String> {
    let cfg = run
        .sources()
        .and_then(|src| ExperimentConfig::resolve(&src))
        .map_err(|e| e.to_string())?;
    super::train::check_config(&cfg).map_err(|e| e.to_string())
}

/// `--dry-run`: prints every run with its state, checking its config; the number of
/// invalid runs.
pub fn list(sweep: &Sweep) -> usize {
    let mut invalid = 0;
    for r in &sweep.runs {
        let checked = check(r);
        let state = match &checked {
            Ok(()) => sweep.state(r).as_str(),
            Err(_) => {
                invalid += 1;
                "invalid"
            }
        };
        println!("{state:<8} {}  risc train {}", r.name, r.args.join(" "));
        if let Err(e) = checked {
            println!("         Error: {e}");
        }
    }
    println!("{} runs in {}", sweep.runs.len(), sweep.out.display());
    invalid
}

/// Runs (or lists, with `dry_run`) the plan on `workers` `risc train` processes (default:
/// one per core). When `stop` is raised (Ctrl-C, which the children receive too and answer
/// with a checkpoint), no further run is started; the sweep waits for the running ones and
/// exits 130, and a rerun continues where it stopped.
pub fn run(
    plan_path: &Path,
    workers: Option<usize>,
    dry_run: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let sweep = Sweep::load(plan_path)?;
    if dry_run {
        let invalid = list(&sweep);
        if invalid > 0 {
            bail!("{invalid} of the plan's runs have an invalid config (above)");
        }
        return Ok(());
    }
    let workers = workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let bar = progress_bar(&sweep.plan.name, sweep.runs.len() as u64);
    let end = run_sweep(
        &sweep,
        workers,
        &Launcher::Process { exe },
        stop,
        &mut |p| {
            bar.set_position(p.ended as u64);
            bar.set_message(format!(
                "{} running, {} queued, {} failed",
                p.running, p.queued, p.failed
            ));
        },
    )?;
    bar.finish();
    let status_path = sweep.out.join("sweep_status.json");
    if stop.load(std::sync::atomic::Ordering::SeqCst) {
        println!(
            "interrupted: {} runs not started; rerun the sweep to continue ({})",
            end.not_started,
            status_path.display()
        );
        std::process::exit(EXIT_INTERRUPTED);
    }
    println!(
        "{} runs in {}: {} failed, {} interrupted (rerun the sweep to continue); status in {}",
        sweep.runs.len(),
        sweep.out.display(),
        end.failed,
        end.status.interrupted(),
        status_path.display()
    );
    if end.failed > 0 {
        bail!(
            "{} run(s) failed; see {}",
            end.failed,
            status_path.display()
        );
    }
    Ok(())
}

/// The sweep's progress bar over its runs.
fn progress_bar(name: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} runs (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(name.to_string());
    bar
}
