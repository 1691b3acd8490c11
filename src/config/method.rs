//! [`MethodParts`]: a method as the controller runs it, made of parts.
//!
//! Every method's parts are a column of its row in the method table
//! ([`super::METHODS`], or a row added at run time with [`Method::register`]). The
//! controller reads only the parts, never the method's name.

use super::{Bootstrap, EnvName, Method};
use crate::env::Direction;
use serde::{Deserialize, Serialize};

/// Which controllers act.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Directions {
    /// Forward only: a phase that ends starts a new forward phase (naive, episodic).
    ForwardOnly,
    /// Forward and backward phases alternate.
    ForwardBackward,
}

/// The goal each direction's phase gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalChoice {
    /// Forward phases draw uniformly from the task's goal states, backward phases from its
    /// initial states (the original's `FBGoalGenerator`).
    TaskGoals,
    /// VaPRL: forward phases chase a task goal drawn before the backward phase, backward
    /// phases go to the curriculum's subgoal for it
    /// ([`crate::switcher::SubgoalCurriculum`]).
    Curriculum,
}

/// What the backward controller is rewarded for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackwardReward {
    /// The task's `reward(s', g)` towards its backward goal; success is terminal.
    Task,
    /// MEDAL's discriminator reward ([`crate::agent::Discriminator`]); no goal, so nothing
    /// is terminal and backward phases end at the phase limit.
    Discriminator,
    /// R3L's novelty reward ([`crate::agent::Novelty`]); no goal either.
    Novelty,
}

/// Extra goals for the stored transitions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relabel {
    /// Only the phase goal.
    None,
    /// VaPRL's hindsight relabelling: at a phase's end every transition is stored again
    /// with `vaprl.relabel_goals` goals, each a state reached later in that phase.
    Hindsight,
}

/// Whether the two directions have their own agents.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sharing {
    /// As `separate_agents` says.
    FromConfig,
    /// One goal-conditioned agent for both (VaPRL).
    Shared,
    /// Two agents with their own replays (MEDAL, R3L: their backward rewards differ).
    Separate,
}

/// When a phase may end before success or the phase limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwitchRule {
    /// Never early: phases end on success or at `phase_step_limit` (FBRL).
    Never,
    /// RISC's hazard on the acting agent's success critic (the paper's switching
    /// function; `SuccessProbabilityGoalSwitcher` in the original's
    /// `risc/agents/goal_generators.py`).
    Risc,
    /// The reverse curriculum: leave a backward phase once the forward agent's success
    /// probability from here drops below `success_threshold` (the paper's Figure 3
    /// baseline; `ReverseCurriculumGoalSwitcher` in `goal_generators.py`).
    ReverseCurriculum,
}

/// When the env is put back at its initial state besides the interventions every
/// `train_horizon` steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resets {
    /// Never: reset-free.
    ResetFree,
    /// After every phase (the episodic oracle).
    EveryPhase,
}

/// What a task lacks for a method's parts ([`MethodParts::unmet_on`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    /// The reverse curriculum's switch rule reads the 4rooms agents' success critic over
    /// grid cells.
    GridTask,
    /// A learned backward reward (MEDAL's discriminator, R3L's novelty) trains beside SAC
    /// agents; the 4rooms trainer has none.
    SacTask,
    /// MEDAL's discriminator and VaPRL's curriculum learn from the forward demos' states.
    Demonstrations,
}

/// What a method is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MethodParts {
    /// Which controllers act.
    pub directions: Directions,
    /// The goal of each phase.
    pub goals: GoalChoice,
    /// Early switches.
    pub switch: SwitchRule,
    /// How the Q target treats truncations when the method fixes it; `None` leaves it to
    /// the config (`agent.bootstrap` on 4rooms, `sac.trunc_as_terminal` on the SAC tasks).
    pub bootstrap: Option<Bootstrap>,
    /// Env resets.
    pub resets: Resets,
    /// The backward controller's reward.
    pub backward_reward: BackwardReward,
    /// Hindsight goals.
    pub relabel: Relabel,
    /// One agent or two.
    pub sharing: Sharing,
}

