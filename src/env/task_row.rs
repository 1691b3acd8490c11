//! The task table: one row per task with everything that names, sizes, scores or loads it.
//! `EnvName::ALL`, `EnvName::as_str`, `EnvName::has_demos`, `EnvName::task_kind`, and a
//! continuous task's widths, `success(s', g)`, `reward(s', g)` and demonstrations
//! ([`super::ContinuousTask`]) all read it.
//!
//! What stays outside the table is what a row cannot hold: each world's state (the
//! serialisable `World` of [`super::ContinuousTask`], one type per task: a checkpoint holds
//! it), the scene that draws it (`super::scene`), and the paper's own vocabulary for the
//! tasks it ran (`crate::report::PaperEnv`).

use super::continuous::{TaskDims, TaskKind};
use super::demos::{self, DemoSet};
use super::{RewardType, door, minitaur, peg, point_mass, tabletop, tabletop_physics};
use crate::error::Result;
use serde::{Deserialize, Serialize};

/// Tasks known to the CLI.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EnvName {
    /// The 4rooms gridworld (RISC's `risc/envs/minigrid_envs.py`, fixed layout).
    FourRooms,
    /// EARL's tabletop, exactly (`earl_benchmark/envs/tabletop_manipulation.py`).
    Tabletop,
    /// The rapier2d tabletop (`src/env/tabletop_physics.rs`; not in the paper).
    TabletopPhysics,
    /// The point-mass sanity task.
    PointMass,
    /// Door2D, the rapier2d slice of EARL's `sawyer_door.py`.
    Door,
    /// Peg2D, the rapier2d slice of EARL's `sawyer_peg.py`.
    Peg,
    /// Minitaur2D, the rapier2d planar analog of EARL's `minitaur_gym_env.py`.
    Minitaur,
}

/// A continuous (SAC) task's columns.
#[derive(Clone, Copy, Debug)]
pub struct ContinuousRow {
    /// Which world it steps.
    pub kind: TaskKind,
    /// Observation, goal and action widths.
    pub dims: TaskDims,
    /// `success(s', g)`.
    pub success: fn(&[f32], &[f32]) -> bool,
    /// `reward(s', g)` under a reward type (tasks with one reward ignore it).
    pub reward: fn(RewardType, &[f32], &[f32]) -> f32,
    /// Its demonstrations, if it has any.
    pub demos: fn() -> Result<Option<DemoSet>>,
}

/// One task's row in [`TASKS`].
#[derive(Clone, Copy, Debug)]
pub struct TaskRow {
    /// The task.
    pub env: EnvName,
    /// Its CLI and config name (`--env`, `env = "…"`).
    pub name: &'static str,
    /// Whether it has demonstrations (`use_demo` loads them; MEDAL and VaPRL need them).
    pub has_demos: bool,
    /// Whether a run is scored by its evaluation return rather than its success (the
    /// walker's dense reward, as the paper scores Minitaur).
    pub scored_by_return: bool,
    /// The continuous task's columns; `None` for 4rooms, which the grid (DQN) family runs.
    pub continuous: Option<ContinuousRow>,
}

const fn dims(obs: usize, goal: usize, action: usize) -> TaskDims {
    TaskDims { obs, goal, action }
}

