//! Sweeps: a plan's runs ([`crate::config::SweepPlan`]) executed on N workers, resumably:
//! what `risc sweep` runs (each run a `risc train` process) and what Python's `risc.sweep`
//! runs (each run a thread of the calling process, as no `risc` binary comes with the wheel).
//!
//! Each run writes its own stable, readable directory under the sweep directory
//! (`<env>-<method>-<preset>[-<key>=<value>…]-s<seed>`). A finished run (its
//! `summary.json`) is skipped, an interrupted one (its `checkpoint.bin`) is resumed, and a
//! failing one is recorded in `sweep_status.json` without stopping the others
//! ([`SweepStatus`]); `logs/<run>.log` holds what each run printed. [`slurm`] submits the
//! runs as one Slurm job array instead and reads their state back.

mod executor;
mod launcher;
mod run_state;
pub mod slurm;
mod status;
mod sweep_dir;

pub use executor::{SweepEnd, SweepProgress, run_sweep};
pub use launcher::{Launcher, RunEnd};
pub use run_state::RunState;
pub use status::{SweepStatus, error_text, tail};
pub use sweep_dir::Sweep;

/// Exit status of `risc train` when another live process holds the run directory.
pub const EXIT_BUSY: i32 = 75;

/// Exit status of `risc train` (and `risc sweep`) when interrupted (Ctrl-C, SIGTERM).
pub const EXIT_INTERRUPTED: i32 = 130;
