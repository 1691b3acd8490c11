//! The `risc` command line (native only).

pub mod bench;
pub mod sys;
pub mod train;
