//! [`run_sweep`]: a sweep's runs on up to N workers until every run has ended or a stop
//! was requested.

use super::launcher::{Launcher, RunEnd, Running};
use super::run_state::RunState;
use super::status::SweepStatus;
use super::sweep_dir::Sweep;
use crate::config::RunSpec;
use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where a sweep stands, after every change.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SweepProgress {
    /// Runs in the plan.
    pub total: usize,
    /// Runs that ended (finished, failed, interrupted or busy) or were done already.
    pub ended: usize,
    /// Runs going now.
    pub running: usize,
    /// Runs not started yet.
    pub queued: usize,
    /// Runs that failed.
    pub failed: usize,
}

/// How a sweep ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweepEnd {
    /// `sweep_status.json` as written.
    pub status: SweepStatus,
    /// Runs that failed.
    pub failed: usize,
    /// Runs not started because a stop was requested.
    pub not_started: usize,
}

/// Runs the sweep's runs that are not done on up to `workers` workers of `launcher`,
/// recording each end in `sweep_status.json`; `progress` sees every change. When `stop` is
/// raised, no further run starts: the running ones checkpoint (a process gets the same
/// signal; a thread sees the flag), the sweep waits for them and returns, and running the
/// sweep again continues where it stopped.
///
/// # Errors
/// I/O errors creating the sweep directory, starting a run or writing the status.
pub fn run_sweep(
    sweep: &Sweep,
    workers: usize,
    launcher: &Launcher,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(&SweepProgress),
) -> Result<SweepEnd> {
    let logs = sweep.out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Error::io(&logs, e))?;
    let mut status = SweepStatus::read(&sweep.out);
    let mut queue: Vec<&RunSpec> = Vec::new();
    for r in &sweep.runs {
        if sweep.state(r) == RunState::Done {
            status.runs.insert(r.name.clone(), "done".into());
        } else {
            queue.push(r);
        }
    }
    queue.reverse();
    let mut p = SweepProgress {
        total: sweep.runs.len(),
        ended: sweep.runs.len() - queue.len(),
        queued: queue.len(),
        ..SweepProgress::default()
    };
    progress(&p);
    std::thread::scope(|scope| -> Result<()> {
        let mut running: Vec<(&RunSpec, Running<'_>, Instant)> = Vec::new();
        loop {
            while running.len() < workers.max(1) && !stop.load(Ordering::SeqCst) {
                let Some(r) = queue.pop() else { break };
                // A run that another process finished meanwhile is not started.
                match launcher.start(scope, r, sweep.dir(r), sweep.log(r), stop)? {
                    Some(run) => running.push((r, run, Instant::now())),
                    None => {
                        status.runs.insert(r.name.clone(), "done".into());
                        p.ended += 1;
                    }
                }
            }
            (p.running, p.queued) = (running.len(), queue.len());
            progress(&p);
            if running.is_empty() {
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(100));
            let mut i = 0;
            while i < running.len() {
                let Some(end) = running[i].1.try_end()? else {
                    i += 1;
                    continue;
                };
                let (r, _, t0) = running.swap_remove(i);
                p.failed += usize::from(matches!(end, RunEnd::Failed(_)));
                p.ended += 1;
                let text = end.status_text(t0.elapsed().as_secs_f64());
                status.runs.insert(r.name.clone(), text);
                status.write(&sweep.out)?;
            }
        }
    })?;
    status.write(&sweep.out)?;
    Ok(SweepEnd {
        status,
        failed: p.failed,
        not_started: queue.len(),
    })
}
