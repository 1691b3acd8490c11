//! The crate-wide error type. Library code returns [`Result`]; binaries wrap it in `anyhow`.

use std::path::PathBuf;

/// Everything that can go wrong in the library, grouped by subsystem.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    // === Configuration ===
    /// A configuration value is out of its allowed range.
    #[error("invalid config value `{key}` = {value}: expected {expected}")]
    Config {
        /// Dotted key path, e.g. `switcher.conservative_factor`.
        key: String,
        /// The offending value, as written.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// A key was set that the chosen task or method would not read.
    #[error("`{key}` is set, but this run would not read it: {reason}")]
    UnreadKey {
        /// Dotted key path.
        key: String,
        /// Why the run does not read it.
        reason: String,
    },
    /// A configuration file or override could not be parsed.
    #[error("could not parse config {source_name}: {message}")]
    ConfigParse {
        /// Where the text came from (a file path, a preset name, `--set`).
        source_name: String,
        /// The parser's message (names the key and the expected type).
        message: String,
    },

    // === Data files ===
    /// A data file (demonstrations, recorded actions) has a malformed line.
    #[error("{source_name}:{line}: field `{field}`: {message}")]
    Data {
        /// The file (or embedded asset) name.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The field that could not be read.
        field: String,
        /// What is wrong with it.
        message: String,
    },

    // === Checkpoints and run directories ===
    /// A checkpoint file is missing, truncated or corrupt.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A policy snapshot cannot be read (truncated, corrupt, another format, or for
    /// other networks than the run's).
    #[error("snapshot {source_name}: {reason}")]
    Snapshot {
        /// The file (or the name the page was given).
        source_name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A run's file, given by name (a file picked or dropped into the page, or fetched
    /// beside it), is not what its name says.
    #[error("{file}: {reason}")]
    RunFile {
        /// The file's name as given (`eval.csv`, `snapshots/step-000050000.bin`, …).
        file: String,
        /// What was expected instead.
        reason: String,
    },
    /// A run directory does not hold what is expected.
    #[error("run directory {path}: {reason}")]
    RunDir {
        /// The directory.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Training diverged: a gradient step gave a NaN or infinite loss, so the agent's
    /// parameters are no longer finite. The run stops there; its metric files hold every
    /// step up to it.
    #[error("run directory {path}: {message}; {kept}")]
    Diverged {
        /// The directory.
        path: PathBuf,
        /// The 1-based train step whose gradient step diverged.
        step: u64,
        /// Which step, which agent and which loss (or α).
        message: String,
        /// What is kept: the checkpoint's step, or that none was written yet.
        kept: String,
    },
    /// Another live process drives this run directory.
    #[error("run directory {path} is in use by process {pid}")]
    RunBusy {
        /// The directory.
        path: PathBuf,
        /// The process holding `run.lock`.
        pid: u32,
    },
    /// The compute path (a GPU device, a program or a training tape) failed.
    #[error(transparent)]
    Compute(#[from] crate::compute::ComputeError),
    /// Loading the paper's data or computing a statistic failed.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    /// A figure or a report could not be made: what was being done, and why.
    #[error("{what}: {reason}")]
    Figure {
        /// What was being done (`reading runs/x/eval.csv`, `drawing failed`).
        what: String,
        /// The underlying error.
        reason: String,
    },
    /// An outside command (`sbatch`, `squeue`) could not run or failed.
    #[error("{what}: {reason}")]
    Command {
        /// The command and what it was for.
        what: String,
        /// Its error, or the last line it printed.
        reason: String,
    },
    /// An I/O error, with the path it happened on.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// `Result` with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for a [`Error::Figure`] error.
    pub fn figure(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Figure {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// Shorthand for a [`Error::Config`] error.
    pub fn config(key: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        Error::Config {
            key: key.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }

    /// Wraps an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
