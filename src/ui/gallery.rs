//! [`Gallery`]: the runs served beside the page for the viewer — `runs/index.json`, which
//! `web/gallery.py` writes into the dist from the committed runs under `assets/results/`
//! (only the files the viewer reads), or natively the same list scanned from that directory.

use crate::config::ExperimentConfig;
use crate::metrics::RecordedRun;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One served run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GalleryEntry {
    /// Its directory under the gallery root (`tabletop/viewer/tabletop-risc-s0`).
    pub path: String,
    /// Task.
    pub env: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Its configured length.
    pub train_steps: u64,
    /// Its files the viewer reads, relative to `path` (`eval.csv`, `snapshots/index.csv`).
    pub files: Vec<String>,
}

impl GalleryEntry {
    /// How many policy snapshots it has.
    pub fn snapshots(&self) -> usize {
        self.files.iter().filter(|f| f.ends_with(".bin")).count()
    }
}

/// The served runs, in path order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gallery {
    /// Every run.
    pub runs: Vec<GalleryEntry>,
}

impl Gallery {
    /// Parses `runs/index.json`.
    ///
    /// # Errors
    /// The parser's message, naming the file.
    pub fn from_json(bytes: &[u8]) -> Result<Self, String> {
        serde_json::from_slice(bytes).map_err(|e| format!("runs/index.json: {e}"))
    }

    /// The runs under `root` (every directory with a `config.toml` this build reads);
    /// empty where there is no file system (the browser).
    pub fn scan(root: &Path) -> Self {
        let mut runs = Vec::new();
        let mut stack = vec![root.to_path_buf()];
        while let Some(dir) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for p in entries.filter_map(|e| e.ok().map(|e| e.path())) {
                if p.is_dir() {
                    stack.push(p);
                }
            }
            let Ok(config) = ExperimentConfig::from_run_dir(&dir) else {
                continue;
            };
            let Ok(rel) = dir.strip_prefix(root) else {
                continue;
            };
            runs.push(GalleryEntry {
                path: rel.to_string_lossy().replace('\\', "/"),
                env: config.env.as_str().to_string(),
                method: config.method.as_str().to_string(),
                seed: config.seed,
                train_steps: config.train_steps,
                // The files the viewer reads (`web/gallery.py` copies the same).
                files: RecordedRun::file_names(&dir).unwrap_or_default(),
            });
        }
        runs.sort_by(|a, b| a.path.cmp(&b.path));
        Self { runs }
    }
}
