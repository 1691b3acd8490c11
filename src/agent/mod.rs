//! Agents: goal-conditioned learners and their schedules.

mod conv_qnet;
mod dqn;
mod schedule;

pub use conv_qnet::{ConvQNet, ConvQNetConfig, DenseCache, Evaluation, GridInput, Head, LocalCache, NetCache};
pub use dqn::{argmax as dqn_argmax, max as dqn_max, ActMode, DqnConfig, EpsilonSchedule, GridDqn, GridTransition, UpdateStats};
pub use schedule::{LinearSchedule, PeriodicSchedule, SwitchSchedule};