/// Parts that replace a base method's (`None` keeps the base's): a method made of existing
/// parts described as data, as Python's `risc.register_method` gives it. In JSON, snake
/// case: `{"sharing": "shared", "switch": "risc", "bootstrap": "terminal"}`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PartOverrides {
    /// Which controllers act.
    pub directions: Option<Directions>,
    /// The goal of each phase.
    pub goals: Option<GoalChoice>,
    /// Early switches.
    pub switch: Option<SwitchRule>,
    /// How the Q target treats truncations (fixed by the method).
    pub bootstrap: Option<Bootstrap>,
    /// Env resets.
    pub resets: Option<Resets>,
    /// The backward controller's reward.
    pub backward_reward: Option<BackwardReward>,
    /// Hindsight goals.
    pub relabel: Option<Relabel>,
    /// One agent or two.
    pub sharing: Option<Sharing>,
}

impl PartOverrides {
    /// `base` with these parts in place of its own.
    pub fn over(self, base: MethodParts) -> MethodParts {
        MethodParts {
            directions: self.directions.unwrap_or(base.directions),
            goals: self.goals.unwrap_or(base.goals),
            switch: self.switch.unwrap_or(base.switch),
            bootstrap: self.bootstrap.or(base.bootstrap),
            resets: self.resets.unwrap_or(base.resets),
            backward_reward: self.backward_reward.unwrap_or(base.backward_reward),
            relabel: self.relabel.unwrap_or(base.relabel),
            sharing: self.sharing.unwrap_or(base.sharing),
        }
    }
}

/// What a method is made of, as its row of the method table holds it.
#[derive(Clone, Copy, Debug)]
pub enum Parts {
    /// Computed from whether the task is a SAC task (`true`) or 4rooms.
    Of(fn(bool) -> MethodParts),
    /// Another method's parts with some replaced.
    Based {
        /// The method whose parts it starts from.
        base: Method,
        /// What it replaces.
        with: PartOverrides,
    },
}

impl Parts {
    /// The parts on a SAC task (`continuous`) or on 4rooms.
    pub fn on(self, continuous: bool) -> MethodParts {
        match self {
            Parts::Of(f) => f(continuous),
            Parts::Based { base, with } => with.over(MethodParts::of(base, continuous)),
        }
    }
}

impl MethodParts {
    /// The parts of `method` (its row's [`super::MethodRow::parts`]); `continuous` says
    /// whether the task is a SAC task, where EARL's FBRL (`buggy_gc_fb_sac`) treats
    /// truncations as terminal.
    pub fn of(method: Method, continuous: bool) -> Self {
        method.row().parts.on(continuous)
    }

    /// A reset-free method with the task's goals, the task's backward reward, no relabelling
    /// and `separate_agents` as configured: what most rows of the method table start from.
    pub fn reset_free(
        directions: Directions,
        switch: SwitchRule,
        bootstrap: Option<Bootstrap>,
    ) -> Self {
        Self {
            directions,
            goals: GoalChoice::TaskGoals,
            switch,
            bootstrap,
            resets: Resets::ResetFree,
            backward_reward: BackwardReward::Task,
            relabel: Relabel::None,
            sharing: Sharing::FromConfig,
        }
    }

    /// What `env` lacks for these parts, if anything: the capability check behind
    /// [`Method::refusal_on`].
    pub fn unmet_on(&self, env: EnvName) -> Option<Need> {
        let continuous = env.task_kind().is_some();
        if self.switch == SwitchRule::ReverseCurriculum && continuous {
            return Some(Need::GridTask);
        }
        if self.backward_reward != BackwardReward::Task && !continuous {
            return Some(Need::SacTask);
        }
        if self.needs_demos() && !env.has_demos() {
            return Some(Need::Demonstrations);
        }
        None
    }

    /// Whether a part learns from demonstrations: MEDAL's discriminator (the forward demos'
    /// states are its positives) or VaPRL's curriculum (demo states are its subgoals).
    pub fn needs_demos(&self) -> bool {
        self.backward_reward == BackwardReward::Discriminator
            || self.goals == GoalChoice::Curriculum
    }

