//! [`SweepStatus`]: `sweep_status.json`, what happened to each run of a sweep.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// What happened to each run.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepStatus {
    /// Run name → `done (N s)`, `failed (exit N): …`, `interrupted`, `busy: …`.
    pub runs: BTreeMap<String, String>,
}

impl SweepStatus {
    /// `sweep_status.json` of the sweep directory `out` (empty when there is none or it
    /// does not parse: it is rebuilt from the run directories).
    pub fn read(out: &Path) -> Self {
        std::fs::read_to_string(out.join("sweep_status.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    }

    /// Writes `sweep_status.json` of `out` atomically.
    ///
    /// # Errors
    /// I/O errors, naming the file.
    pub fn write(&self, out: &Path) -> Result<()> {
        let path = out.join("sweep_status.json");
        let tmp = path.with_extension("tmp");
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))
    }

    /// Runs whose status is `interrupted`.
    pub fn interrupted(&self) -> usize {
        self.runs.values().filter(|v| *v == "interrupted").count()
    }
}

/// The error message of a failed run's log (from `Error:` to the backtrace), else its tail.
pub fn tail(path: &Path, lines: usize) -> String {
    error_text(&std::fs::read_to_string(path).unwrap_or_default(), lines)
}

/// The error message in `text` (from `Error:` to the backtrace, at most `lines` + 2
/// lines), else its last `lines` lines; joined by ` | `.
pub fn error_text(text: &str, lines: usize) -> String {
    let v: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if let Some(i) = v.iter().position(|l| l.starts_with("Error:")) {
        return v[i..]
            .iter()
            .take_while(|l| !l.contains("backtrace"))
            .take(lines + 2)
            .copied()
            .collect::<Vec<_>>()
            .join(" | ");
    }
    v[v.len().saturating_sub(lines)..].join(" | ")
}
