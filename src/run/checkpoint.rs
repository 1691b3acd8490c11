//! Checkpoints: the complete training state plus the metric files' offsets, written
//! atomically (temp file, fsync, rename) and verified on load.
//!
//! Format: `RISCCKPT` · format version (u32 LE) · payload length (u64 LE) · CRC-32 of the
//! payload (u32 LE) · payload (bincode of [`Checkpoint`], whose first fields are the build
//! that wrote it and the kind of run, so that a checkpoint this build cannot decode still
//! says where it came from).
//!
//! The payload is the training state as laid out in memory by the build that wrote it: a
//! build that adds a config field or a network changes the layout, and its checkpoints load
//! only into a build with the same layout. Resume long runs with the binary that started
//! them (copy it aside); the error names that build.

use super::any_run::Run;
use super::controller::Controller;
use super::task::Task;
use crate::error::{Error, Result};
use crate::metrics::FileOffsets;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RISCCKPT";
/// 3: the build and the kind of run lead the payload (2 had the crate version, 1 had it
/// last).
const FORMAT: u32 = 3;

/// The build of this binary: the crate version and the commit it was built from
/// (`-dirty` when the work tree had uncommitted changes to tracked files), embedded by
/// `build.rs`.
pub const BUILD: &str = concat!(
    "risc ",
    env!("CARGO_PKG_VERSION"),
    " (",
    env!("RISC_COMMIT"),
    ")"
);

/// What a checkpoint can hold: a [`Run`] or one family's [`Controller`].
pub trait Checkpointed: Serialize + DeserializeOwned {
    /// The kind of run, as the checkpoint records it.
    fn kind(&self) -> &'static str;
    /// Re-creates scratch state after deserialisation.
    fn after_load(&mut self);
}

impl Checkpointed for Run {
    fn kind(&self) -> &'static str {
        Run::kind(self)
    }
    fn after_load(&mut self) {
        Run::after_load(self);
    }
}

impl<T: Task> Checkpointed for Controller<T> {
    fn kind(&self) -> &'static str {
        T::KIND
    }
    fn after_load(&mut self) {
        Controller::after_load(self);
    }
}

/// Everything needed to continue a run byte for byte.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint<T = Run> {
    /// The build that wrote it ([`BUILD`]).
    pub build: String,
    /// The kind of run (`four-rooms`, `continuous`).
    pub kind: String,
    /// Lengths of the metric files when the checkpoint was taken.
    pub offsets: FileOffsets,
    /// The run (networks, optimisers, replays, schedules, RNG streams, controller).
    pub trainer: T,
}

/// The leading fields of every format-3 payload, readable whatever follows.
#[derive(Deserialize)]
struct Header {
    build: String,
    kind: String,
}

/// An `io::Write` that only feeds a CRC-32.
struct CrcWriter(crc32fast::Hasher);

impl std::io::Write for CrcWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.update(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Borrowed form of [`Checkpoint`] for writing without a copy of the run.
#[derive(Serialize)]
struct CheckpointRef<'a, T> {
    build: &'a str,
    kind: &'a str,
    offsets: FileOffsets,
    trainer: &'a T,
}

/// Writes a checkpoint of `trainer` and `offsets` to `path` atomically.
///
/// # Errors
/// I/O errors with the path.
pub fn save_checkpoint<T: Checkpointed>(
    path: &Path,
    trainer: &T,
    offsets: FileOffsets,
) -> Result<()> {
    write_payload(
        path,
        &CheckpointRef {
            build: BUILD,
            kind: trainer.kind(),
            offsets,
            trainer,
        },
    )
}

