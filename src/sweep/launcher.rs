//! [`Launcher`]: how a sweep's worker runs one run, as a `risc train` process or as a
//! thread of this process, and [`RunEnd`], how it ended.

use super::run_state::RunState;
use super::status::tail;
use super::{EXIT_BUSY, EXIT_INTERRUPTED};
use crate::config::{ExperimentConfig, RunSpec};
use crate::error::{Error, Result};
use crate::metrics::{Outcome, RunDir};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::thread::ScopedJoinHandle;

/// How a worker runs a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Launcher {
    /// A `risc train` child process of the binary `exe` (its stderr in `logs/<run>.log`);
    /// Ctrl-C reaches it through the process group and it checkpoints.
    Process {
        /// The `risc` binary.
        exe: PathBuf,
    },
    /// A thread of this process driving a [`RunDir`] (what `risc train` drives); a raised
    /// stop flag makes it checkpoint and return.
    Thread,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// It finished (`summary.json` written).
    Done,
    /// It stopped at a checkpoint on request.
    Interrupted,
    /// Another live process holds its directory.
    Busy,
    /// It failed: what its status line says after `failed` (` (exit Some(1)): <the log's
    /// error>` for a process, `: <the error>` for a thread).
    Failed(String),
}

impl RunEnd {
    /// Its line of `sweep_status.json`, for a run that took `seconds`.
    pub fn status_text(&self, seconds: f64) -> String {
        match self {
            RunEnd::Done => format!("done ({seconds:.0} s)"),
            RunEnd::Interrupted => "interrupted".into(),
            RunEnd::Busy => "busy: another process is running it".into(),
            RunEnd::Failed(why) => format!("failed{why}"),
        }
    }
}

impl Launcher {
    /// The per-run step of every process worker, local or Slurm: `None` when the run in
    /// `dir` is done, else the `risc train` command of `exe` that resumes it from its
    /// checkpoint or starts it.
    pub fn command(exe: &Path, dir: &Path, run: &RunSpec) -> Option<Command> {
        let mut cmd = Command::new(exe);
        cmd.arg("train");
        match RunState::of(dir) {
            RunState::Done => return None,
            RunState::Partial => cmd.arg("--resume").arg(dir),
            RunState::New => cmd.args(&run.args).arg("--out").arg(dir),
        };
        Some(cmd)
    }

    /// Starts `run` in `dir`, its output in `log`; `None` when it is done.
    pub(super) fn start<'scope>(
        &self,
        scope: &'scope std::thread::Scope<'scope, '_>,
        run: &'scope RunSpec,
        dir: PathBuf,
        log: PathBuf,
        stop: &'scope AtomicBool,
    ) -> Result<Option<Running<'scope>>> {
        match self {
            Launcher::Process { exe } => {
                let Some(mut cmd) = Self::command(exe, &dir, run) else {
                    return Ok(None);
                };
                let file = std::fs::File::create(&log).map_err(|e| Error::io(&log, e))?;
                let child = cmd
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::from(file))
                    .spawn()
                    .map_err(|e| Error::io(exe, e))?;
                Ok(Some(Running::Child(child, log)))
            }
            Launcher::Thread => {
                if RunState::of(&dir) == RunState::Done {
                    return Ok(None);
                }
                let handle = scope.spawn(move || in_thread(run, &dir, &log, stop));
                Ok(Some(Running::Thread(Some(handle))))
            }
        }
    }
}

/// A run a worker started.
pub(super) enum Running<'scope> {
    /// A child process and its log.
    Child(Child, PathBuf),
    /// A thread (`None` once joined).
    Thread(Option<ScopedJoinHandle<'scope, RunEnd>>),
}

impl Running<'_> {
    /// How it ended, once it has.
    pub(super) fn try_end(&mut self) -> Result<Option<RunEnd>> {
        match self {
            Running::Child(child, log) => {
                let Some(exit) = child.try_wait().map_err(|e| Error::io(&*log, e))? else {
                    return Ok(None);
                };
                Ok(Some(match exit.code() {
                    Some(0) => RunEnd::Done,
                    Some(EXIT_INTERRUPTED) => RunEnd::Interrupted,
                    Some(EXIT_BUSY) => RunEnd::Busy,
                    code => RunEnd::Failed(format!(" (exit {code:?}): {}", tail(log, 3))),
                }))
            }
            Running::Thread(slot) => {
                if !slot.as_ref().is_some_and(|h| h.is_finished()) {
                    return Ok(None);
                }
                let joined = slot.take().map(ScopedJoinHandle::join);
                Ok(Some(match joined {
                    Some(Ok(end)) => end,
                    _ => RunEnd::Failed(": the run's thread panicked".into()),
                }))
            }
        }
    }
}

/// Runs `run` in `dir` on this thread (resumed from its checkpoint when it has one), its
/// command line and how it ended written to `log`.
fn in_thread(run: &RunSpec, dir: &Path, log: &Path, stop: &AtomicBool) -> RunEnd {
    let drive = || -> Result<Outcome> {
        let mut run_dir = match RunState::of(dir) {
            RunState::Partial => RunDir::open(dir)?,
            _ => RunDir::create(ExperimentConfig::resolve(&run.sources()?)?, dir)?,
        };
        run_dir.drive(stop, &mut |_, _| {})
    };
    let result = drive();
    let (end, line) = match &result {
        Ok(Outcome::Finished(_)) => (RunEnd::Done, "finished".to_string()),
        Ok(Outcome::Interrupted(step)) => (RunEnd::Interrupted, format!("interrupted at {step}")),
        Err(Error::RunBusy { pid, .. }) => (RunEnd::Busy, format!("busy: process {pid}")),
        Err(e) => (RunEnd::Failed(format!(": {e}")), format!("Error: {e}")),
    };
    let text = format!(
        "risc train {} --out {}
{line}
",
        run.args.join(" "),
        dir.display()
    );
    if let Err(e) = std::fs::write(log, text) {
        tracing::warn!(log = %log.display(), "cannot write the run's log: {e}");
    }
    end
}
