//! [`Scene`]: what a continuous task looks like right now, as plain shapes in world
//! coordinates (the playground draws them; nothing here knows about the UI).
//!
//! Every shape has a [`Role`]: the static world, the bodies that move, the effector the
//! agent drives (hand, gripper, the walker's body), and the ghost of the current goal,
//! which is the object as it would be at the goal. [`Scene::of`] builds the scene of any
//! [`ContinuousTask`], and [`Scene::slice_axes`] names the two state coordinates that the
//! success-critic slice spans: the object's position, or the hand's for the door, whose
//! object has one degree of freedom.

use super::continuous::{ContinuousTask, TaskKind};
use super::{door, minitaur, peg, point_mass, tabletop, tabletop_physics};
use serde::{Deserialize, Serialize};

/// What a shape stands for (the playground colours by it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Ground, walls, table, block, safe.
    Static,
    /// A moving body (door, peg, mug, the walker's legs).
    Body,
    /// What the agent drives directly (hand, gripper, fingers, the walker's body).
    Effector,
    /// The goal: the object as it would be at the goal.
    Goal,
}

/// A shape in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    /// A disc.
    Circle {
        /// Centre.
        center: [f32; 2],
        /// Radius.
        radius: f32,
    },
    /// A rectangle rotated by `angle` about its centre.
    Rect {
        /// Centre.
        center: [f32; 2],
        /// Half-extents before the rotation.
        half: [f32; 2],
        /// Rotation (rad, counter-clockwise).
        angle: f32,
    },
}

/// One shape with its role.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// Where and what.
    pub geometry: Geometry,
    /// What it stands for.
    pub role: Role,
}

/// Everything to draw for one moment of a continuous task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// World rectangle to show: `[x_min, y_min, x_max, y_max]`.
    pub bounds: [f32; 4],
    /// Shapes, back to front.
    pub shapes: Vec<Shape>,
    /// Axis names (`"x"`, `"y"`, `"z"`): what the horizontal and vertical axes are.
    pub axes: [String; 2],
}

/// The state coordinates a success-critic slice spans, with their ranges and names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliceAxes {
    /// State indices `[horizontal, vertical]`.
    pub index: [usize; 2],
    /// `(low, high)` of each.
    pub range: [(f32, f32); 2],
    /// What the slice is over, e.g. "mug position".
    pub label: &'static str,
}

fn rect(center: [f32; 2], half: [f32; 2], angle: f32, role: Role) -> Shape {
    Shape {
        geometry: Geometry::Rect {
            center,
            half,
            angle,
        },
        role,
    }
}

fn circle(center: [f32; 2], radius: f32, role: Role) -> Shape {
    Shape {
        geometry: Geometry::Circle { center, radius },
        role,
    }
}

impl Scene {
    /// The scene of `task` now, with the goal `goal` (a goal vector of the task) drawn as a
    /// ghost when given.
    pub fn of(task: &ContinuousTask, goal: Option<&[f32]>) -> Self {
        let state = task.state();
        match task.kind() {
            TaskKind::Tabletop | TaskKind::TabletopPhysics => tabletop_scene(&state, goal),
            TaskKind::PointMass => point_mass_scene(&state, goal),
            TaskKind::Door => door_scene(&state, goal),
            TaskKind::Peg => peg_scene(&state, goal, task.options().peg.slot),
            TaskKind::Minitaur => match task.as_minitaur() {
                Some(m) => minitaur_scene(m, goal),
                None => unreachable_scene(),
            },
        }
    }

    /// Where the thing the goals are about is now, in the scene's world coordinates: the
    /// mug, the point, the door's handle, the peg's head, the walker's body (the playground
    /// draws its trail).
    pub fn tracked_point(task: &ContinuousTask) -> [f32; 2] {
        if let Some(m) = task.as_minitaur() {
            return m.bodies()[0].pos;
        }
        let s = task.state();
        let [i, j] = match task.kind() {
            TaskKind::Tabletop | TaskKind::TabletopPhysics => [2, 3],
            TaskKind::PointMass => [0, 1],
            TaskKind::Door => [4, 5],
            TaskKind::Peg => [4, 6],
            TaskKind::Minitaur => return [0.0, 0.0],
        };
        [s[i], s[j]]
    }

