//! `GpuTape` in a build without the `gpu` feature: a type with no values whose constructor
//! names the feature (as `gpu_absent.rs` does for the evaluator).

use super::tape::Tape;
use super::{ComputeError, GpuOptions, TapeRunner};

/// The WGSL tape runner, absent from this build (`cargo build --features gpu` has it).
#[derive(Debug)]
pub enum GpuTape {}

impl GpuTape {
    /// Always [`ComputeError::Unavailable`]: this build has no GPU path.
    ///
    /// # Errors
    /// Always.
    #[allow(clippy::unused_async)]
    pub async fn new(tape: Tape, seeds: usize, options: GpuOptions) -> Result<Self, ComputeError> {
        let _ = (tape, seeds, options);
        Err(ComputeError::Unavailable(
            "risc was built without the `gpu` feature (cargo build --features gpu)".into(),
        ))
    }

    /// Never called: there is no value to call it on.
    ///
    /// # Errors
    /// None.
    pub fn run_steps(&mut self, _steps: usize) -> Result<(), ComputeError> {
        match *self {}
    }
}

/// A readback of the absent GPU path: no values.
#[derive(Debug)]
pub enum PendingRead {}

impl GpuTape {
    /// Never called: there is no value to call it on.
    pub fn start_read(&self, _seed: usize, _offset: usize, _len: usize) -> PendingRead {
        match *self {}
    }

    /// Never called: there is no value to call it on.
    pub fn try_finish(&self, _read: &PendingRead) -> Option<Result<Vec<f32>, ComputeError>> {
        match *self {}
    }
}

impl TapeRunner for GpuTape {
    fn name(&self) -> String {
        match *self {}
    }
    fn tape(&self) -> &Tape {
        match *self {}
    }
    fn seeds(&self) -> usize {
        match *self {}
    }
    fn write_state(&mut self, _seed: usize, _offset: usize, _data: &[f32]) {
        match *self {}
    }
    fn write_replay(&mut self, _seed: usize, _row: usize, _data: &[f32]) {
        match *self {}
    }
    fn step(&mut self) -> Result<(), ComputeError> {
        match *self {}
    }
    fn read_state(
        &mut self,
        _seed: usize,
        _offset: usize,
        _len: usize,
    ) -> Result<Vec<f32>, ComputeError> {
        match *self {}
    }
}