/// Every task, in `EnvName`'s declaration order.
pub const TASKS: [TaskRow; 7] = [
    TaskRow {
        env: EnvName::FourRooms,
        name: "four-rooms",
        has_demos: false,
        scored_by_return: false,
        continuous: None,
    },
    TaskRow {
        env: EnvName::Tabletop,
        name: "tabletop",
        has_demos: true,
        scored_by_return: false,
        continuous: Some(ContinuousRow {
            kind: TaskKind::Tabletop,
            dims: dims(
                tabletop::STATE_DIM,
                tabletop::GOAL_DIM,
                tabletop::ACTION_DIM,
            ),
            success: tabletop::success,
            reward: tabletop::reward,
            demos: || Ok(Some(demos::earl_tabletop()?)),
        }),
    },
    TaskRow {
        env: EnvName::TabletopPhysics,
        name: "tabletop-physics",
        has_demos: true,
        scored_by_return: false,
        continuous: Some(ContinuousRow {
            kind: TaskKind::TabletopPhysics,
            dims: dims(
                tabletop::STATE_DIM,
                tabletop::GOAL_DIM,
                tabletop::ACTION_DIM,
            ),
            success: tabletop::success,
            reward: tabletop::reward,
            demos: || Ok(Some(tabletop_physics::scripted_demos(0)?)),
        }),
    },
    TaskRow {
        env: EnvName::PointMass,
        name: "point-mass",
        has_demos: false,
        scored_by_return: false,
        continuous: Some(ContinuousRow {
            kind: TaskKind::PointMass,
            dims: dims(point_mass::DIM, point_mass::DIM, point_mass::DIM),
            success: point_mass::success,
            reward: |_, s, g| point_mass::reward(s, g),
            demos: || Ok(None),
        }),
    },
    TaskRow {
        env: EnvName::Door,
        name: "door",
        has_demos: true,
        scored_by_return: false,
        continuous: Some(ContinuousRow {
            kind: TaskKind::Door,
            dims: dims(door::STATE_DIM, door::GOAL_DIM, door::ACTION_DIM),
            success: door::success,
            reward: door::reward,
            demos: || Ok(Some(door::scripted_demos(0)?)),
        }),
    },
    TaskRow {
        env: EnvName::Peg,
        name: "peg",
        has_demos: true,
        scored_by_return: false,
        continuous: Some(ContinuousRow {
            kind: TaskKind::Peg,
            dims: dims(peg::STATE_DIM, peg::GOAL_DIM, peg::ACTION_DIM),
            success: peg::success,
            reward: peg::reward,
            demos: || Ok(Some(peg::scripted_demos(0)?)),
        }),
    },
    TaskRow {
        env: EnvName::Minitaur,
        name: "minitaur",
        has_demos: false,
        scored_by_return: true,
        continuous: Some(ContinuousRow {
            kind: TaskKind::Minitaur,
            dims: dims(
                minitaur::STATE_DIM,
                minitaur::GOAL_DIM,
                minitaur::ACTION_DIM,
            ),
            success: minitaur::success,
            reward: |_, s, g| minitaur::reward(s, g),
            demos: || Ok(None),
        }),
    },
];

impl EnvName {
    /// Every task, in the task table's order ([`TASKS`]).
    pub const ALL: [EnvName; TASKS.len()] = {
        let mut all = [EnvName::FourRooms; TASKS.len()];
        let mut i = 0;
        while i < TASKS.len() {
            all[i] = TASKS[i].env;
            i += 1;
        }
        all
    };

    /// The task's row of the task table.
    pub fn row(self) -> &'static TaskRow {
        &TASKS[self as usize]
    }

    /// The CLI name.
    pub fn as_str(self) -> &'static str {
        self.row().name
    }

    /// Whether the task has demonstrations (`use_demo` loads them).
    pub fn has_demos(self) -> bool {
        self.row().has_demos
    }

    /// The continuous task, for the tasks the continuous (SAC) trainer runs.
    pub fn task_kind(self) -> Option<TaskKind> {
        self.row().continuous.map(|c| c.kind)
    }
}

impl TaskKind {
    /// The continuous task's columns of the task table.
    pub fn row(self) -> &'static ContinuousRow {
        TASKS
            .iter()
            .filter_map(|r| r.continuous.as_ref())
            .find(|c| c.kind == self)
            .unwrap_or_else(|| unreachable!("every TaskKind has a row (checked by a test)"))
    }
}

impl std::str::FromStr for EnvName {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|e| e.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|e| e.as_str()).collect();
                format!("unknown task `{s}`: expected one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row `i` is the task with discriminant `i` (what `EnvName::row` indexes by), names
    /// are serde's spelling, every continuous kind has exactly one row, and a task has
    /// demos exactly when its loader gives some.
    #[test]
    fn the_task_table_is_consistent() {
        for (i, r) in TASKS.iter().enumerate() {
            assert_eq!(r.env as usize, i, "{}", r.name);
            assert_eq!(
                serde_json::to_string(&r.env).expect("serialises"),
                format!("\"{}\"", r.name)
            );
            if let Some(c) = r.continuous {
                let n = TASKS
                    .iter()
                    .filter(|o| o.continuous.is_some_and(|oc| oc.kind == c.kind))
                    .count();
                assert_eq!(n, 1, "{}", r.name);
                let loaded = (c.demos)().expect("demos load").is_some();
                assert_eq!(loaded, r.has_demos, "{}", r.name);
            }
        }
    }
}
