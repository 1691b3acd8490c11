//! `TabletopPhysics`: the rapier2d variant of the tabletop (not in the paper: EARL's task has
//! no physics).
//!
//! Same observation, goals, initial state and success as [`super::tabletop`], but the
//! gripper and the mug are bodies that collide, so the mug can be shoved:
//! * top-down, gravity 0; static walls with inner faces at ±3.0;
//! * gripper: dynamic ball r 0.10 m, 1 kg, rotation locked, driven by a velocity servo
//!   each substep, `v = clamp((p* − p)/0.02 s, 4 m/s)` towards `p* = clip(p + Δ, ±2.8)`
//!   with `Δ` the exact task's displacement for the action;
//! * mug: dynamic ball r 0.20 m, 0.5 kg, linear damping 8 s⁻¹, restitution 0, friction 0.5;
//! * grasp (before the move, like the exact task): if `Δ₂ > 0` and the centres are closer
//!   than 0.4, a `FixedJoint` at the current relative pose (contacts off on the joint);
//!   `Δ₂ ≤ 0` removes it;
//! * control step 0.05 s = 10 substeps of 5 ms.
//!
//! The world is rebuilt from the task's state (positions, velocities, grasp) at every
//! control step, so the task is a plain, serialisable value and every step is a pure
//! function of it (bit-identical across clones, checkpoints and `enhanced-determinism`
//! platforms); only contact warm-starting between control steps is dropped.
//!
//! [`scripted_demos`] drives it with a seeded scripted waypoint controller.

use super::demos::{DemoSet, DemoTransition, Demos};
use super::scripted::{ScriptedSteps, unreached};
use super::tabletop::{
    self, ACTION_DIM, GOAL_DIM, GOAL_STATES, GRASP_RADIUS, INITIAL_STATE, MOVE_DISTANCE, OBS_DIM,
    STATE_DIM,
};
use crate::error::Result;
use crate::seed::SeedStream;
use rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// Inner face of the walls.
pub const WALL: f32 = 3.0;
/// The four static walls as (centre, half-extents), in the order they enter the world
/// (+x, −x, +y, −y): 1 m thick, their inner faces at ±[`WALL`]. The physics and the
/// playground's scene both read them.
pub const WALL_BOXES: [([f32; 2], [f32; 2]); 4] = [
    ([WALL + 0.5, 0.0], [0.5, WALL + 1.0]),
    ([-WALL - 0.5, 0.0], [0.5, WALL + 1.0]),
    ([0.0, WALL + 0.5], [WALL + 1.0, 0.5]),
    ([0.0, -WALL - 0.5], [WALL + 1.0, 0.5]),
];
/// Servo targets are clipped to `[−TARGET_BOUND, TARGET_BOUND]²`.
pub const TARGET_BOUND: f32 = 2.8;
/// Gripper radius (m).
pub const GRIPPER_RADIUS: f32 = 0.10;
/// Mug radius (m).
pub const MUG_RADIUS: f32 = 0.20;
/// Substeps per control step.
pub const SUBSTEPS: usize = 10;
/// Substep length (s).
pub const SUBSTEP_DT: f32 = 0.005;
/// Servo time constant (s).
pub const SERVO_TAU: f32 = 0.02;
/// Servo speed limit (m/s).
pub const SERVO_MAX_SPEED: f32 = 4.0;

/// The rapier2d tabletop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TabletopPhysics {
    grip: [f32; 2],
    grip_vel: [f32; 2],
    mug: [f32; 2],
    mug_vel: [f32; 2],
    /// Mug centre relative to the gripper while held.
    grasp: Option<[f32; 2]>,
    goal: [f32; GOAL_DIM],
}

impl Default for TabletopPhysics {
    /// At the initial state, at rest, with the first goal state.
    fn default() -> Self {
        let mut t = Self {
            grip: [0.0; 2],
            grip_vel: [0.0; 2],
            mug: [0.0; 2],
            mug_vel: [0.0; 2],
            grasp: None,
            goal: GOAL_STATES[0],
        };
        t.set_state(&INITIAL_STATE);
        t
    }
}

fn v2(p: [f32; 2]) -> Vector {
    Vector::new(p[0], p[1])
}

impl TabletopPhysics {
    /// Back to [`INITIAL_STATE`] at rest, nothing held, with `goal`.
    pub fn reset(&mut self, goal: [f32; GOAL_DIM]) -> [f32; OBS_DIM] {
        self.set_state(&INITIAL_STATE);
        self.goal = goal;
        self.observation()
    }

