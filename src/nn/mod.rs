//! Neural networks on the CPU: layers over one flat `f32` parameter vector per network.
//!
//! A layer is a *descriptor* (shapes and an offset into the network's parameter vector);
//! its forward pass reads `params`, its backward pass accumulates into a gradient vector
//! of the same layout. One flat vector per network makes Adam, target copies, Polyak
//! averaging, checkpoints and (later) GPU uploads one contiguous operation each.
//! Matrix products go through [`gemm`], which takes `rten-gemm` or `matrixmultiply` per
//! shape (the same bits either way); batch-1 linear layers use a GEMV.

pub mod activation;
mod adam;
mod conv2d;
pub mod gemm;
pub mod grad_check;
pub mod init;
mod layer_norm;
mod linear;
pub mod loss;
pub mod squashed;

pub use adam::{Adam, adam_update};
pub use conv2d::Conv2d;
pub use layer_norm::LayerNorm;
pub use linear::Linear;
