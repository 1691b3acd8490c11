//! [`EnvView`]: the live 4rooms picture — walls, goal, start, the agent, a fading trail
//! coloured by direction, and markers where phases ended, by reason.

use crate::env::{Cell, Direction, EpisodeEnd, FourRoomsLayout, Truncation};
use egui::{Color32, Rect, Sense, Stroke, Ui, Vec2, vec2};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Colour of the forward controller (trail, labels).
pub const FORWARD: Color32 = Color32::from_rgb(31, 119, 180);
/// Colour of the backward controller.
pub const BACKWARD: Color32 = Color32::from_rgb(255, 127, 14);

/// Why a phase ended, as drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MarkerKind {
    /// The phase reached its goal (filled green circle).
    Success,
    /// The switcher handed over (red cross).
    Switch,
    /// The phase hit `M` steps (grey square).
    PhaseLimit,
}

impl MarkerKind {
    /// The marker of an episode end.
    pub fn of(end: EpisodeEnd) -> Self {
        match end {
            EpisodeEnd::Terminated => MarkerKind::Success,
            EpisodeEnd::Truncated(Truncation::Switch) => MarkerKind::Switch,
            EpisodeEnd::Truncated(_) => MarkerKind::PhaseLimit,
        }
    }

    /// Its colour.
    pub fn colour(self) -> Color32 {
        match self {
            MarkerKind::Success => Color32::from_rgb(44, 160, 44),
            MarkerKind::Switch => Color32::from_rgb(214, 39, 40),
            MarkerKind::PhaseLimit => Color32::from_gray(120),
        }
    }
}

/// The trail colour of a step by `direction`, `age` steps old out of `len` kept: newest
/// opaque, oldest nearly transparent.
pub fn trail_colour(direction: Direction, age: usize, len: usize) -> Color32 {
    let base = match direction {
        Direction::Forward => FORWARD,
        Direction::Backward => BACKWARD,
    };
    let fresh = if len <= 1 {
        1.0
    } else {
        1.0 - age as f32 / len as f32
    };
    let alpha = (30.0 + 225.0 * fresh.clamp(0.0, 1.0)).round() as u8;
    Color32::from_rgba_unmultiplied(base.r(), base.g(), base.b(), alpha)
}

/// Recent history of the agent for drawing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvView {
    trail: VecDeque<(Cell, Direction)>,
    markers: VecDeque<(Cell, MarkerKind)>,
    trail_len: usize,
    marker_len: usize,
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
            trail: VecDeque::with_capacity(trail_len),
            markers: VecDeque::with_capacity(marker_len),
            trail_len,
            marker_len,
        }
    }

    /// Records where the agent is after a step by the `direction` controller.
    pub fn record_step(&mut self, cell: Cell, direction: Direction) {
        if self.trail.len() == self.trail_len {
            self.trail.pop_front();
        }
        self.trail.push_back((cell, direction));
    }

    /// Records a phase end at `cell`.
    pub fn record_phase_end(&mut self, cell: Cell, end: EpisodeEnd) {
        if self.markers.len() == self.marker_len {
            self.markers.pop_front();
        }
        self.markers.push_back((cell, MarkerKind::of(end)));
    }

    /// Forgets the history.
    pub fn clear(&mut self) {
        self.trail.clear();
        self.markers.clear();
    }

    /// The trail, oldest first.
    pub fn trail(&self) -> impl Iterator<Item = &(Cell, Direction)> {
        self.trail.iter()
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
        let len = self.trail.len();
        let mut prev: Option<Cell> = None;
        for (k, &(cell, d)) in self.trail.iter().enumerate() {
            let colour = trail_colour(d, len - 1 - k, len);
            if let Some(p) = prev {
                painter.line_segment(
                    [cell_rect(p).center(), cell_rect(cell).center()],
                    Stroke::new(c * 0.25, colour),
                );
            }
            prev = Some(cell);
        }
        for &(cell, kind) in &self.markers {
            let r = cell_rect(cell);
            let col = kind.colour();
            match kind {
                MarkerKind::Success => {
                    painter.circle_filled(r.center(), c * 0.3, col);
                }
                MarkerKind::Switch => {
                    let s = r.shrink(c * 0.25);
                    let st = Stroke::new(2.0, col);
                    painter.line_segment([s.left_top(), s.right_bottom()], st);
                    painter.line_segment([s.right_top(), s.left_bottom()], st);
                }
                MarkerKind::PhaseLimit => {
                    painter.rect_filled(r.shrink(c * 0.3), 0.0, col);
                }
            }
        }
        let a = cell_rect(agent);
        painter.circle_filled(a.center(), c * 0.42, Color32::from_rgb(220, 30, 30));
        painter.circle_stroke(a.center(), c * 0.42, Stroke::new(1.0, Color32::BLACK));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_follow_the_reason() {
        assert_eq!(MarkerKind::of(EpisodeEnd::Terminated), MarkerKind::Success);
        assert_eq!(
            MarkerKind::of(EpisodeEnd::Truncated(Truncation::Switch)),
            MarkerKind::Switch
        );
        assert_eq!(
            MarkerKind::of(EpisodeEnd::Truncated(Truncation::PhaseLimit)),
            MarkerKind::PhaseLimit
        );
    }

    #[test]
    fn trail_fades_with_age_and_keeps_direction_colours() {
        let new = trail_colour(Direction::Forward, 0, 10);
        let old = trail_colour(Direction::Forward, 9, 10);
        assert!(new.a() > old.a(), "{new:?} vs {old:?}");
        assert_eq!(new.a(), 255);
        let back = trail_colour(Direction::Backward, 0, 10);
        assert_eq!(
            (back.r(), back.g(), back.b()),
            (BACKWARD.r(), BACKWARD.g(), BACKWARD.b())
        );
    }

    #[test]
    fn history_is_bounded() {
        let mut v = EnvView::new(3, 2);
        for x in 1..=5u8 {
            v.record_step(Cell::new(x, 1), Direction::Forward);
            v.record_phase_end(Cell::new(x, 1), EpisodeEnd::Terminated);
        }
        let xs: Vec<u8> = v.trail().map(|(c, _)| c.x).collect();
        assert_eq!(xs, vec![3, 4, 5]);
        assert_eq!(v.markers.len(), 2);
    }
}