    /// Whether success ends (and is terminal in) a phase in `d`: not for a backward
    /// controller with its own reward, which has no goal.
    pub fn success_ends(&self, d: Direction) -> bool {
        d == Direction::Forward || self.backward_reward == BackwardReward::Task
    }

    /// Whether the run has a separate backward agent, given `separate_agents`.
    pub fn separate_agents(&self, configured: bool) -> bool {
        self.has_backward()
            && match self.sharing {
                Sharing::FromConfig => configured,
                Sharing::Shared => false,
                Sharing::Separate => true,
            }
    }

    /// Whether backward phases exist.
    pub fn has_backward(&self) -> bool {
        self.directions == Directions::ForwardBackward
    }

    /// Whether the agent acting in `d` needs a success critic: RISC's switcher reads the
    /// acting agent's, the reverse curriculum only the forward agent's, VaPRL's curriculum
    /// its one agent's.
    pub fn needs_success_critic(&self, d: Direction) -> bool {
        if self.goals == GoalChoice::Curriculum {
            return true;
        }
        match self.switch {
            SwitchRule::Never => false,
            SwitchRule::Risc => true,
            SwitchRule::ReverseCurriculum => d == Direction::Forward,
        }
    }

    /// The direction of the phase after one in `d` ended; `reset` says whether the env was
    /// just reset (an intervention or an episodic reset), which always starts forward.
    pub fn next_direction(&self, d: Direction, reset: bool) -> Direction {
        if reset {
            return Direction::Forward;
        }
        match self.directions {
            Directions::ForwardOnly => Direction::Forward,
            Directions::ForwardBackward => d.flip(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a task refuses follows from the parts, whatever the method is called: a made-up
    /// combination is judged by the same rules as the paper's methods.
    #[test]
    fn refusals_come_from_the_parts_and_the_task() {
        let risc = |continuous| MethodParts::of(Method::Risc, continuous);
        let with_reward = |r| MethodParts {
            backward_reward: r,
            ..risc(true)
        };
        // A learned backward reward needs the SAC trainer; novelty needs nothing else.
        assert_eq!(
            with_reward(BackwardReward::Novelty).unmet_on(EnvName::FourRooms),
            Some(Need::SacTask)
        );
        assert_eq!(
            with_reward(BackwardReward::Novelty).unmet_on(EnvName::PointMass),
            None
        );
        // The discriminator and the curriculum need demonstrations.
        assert_eq!(
            with_reward(BackwardReward::Discriminator).unmet_on(EnvName::Minitaur),
            Some(Need::Demonstrations)
        );
        let curriculum = MethodParts {
            goals: GoalChoice::Curriculum,
            ..risc(true)
        };
        assert_eq!(curriculum.unmet_on(EnvName::Peg), None);
        assert_eq!(
            curriculum.unmet_on(EnvName::FourRooms),
            Some(Need::Demonstrations)
        );
        // The reverse curriculum's switch rule needs the grid.
        let rc = MethodParts {
            switch: SwitchRule::ReverseCurriculum,
            ..risc(true)
        };
        assert_eq!(rc.unmet_on(EnvName::Door), Some(Need::GridTask));
        assert_eq!(
            MethodParts {
                switch: SwitchRule::ReverseCurriculum,
                ..risc(false)
            }
            .unmet_on(EnvName::FourRooms),
            None
        );
        // Every method's refusal on every task is its parts' verdict, but for the two
        // ablations that are other methods' runs on 4rooms.
        for env in EnvName::ALL {
            let continuous = env.task_kind().is_some();
            for m in Method::ALL {
                let alias =
                    !continuous && matches!(m, Method::RiscNoBootstrap | Method::RiscNoSwitching);
                let by_parts = MethodParts::of(m, continuous).unmet_on(env).is_some();
                assert_eq!(
                    m.refusal_on(env).is_some(),
                    alias || by_parts,
                    "{m:?} on {env:?}"
                );
            }
        }
    }
}
