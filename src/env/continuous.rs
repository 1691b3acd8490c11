//! [`ContinuousTask`]: the continuous goal-conditioned tasks behind one interface (the
//! reset-free trainer and `risc rollout` drive them through it).
//!
//! Every task keeps its state and goal apart and exposes `success(s', g)` and
//! `reward(s', g)` as pure functions of the vectors (RISC relabels every transition with
//! them, `risc/envs/earl.py`), its goal states (forward goals), its initial states
//! (backward goals and the reset state) and its demonstrations.

use super::RewardType;
use super::demos::DemoSet;
use super::door::{self, Door};
use super::minitaur::{self, Minitaur, MinitaurOptions};
use super::peg::{self, Peg, PegOptions};
use super::point_mass::PointMass;
use super::tabletop::{self, GOAL_STATES, INITIAL_STATE, Tabletop};
use super::tabletop_physics::TabletopPhysics;
use crate::error::Result;
use crate::seed::{Rng, SeedStream};
use serde::{Deserialize, Serialize};

/// Observation, goal and action widths of a continuous task (what its agents are sized by).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskDims {
    /// Observation features.
    pub obs: usize,
    /// Goal features.
    pub goal: usize,
    /// Action features (each in `[−1, 1]`).
    pub action: usize,
}

/// The options of the tasks that have some (each task reads its own).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TaskOptions {
    /// The walker's.
    pub minitaur: MinitaurOptions,
    /// The peg's.
    pub peg: PegOptions,
}

/// Which continuous task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// EARL's tabletop, exactly ([`Tabletop`]).
    Tabletop,
    /// The rapier2d tabletop ([`TabletopPhysics`]).
    TabletopPhysics,
    /// The point-mass sanity task ([`PointMass`]).
    PointMass,
    /// Door2D, the rapier2d door ([`Door`]).
    Door,
    /// Peg2D, the rapier2d peg insertion ([`Peg`]).
    Peg,
    /// Minitaur2D, the rapier2d planar quadruped ([`Minitaur`]).
    Minitaur,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum World {
    Tabletop(Tabletop),
    TabletopPhysics(TabletopPhysics),
    PointMass(PointMass),
    Door(Box<Door>),
    Peg(Box<Peg>),
    Minitaur(Box<Minitaur>),
}

/// A continuous task instance: the world plus the reward kind.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContinuousTask {
    kind: TaskKind,
    reward_type: RewardType,
    world: World,
}

impl ContinuousTask {
    /// A task at its initial state. `reward_type` selects sparse or dense for the tabletops,
    /// the door and the peg (the point mass is always sparse, the walker always dense).
    pub fn new(kind: TaskKind, reward_type: RewardType) -> Self {
        Self::with_seeds(kind, reward_type, &SeedStream::new(0))
    }

    /// [`ContinuousTask::new`] with the task's own random streams (the door's ρ0) derived
    /// from `seeds`, so each run seed sees its own initial states.
    pub fn with_seeds(kind: TaskKind, reward_type: RewardType, seeds: &SeedStream) -> Self {
        Self::with_options(kind, reward_type, TaskOptions::default(), seeds)
    }

    /// [`ContinuousTask::with_seeds`] with task options (each task reads its own).
    pub fn with_options(
        kind: TaskKind,
        reward_type: RewardType,
        options: TaskOptions,
        seeds: &SeedStream,
    ) -> Self {
        let world = match kind {
            TaskKind::Tabletop => World::Tabletop(Tabletop::default()),
            TaskKind::TabletopPhysics => World::TabletopPhysics(TabletopPhysics::default()),
            TaskKind::PointMass => World::PointMass(PointMass::default()),
            TaskKind::Door => World::Door(Box::new(Door::new(seeds))),
            TaskKind::Peg => World::Peg(Box::new(Peg::new(seeds).with_options(options.peg))),
            TaskKind::Minitaur => World::Minitaur(Box::new(Minitaur::new(options.minitaur, seeds))),
        };
        Self {
            kind,
            reward_type,
            world,
        }
    }

    /// The task.
    pub fn kind(&self) -> TaskKind {
        self.kind
    }

    /// A fresh task of the same kind, reward and options, with the streams of seed 0
    /// (evaluation episodes are built from it and reset from the run's `eval` stream).
    pub fn sibling(&self) -> Self {
        Self::with_options(
            self.kind,
            self.reward_type,
            self.options(),
            &SeedStream::new(0),
        )
    }

    /// The task's options (defaults for the parts of other tasks).
    pub fn options(&self) -> TaskOptions {
        let mut o = TaskOptions::default();
        match &self.world {
            World::Minitaur(m) => o.minitaur = m.options(),
            World::Peg(p) => o.peg = p.options(),
            _ => {}
        }
        o
    }

    /// The walker, for the diagnostics only it has (falls, motor shutdowns).
    pub fn as_minitaur(&self) -> Option<&Minitaur> {
        match &self.world {
            World::Minitaur(m) => Some(m),
            _ => None,
        }
    }

    /// State, goal and action widths (the task table's).
    pub fn dims(&self) -> TaskDims {
        self.kind.row().dims
    }

