//! Goal-conditioned soft actor-critic with the RISC success critic, for the continuous
//! (EARL) tasks; faithful to the original `risc/agents/sac.py`.
//!
//! * [`mlp`]: the trunk `Linear → LayerNorm → Tanh` and ReLU MLPs;
//! * [`gaussian`]: the tanh-squashed Gaussian actor and its exact log-probability;
//! * [`critic`]: twin critic heads on one shared trunk (Q-critic and success critic);
//! * [`agent`]: [`SacAgent`], its configuration and its update.
//!
//! Every network is a descriptor over one flat `f32` parameter vector (see [`crate::nn`]);
//! every matrix product is a batched GEMM through [`crate::nn::Linear`].

pub mod agent;
pub mod critic;
pub mod gaussian;
pub mod mlp;
pub mod program;
pub mod tape;

pub use agent::{SacAgent, SacConfig, SacDims, SacTransition, SacUpdateStats};
pub use critic::{CriticCache, HeadOutput, TrunkPlacement, TwinCritic};
pub use gaussian::{ActorCache, GaussianActor, LOG_STD_MAX, LOG_STD_MIN};
pub use mlp::{Mlp, MlpCache, Trunk, TrunkCache};
pub use tape::{SacLayout, SacTape};
