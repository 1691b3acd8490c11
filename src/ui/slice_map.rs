//! [`SliceMap`]: the success critic of a continuous task over a 2-D slice of its state (the
//! object's position; [`Scene::slice_axes`]), with everything else at the current state and
//! the current phase's goal: "how sure is the acting controller that it would succeed if the
//! object were here?".

use crate::agent::sac::SacAgent;
use crate::compute::StateSlice;
use crate::env::scene::Scene;
use crate::env::{Direction, TaskKind};
use crate::run::ContinuousTrainer;
use serde::{Deserialize, Serialize};

/// Samples along each axis.
pub const SLICE_RESOLUTION: usize = 32;

/// A success-critic slice, row-major with row 0 at the top (highest vertical value), so it
/// draws like the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SliceMap {
    /// Train step it was computed at.
    pub step: u64,
    /// `columns × rows` success probabilities, row 0 at the top.
    pub values: Vec<f32>,
    /// Samples per axis `[columns, rows]`.
    pub resolution: [usize; 2],
    /// `(low, high)` of the horizontal and the vertical axis.
    pub ranges: [(f32, f32); 2],
    /// What the slice is over.
    pub label: String,
    /// Which direction's controller it shows.
    pub direction: Direction,
}

impl SliceMap {
    /// The slice of the run's acting agent at its current state and goal; `None` when the
    /// run has no success critic (FBRL, naive, episodic) or no goal yet.
    pub fn from_trainer(t: &mut ContinuousTrainer) -> Option<Self> {
        let phase = t.phase();
        let direction = phase.direction;
        let goal = phase
            .goal
            .clone()
            .or_else(|| t.env().goal_states().into_iter().next())?;
        let (kind, state, step) = (t.env().kind(), t.env().state(), t.steps_done());
        Self::of(t.agent_mut(direction), kind, state, &goal, direction, step)
    }

    /// The slice of `agent`'s success critic for a `kind` task at `state` towards `goal`
    /// (a viewer's deployed episode); `None` when the agent has no success critic.
    pub fn of(
        agent: &mut SacAgent,
        kind: TaskKind,
        state: Vec<f32>,
        goal: &[f32],
        direction: Direction,
        step: u64,
    ) -> Option<Self> {
        let axes = Scene::slice_axes(kind);
        let mut base = state;
        base.extend_from_slice(goal);
        let [cols, rows] = [SLICE_RESOLUTION; 2];
        let slice = StateSlice {
            base,
            axes: axes.index,
            ranges: axes.range,
            resolution: [cols, rows],
        };
        let inputs = slice.inputs();
        let p = agent.success_map(&inputs, slice.len())?;
        // StateSlice rows go up from the low end; the map's row 0 is the top.
        let mut values = Vec::with_capacity(p.len());
        for r in (0..rows).rev() {
            values.extend_from_slice(&p[r * cols..(r + 1) * cols]);
        }
        Some(Self {
            step,
            values,
            resolution: [cols, rows],
            ranges: axes.range,
            label: axes.label.to_string(),
            direction,
        })
    }
}
