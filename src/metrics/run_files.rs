//! Append-only metric files of a run directory, with checkpointable offsets.

use super::records::{EvalRecord, Fig3Record, PhaseRecord};
use super::tensorboard::{TensorBoardCursor, TensorBoardLog};
use crate::error::{Error, Result};
use crate::run::{Run, Snapshot};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Byte lengths of the metric files at a checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileOffsets {
    /// `eval.csv`.
    pub eval: u64,
    /// `phases.csv`.
    pub phases: u64,
    /// `fig3.jsonl`.
    pub fig3: u64,
    /// `snapshots/index.csv`.
    pub snapshots: u64,
    /// `tb/`'s event file.
    pub tensorboard: TensorBoardCursor,
}

/// The header of `snapshots/index.csv`.
pub const SNAPSHOT_INDEX_HEADER: &str = "step,file,bytes\n";

/// The directory of a run's policy snapshots, and the file of the one at `step`.
pub fn snapshot_file(step: u64) -> String {
    format!("step-{step:09}.bin")
}

/// The open metric files of one run.
#[derive(Debug)]
pub struct RunFiles {
    dir: PathBuf,
    eval: File,
    phases: File,
    /// `fig3.jsonl`, for runs whose task has Figure 3 maps (4rooms).
    fig3: Option<File>,
    /// `snapshots/index.csv`, for runs that take policy snapshots.
    snapshots: Option<File>,
    /// `tb/`, unless the run's config turns TensorBoard off.
    tensorboard: Option<TensorBoardLog>,
    offsets: FileOffsets,
}

fn open_append(path: &Path, truncate_to: Option<u64>) -> Result<File> {
    let f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    if let Some(len) = truncate_to {
        cut_back(&f, path, len)?;
    }
    Ok(f)
}

/// Cuts the file `f` at `path` back to `len` bytes, its length at a checkpoint (what a
/// killed process wrote after it goes).
///
/// # Errors
/// [`Error::RunDir`] when the file is shorter than `len` (it was damaged); I/O errors.
pub(super) fn cut_back(f: &File, path: &Path, len: u64) -> Result<()> {
    let actual = f.metadata().map_err(|e| Error::io(path, e))?.len();
    if actual < len {
        return Err(Error::RunDir {
            path: path.to_path_buf(),
            reason: format!("is {actual} bytes, shorter than the checkpoint's {len}"),
        });
    }
    f.set_len(len).map_err(|e| Error::io(path, e))
}

fn takes_snapshots(run: &Run) -> bool {
    run.config().snapshot_frequency > 0
}

/// `snapshots/index.csv` (creating `snapshots/`), truncated to `len`.
fn open_snapshot_index(dir: &Path, len: u64) -> Result<File> {
    let sub = dir.join("snapshots");
    std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
    open_append(&sub.join("index.csv"), Some(len))
}

