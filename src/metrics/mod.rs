//! Typed metric records, the run directory's files, and [`RunDir`], the driver of one run in
//! its directory.
//!
//! | file | one row per | columns |
//! |---|---|---|
//! | `eval.csv` | evaluation | `step,success,return,success_all_states` (the last empty unless `eval_every_state`) |
//! | `phases.csv` | phase end | `step,direction,length,end,success_prob` |
//! | `fig3.jsonl` | Figure 3 dump | JSON [`Fig3Record`] |
//! | `summary.json` | run | JSON [`Summary`] |
//! | `devices.toml` | device a run's gradient steps moved to | TOML [`TrainingDevices`] (only for runs that trained on a GPU) |
//! | `tb/events.out.tfevents.*` | all of the above, and a periodic summary | TensorBoard ([`tensorboard`]) |
//!
//! Rows are appended as they happen; the byte length of each file is part of every
//! checkpoint, so a resumed run truncates back to it and continues byte for byte.
//! [`RecordedRun`] reads them back from bytes (the playground's viewer).

mod colour_map;
pub mod process;
mod recorded_run;
mod records;
mod run_dir;
mod run_files;
pub mod tensorboard;
mod training_devices;

pub use colour_map::viridis_rgb;
pub use recorded_run::{RecordedRun, RunFile, parse_evals, parse_fig3, parse_phases};
pub use records::{
    BaselineDiagnostics, EvalRecord, Fig3Record, PhaseRecord, Summary, Timing, WalkerDiagnostics,
};
pub use run_dir::{CHECKPOINT, Driving, Outcome, RunDir};
pub use run_files::{FileOffsets, RunFiles, SNAPSHOT_INDEX_HEADER, snapshot_file};
pub use training_devices::{CPU, DEVICES_FILE, DeviceSegment, TrainingDevices};
