//! [`EventFile`]: one TensorBoard event file, appended record by record, and
//! [`read_events`], its reader.
//!
//! The format is TensorFlow's TFRecord of serialized `Event` protos: each record is its
//! length (u64 LE), the masked CRC-32C of those 8 bytes (u32 LE), the bytes, and their
//! masked CRC-32C (u32 LE). The mask is TensorFlow's `((crc >> 15) | (crc << 17)) +
//! 0xa282ead8`. The first record holds `file_version = "brain.Event:2"`.

use super::proto::{Event, Summary, What};
use crate::error::{Error, Result};
use prost::Message;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What every event file's name starts with (TensorBoard finds files by `tfevents`).
pub const EVENT_FILE_PREFIX: &str = "events.out.tfevents.";

/// The version string of the first record.
pub const FILE_VERSION: &str = "brain.Event:2";

/// TensorFlow's masked CRC-32C of `bytes`.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    crc32c::crc32c(bytes)
        .rotate_right(15)
        .wrapping_add(0xa282_ead8)
}

/// One record: length, its masked CRC, the bytes, their masked CRC.
pub fn encode_record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// The records of `bytes` in order, each checked against its CRCs; the error names the
/// byte offset of the first record that is cut short or damaged.
pub fn decode_records(bytes: &[u8]) -> std::result::Result<Vec<&[u8]>, String> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < bytes.len() {
        let rest = &bytes[at..];
        let header = rest
            .get(..12)
            .ok_or_else(|| format!("the record at byte {at} is cut short in its header"))?;
        let (len_bytes, len_crc) = header.split_at(8);
        if masked_crc(len_bytes).to_le_bytes() != len_crc {
            return Err(format!("the record at byte {at} fails its length's CRC"));
        }
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap_or([0; 8]));
        let end = usize::try_from(len)
            .ok()
            .and_then(|n| n.checked_add(16))
            .filter(|&n| n <= rest.len())
            .ok_or_else(|| format!("the record at byte {at} ({len} bytes) is cut short"))?;
        let (data, crc) = rest[12..end].split_at(end - 16);
        if masked_crc(data).to_le_bytes() != crc {
            return Err(format!("the record at byte {at} fails its data's CRC"));
        }
        out.push(data);
        at += end;
    }
    Ok(out)
}

/// Every event of the file at `path`, in order.
///
/// # Errors
/// I/O errors, and [`Error::RunDir`] naming the file and the offset of a record that is
/// damaged or not an `Event`.
pub fn read_events(path: &Path) -> Result<Vec<Event>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |reason: String| Error::RunDir {
        path: path.to_path_buf(),
        reason,
    };
    decode_records(&bytes)
        .map_err(bad)?
        .into_iter()
        .enumerate()
        .map(|(i, data)| {
            Event::decode(data).map_err(|e| bad(format!("record {i} is not an Event: {e}")))
        })
        .collect()
}