impl RunFiles {
    /// Creates the files of a new run of `run` (with headers): `fig3.jsonl` for a task
    /// with Figure 3 maps, `snapshots/` for a run that takes snapshots, `tb/` unless its
    /// config turns TensorBoard off.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn create(dir: &Path, run: &Run) -> Result<Self> {
        let fig3 = dir.join("fig3.jsonl");
        let tensorboard = run
            .config()
            .tensorboard
            .then(|| TensorBoardLog::create(&dir.join("tb"), run.fig3_cells()))
            .transpose()?;
        let mut files = Self {
            dir: dir.to_path_buf(),
            eval: open_append(&dir.join("eval.csv"), Some(0))?,
            phases: open_append(&dir.join("phases.csv"), Some(0))?,
            fig3: run
                .has_fig3()
                .then(|| open_append(&fig3, Some(0)))
                .transpose()?,
            snapshots: takes_snapshots(run)
                .then(|| open_snapshot_index(dir, 0))
                .transpose()?,
            tensorboard,
            offsets: FileOffsets::default(),
        };
        files.write_eval_raw(EvalRecord::HEADER)?;
        files.write_phase_raw(PhaseRecord::HEADER)?;
        if files.snapshots.is_some() {
            files.write_snapshot_row(SNAPSHOT_INDEX_HEADER)?;
        }
        Ok(files)
    }

    /// Re-opens the files of `run` being resumed, truncated to the checkpoint's offsets.
    ///
    /// # Errors
    /// If a file is shorter than its offset (it was damaged) or on I/O errors.
    pub fn resume(dir: &Path, offsets: FileOffsets, run: &Run) -> Result<Self> {
        let fig3 = dir.join("fig3.jsonl");
        let tb = dir.join("tb");
        let tensorboard = run
            .config()
            .tensorboard
            .then(|| TensorBoardLog::resume(&tb, offsets.tensorboard, run.fig3_cells()))
            .transpose()?;
        Ok(Self {
            dir: dir.to_path_buf(),
            eval: open_append(&dir.join("eval.csv"), Some(offsets.eval))?,
            phases: open_append(&dir.join("phases.csv"), Some(offsets.phases))?,
            fig3: run
                .has_fig3()
                .then(|| open_append(&fig3, Some(offsets.fig3)))
                .transpose()?,
            snapshots: takes_snapshots(run)
                .then(|| open_snapshot_index(dir, offsets.snapshots))
                .transpose()?,
            tensorboard,
            offsets,
        })
    }

    /// Current offsets (to store in a checkpoint).
    pub fn offsets(&self) -> FileOffsets {
        FileOffsets {
            tensorboard: self
                .tensorboard
                .as_ref()
                .map(TensorBoardLog::cursor)
                .unwrap_or_default(),
            ..self.offsets
        }
    }

    /// Wall seconds this process spent writing `tb/` (0 without it).
    pub fn tensorboard_seconds(&self) -> f64 {
        self.tensorboard
            .as_ref()
            .map_or(0.0, TensorBoardLog::seconds)
    }

    /// The periodic TensorBoard summary of `run` at `step` ([`TensorBoardLog::periodic`]);
    /// nothing without `tb/`.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn periodic(&mut self, step: u64, run: &Run) -> Result<()> {
        match self.tensorboard.as_mut() {
            Some(tb) => tb.periodic(step, run),
            None => Ok(()),
        }
    }

    fn write_eval_raw(&mut self, s: &str) -> Result<()> {
        self.eval
            .write_all(s.as_bytes())
            .map_err(|e| Error::io(self.dir.join("eval.csv"), e))?;
        self.offsets.eval += s.len() as u64;
        Ok(())
    }

    fn write_phase_raw(&mut self, s: &str) -> Result<()> {
        self.phases
            .write_all(s.as_bytes())
            .map_err(|e| Error::io(self.dir.join("phases.csv"), e))?;
        self.offsets.phases += s.len() as u64;
        Ok(())
    }

    /// Appends an evaluation row.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn eval(&mut self, r: &EvalRecord) -> Result<()> {
        if let Some(tb) = self.tensorboard.as_mut() {
            tb.eval(r)?;
        }
        self.write_eval_raw(&r.csv())
    }

    /// Appends a phase row.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn phase(&mut self, r: &PhaseRecord) -> Result<()> {
        if let Some(tb) = self.tensorboard.as_mut() {
            tb.phase(r)?;
        }
        self.write_phase_raw(&r.csv())
    }

    /// Appends a Figure 3 record.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn fig3(&mut self, r: &Fig3Record) -> Result<()> {
        let Some(fig3) = self.fig3.as_mut() else {
            return Err(Error::RunDir {
                path: self.dir.join("fig3.jsonl"),
                reason: "this run's task has no Figure 3 maps".into(),
            });
        };
        if let Some(tb) = self.tensorboard.as_mut() {
            tb.fig3(r)?;
        }
        let mut line = serde_json::to_string(r).unwrap_or_default();
        line.push('\n');
        fig3.write_all(line.as_bytes())
            .map_err(|e| Error::io(self.dir.join("fig3.jsonl"), e))?;
        self.offsets.fig3 += line.len() as u64;
        Ok(())
    }

    fn write_snapshot_row(&mut self, s: &str) -> Result<()> {
        let path = self.dir.join("snapshots").join("index.csv");
        let Some(index) = self.snapshots.as_mut() else {
            return Err(Error::RunDir {
                path,
                reason: "this run takes no snapshots (snapshot_frequency = 0)".into(),
            });
        };
        index
            .write_all(s.as_bytes())
            .map_err(|e| Error::io(&path, e))?;
        self.offsets.snapshots += s.len() as u64;
        Ok(())
    }

    /// Writes a policy snapshot (`snapshots/step-<step>.bin`, atomically) and its row of
    /// `snapshots/index.csv`.
    ///
    /// # Errors
    /// I/O errors with the path, or a run that takes no snapshots.
    pub fn snapshot(&mut self, snapshot: &Snapshot) -> Result<()> {
        let name = snapshot_file(snapshot.step);
        let path = self.dir.join("snapshots").join(&name);
        let bytes = snapshot.to_bytes();
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, &bytes).map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
        self.write_snapshot_row(&format!("{},{name},{}\n", snapshot.step, bytes.len()))
    }

    /// Flushes everything to the OS and disk (before a checkpoint refers to the offsets).
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn sync(&mut self) -> Result<()> {
        for (f, name) in [
            (Some(&mut self.eval), "eval.csv"),
            (Some(&mut self.phases), "phases.csv"),
            (self.fig3.as_mut(), "fig3.jsonl"),
            (self.snapshots.as_mut(), "snapshots/index.csv"),
        ] {
            let Some(f) = f else { continue };
            f.flush().map_err(|e| Error::io(self.dir.join(name), e))?;
            f.sync_data()
                .map_err(|e| Error::io(self.dir.join(name), e))?;
        }
        match self.tensorboard.as_mut() {
            Some(tb) => tb.sync(),
            None => Ok(()),
        }
    }
}
