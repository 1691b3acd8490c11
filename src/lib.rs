//! # risc — reset-free RL with an intelligently switching controller
//!
//! A Rust implementation of RISC (Patil, Rajendran, Berseth, Chandar, ICLR 2024), faithful
//! to the original code where the paper is silent (see `shared/docs/risc-spec.md` and the
//! README's list of deviations).
//!
//! Data flow, one module per stage:
//!
//! ```text
//! env ──► replay ──► agent ──► switcher ──► run ──► metrics
//!  (4rooms)  (circular)  (DQN + success   (RISC, RC,   (Trainer,     (eval.csv, phases.csv,
//!                         critic; nn)      goals)       checkpoints)  fig3.jsonl, summary)
//! ```
//!
//! `nn` (layers on flat parameter vectors, GEMM through `matrixmultiply`) is a leaf used by
//! `agent`; `config` builds everything from typed, validated TOML; `seed` derives every
//! random stream from one master seed; `report` holds the paper's statistics.

pub mod agent;
pub mod compute;
pub mod config;
pub mod env;
pub mod error;
pub mod metrics;
pub mod nn;
pub mod platform;
pub mod replay;
pub mod report;
pub mod run;
pub mod seed;
pub mod switcher;
pub mod ui;

pub use error::{Error, Result};