/// The event files in `dir`, sorted by name (none when `dir` is missing).
///
/// # Errors
/// I/O errors listing `dir`.
pub fn event_files(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let named = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(EVENT_FILE_PREFIX));
        if named && path.is_file() {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

fn wall_time() -> f64 {
    web_time::SystemTime::now()
        .duration_since(web_time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn host_name() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let clean: String = name
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_'))
        .collect();
    if clean.is_empty() {
        "localhost".into()
    } else {
        clean
    }
}

/// An event file being appended to.
#[derive(Debug)]
pub struct EventFile {
    path: PathBuf,
    file: File,
    len: u64,
}

impl EventFile {
    /// A new event file in `dir` (created if missing; event files already there, left by
    /// a run that restarts from step 0, are removed), holding its version record.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        for old in event_files(dir)? {
            std::fs::remove_file(&old).map_err(|e| Error::io(&old, e))?;
        }
        let secs = wall_time() as u64;
        let path = dir.join(format!("{EVENT_FILE_PREFIX}{secs}.{}", host_name()));
        let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        let mut out = Self { path, file, len: 0 };
        out.write(&Event {
            wall_time: wall_time(),
            step: 0,
            what: Some(What::FileVersion(FILE_VERSION.into())),
        })?;
        Ok(out)
    }

    /// The one event file in `dir`, cut back to `len` bytes (its length at a checkpoint:
    /// what a killed run wrote after it is dropped, so no step appears twice).
    ///
    /// # Errors
    /// [`Error::RunDir`] when `dir` holds no event file or several, or the file is shorter
    /// than `len`; I/O errors with the path.
    pub fn resume(dir: &Path, len: u64) -> Result<Self> {
        let files = event_files(dir)?;
        let [path] = files.as_slice() else {
            return Err(Error::RunDir {
                path: dir.to_path_buf(),
                reason: format!(
                    "holds {} TensorBoard event files ({EVENT_FILE_PREFIX}*), where the run \
                     wrote one: restore it, or resume with the others moved aside",
                    files.len()
                ),
            });
        };
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        super::super::run_files::cut_back(&file, path, len)?;
        Ok(Self {
            path: path.clone(),
            file,
            len,
        })
    }

    /// Appends one event.
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn write(&mut self, event: &Event) -> Result<()> {
        let record = encode_record(&event.encode_to_vec());
        self.file
            .write_all(&record)
            .map_err(|e| Error::io(&self.path, e))?;
        self.len += record.len() as u64;
        Ok(())
    }

    /// Appends a summary of `values` at `step` (nothing when there are none).
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn summary(&mut self, step: u64, value: Vec<super::proto::Value>) -> Result<()> {
        if value.is_empty() {
            return Ok(());
        }
        self.write(&Event {
            wall_time: wall_time(),
            step: i64::try_from(step).unwrap_or(i64::MAX),
            what: Some(What::Summary(Summary { value })),
        })
    }

    /// Bytes written so far (what a checkpoint stores).
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether nothing was written (never, after [`EventFile::create`]).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes the file to disk (before a checkpoint refers to its length).
    ///
    /// # Errors
    /// I/O errors with the path.
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync_data().map_err(|e| Error::io(&self.path, e))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::metrics::tensorboard::proto::{Datum, Value};

    /// TensorFlow's own `masked_crc32c` of known inputs (from its `crc32c_test.cc` values:
    /// CRC-32C of 32 zero bytes is 0x8a9136aa, of "123456789" 0xe3069283).
    #[test]
    #[allow(clippy::manual_rotate)] // TensorFlow's formula, as `crc32c.h` writes it
    fn crc32c_and_its_mask_match_tensorflow() {
        assert_eq!(crc32c::crc32c(&[0u8; 32]), 0x8a91_36aa);
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        let c: u32 = 0xe306_9283;
        let masked = ((c >> 15) | (c << 17)).wrapping_add(0xa282_ead8);
        assert_eq!(masked_crc(b"123456789"), masked);
    }

    #[test]
    fn records_decode_to_what_was_written_and_damage_is_named() {
        let a = encode_record(b"hello");
        assert_eq!(a.len(), 5 + 16);
        assert_eq!(&a[..8], &5u64.to_le_bytes());
        let mut two = a.clone();
        two.extend(encode_record(b""));
        assert_eq!(decode_records(&two).unwrap(), vec![&b"hello"[..], &b""[..]]);
        let mut bad = a.clone();
        bad[13] ^= 1;
        assert!(decode_records(&bad).unwrap_err().contains("data's CRC"));
        let mut bad_len = a.clone();
        bad_len[0] ^= 1;
        assert!(
            decode_records(&bad_len)
                .unwrap_err()
                .contains("length's CRC")
        );
        assert!(
            decode_records(&two[..two.len() - 1])
                .unwrap_err()
                .contains("byte 21")
        );
    }

    #[test]
    fn a_file_resumed_at_a_length_drops_what_followed_it() {
        let dir = std::env::temp_dir().join(format!("risc-tb-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let scalar = |v: f32| Value {
            tag: "x".into(),
            value: Some(Datum::SimpleValue(v)),
        };
        let mut f = EventFile::create(&dir).unwrap();
        f.summary(1, vec![scalar(1.0)]).unwrap();
        let kept = f.len();
        f.summary(2, vec![scalar(2.0)]).unwrap();
        drop(f);
        let mut f = EventFile::resume(&dir, kept).unwrap();
        f.summary(2, vec![scalar(3.0)]).unwrap();
        let events = read_events(f.path()).unwrap();
        let steps: Vec<i64> = events.iter().map(|e| e.step).collect();
        assert_eq!(steps, [0, 1, 2]);
        assert_eq!(events[0].what, Some(What::FileVersion(FILE_VERSION.into())));
        let Some(What::Summary(s)) = &events[2].what else {
            panic!("a summary")
        };
        assert_eq!(s.value, vec![scalar(3.0)]);
        assert!(EventFile::resume(&dir, f.len() + 1).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
