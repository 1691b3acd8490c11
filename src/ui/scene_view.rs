//! [`SceneView`]: draws a continuous task's [`Scene`]: the rapier bodies, the hand or the
//! walker, the phase goal as a translucent ghost, and over them the object's recent trail
//! by direction with markers where phases ended (success, switch, phase limit).

use super::trail::Trail;
use crate::env::scene::{Geometry, Role, Scene};
use egui::{Color32, Pos2, Rect, Sense, Shape as EShape, Stroke, Ui, Vec2, pos2, vec2};

/// The colour of a role.
pub fn role_colour(role: Role) -> Color32 {
    match role {
        Role::Static => Color32::from_gray(120),
        Role::Body => Color32::from_rgb(70, 130, 180),
        Role::Effector => Color32::from_rgb(230, 140, 40),
        Role::Goal => Color32::from_rgba_unmultiplied(60, 200, 90, 70),
    }
}

/// World → screen: `bounds` fitted into `rect` with one scale for both axes (y up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneTransform {
    scale: f32,
    origin: Pos2,
    bounds: [f32; 4],
}

impl SceneTransform {
    /// The transform that fits `bounds` into `rect`, centred.
    pub fn fit(bounds: [f32; 4], rect: Rect) -> Self {
        let [x0, y0, x1, y1] = bounds;
        let (w, h) = ((x1 - x0).max(1e-6), (y1 - y0).max(1e-6));
        let scale = (rect.width() / w).min(rect.height() / h);
        let used = vec2(w * scale, h * scale);
        let origin = rect.center() - used / 2.0;
        Self {
            scale,
            origin,
            bounds,
        }
    }

    /// The screen point of world point `p`.
    pub fn point(&self, p: [f32; 2]) -> Pos2 {
        pos2(
            self.origin.x + (p[0] - self.bounds[0]) * self.scale,
            self.origin.y + (self.bounds[3] - p[1]) * self.scale,
        )
    }

    /// A world length on screen.
    pub fn length(&self, l: f32) -> f32 {
        l * self.scale
    }
}

/// The view of a continuous task.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneView {
    /// The scene to draw.
    pub scene: Option<Scene>,
    /// The tracked object's recent positions and phase ends, in world coordinates
    /// ([`Scene::tracked_point`]).
    pub trail: Trail<[f32; 2]>,
}

impl Default for SceneView {
    fn default() -> Self {
        Self {
            scene: None,
            trail: Trail::new(0, 0),
        }
    }
}

/// A trail segment longer than this fraction of the view's diagonal is a jump (an
/// intervention put the task back at its start), not motion, and is not drawn.
const JUMP: f32 = 0.15;

/// The phase-end markers are drawn as on a 16-point grid cell.
const MARKER_UNIT: f32 = 16.0;

impl SceneView {
    /// Paints the scene into `rect`.
    pub fn paint(&self, painter: &egui::Painter, rect: Rect) {
        painter.rect_filled(rect, 2.0, Color32::from_gray(24));
        let Some(scene) = &self.scene else {
            return;
        };
        let tf = SceneTransform::fit(scene.bounds, rect);
        let clipped = painter.with_clip_rect(rect);
        for s in &scene.shapes {
            let fill = role_colour(s.role);
            let stroke = match s.role {
                Role::Goal => Stroke::new(1.5, Color32::from_rgb(60, 200, 90)),
                _ => Stroke::NONE,
            };
            match s.geometry {
                Geometry::Circle { center, radius } => {
                    clipped.circle(tf.point(center), tf.length(radius).max(1.5), fill, stroke);
                }
                Geometry::Rect {
                    center,
                    half,
                    angle,
                } => {
                    let (sn, cs) = (angle.sin(), angle.cos());
                    let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
                        .map(|[u, v]: [f32; 2]| {
                            let (x, y) = (u * half[0], v * half[1]);
                            tf.point([center[0] + cs * x - sn * y, center[1] + sn * x + cs * y])
                        })
                        .to_vec();
                    clipped.add(EShape::convex_polygon(corners, fill, stroke));
                }
            }
        }
        self.paint_trail(&clipped, &tf, rect);
        clipped.text(
            rect.left_bottom() + vec2(4.0, -4.0),
            egui::Align2::LEFT_BOTTOM,
            format!("horizontal {}, vertical {}", scene.axes[0], scene.axes[1]),
            egui::FontId::proportional(10.0),
            Color32::from_gray(160),
        );
    }

    fn paint_trail(&self, painter: &egui::Painter, tf: &SceneTransform, rect: Rect) {
        let jump = JUMP * rect.size().length();
        self.trail
            .paint(painter, |&p| tf.point(p), 2.0, MARKER_UNIT, jump);
    }

    /// Allocates `size` and paints the scene there; returns the rect.
    pub fn ui(&self, ui: &mut Ui, size: Vec2) -> Rect {
        let (rect, _) = ui.allocate_exact_size(size, Sense::hover());
        self.paint(ui.painter(), rect);
        rect
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transform_keeps_the_aspect_and_puts_y_up() {
        let rect = Rect::from_min_size(pos2(10.0, 20.0), vec2(200.0, 100.0));
        let tf = SceneTransform::fit([-1.0, 0.0, 1.0, 1.0], rect);
        // 2 × 1 world into 200 × 100: scale 100, fills the rect.
        assert_eq!(tf.point([-1.0, 1.0]), pos2(10.0, 20.0));
        assert_eq!(tf.point([1.0, 0.0]), pos2(210.0, 120.0));
        assert_eq!(tf.length(0.5), 50.0);
        // A square world into the same rect is centred horizontally.
        let sq = SceneTransform::fit([0.0, 0.0, 1.0, 1.0], rect);
        assert_eq!(sq.point([0.0, 1.0]), pos2(60.0, 20.0));
        assert_eq!(sq.point([1.0, 0.0]), pos2(160.0, 120.0));
    }

    #[test]
    fn roles_have_distinct_colours_and_the_goal_is_translucent() {
        let c: Vec<Color32> = [Role::Static, Role::Body, Role::Effector, Role::Goal]
            .map(role_colour)
            .to_vec();
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                assert_ne!(c[i], c[j]);
            }
        }
        assert!(role_colour(Role::Goal).a() < 255);
    }
}
