//! [`Snapshot`]: the networks a viewer needs to run a run's deployed policy and draw its
//! maps at one train step, stored compactly beside the run's metric files.
//!
//! A run directory's `snapshots/` holds `step-<step>.bin` every `snapshot_frequency` train
//! steps (at step 0, every multiple, and at the end) and `index.csv` (`step,file,bytes`).
//! A snapshot holds, for each controller (`forward/…`, `backward/…` when the agents are
//! separate), the parameters [`super::Learner::snapshot_tensors`] names: the actor and the
//! success critic (trunk and success heads) of a SAC agent, the Q-net and the success net
//! of a DQN agent. It holds no optimiser, replay or target network: it cannot resume a run
//! (the checkpoint does that), only show one.
//!
//! Format: `RISCSNAP` · format version (u32 LE) · payload length (u64 LE) · CRC-32 of the
//! payload (u32 LE) · payload (bincode of [`Snapshot`]). Parameters are stored as IEEE
//! half precision (`f16` bits; relative rounding error ≤ 2⁻¹¹), which halves the bytes;
//! `tests/policy_snapshots.rs` bounds what that changes in the deployed actions. The bytes
//! depend only on the run (no build string, no time), so a rerun writes the same files.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

const MAGIC: &[u8; 8] = b"RISCSNAP";
/// The snapshot layout this build writes and reads.
pub const SNAPSHOT_FORMAT: u32 = 1;
const HEADER: usize = 24;

/// One named parameter vector in half precision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tensor {
    /// `forward/actor`, `backward/success`, …
    pub name: String,
    /// `f16` bit patterns.
    pub bits: Vec<u16>,
}

impl Tensor {
    /// `values` rounded to half precision (round to nearest even).
    pub fn from_f32(name: impl Into<String>, values: &[f32]) -> Self {
        Self {
            name: name.into(),
            bits: values
                .iter()
                .map(|&v| half::f16::from_f32(v).to_bits())
                .collect(),
        }
    }

    /// The values as `f32` (exact: every `f16` is an `f32`).
    pub fn to_f32(&self) -> Vec<f32> {
        self.bits
            .iter()
            .map(|&b| half::f16::from_bits(b).to_f32())
            .collect()
    }
}

/// The networks of a run at one train step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// The task (`EnvName`'s name).
    pub env: String,
    /// The method (`Method`'s name).
    pub method: String,
    /// The run's seed.
    pub seed: u64,
    /// Train steps done when it was taken.
    pub step: u64,
    /// The parameters, forward controller first.
    pub tensors: Vec<Tensor>,
}

impl Snapshot {
    /// The tensor called `name`.
    pub fn tensor(&self, name: &str) -> Option<&Tensor> {
        self.tensors.iter().find(|t| t.name == name)
    }

    /// Bytes of parameters (2 per value).
    pub fn parameter_bytes(&self) -> usize {
        self.tensors.iter().map(|t| 2 * t.bits.len()).sum()
    }

    /// The file's bytes (header and payload).
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = bincode::serialize(self).unwrap_or_default();
        let mut out = Vec::with_capacity(HEADER + payload.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&SNAPSHOT_FORMAT.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Reads the bytes of a snapshot file called `source_name` (for the error messages).
    ///
    /// # Errors
    /// [`Error::Snapshot`] if the bytes are not a snapshot, are truncated or corrupt, or
    /// are of another format than [`SNAPSHOT_FORMAT`].
    pub fn from_bytes(bytes: &[u8], source_name: &str) -> Result<Self> {
        let bad = |reason: String| Error::Snapshot {
            source_name: source_name.to_string(),
            reason,
        };
        if bytes.len() < HEADER || &bytes[..8] != MAGIC {
            return Err(bad(
                "not a risc policy snapshot (expected a file starting with RISCSNAP)".into(),
            ));
        }
        let word =
            |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let format = word(8);
        if format != SNAPSHOT_FORMAT {
            return Err(bad(format!(
                "snapshot format {format}; this build of risc reads format {SNAPSHOT_FORMAT}: \
                 open it with the build that wrote the run"
            )));
        }
        let len = u64::from(word(12)) | (u64::from(word(16)) << 32);
        let payload = &bytes[HEADER..];
        if payload.len() as u64 != len {
            return Err(bad(format!(
                "truncated: {} payload bytes, the header says {len}",
                payload.len()
            )));
        }
        if crc32fast::hash(payload) != word(20) {
            return Err(bad("corrupt: checksum mismatch".into()));
        }
        bincode::deserialize(payload).map_err(|e| bad(format!("cannot decode: {e}")))
    }
}

/// Takes the tensors of `tensors` called `name`, checking its length.
///
/// # Errors
/// [`Error::Snapshot`] naming the tensor if it is missing or of another length than
/// `expected` (a snapshot of other networks than this run's).
pub fn tensor_values(tensors: &[Tensor], name: &str, expected: usize) -> Result<Vec<f32>> {
    let bad = |reason: String| Error::Snapshot {
        source_name: name.to_string(),
        reason,
    };
    let t = tensors
        .iter()
        .find(|t| t.name == name)
        .ok_or_else(|| bad("missing: the run's networks need it".into()))?;
    if t.bits.len() != expected {
        return Err(bad(format!(
            "{} values, this run's network has {expected}: the snapshot is of another \
             configuration",
            t.bits.len()
        )));
    }
    Ok(t.to_f32())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot {
        Snapshot {
            env: "door".into(),
            method: "risc".into(),
            seed: 3,
            step: 50_000,
            tensors: vec![Tensor::from_f32(
                "forward/actor",
                &[0.1, -2.5, 1e-5, 65504.0],
            )],
        }
    }

    #[test]
    fn round_trips_and_rounds_to_half_precision() {
        let s = sample();
        let back = Snapshot::from_bytes(&s.to_bytes(), "x.bin").expect("reads back");
        assert_eq!(back, s);
        let v = back.tensors[0].to_f32();
        for (a, b) in v.iter().zip([0.1f32, -2.5, 1e-5, 65504.0]) {
            assert!(
                (a - b).abs() <= b.abs() * 2f32.powi(-11) + 6e-8,
                "{a} vs {b}"
            );
        }
        assert_eq!(s.parameter_bytes(), 8);
    }

    #[test]
    fn damaged_bytes_name_the_file_and_the_problem() {
        let bytes = sample().to_bytes();
        let msg = |b: &[u8]| {
            Snapshot::from_bytes(b, "step-50.bin")
                .expect_err("damaged bytes are refused")
                .to_string()
        };
        assert!(msg(&bytes[..bytes.len() - 3]).contains("step-50.bin: truncated"));
        assert!(msg(b"hello").contains("not a risc policy snapshot"));
        let mut other = bytes.clone();
        other[8] = 9;
        assert!(msg(&other).contains("snapshot format 9"));
        let mut flipped = bytes;
        let last = flipped.len() - 1;
        flipped[last] ^= 1;
        assert!(msg(&flipped).contains("checksum"));
    }

    #[test]
    fn a_tensor_of_another_shape_is_refused_by_name() {
        let s = sample();
        let err = tensor_values(&s.tensors, "forward/actor", 5).expect_err("wrong size");
        assert!(err.to_string().contains("forward/actor"), "{err}");
        assert!(tensor_values(&s.tensors, "forward/success", 4).is_err());
        assert_eq!(
            tensor_values(&s.tensors, "forward/actor", 4)
                .expect("fits")
                .len(),
            4
        );
    }
}