    /// The two state coordinates a success-critic slice of `kind` spans.
    pub fn slice_axes(kind: TaskKind) -> SliceAxes {
        match kind {
            TaskKind::Tabletop | TaskKind::TabletopPhysics => SliceAxes {
                index: [2, 3],
                range: [(-2.8, 2.8), (-2.8, 2.8)],
                label: "mug position",
            },
            TaskKind::PointMass => SliceAxes {
                index: [0, 1],
                range: [(-point_mass::BOUND, point_mass::BOUND); 2],
                label: "point position",
            },
            TaskKind::Door => SliceAxes {
                index: [0, 1],
                range: [
                    (door::WORKSPACE_X[0], door::WORKSPACE_X[1]),
                    (door::WORKSPACE_Y[0], door::WORKSPACE_Y[1]),
                ],
                label: "hand position",
            },
            TaskKind::Peg => SliceAxes {
                index: [4, 6],
                range: [(-peg::RIM_X, peg::RIM_X), (0.0, 0.3)],
                label: "peg head position",
            },
            TaskKind::Minitaur => SliceAxes {
                // base x against the sine of half the pitch: upright in the middle row
                index: [28, 25],
                range: [(-minitaur::PEN_X, minitaur::PEN_X), (-1.0, 1.0)],
                label: "base x (horizontal) and sin(pitch/2) (vertical)",
            },
        }
    }
}

fn unreachable_scene() -> Scene {
    Scene {
        bounds: [-1.0, -1.0, 1.0, 1.0],
        shapes: Vec::new(),
        axes: ["x".into(), "y".into()],
    }
}

fn tabletop_scene(s: &[f32], goal: Option<&[f32]>) -> Scene {
    let wall = tabletop_physics::WALL;
    let mut shapes = Vec::new();
    for (c, h) in tabletop_physics::WALL_BOXES {
        shapes.push(rect(c, h, 0.0, Role::Static));
    }
    if let Some(g) = goal {
        shapes.push(circle([g[2], g[3]], tabletop::SUCCESS_RADIUS, Role::Goal));
    }
    shapes.push(circle(
        [s[2], s[3]],
        tabletop_physics::MUG_RADIUS,
        Role::Body,
    ));
    shapes.push(circle(
        [s[0], s[1]],
        tabletop_physics::GRIPPER_RADIUS,
        Role::Effector,
    ));
    Scene {
        bounds: [-wall - 0.2, -wall - 0.2, wall + 0.2, wall + 0.2],
        shapes,
        axes: ["x".into(), "y".into()],
    }
}

fn point_mass_scene(s: &[f32], goal: Option<&[f32]>) -> Scene {
    let b = point_mass::BOUND;
    let mut shapes = Vec::new();
    if let Some(g) = goal {
        shapes.push(circle([g[0], g[1]], point_mass::SUCCESS_RADIUS, Role::Goal));
    }
    shapes.push(circle([s[0], s[1]], 0.04, Role::Effector));
    Scene {
        bounds: [-b - 0.1, -b - 0.1, b + 0.1, b + 0.1],
        shapes,
        axes: ["x".into(), "y".into()],
    }
}

/// The door's three colliders at angle `theta`.
fn door_shapes(theta: f32, role: Role, out: &mut Vec<Shape>) {
    for (c, h) in [door::PANEL, door::POST, door::BAR] {
        out.push(rect(door::door_point(theta, c), h, theta, role));
    }
}

fn door_scene(s: &[f32], goal: Option<&[f32]>) -> Scene {
    let mut shapes = Vec::new();
    for (c, h) in door::SAFE_WALLS {
        shapes.push(rect(c, h, 0.0, Role::Static));
    }
    shapes.push(circle(door::HINGE, 0.012, Role::Static));
    if let Some(g) = goal {
        door_shapes(door::angle_of_handle([g[4], g[5]]), Role::Goal, &mut shapes);
    }
    door_shapes(door::angle_of_handle([s[4], s[5]]), Role::Body, &mut shapes);
    shapes.push(circle([s[0], s[1]], door::HAND_RADIUS, Role::Effector));
    Scene {
        bounds: [-0.55, 0.25, 0.55, 1.1],
        shapes,
        axes: ["x".into(), "y".into()],
    }
}

/// The peg (shaft and knob) with its head at `head` (x, z).
fn peg_shapes(head: [f32; 2], role: Role, out: &mut Vec<Shape>) {
    let centre = [head[0] - peg::HEAD[0], head[1] - peg::HEAD[1]];
    out.push(rect(centre, peg::SHAFT_HALF, 0.0, role));
    let (k, kh) = peg::KNOB;
    out.push(rect([centre[0] + k[0], centre[1] + k[1]], kh, 0.0, role));
}

