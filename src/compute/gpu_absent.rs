//! `GpuEvaluator` in a build without the `gpu` feature: a type with no values. Its
//! constructor fails with a [`ComputeError::Unavailable`] that names the feature, so
//! `--device gpu` and `risc bench gpu` say what to rebuild with, and `--device auto` falls
//! back to the CPU as it does on a machine without an adapter.

use super::{ComputeError, GpuOptions, Job, QEvaluator};

/// The WGSL evaluator, absent from this build (`cargo build --features gpu` has it).
#[derive(Debug)]
pub enum GpuEvaluator {}

impl GpuEvaluator {
    /// Always [`ComputeError::Unavailable`]: this build has no GPU path.
    ///
    /// # Errors
    /// Always.
    #[allow(clippy::unused_async)]
    pub async fn new(options: GpuOptions) -> Result<Self, ComputeError> {
        let _ = options;
        Err(ComputeError::Unavailable(
            "risc was built without the `gpu` feature (cargo build --features gpu)".into(),
        ))
    }

    /// Never called: there is no value to call it on.
    ///
    /// # Errors
    /// None.
    pub fn submit(&mut self, _jobs: &[Job<'_>]) -> Result<(), ComputeError> {
        match *self {}
    }

    /// Never called: there is no value to call it on.
    pub fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>> {
        match *self {}
    }

    /// Never called: there is no value to call it on.
    ///
    /// # Errors
    /// None.
    pub fn evaluate_blocking(&mut self, _jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError> {
        match *self {}
    }
}

impl QEvaluator for GpuEvaluator {
    fn name(&self) -> String {
        match *self {}
    }

    fn evaluate(&mut self, _jobs: &[Job<'_>]) -> Result<Vec<Vec<f32>>, ComputeError> {
        match *self {}
    }

    fn submit(&mut self, _jobs: &[Job<'_>]) -> Result<(), ComputeError> {
        match *self {}
    }

    fn try_collect(&mut self) -> Option<Result<Vec<Vec<f32>>, ComputeError>> {
        match *self {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compute::{DevicePref, gpu_for};

    #[test]
    fn a_build_without_gpu_names_the_feature_and_auto_falls_back_to_the_cpu() {
        let Err(e) = pollster_free_block_on(gpu_for(DevicePref::Gpu)) else {
            panic!("--device gpu must fail in a build without the gpu feature");
        };
        assert!(e.to_string().contains("`gpu` feature"), "{e}");
        assert!(matches!(
            pollster_free_block_on(gpu_for(DevicePref::Auto)),
            Ok(None)
        ));
        assert!(matches!(
            pollster_free_block_on(gpu_for(DevicePref::Cpu)),
            Ok(None)
        ));
    }

    /// Polls a future that never waits (this file's are all immediate) to completion.
    fn pollster_free_block_on<F: std::future::Future>(f: F) -> F::Output {
        let mut f = std::pin::pin!(f);
        let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
        match f.as_mut().poll(&mut cx) {
            std::task::Poll::Ready(v) => v,
            std::task::Poll::Pending => panic!("an immediate future waited"),
        }
    }
}