    /// The current state (without the goal).
    pub fn state(&self) -> Vec<f32> {
        match &self.world {
            World::Tabletop(t) => t.state().to_vec(),
            World::TabletopPhysics(t) => t.state().to_vec(),
            World::PointMass(p) => p.position().to_vec(),
            World::Door(d) => d.state().to_vec(),
            World::Peg(p) => p.state().to_vec(),
            World::Minitaur(m) => m.state().to_vec(),
        }
    }

    /// Places the task at `state` (see each task's `set_state`).
    ///
    /// # Panics
    /// If `state` is shorter than the state width.
    pub fn set_state(&mut self, state: &[f32]) {
        match &mut self.world {
            World::Tabletop(t) => t.set_state(state),
            World::TabletopPhysics(t) => t.set_state(state),
            World::PointMass(p) => p.set_position([state[0], state[1]]),
            World::Door(d) => d.set_state(state),
            World::Peg(p) => p.set_state(state),
            World::Minitaur(m) => m.set_state(state),
        }
    }

    /// Back to the (first) initial state; returns it. The door draws its angle and the peg
    /// its head x from ρ0 (their own seeded streams, [`Door::reset_random`],
    /// [`Peg::reset_random`]); the walker draws its randomizer, spawns and settles
    /// ([`Minitaur::reset_random`]).
    pub fn reset(&mut self) -> Vec<f32> {
        match &mut self.world {
            World::Door(d) => return d.reset_random().to_vec(),
            World::Peg(p) => return p.reset_random().to_vec(),
            World::Minitaur(m) => return m.reset_random().to_vec(),
            _ => {}
        }
        let s = self.initial_states()[0].clone();
        self.set_state(&s);
        s
    }

    /// [`ContinuousTask::reset`] with any ρ0 draw taken from `rng` (the tasks with a single
    /// initial state draw nothing, so `rng` is untouched for them).
    pub fn reset_with(&mut self, rng: &mut Rng) -> Vec<f32> {
        match &mut self.world {
            World::Door(d) => return d.reset_with(rng).to_vec(),
            World::Peg(p) => return p.reset_with(rng).to_vec(),
            World::Minitaur(m) => return m.reset_with(rng).to_vec(),
            _ => {}
        }
        self.reset()
    }

    /// Applies `action` and returns the next state.
    pub fn step(&mut self, action: &[f32]) -> Vec<f32> {
        match &mut self.world {
            World::Tabletop(t) => t.step(action)[..tabletop::STATE_DIM].to_vec(),
            World::TabletopPhysics(t) => t.step(action)[..tabletop::STATE_DIM].to_vec(),
            World::PointMass(p) => p.step(action).to_vec(),
            World::Door(d) => d.step(action)[..door::STATE_DIM].to_vec(),
            World::Peg(p) => p.step(action)[..peg::STATE_DIM].to_vec(),
            World::Minitaur(m) => m.step(action)[..minitaur::STATE_DIM].to_vec(),
        }
    }

    /// `success(s', g)` (the task table's).
    pub fn success(&self, state: &[f32], goal: &[f32]) -> bool {
        (self.kind.row().success)(state, goal)
    }

    /// `reward(s', g)` (the task table's, under the task's reward type).
    pub fn reward(&self, state: &[f32], goal: &[f32]) -> f32 {
        (self.kind.row().reward)(self.reward_type, state, goal)
    }

    /// Forward goals.
    pub fn goal_states(&self) -> Vec<Vec<f32>> {
        match &self.world {
            World::Tabletop(_) | World::TabletopPhysics(_) => {
                GOAL_STATES.iter().map(|g| g.to_vec()).collect()
            }
            World::PointMass(p) => p.goals().iter().map(|g| g.to_vec()).collect(),
            World::Door(_) => vec![door::GOAL_STATE.to_vec()],
            World::Peg(_) => vec![peg::GOAL_STATE.to_vec()],
            World::Minitaur(_) => minitaur::GOAL_STATES.iter().map(|g| g.to_vec()).collect(),
        }
    }

    /// Initial states (backward goals); the first is the reset state, except for the
    /// walker, whose backward goal is a base position (the start, or with its quirk a
    /// forward goal) and whose reset spawns and settles the robot.
    pub fn initial_states(&self) -> Vec<Vec<f32>> {
        match &self.world {
            World::Tabletop(_) | World::TabletopPhysics(_) => vec![INITIAL_STATE.to_vec()],
            World::PointMass(p) => vec![p.start().to_vec()],
            World::Door(_) => vec![door::INITIAL_STATE.to_vec()],
            World::Peg(_) => (0..peg::INITIAL_HEAD_X.len())
                .map(|i| peg::initial_state(i).to_vec())
                .collect(),
            World::Minitaur(m) => vec![m.backward_goal().to_vec()],
        }
    }

    /// The task's demonstrations (the task table's): EARL's recorded ones for `tabletop`,
    /// the seeded scripted ones (seed 0) for `tabletop-physics`, `door` and `peg`, none for
    /// the point mass and the walker (as EARL).
    ///
    /// # Errors
    /// As [`super::demos::earl_tabletop`], [`super::tabletop_physics::scripted_demos`],
    /// [`door::scripted_demos`] and [`peg::scripted_demos`].
    pub fn demos(&self) -> Result<Option<DemoSet>> {
        (self.kind.row().demos)()
    }
}
