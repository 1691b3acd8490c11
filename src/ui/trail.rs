//! [`Trail`]: the recent history of a run for drawing — where the agent (or the object it
//! moves) was at each of the last steps, by direction, and where phases ended, by reason.
//! The grid view keeps cells, the continuous scenes world points.

use crate::env::{Direction, EpisodeEnd, Truncation};
use egui::Color32;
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
    /// The phase hit `M` steps, or an intervention reset the task (grey square).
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

/// Paints the marker of `kind` centred at `at`, `unit` points across (a grid cell, or its
/// equivalent in a scene): a dot for success, a cross for a switch, a square for a phase
/// limit.
fn paint_marker(painter: &egui::Painter, at: egui::Pos2, kind: MarkerKind, unit: f32) {
    let col = kind.colour();
    match kind {
        MarkerKind::Success => {
            painter.circle_filled(at, unit * 0.3, col);
        }
        MarkerKind::Switch => {
            let (h, st) = (unit * 0.25, egui::Stroke::new(2.0, col));
            painter.line_segment([at + egui::vec2(-h, -h), at + egui::vec2(h, h)], st);
            painter.line_segment([at + egui::vec2(h, -h), at + egui::vec2(-h, h)], st);
        }
        MarkerKind::PhaseLimit => {
            let side = egui::Vec2::splat(unit * 0.4);
            painter.rect_filled(egui::Rect::from_center_size(at, side), 0.0, col);
        }
    }
}

/// The trail colour of a step by `direction`, `age` steps old out of `len` kept: newest
/// opaque, oldest nearly transparent.
fn trail_colour(direction: Direction, age: usize, len: usize) -> Color32 {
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

/// The last `trail_len` positions `P` with the direction that reached them, and the last
/// `marker_len` phase ends with where they happened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trail<P> {
    steps: VecDeque<(P, Direction)>,
    markers: VecDeque<(P, MarkerKind)>,
    trail_len: usize,
    marker_len: usize,
}

impl<P> Trail<P> {
    /// Keeps the last `trail_len` steps and `marker_len` phase ends.
    pub fn new(trail_len: usize, marker_len: usize) -> Self {
        Self {
            steps: VecDeque::with_capacity(trail_len),
            markers: VecDeque::with_capacity(marker_len),
            trail_len,
            marker_len,
        }
    }

    /// Records the position after a step by the `direction` controller.
    pub fn record_step(&mut self, at: P, direction: Direction) {
        if self.steps.len() == self.trail_len {
            self.steps.pop_front();
        }
        self.steps.push_back((at, direction));
    }

    /// Records a phase end at `at`.
    pub fn record_phase_end(&mut self, at: P, end: EpisodeEnd) {
        if self.markers.len() == self.marker_len {
            self.markers.pop_front();
        }
        self.markers.push_back((at, MarkerKind::of(end)));
    }

    /// Forgets the history.
    pub fn clear(&mut self) {
        self.steps.clear();
        self.markers.clear();
    }

    /// The steps, oldest first.
    pub fn steps(&self) -> impl ExactSizeIterator<Item = &(P, Direction)> {
        self.steps.iter()
    }

    /// The phase ends, oldest first.
    pub fn markers(&self) -> impl ExactSizeIterator<Item = &(P, MarkerKind)> {
        self.markers.iter()
    }

    /// Paints the trail as segments `width` points wide that fade with age, then the
    /// phase-end markers `unit` points across; `to_screen` places a position. A segment
    /// longer than `max_jump` points is a jump (an intervention put the task back at its
    /// start), not motion, and is left out.
    pub fn paint(
        &self,
        painter: &egui::Painter,
        to_screen: impl Fn(&P) -> egui::Pos2,
        width: f32,
        unit: f32,
        max_jump: f32,
    ) {
        let len = self.steps.len();
        let mut prev: Option<egui::Pos2> = None;
        for (k, (p, d)) in self.steps.iter().enumerate() {
            let here = to_screen(p);
            if let Some(q) = prev
                && (here - q).length() <= max_jump
            {
                let colour = trail_colour(*d, len - 1 - k, len);
                painter.line_segment([q, here], egui::Stroke::new(width, colour));
            }
            prev = Some(here);
        }
        for (p, kind) in &self.markers {
            paint_marker(painter, to_screen(p), *kind, unit);
        }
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
        let mut v = Trail::new(3, 2);
        for x in 1..=5u8 {
            v.record_step(x, Direction::Forward);
            v.record_phase_end(x, EpisodeEnd::Terminated);
        }
        let xs: Vec<u8> = v.steps().map(|&(x, _)| x).collect();
        assert_eq!(xs, vec![3, 4, 5]);
        let ms: Vec<u8> = v.markers().map(|&(x, _)| x).collect();
        assert_eq!(ms, vec![4, 5]);
        v.clear();
        assert_eq!((v.steps().len(), v.markers().len()), (0, 0));
    }

    #[test]
    fn paint_joins_steps_leaves_out_jumps_and_marks_phase_ends() {
        let mut v = Trail::new(10, 4);
        for x in [0.0f32, 1.0, 2.0, 50.0, 51.0] {
            v.record_step(x, Direction::Forward);
        }
        v.record_phase_end(2.0, EpisodeEnd::Terminated);
        v.record_phase_end(51.0, EpisodeEnd::Truncated(Truncation::Switch));
        let ctx = egui::Context::default();
        let mut out = ctx.run_ui(egui::RawInput::default(), |ui| {
            let painter = ui.ctx().layer_painter(egui::LayerId::background());
            v.paint(&painter, |&x| egui::pos2(10.0 * x, 0.0), 2.0, 16.0, 15.0);
        });
        let segments: Vec<[f32; 2]> = out
            .shapes
            .iter()
            .filter_map(|c| match &c.shape {
                egui::Shape::LineSegment { points, .. } if points[0].y == 0.0 => {
                    Some([points[0].x, points[1].x])
                }
                _ => None,
            })
            .collect();
        // 0→1, 1→2 and 50→51 are motion; 2→50 is a jump. The switch's cross is two more
        // segments, off the y = 0 line.
        assert_eq!(segments, vec![[0.0, 10.0], [10.0, 20.0], [500.0, 510.0]]);
        let dots = out
            .shapes
            .iter()
            .filter(|c| matches!(&c.shape, egui::Shape::Circle(d) if d.center.x == 20.0))
            .count();
        assert_eq!(dots, 1, "the success dot at x = 2");
        out.textures_delta.clear();
    }
}
