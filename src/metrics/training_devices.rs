//! [`TrainingDevices`]: `devices.toml` in a run directory, where the run's gradient steps
//! ran. A GPU update differs from the CPU's by rounding, so a run that moved between them
//! is neither device's run; the file says which steps each one took, and `risc train
//! --resume` reads it to continue on the device the run was on.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file's name inside a run directory.
pub const DEVICES_FILE: &str = "devices.toml";

/// What an agent on the CPU trains on, in [`DeviceSegment::agents`].
pub const CPU: &str = "cpu";

/// The steps from `step` on, until the next segment, and what each agent (forward, then
/// backward when separate) trained on: a GPU tape's name (`gpu: …`) or [`CPU`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceSegment {
    /// The first step of the segment.
    pub step: u64,
    /// Each agent's device.
    pub agents: Vec<String>,
}

impl DeviceSegment {
    /// Whether an agent trained on a GPU.
    pub fn on_gpu(&self) -> bool {
        self.agents.iter().any(|a| a.starts_with("gpu"))
    }
}

/// The segments of a run, oldest first. A run whose gradient steps all ran on the CPU has
/// no file, and reads as no segments.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingDevices {
    /// The segments (`[[segment]]` tables).
    #[serde(default, rename = "segment")]
    pub segments: Vec<DeviceSegment>,
}

impl TrainingDevices {
    /// The record in run directory `dir` (empty when it has none).
    ///
    /// # Errors
    /// [`Error::Io`] reading the file, [`Error::RunDir`] for a file that is not a record.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(DEVICES_FILE);
        if !path.exists() {
            return Ok(Self::default());
        }
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        toml::from_str(&text).map_err(|e| Error::RunDir {
            path: dir.to_path_buf(),
            reason: format!("{DEVICES_FILE}: {e}"),
        })
    }

    /// The newest segment.
    pub fn last(&self) -> Option<&DeviceSegment> {
        self.segments.last()
    }

    /// Notes that the steps from `step` on train on `agents`: segments from `step` on (of
    /// steps a resumed checkpoint undid) are dropped, and a segment is added unless the
    /// last one already says `agents`. Returns whether the record changed; nothing is
    /// added while every step so far ran on the CPU.
    pub fn note(&mut self, step: u64, agents: Vec<String>) -> bool {
        let before = self.segments.len();
        self.segments.retain(|s| s.step < step);
        let seg = DeviceSegment { step, agents };
        let same = match self.last() {
            Some(last) => last.agents == seg.agents,
            None => !seg.on_gpu(),
        };
        if !same {
            self.segments.push(seg);
        }
        !same || self.segments.len() != before
    }

    /// Writes the record to run directory `dir` (atomically).
    ///
    /// # Errors
    /// [`Error::Io`] writing the file.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let body = toml::to_string(self).map_err(|e| Error::RunDir {
            path: dir.to_path_buf(),
            reason: format!("{DEVICES_FILE}: {e}"),
        })?;
        let text = format!(
            "# Where this run's gradient steps ran, from each segment's step on (written by\n\
             # `risc train`; `--resume` continues on the GPU when the last segment is there).\n\n\
             {body}"
        );
        super::run_dir::write_atomic(&dir.join(DEVICES_FILE), &text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gpu() -> Vec<String> {
        vec!["gpu: lavapipe".into()]
    }

    #[test]
    fn a_cpu_run_records_nothing_and_a_move_records_a_segment() {
        let mut r = TrainingDevices::default();
        assert!(!r.note(0, vec![CPU.into()]), "all on the CPU so far");
        assert!(r.note(0, gpu()));
        assert!(!r.note(300, gpu()), "a resume on the same GPU");
        assert!(r.note(500, vec![CPU.into()]));
        assert_eq!(r.segments.len(), 2);
        assert!(r.segments[0].on_gpu() && !r.segments[1].on_gpu());
        // Resumed on the GPU from the checkpoint of step 400: the CPU's segment is undone.
        assert!(r.note(400, gpu()));
        assert_eq!(
            r.segments,
            vec![DeviceSegment {
                step: 0,
                agents: gpu()
            }]
        );
    }

    #[test]
    fn the_record_reads_back_and_a_bad_file_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("risc-devices-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        assert_eq!(
            TrainingDevices::read(&dir).expect("no file"),
            TrainingDevices::default()
        );
        let mut r = TrainingDevices::default();
        r.note(
            0,
            vec!["gpu: lavapipe (LLVM 15, 256 bits)".into(), CPU.into()],
        );
        r.write(&dir).expect("written");
        assert_eq!(TrainingDevices::read(&dir).expect("no file"), r);
        std::fs::write(dir.join(DEVICES_FILE), "[[segment]]\nstep = 0\n").expect("written");
        let e = TrainingDevices::read(&dir)
            .expect_err("no agents")
            .to_string();
        assert!(e.contains(DEVICES_FILE) && e.contains("agents"), "{e}");
        std::fs::remove_dir_all(&dir).expect("removed");
    }
}
