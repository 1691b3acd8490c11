//! The `[slurm]` table of a sweep plan: how `risc sweep --slurm` submits its runs.

use crate::{Error, Result};
use serde::Deserialize;
use std::path::PathBuf;

/// The `[slurm]` table of a plan: how its runs are submitted (all optional).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--qos`.
    pub qos: Option<String>,
    /// `--time` of each run, in Slurm's formats (`"12:00:00"`, `"2-00:00:00"`).
    pub time_limit: Option<String>,
    /// `--mem` of each run (`"4G"`).
    pub memory: Option<String>,
    /// `--cpus-per-task` (default 1: a run trains on one thread).
    pub cpus_per_run: Option<u32>,
    /// At most this many runs at once (the array's `%N` throttle).
    pub max_parallel: Option<u32>,
    /// Seconds before the time limit at which a run is told to checkpoint, and its task
    /// requeued (default 120).
    pub signal_seconds: Option<u32>,
    /// Further `#SBATCH` options, one per line (`"--constraint=avx2"`).
    #[serde(default)]
    pub extra_sbatch: Vec<String>,
    /// The `risc` binary the tasks run, on a filesystem every node sees (default: the one
    /// that submits).
    pub binary: Option<PathBuf>,
}

/// A value that goes into an `#SBATCH` line (an option, a path): one word, printable.
///
/// # Errors
/// [`Error::Config`] naming `key`.
pub fn check_sbatch_word(key: &str, value: &str) -> Result<()> {
    if value.is_empty() || value.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err(Error::config(
            key,
            format!("{value:?}"),
            "one word without spaces",
        ));
    }
    Ok(())
}

impl SlurmOptions {
    /// The one-word `#SBATCH` options: `(sbatch flag, key in [slurm], value)`.
    pub fn word_options(&self) -> [(&'static str, &'static str, Option<&str>); 5] {
        [
            ("partition", "partition", self.partition.as_deref()),
            ("account", "account", self.account.as_deref()),
            ("qos", "qos", self.qos.as_deref()),
            ("time", "time_limit", self.time_limit.as_deref()),
            ("mem", "memory", self.memory.as_deref()),
        ]
    }

    /// Refuses values that `sbatch` would misread or that would break the script.
    ///
    /// # Errors
    /// [`Error::Config`] naming the field.
    pub fn validate(&self) -> Result<()> {
        for (_, field, value) in self.word_options() {
            if let Some(v) = value {
                check_sbatch_word(&format!("slurm.{field}"), v)?;
            }
        }
        for (field, value) in [
            ("cpus_per_run", self.cpus_per_run),
            ("max_parallel", self.max_parallel),
        ] {
            if value == Some(0) {
                return Err(Error::config(&format!("slurm.{field}"), 0, "at least 1"));
            }
        }
        if let Some(s) = self.signal_seconds
            && !(1..=65_535).contains(&s)
        {
            return Err(Error::config("slurm.signal_seconds", s, "1 to 65535"));
        }
        for (i, line) in self.extra_sbatch.iter().enumerate() {
            if !line.starts_with('-') || line.chars().any(char::is_control) {
                return Err(Error::config(
                    &format!("slurm.extra_sbatch[{i}]"),
                    format!("{line:?}"),
                    "one sbatch option (`--name=value`)",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_that_would_break_the_script_are_refused_by_name() {
        let bad = |text: &str| {
            let opts: SlurmOptions = toml::from_str(text).expect("parses");
            opts.validate().expect_err(text).to_string()
        };
        assert!(bad("partition = \"a b\"").contains("slurm.partition"));
        assert!(bad("memory = \"4G\\n#SBATCH --x\"").contains("slurm.memory"));
        assert!(bad("cpus_per_run = 0").contains("slurm.cpus_per_run"));
        assert!(bad("signal_seconds = 0").contains("slurm.signal_seconds"));
        assert!(bad("extra_sbatch = [\"gres=gpu:1\"]").contains("slurm.extra_sbatch[0]"));
        let unknown = toml::from_str::<SlurmOptions>("partiton = \"cpu\"").expect_err("typo");
        assert!(unknown.to_string().contains("partiton"), "{unknown}");
    }
}
