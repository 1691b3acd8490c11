//! [`EnvView`]: the live 4rooms picture — walls, goal, start, the agent, a fading trail
//! coloured by direction, and markers where phases ended, by reason.

use super::trail::Trail;
pub use super::trail::{BACKWARD, FORWARD};
use crate::env::{Cell, Direction, EpisodeEnd, FourRoomsLayout};
use egui::{Color32, Rect, Sense, Stroke, Ui, Vec2, vec2};
use serde::{Deserialize, Serialize};

/// Recent history of the agent for drawing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvView {
    history: Trail<Cell>,
}

impl Default for EnvView {
    fn default() -> Self {
        Self::new(60, 40)
    }
}

impl EnvView {
    /// Keeps the last `trail_len` cells and `marker_len` phase ends.
    pub fn new(trail_len: usize, marker_len: usize) -> Self {
        Self {
            history: Trail::new(trail_len, marker_len),
        }
    }

    /// Records where the agent is after a step by the `direction` controller.
    pub fn record_step(&mut self, cell: Cell, direction: Direction) {
        self.history.record_step(cell, direction);
    }

    /// Records a phase end at `cell`.
    pub fn record_phase_end(&mut self, cell: Cell, end: EpisodeEnd) {
        self.history.record_phase_end(cell, end);
    }

    /// Forgets the history.
    pub fn clear(&mut self) {
        self.history.clear();
    }

    /// The trail, oldest first.
    pub fn trail(&self) -> impl Iterator<Item = &(Cell, Direction)> {
        self.history.steps()
    }

    /// Draws the grid `side` points wide; `agent` and the phase `goal` are highlighted.
    pub fn ui(
        &self,
        ui: &mut Ui,
        layout: &FourRoomsLayout,
        agent: Cell,
        goal: Option<(Cell, Direction)>,
        side: f32,
    ) {
        let n = super::grid_maps::SIDE;
        let (rect, _) = ui.allocate_exact_size(Vec2::splat(side), Sense::hover());
        let painter = ui.painter_at(rect);
        let c = side / n as f32;
        let cell_rect = |cell: Cell| {
            Rect::from_min_size(
                rect.min + vec2(f32::from(cell.x) * c, f32::from(cell.y) * c),
                Vec2::splat(c),
            )
        };
        painter.rect_filled(rect, 0.0, Color32::from_gray(245));
        for (i, &w) in layout.walls().iter().enumerate() {
            if w {
                painter.rect_filled(cell_rect(Cell::from_index(i)), 0.0, Color32::from_gray(40));
            }
        }
        let label = |cell: Cell, text: &str, fill: Color32| {
            let r = cell_rect(cell).shrink(c * 0.05);
            painter.rect_filled(r, 2.0, fill);
            painter.text(
                r.center(),
                egui::Align2::CENTER_CENTER,
                text,
                egui::FontId::proportional(c * 0.7),
                Color32::WHITE,
            );
        };
        label(layout.start(), "S", Color32::from_rgb(120, 120, 200));
        label(layout.goal(), "G", Color32::from_rgb(44, 160, 44));
        if let Some((g, d)) = goal {
            let colour = match d {
                Direction::Forward => FORWARD,
                Direction::Backward => BACKWARD,
            };
            painter.rect_stroke(
                cell_rect(g).shrink(1.0),
                2.0,
                Stroke::new(2.0, colour),
                egui::StrokeKind::Inside,
            );
        }
        // One step moves at most one cell; a longer segment is an intervention's reset.
        let jump = 1.5 * c;
        self.history.paint(
            &painter,
            |&cell| cell_rect(cell).center(),
            c * 0.25,
            c,
            jump,
        );
        let a = cell_rect(agent);
        painter.circle_filled(a.center(), c * 0.42, Color32::from_rgb(220, 30, 30));
        painter.circle_stroke(a.center(), c * 0.42, Stroke::new(1.0, Color32::BLACK));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_is_bounded() {
        let mut v = EnvView::new(3, 2);
        for x in 1..=5u8 {
            v.record_step(Cell::new(x, 1), Direction::Forward);
            v.record_phase_end(Cell::new(x, 1), EpisodeEnd::Terminated);
        }
        let xs: Vec<u8> = v.trail().map(|(c, _)| c.x).collect();
        assert_eq!(xs, vec![3, 4, 5]);
        assert_eq!(v.history.markers().len(), 2);
    }
}
