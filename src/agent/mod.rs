//! Agents: goal-conditioned learners and their schedules, and the reward models of the
//! baselines' backward controllers ([`Discriminator`] for MEDAL, [`Novelty`] for R3L).

mod conv_qnet;
mod discriminator;
mod dqn;
mod intrinsic;
mod non_finite;
mod novelty;
pub mod sac;
mod schedule;

pub use discriminator::{Discriminator, MedalConfig};
pub use intrinsic::{Intrinsic, IntrinsicDiagnostics};
pub use non_finite::NonFinite;
pub use novelty::{Novelty, R3lConfig};

pub use conv_qnet::{
    ConvQNet, ConvQNetConfig, DenseCache, Evaluation, GridInput, Head, LocalCache, NetCache,
    QOutput,
};
pub use dqn::{
    ActMode, DqnConfig, EpsilonSchedule, GridDqn, GridTransition, UpdateStats,
    argmax as dqn_argmax, max as dqn_max,
};
pub use schedule::{LinearSchedule, PeriodicSchedule, SwitchSchedule};
