//! Typed metric records and the run directory's files.
//!
//! | file | one row per | columns |
//! |---|---|---|
//! | `eval.csv` | evaluation | `step,success,return,success_all_states` |
//! | `phases.csv` | phase end | `step,direction,length,end,success_prob` |
//! | `fig3.jsonl` | Figure 3 dump | JSON [`Fig3Record`] |
//! | `summary.json` | run | JSON [`Summary`] |
//!
//! Rows are appended as they happen; the byte length of each file is part of every
//! checkpoint, so a resumed run truncates back to it and continues byte for byte.

mod records;
mod run_files;

pub use records::{
    BaselineDiagnostics, EvalRecord, Fig3Record, PhaseRecord, Summary, Timing, WalkerDiagnostics,
};
pub use run_files::{FileOffsets, RunFiles};
