//! The `risc` command line (native only).

pub mod bench;
pub mod bench_gpu;
pub mod figure3;
pub mod figure_files;
pub mod figures;
pub mod report;
pub mod report_figures;
pub mod rollout;
pub mod sweep;
pub mod sys;
pub mod train;
