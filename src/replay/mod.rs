//! Replay buffers.

mod circular;

pub use circular::CircularReplay;
