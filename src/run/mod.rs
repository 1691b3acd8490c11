//! The reset-free controller: one unbroken run of a forward and a backward agent.

mod checkpoint;
mod continuous;
mod driver;
mod trainer;

pub use checkpoint::{Checkpoint, load_checkpoint, load_checkpoint_as, save_checkpoint};
pub use continuous::{ContinuousPhase, ContinuousTrainer};
pub use driver::RunTrainer;
pub use trainer::{Counters, Phase, StepReport, Trainer};