    /// Places the bodies (at rest) at a state `[grip_x, grip_y, mug_x, mug_y, att, att]`;
    /// held iff the first flag is `0`. Positions are clipped so the bodies fit inside the
    /// walls.
    ///
    /// # Panics
    /// If `state` has fewer than 5 entries.
    pub fn set_state(&mut self, state: &[f32]) {
        let g = WALL - GRIPPER_RADIUS;
        let m = WALL - MUG_RADIUS;
        self.grip = [state[0].clamp(-g, g), state[1].clamp(-g, g)];
        self.mug = [state[2].clamp(-m, m), state[3].clamp(-m, m)];
        self.grip_vel = [0.0; 2];
        self.mug_vel = [0.0; 2];
        self.grasp =
            (state[4] == 0.0).then(|| [self.mug[0] - self.grip[0], self.mug[1] - self.grip[1]]);
    }

    /// Replaces the goal part of the observation.
    pub fn set_goal(&mut self, goal: [f32; GOAL_DIM]) {
        self.goal = goal;
    }

    /// The current goal.
    pub fn goal(&self) -> [f32; GOAL_DIM] {
        self.goal
    }

    /// Whether the mug is held.
    pub fn attached(&self) -> bool {
        self.grasp.is_some()
    }

    /// The state part of the observation (same layout as the exact task).
    pub fn state(&self) -> [f32; STATE_DIM] {
        let flag = if self.attached() { 0.0 } else { -1.0 };
        [
            self.grip[0],
            self.grip[1],
            self.mug[0],
            self.mug[1],
            flag,
            flag,
        ]
    }

    /// The observation state ⊕ goal.
    pub fn observation(&self) -> [f32; OBS_DIM] {
        let mut o = [0.0; OBS_DIM];
        o[..STATE_DIM].copy_from_slice(&self.state());
        o[STATE_DIM..].copy_from_slice(&self.goal);
        o
    }

    /// One control step (see the module docs); missing action entries count as 0.
    pub fn step(&mut self, action: &[f32]) -> [f32; OBS_DIM] {
        let mut delta = [0.0f32; ACTION_DIM];
        for (d, &a) in delta.iter_mut().zip(action) {
            let a = f64::from(a).clamp(-1.0, 1.0);
            *d = (-MOVE_DISTANCE + (a + 1.0) * 0.5 * (2.0 * MOVE_DISTANCE)) as f32;
        }
        if delta[2] > 0.0 {
            if self.grasp.is_none() {
                let rel = [self.mug[0] - self.grip[0], self.mug[1] - self.grip[1]];
                if f64::from((rel[0] * rel[0] + rel[1] * rel[1]).sqrt()) < GRASP_RADIUS {
                    self.grasp = Some(rel);
                }
            }
        } else {
            self.grasp = None;
        }
        let target = [
            (self.grip[0] + delta[0]).clamp(-TARGET_BOUND, TARGET_BOUND),
            (self.grip[1] + delta[1]).clamp(-TARGET_BOUND, TARGET_BOUND),
        ];
        self.simulate(target);
        self.observation()
    }

    fn simulate(&mut self, target: [f32; 2]) {
        let mut world = PhysicsWorld {
            gravity: Vector::ZERO,
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = SUBSTEP_DT;
        for (c, h) in WALL_BOXES {
            world.insert_collider(
                ColliderBuilder::cuboid(h[0], h[1])
                    .translation(Vector::new(c[0], c[1]))
                    .friction(0.5)
                    .restitution(0.0),
                None,
            );
        }
        let (grip, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(v2(self.grip))
                .linvel(v2(self.grip_vel))
                .lock_rotations()
                .can_sleep(false),
            ColliderBuilder::ball(GRIPPER_RADIUS)
                .mass(1.0)
                .friction(0.5)
                .restitution(0.0),
        );
        let (mug, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(v2(self.mug))
                .linvel(v2(self.mug_vel))
                .linear_damping(8.0)
                .lock_rotations()
                .can_sleep(false),
            ColliderBuilder::ball(MUG_RADIUS)
                .mass(0.5)
                .friction(0.5)
                .restitution(0.0),
        );
        if let Some(rel) = self.grasp {
            world.insert_impulse_joint(
                grip,
                mug,
                FixedJointBuilder::new()
                    .local_anchor1(v2(rel))
                    .contacts_enabled(false),
            );
        }
        let goal = v2(target);
        for _ in 0..SUBSTEPS {
            if let Some(b) = world.bodies.get_mut(grip) {
                let mut v = (goal - b.translation()) / SERVO_TAU;
                let speed = v.length();
                if speed > SERVO_MAX_SPEED {
                    v *= SERVO_MAX_SPEED / speed;
                }
                b.set_linvel(v, true);
            }
            world.step();
        }
        let read = |h: RigidBodyHandle| {
            world
                .bodies
                .get(h)
                .map(|b| {
                    let (p, v) = (b.translation(), b.linvel());
                    ([p.x, p.y], [v.x, v.y])
                })
                .unwrap_or(([0.0; 2], [0.0; 2]))
        };
        (self.grip, self.grip_vel) = read(grip);
        (self.mug, self.mug_vel) = read(mug);
    }
}

/// Episode cap of the scripted controller (its episodes take 90–130 steps).
pub const DEMO_MAX_STEPS: usize = 400;
/// Standard deviation of the Gaussian noise on the scripted xy actions.
pub const DEMO_NOISE: f32 = 0.05;
/// How the scripts' steps are recorded.
const DEMO_STEPS: ScriptedSteps = ScriptedSteps {
    noise: DEMO_NOISE,
    state_dim: STATE_DIM,
    success: tabletop::success,
    reward: tabletop::sparse_reward,
};

/// `0.5·unit(d)`, slowed to `‖d‖/0.2` inside the last step so it lands on the waypoint.
fn toward(from: [f32; 2], to: [f32; 2]) -> [f32; 2] {
    let d = [to[0] - from[0], to[1] - from[1]];
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if n < 1e-9 {
        return [0.0; 2];
    }
    let speed = 0.5f32.min(n / MOVE_DISTANCE as f32);
    [speed * d[0] / n, speed * d[1] / n]
}

/// Distance from the gripper centre to the mug centre while held by the scripted
/// controller: just outside contact (0.30), well inside the grasp radius.
pub const DEMO_GRASP_OFFSET: f32 = 0.32;

fn sub(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f32; 2], b: [f32; 2]) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

