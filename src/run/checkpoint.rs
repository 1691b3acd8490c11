//! Checkpoints: the complete training state plus the metric files' offsets, written
//! atomically (temp file, fsync, rename) and verified on load.
//!
//! Format: `RISCCKPT` · format version (u32 LE) · payload length (u64 LE) · CRC-32 of the
//! payload (u32 LE) · payload (bincode of [`Checkpoint`]).

use super::{RunTrainer, Trainer};
use crate::error::{Error, Result};
use crate::metrics::FileOffsets;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RISCCKPT";
const FORMAT: u32 = 1;

/// Everything needed to continue a run byte for byte (`T` is the 4rooms [`Trainer`] or
/// the [`super::ContinuousTrainer`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint<T = Trainer> {
    /// The trainer (networks, optimisers, replays, schedules, RNG streams, controller).
    pub trainer: T,
    /// Lengths of the metric files when the checkpoint was taken.
    pub offsets: FileOffsets,
    /// Crate version that wrote it.
    pub version: String,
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
    trainer: &'a T,
    offsets: FileOffsets,
    version: &'a str,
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
        return Err(bad(format!("format {format}, expected {FORMAT}")));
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
    let mut ckpt: Checkpoint<T> =
        bincode::deserialize(payload).map_err(|e| bad(format!("cannot decode: {e}")))?;
    ckpt.trainer.after_load();
    Ok(ckpt)
}
