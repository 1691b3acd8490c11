//! The reset-free controller: one unbroken run of a forward and a backward agent.

mod checkpoint;
mod trainer;

pub use checkpoint::{Checkpoint, load_checkpoint, save_checkpoint};
pub use trainer::{Counters, Phase, StepReport, Trainer};