fn peg_scene(s: &[f32], goal: Option<&[f32]>, slot: peg::Slot) -> Scene {
    let mut shapes = Vec::new();
    for (c, h) in peg::static_boxes(slot) {
        shapes.push(rect(c, h, 0.0, Role::Static));
    }
    if let Some(g) = goal {
        peg_shapes([g[4], g[6]], Role::Goal, &mut shapes);
    }
    peg_shapes([s[4], s[6]], Role::Body, &mut shapes);
    let hand = [s[0], s[2]];
    shapes.push(rect(hand, peg::PALM_HALF, 0.0, Role::Effector));
    let offset = s[3] * peg::FINGER_RANGE[1];
    for side in [-1.0f32, 1.0] {
        shapes.push(rect(
            [hand[0] + side * offset, hand[1] - peg::FINGER_DROP],
            peg::FINGER_HALF,
            0.0,
            Role::Effector,
        ));
    }
    Scene {
        bounds: [-0.62, -0.1, 0.62, 0.55],
        shapes,
        axes: ["x".into(), "z".into()],
    }
}

fn minitaur_scene(m: &minitaur::Minitaur, goal: Option<&[f32]>) -> Scene {
    let mut shapes = Vec::new();
    for (c, h) in minitaur::PEN_BOXES {
        shapes.push(rect(c, h, 0.0, Role::Static));
    }
    if let Some(g) = goal {
        let r = minitaur::SUCCESS_RADIUS;
        shapes.push(rect([g[0], 0.01], [r, 0.01], 0.0, Role::Goal));
        shapes.push(rect(
            [g[0], 0.2],
            [minitaur::BODY_HALF[0], minitaur::BODY_HALF[1]],
            0.0,
            Role::Goal,
        ));
    }
    for (center, half, angle) in m.links() {
        shapes.push(rect(center, half, angle, Role::Body));
    }
    for f in m.feet() {
        shapes.push(circle(f, minitaur::FOOT_RADIUS, Role::Body));
    }
    let b = m.bodies()[0];
    shapes.push(rect(b.pos, minitaur::BODY_HALF, b.angle, Role::Effector));
    let x = b.pos[0].clamp(-minitaur::PEN_X + 0.6, minitaur::PEN_X - 0.6);
    Scene {
        bounds: [x - 0.7, -0.15, x + 0.7, 0.55],
        shapes,
        axes: ["x".into(), "y".into()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::RewardType;

    #[test]
    fn every_task_has_a_scene_with_its_goal_ghost() {
        for kind in [
            TaskKind::Tabletop,
            TaskKind::TabletopPhysics,
            TaskKind::PointMass,
            TaskKind::Door,
            TaskKind::Peg,
            TaskKind::Minitaur,
        ] {
            let t = ContinuousTask::new(kind, RewardType::Dense);
            let g = t.goal_states()[0].clone();
            let plain = Scene::of(&t, None);
            let with = Scene::of(&t, Some(&g));
            assert!(
                !plain.shapes.iter().any(|s| s.role == Role::Goal),
                "{kind:?}"
            );
            assert!(with.shapes.iter().any(|s| s.role == Role::Goal), "{kind:?}");
            assert!(
                with.shapes.iter().any(|s| s.role == Role::Effector),
                "{kind:?}"
            );
            let [x0, y0, x1, y1] = with.bounds;
            assert!(x1 > x0 && y1 > y0);
            let axes = Scene::slice_axes(kind);
            let d = t.dims().obs;
            assert!(axes.index.iter().all(|&i| i < d), "{kind:?}");
            // The tracked point is inside the view, and it is the centre of a body shape.
            let p = Scene::tracked_point(&t);
            assert!(
                p[0] > x0 && p[0] < x1 && p[1] > y0 && p[1] < y1,
                "{kind:?} {p:?}"
            );
            let on_a_body = with.shapes.iter().any(|s| match s.geometry {
                Geometry::Circle { center, .. } | Geometry::Rect { center, .. } => {
                    s.role != Role::Goal
                        && s.role != Role::Static
                        && (center[0] - p[0]).abs() < 0.2
                        && (center[1] - p[1]).abs() < 0.2
                }
            });
            assert!(on_a_body, "{kind:?} {p:?}");
        }
    }

    #[test]
    fn the_door_ghost_is_the_closed_door() {
        let t = ContinuousTask::new(TaskKind::Door, RewardType::Sparse);
        let s = Scene::of(&t, Some(&door::GOAL_STATE));
        let ghost: Vec<f32> = s
            .shapes
            .iter()
            .filter(|s| s.role == Role::Goal)
            .map(|s| match s.geometry {
                Geometry::Rect { angle, .. } => angle,
                Geometry::Circle { .. } => f32::NAN,
            })
            .collect();
        assert_eq!(ghost.len(), 3);
        assert!(ghost.iter().all(|a| a.abs() < 1e-3), "{ghost:?}");
    }
}