/// Distance from `c` to the segment `a → b`.
fn segment_distance(a: [f32; 2], b: [f32; 2], c: [f32; 2]) -> f32 {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(c, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
    dot(sub(c, q), sub(c, q)).sqrt()
}

fn unit(v: [f32; 2]) -> [f32; 2] {
    let n = dot(v, v).sqrt().max(1e-6);
    [v[0] / n, v[1] / n]
}

/// Reachable servo targets, with a margin for the scripted controller.
const DEMO_REACH: f32 = 2.75;

fn reachable(p: [f32; 2]) -> bool {
    p[0].abs() <= DEMO_REACH && p[1].abs() <= DEMO_REACH
}

/// The grasp offset `o = mug − grip` the controller holds the mug with: behind the mug
/// (pushing it towards its target) if the grasp point and the gripper's final position
/// `g_m − o` are reachable, else from a side, else from the front.
fn grasp_offset(mug: [f32; 2], mug_goal: [f32; 2]) -> [f32; 2] {
    let u = unit(sub(mug_goal, mug));
    let p = [-u[1], u[0]];
    let k = DEMO_GRASP_OFFSET;
    let candidates = [
        [k * u[0], k * u[1]],
        [k * p[0], k * p[1]],
        [-k * p[0], -k * p[1]],
        [-k * u[0], -k * u[1]],
    ];
    candidates
        .into_iter()
        .find(|o| reachable(sub(mug, *o)) && reachable(sub(mug_goal, *o)))
        .unwrap_or(candidates[0])
}

/// The next waypoint on the way to `w` without touching the mug: `w` itself if the
/// straight path clears the mug, else a point beside the mug, else a step away from it.
fn avoiding_mug(grip: [f32; 2], w: [f32; 2], mug: [f32; 2]) -> [f32; 2] {
    let clear = 0.31;
    if segment_distance(grip, w, mug) >= clear || dot(sub(grip, w), sub(grip, w)) < 0.01 {
        return w;
    }
    let d = unit(sub(w, mug));
    let mut q = [-d[1], d[0]];
    if dot(sub(grip, mug), q) < 0.0 {
        q = [-q[0], -q[1]];
    }
    let side = [
        (mug[0] + 0.7 * q[0] + 0.3 * d[0]).clamp(-DEMO_REACH, DEMO_REACH),
        (mug[1] + 0.7 * q[1] + 0.3 * d[1]).clamp(-DEMO_REACH, DEMO_REACH),
    ];
    if segment_distance(grip, side, mug) >= clear {
        return side;
    }
    let away = unit(sub(grip, mug));
    [grip[0] + 0.3 * away[0], grip[1] + 0.3 * away[1]]
}

/// Runs the scripted waypoint controller from the env's current state towards
/// mug target `mug_goal` (goal `g = [0, 0, mug_goal, −1, −1]`): move, around the mug, to
/// a grasp point [`DEMO_GRASP_OFFSET`] from it (grip −1), grip +1 there (it attaches inside 0.4), carry the
/// mug until `‖m − g_m‖ < 0.05`, release (grip −1) and move the gripper home; the episode
/// ends at the first success. Speed 0.5 (`0.5·unit(w − p)`, slowed inside the last
/// step), noise `N(0, 0.05²)` added to the xy actions, then clipped to `[−1, 1]`.
///
/// # Errors
/// [`Error::Data`](crate::error::Error::Data) if the episode does not succeed within [`DEMO_MAX_STEPS`].
pub fn scripted_episode(
    env: &mut TabletopPhysics,
    goal: [f32; GOAL_DIM],
    rng: &mut crate::seed::Rng,
    name: &str,
) -> Result<Vec<DemoTransition>> {
    env.set_goal(goal);
    let mug_goal = [goal[2], goal[3]];
    let mut placed = false;
    let mut offset: Option<[f32; 2]> = None;
    let mut out = Vec::new();
    for _ in 0..DEMO_MAX_STEPS {
        let s = env.state();
        let (grip, mug) = ([s[0], s[1]], [s[2], s[3]]);
        let dm = dot(sub(mug, mug_goal), sub(mug, mug_goal)).sqrt();
        placed |= env.attached() && dm < 0.05;
        let (xy, g) = if placed {
            (toward(grip, avoiding_mug(grip, [0.0, 0.0], mug)), -1.0)
        } else if env.attached() {
            // Carry: move the gripper so the held mug heads for its target.
            (toward(mug, mug_goal), 1.0)
        } else {
            let o = *offset.get_or_insert_with(|| grasp_offset(mug, mug_goal));
            let w = sub(mug, o);
            let there = dot(sub(grip, w), sub(grip, w)) < 0.08 * 0.08;
            (
                toward(grip, avoiding_mug(grip, w, mug)),
                if there { 1.0 } else { -1.0 },
            )
        };
        let obs_step = |a: &[f32]| (env.observation(), env.step(a));
        if DEMO_STEPS.record(&mut out, rng, xy, g, obs_step) {
            return Ok(out);
        }
    }
    Err(unreached(format!("scripted demo {name}"), DEMO_MAX_STEPS))
}

/// The seeded scripted demos (EARL's counts): 12 forward episodes from the initial state,
/// 3 per goal state (goal `i mod 4`), and 12 backward episodes, backward episode `i`
/// starting at forward episode `i`'s end state with the initial state as goal. Episode
/// streams are `demo/forward/<i>` and `demo/backward/<i>` of `SeedStream::new(seed)`.
///
/// # Errors
/// As [`scripted_episode`].
pub fn scripted_demos(seed: u64) -> Result<DemoSet> {
    let seeds = SeedStream::new(seed);
    let mut set = DemoSet {
        forward: Demos::default(),
        backward: Demos::default(),
    };
    for i in 0..12 {
        let mut env = TabletopPhysics::default();
        let goal = GOAL_STATES[i % GOAL_STATES.len()];
        env.reset(goal);
        let name = format!("forward {i}");
        let f = scripted_episode(
            &mut env,
            goal,
            &mut seeds.rng(&format!("demo/{name}")),
            &name,
        )?;
        set.forward.push_episode(f);
        // Backward from where the forward episode ended, at rest.
        let end = env.state();
        env.set_state(&end);
        let name = format!("backward {i}");
        let b = scripted_episode(
            &mut env,
            INITIAL_STATE,
            &mut seeds.rng(&format!("demo/{name}")),
            &name,
        )?;
        set.backward.push_episode(b);
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pushing_moves_the_mug_and_walls_stop_it() {
        let mut t = TabletopPhysics::default();
        t.set_state(&[2.0, 0.0, 2.35, 0.0, -1.0, -1.0]);
        for _ in 0..20 {
            t.step(&[1.0, 0.0, -1.0]);
        }
        let s = t.state();
        assert!(s[2] > 2.5, "pushed: {s:?}");
        assert!(s[2] <= WALL - MUG_RADIUS + 0.02, "inside the wall: {s:?}");
        assert!(!t.attached());
    }

    #[test]
    fn grasp_carries_the_mug() {
        let mut t = TabletopPhysics::default();
        t.set_state(&[2.2, 0.0, 2.5, 0.0, -1.0, -1.0]);
        let mut o = t.step(&[-0.5, 0.0, 1.0]);
        for _ in 0..10 {
            o = t.step(&[-0.5, 0.0, 1.0]);
        }
        assert_eq!(o[4], 0.0);
        assert!(o[2] < 2.0, "carried: {o:?}");
        assert!((o[2] - o[0] - 0.3).abs() < 0.05, "offset kept: {o:?}");
    }
}
