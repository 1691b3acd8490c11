//! Agents: goal-conditioned learners and their schedules.

mod conv_qnet;
mod dqn;
pub mod sac;
mod schedule;

pub use conv_qnet::{
    ConvQNet, ConvQNetConfig, DenseCache, Evaluation, GridInput, Head, LocalCache, NetCache,
    QOutput,
};
pub use dqn::{
    ActMode, DqnConfig, EpsilonSchedule, GridDqn, GridTransition, UpdateStats,
    argmax as dqn_argmax, max as dqn_max,
};
pub use schedule::{LinearSchedule, PeriodicSchedule, SwitchSchedule};
