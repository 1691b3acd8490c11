//! [`RunState`]: where one run of a sweep stands, from its directory.

use std::path::Path;

/// Where a run stands: finished, stopped at a checkpoint, or not started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Its `summary.json` exists.
    Done,
    /// Its `checkpoint.bin` exists (resumed, not restarted).
    Partial,
    /// Neither.
    New,
}

impl RunState {
    /// The state of the run directory `dir`.
    pub fn of(dir: &Path) -> Self {
        if dir.join("summary.json").exists() {
            RunState::Done
        } else if dir.join("checkpoint.bin").exists() {
            RunState::Partial
        } else {
            RunState::New
        }
    }

    /// `done`, `partial` or `new`, as `risc sweep --dry-run` lists them.
    pub fn as_str(self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Partial => "partial",
            RunState::New => "new",
        }
    }
}
