//! [`GridMaps`]: every per-cell map the views show, as full 19×19 row-major grids (NaN on
//! walls), and the one function that takes them from a live run.
//!
//! [`GridMaps::from_trainer`] is the single place that evaluates the networks for the
//! views; switching the value source (e.g. to batched `compute` evaluation) changes only
//! that function.

use crate::env::FourRoomsLayout;
use crate::metrics::Fig3Record;
use crate::run::Trainer;
use serde::{Deserialize, Serialize};

/// Grid side (4rooms).
pub const SIDE: usize = 19;

/// Per-cell maps over the full grid; walls and missing values are NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridMaps {
    /// Train step the maps were taken at.
    pub step: u64,
    /// Forward agent's `max_a Q(s ⊕ g_F, a)`.
    pub q_forward: Vec<f32>,
    /// Backward agent's `max_a Q(s ⊕ g_B, a)` (all NaN without a backward agent).
    pub q_backward: Vec<f32>,
    /// Forward success critic's probability.
    pub success_forward: Vec<f32>,
    /// Local visitation (last `visitation_window` forward transitions).
    pub visitation_local: Vec<f32>,
    /// Global visitation (all steps).
    pub visitation_global: Vec<f32>,
}

fn scatter<T: Copy>(layout: &FourRoomsLayout, values: &[T], f: impl Fn(T) -> f32) -> Vec<f32> {
    let mut out = vec![f32::NAN; SIDE * SIDE];
    if values.len() == layout.free_cells().len() {
        for (c, &v) in layout.free_cells().iter().zip(values) {
            out[c.index()] = f(v);
        }
    }
    out
}

impl GridMaps {
    /// The maps of a Figure 3 record (entries in the layout's free-cell order).
    pub fn from_fig3(layout: &FourRoomsLayout, rec: &Fig3Record) -> Self {
        Self {
            step: rec.step,
            q_forward: scatter(layout, &rec.q_forward, |v| v),
            q_backward: scatter(layout, &rec.q_backward, |v| v),
            success_forward: scatter(layout, &rec.success_forward, |v| v),
            visitation_local: scatter(layout, &rec.visitation_local, |v| v as f32),
            visitation_global: scatter(layout, &rec.visitation_global, |v| v as f32),
        }
    }

    /// The maps of a live run at its current step (the value source of the playground).
    pub fn from_trainer(trainer: &mut Trainer) -> Self {
        let layout = FourRoomsLayout::paper();
        let maps = trainer.value_maps();
        Self::from_fig3(&layout, &trainer.fig3_record_with(maps))
    }

    /// All-NaN maps (nothing computed yet).
    pub fn empty() -> Self {
        let nan = vec![f32::NAN; SIDE * SIDE];
        Self {
            step: 0,
            q_forward: nan.clone(),
            q_backward: nan.clone(),
            success_forward: nan.clone(),
            visitation_local: nan.clone(),
            visitation_global: nan,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fig3_entries_land_on_their_cells_and_walls_stay_nan() {
        let layout = FourRoomsLayout::paper();
        let n = layout.free_cells().len();
        let rec = Fig3Record {
            step: 7,
            cells: None,
            q_forward: (0..n).map(|i| i as f32).collect(),
            success_forward: vec![0.5; n],
            q_backward: Vec::new(),
            visitation_local: vec![3; n],
            visitation_global: vec![9; n],
            optimal_q_gap_pct: None,
        };
        let m = GridMaps::from_fig3(&layout, &rec);
        assert_eq!(m.step, 7);
        for (i, c) in layout.free_cells().iter().enumerate() {
            assert_eq!(m.q_forward[c.index()], i as f32);
        }
        for (i, &w) in layout.walls().iter().enumerate() {
            assert_eq!(w, m.q_forward[i].is_nan(), "cell {i}");
        }
        assert!(m.q_backward.iter().all(|v| v.is_nan()), "no backward agent");
        assert_eq!(m.visitation_global[layout.start().index()], 9.0);
    }
}