fn write_payload<P: Serialize>(path: &Path, ckpt: &P) -> Result<()> {
    // Stream the payload twice (once through the CRC, once to disk) instead of building it
    // in memory: a checkpoint holds every network, optimiser and replay.
    let ser_err = |e: bincode::Error| Error::Checkpoint {
        path: path.to_path_buf(),
        reason: format!("could not serialise: {e}"),
    };
    let len = bincode::serialized_size(ckpt).map_err(ser_err)?;
    let mut crc = CrcWriter(crc32fast::Hasher::new());
    bincode::serialize_into(&mut crc, ckpt).map_err(ser_err)?;
    let tmp = path.with_extension("tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = Vec::with_capacity(24);
    header.extend_from_slice(MAGIC);
    header.extend_from_slice(&FORMAT.to_le_bytes());
    header.extend_from_slice(&len.to_le_bytes());
    header.extend_from_slice(&crc.0.finalize().to_le_bytes());
    w.write_all(&header).map_err(|e| Error::io(&tmp, e))?;
    bincode::serialize_into(&mut w, ckpt).map_err(ser_err)?;
    // The file is closed at the end of this block, before the rename.
    {
        let file = w
            .into_inner()
            .map_err(|e| Error::io(&tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    Ok(())
}

/// Reads and verifies a checkpoint of any run.
///
/// # Errors
/// [`Error::Checkpoint`] if it is missing, truncated, of another format or corrupt.
pub fn load_checkpoint(path: &Path) -> Result<Checkpoint> {
    load_checkpoint_as::<Run>(path)
}

/// Reads and verifies a checkpoint holding a `T`.
///
/// # Errors
/// [`Error::Checkpoint`] if it is missing, truncated, of another format or corrupt, or was
/// written by a build that lays the state out differently (the error names that build and
/// the kind of run).
pub fn load_checkpoint_as<T: Checkpointed>(path: &Path) -> Result<Checkpoint<T>> {
    let bad = |reason: String| Error::Checkpoint {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    if bytes.len() < 24 || &bytes[..8] != MAGIC {
        return Err(bad("not a risc checkpoint (bad header)".into()));
    }
    let format = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if format != FORMAT {
        return Err(bad(format!(
            "format {format}, this build ({BUILD}) reads format {FORMAT}: it was written by an \
             earlier build of risc; resume it with the binary that wrote it"
        )));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[12..20]);
    let len = u64::from_le_bytes(len8);
    let crc = u32::from_le_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    let payload = &bytes[24..];
    if payload.len() as u64 != len {
        return Err(bad(format!(
            "truncated: {} payload bytes, header says {len}",
            payload.len()
        )));
    }
    if crc32fast::hash(payload) != crc {
        return Err(bad("corrupt: checksum mismatch".into()));
    }
    let mut ckpt: Checkpoint<T> = bincode::deserialize(payload).map_err(|e| {
        let writer = bincode::deserialize::<Header>(payload).map_or_else(
            |_| "an unknown build".into(),
            |h| format!("{} (a {} run)", h.build, h.kind),
        );
        bad(format!(
            "cannot decode ({e}). It was written by {writer}, and this build ({BUILD}) lays \
             the training state out differently: resume it with the binary that wrote it"
        ))
    })?;
    ckpt.trainer.after_load();
    Ok(ckpt)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("risc-ckpt-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("checkpoint.bin")
    }

    /// A checkpoint of another build whose state this build cannot decode is refused
    /// naming that build, its kind of run and what to do; an earlier format says so.
    #[test]
    fn checkpoints_of_another_build_name_it() {
        #[derive(Serialize)]
        struct Foreign<'a> {
            build: &'a str,
            kind: &'a str,
            offsets: FileOffsets,
            trainer: (u8, &'a str),
        }
        let path = scratch("layout");
        let other = "risc 0.1.0 (0123456789ab)";
        let foreign = Foreign {
            build: other,
            kind: "continuous",
            offsets: FileOffsets::default(),
            trainer: (7, "a layout of another build"),
        };
        write_payload(&path, &foreign).unwrap();
        let err = load_checkpoint(&path).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(
            err.contains("written by risc 0.1.0 (0123456789ab) (a continuous run)"),
            "{err}"
        );
        assert!(err.contains(BUILD), "names this build too: {err}");
        assert!(err.contains("binary that wrote it"), "{err}");
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = load_checkpoint(&path).unwrap_err().to_string();
        assert!(
            err.contains("format 2,") && err.contains("reads format 3"),
            "{err}"
        );
        let _ = std::fs::remove_file(&path);
    }

    /// Built from a git checkout, the build names its commit.
    #[test]
    fn the_build_names_its_commit() {
        let commit = env!("RISC_COMMIT");
        assert!(BUILD.contains(commit));
        if std::path::Path::new(".git").exists() {
            let hash = commit.trim_end_matches("-dirty");
            assert!(
                hash.len() == 12 && hash.chars().all(|c| c.is_ascii_hexdigit()),
                "{commit}"
            );
        }
    }
}
