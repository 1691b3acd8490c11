//! Checkpoints: the complete training state plus the metric files' offsets, written
//! atomically (temp file, fsync, rename) and verified on load.
//!
//! Format: `RISCCKPT` · format version (u32 LE) · payload length (u64 LE) · CRC-32 of the
//! payload (u32 LE) · payload (bincode of [`Checkpoint`], whose first field is the version
//! of the crate that wrote it, so that a checkpoint this build cannot decode still says
//! where it came from).
//!
//! The payload is the trainer's state as laid out in memory by the build that wrote it: a
//! build that adds a config field or a network changes the layout, and its checkpoints load
//! only into a build with the same layout. Resume long runs with the binary that started
//! them (copy it aside).

use super::{RunTrainer, Trainer};
use crate::error::{Error, Result};
use crate::metrics::FileOffsets;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RISCCKPT";
/// 2: the version leads the payload (1 had it last).
const FORMAT: u32 = 2;

/// Everything needed to continue a run byte for byte (`T` is the 4rooms [`Trainer`] or
/// the [`super::ContinuousTrainer`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint<T = Trainer> {
    /// Crate version that wrote it.
    pub version: String,
    /// Lengths of the metric files when the checkpoint was taken.
    pub offsets: FileOffsets,
    /// The trainer (networks, optimisers, replays, schedules, RNG streams, controller).
    pub trainer: T,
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

/// Borrowed form of [`Checkpoint`] for writing without a copy of the trainer.
#[derive(Serialize)]
struct CheckpointRef<'a, T> {
    version: &'a str,
    offsets: FileOffsets,
    trainer: &'a T,
}

/// Writes a checkpoint of `trainer` and `offsets` to `path` atomically.
///
/// # Errors
/// I/O errors with the path.
pub fn save_checkpoint<T: Serialize>(path: &Path, trainer: &T, offsets: FileOffsets) -> Result<()> {
    let ckpt = CheckpointRef {
        trainer,
        offsets,
        version: env!("CARGO_PKG_VERSION"),
    };
    // Stream the payload twice (once through the CRC, once to disk) instead of building it
    // in memory: a checkpoint holds every network, optimiser and replay.
    let ser_err = |e: bincode::Error| Error::Checkpoint {
        path: path.to_path_buf(),
        reason: format!("could not serialise: {e}"),
    };
    let len = bincode::serialized_size(&ckpt).map_err(ser_err)?;
    let mut crc = CrcWriter(crc32fast::Hasher::new());
    bincode::serialize_into(&mut crc, &ckpt).map_err(ser_err)?;
    let tmp = path.with_extension("tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = Vec::with_capacity(24);
    header.extend_from_slice(MAGIC);
    header.extend_from_slice(&FORMAT.to_le_bytes());
    header.extend_from_slice(&len.to_le_bytes());
    header.extend_from_slice(&crc.0.finalize().to_le_bytes());
    w.write_all(&header).map_err(|e| Error::io(&tmp, e))?;
    bincode::serialize_into(&mut w, &ckpt).map_err(ser_err)?;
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

/// Reads and verifies a 4rooms checkpoint.
///
/// # Errors
/// [`Error::Checkpoint`] if it is missing, truncated, of another format or corrupt.
pub fn load_checkpoint(path: &Path) -> Result<Checkpoint> {
    load_checkpoint_as::<Trainer>(path)
}

/// Reads and verifies a checkpoint of trainer type `T`.
///
/// # Errors
/// [`Error::Checkpoint`] if it is missing, truncated, of another format or corrupt (or
/// holds another trainer type).
pub fn load_checkpoint_as<T: RunTrainer>(path: &Path) -> Result<Checkpoint<T>> {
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
            "format {format}, this build reads format {FORMAT}: it was written by another build \
             of risc; resume it with the binary that wrote it"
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
        let writer = bincode::deserialize::<String>(payload)
            .map_or_else(|_| "an unknown version".into(), |v| format!("risc {v}"));
        bad(format!(
            "cannot decode ({e}). It was written by {writer}, and this build \
             (risc {}) lays the training state out differently (a config field or a network \
             was added or changed): resume it with the binary that wrote it",
            env!("CARGO_PKG_VERSION")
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

    /// A checkpoint whose training state this build lays out differently (here: not a
    /// trainer at all) is refused with the writer's version and what to do, and a
    /// format-1 file (an earlier build's) says so.
    #[test]
    fn checkpoints_of_another_layout_name_their_writer() {
        let path = scratch("layout");
        save_checkpoint(&path, &(7u8, "not a trainer"), FileOffsets::default()).unwrap();
        let err = load_checkpoint(&path).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(
            err.contains(concat!("written by risc ", env!("CARGO_PKG_VERSION"))),
            "{err}"
        );
        assert!(err.contains("binary that wrote it"), "{err}");
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = load_checkpoint(&path).unwrap_err().to_string();
        assert!(err.contains("format 1, this build reads format 2"), "{err}");
        let _ = std::fs::remove_file(&path);
    }
}
