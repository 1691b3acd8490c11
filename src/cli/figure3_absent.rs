//! `risc figure3` in a build without the `ui` feature: Figure 3 is drawn by the egui views,
//! so the command says which feature it needs instead of running.

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// No re-exec without the renderer: always `None`.
///
/// # Errors
/// None.
pub fn in_quiet_child() -> Result<Option<i32>> {
    Ok(None)
}

/// Always an error that names the `ui` feature.
///
/// # Errors
/// Always.
pub fn run(_runs: &[PathBuf], _steps: &[u64], _out: &Path) -> Result<Vec<PathBuf>> {
    bail!(
        "risc figure3 renders through egui: this risc was built without the `ui` feature \
         (cargo build --features ui, or the default features)"
    )
}
