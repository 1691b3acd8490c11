//! # risc — reset-free RL with an intelligently switching controller
//!
//! A Rust implementation of RISC (Patil, Rajendran, Berseth, Chandar, ICLR 2024), faithful
//! to the original code where the paper is silent (chandar-lab/RISC at commit `7194290`;
//! the README's *Sources* names the code these docs cite, its *Deviations* where we differ).
//!
//! Data flow, one module per stage:
//!
//! ```text
//! env ──► replay ──► agent ──► switcher ──► run ──► metrics ──► ui
//!  (4rooms, tabletop,  (circular)  (DQN, SAC +   (RISC, RC,   (Controller,   (eval.csv,   (egui views,
//!   rapier2d tasks)                success       goals)       Task/Learner,  phases.csv,   Figure 3,
//!                                  critics)                   checkpoints)   fig3.jsonl)   playground)
//! ```
//!
//! Where to start reading: [`run::Controller`] is the reset-free loop, written once; it
//! drives a [`run::Task`] and two [`run::Learner`]s, implemented by [`run::GridTask`]
//! (4rooms, DQN) and [`run::SacTask`] (the continuous tasks, SAC). A method is a
//! [`config::MethodParts`] value assembled in [`config::MethodParts::of`]; the README's
//! *Architecture* section walks through adding a method and a task. The paper's other
//! baselines are such methods: MEDAL ([`agent::Discriminator`]), R3L ([`agent::Novelty`]) and
//! VaPRL ([`switcher::SubgoalCurriculum`], [`run::Hindsight`]). [`metrics::RunDir`] drives one
//! run in its directory, for `risc train` and for the Python package (`python/`, whose
//! `risc.train` is the same driver); [`config::rlhive`] reads the original's YAML configs.
//!
//! `nn` (layers on flat parameter vectors, GEMM through `rten-gemm` and `matrixmultiply`) and `compute`
//! (the same networks as programs for batched evaluation: a CPU reference and WGSL kernels
//! through wgpu) are leaves used by `agent` and `run`; `config` builds everything from typed,
//! validated TOML; `seed` derives every random stream from one master seed; `report` holds
//! the paper's statistics; `platform` is the one file that knows native from web; `profile`
//! times the zones of a train step for `risc bench train`'s cost breakdown.
//!
//! [`figures`] draws run directories and writes `risc report`'s tables (after `metrics` and
//! `report` on the flow); [`sweep`] runs a plan's runs on N workers (after `metrics`: each
//! worker drives a run directory).
//!
//! Cargo features: the core above builds with `--no-default-features`; `figures` adds
//! [`figures`] (plotters, resvg; native only; the Python package uses the core and it),
//! `gpu` the WGSL evaluator, `ui` the egui views and `platform` (and `gpu`), `cli` the
//! `risc` binary (and `figures`). The defaults are `cli`, `ui` and `gpu`.

pub mod agent;
pub mod compute;
pub mod config;
pub mod env;
pub mod error;
#[cfg(all(feature = "figures", not(target_arch = "wasm32")))]
pub mod figures;
pub mod metrics;
pub mod nn;
#[cfg(feature = "ui")]
pub mod platform;
pub mod profile;
pub mod replay;
pub mod report;
pub mod run;
pub mod seed;
pub mod sweep;
pub mod switcher;
#[cfg(feature = "ui")]
pub mod ui;

pub use error::{Error, Result};
