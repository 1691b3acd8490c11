//! `Door`: Door2D, the rapier2d slice at z = 0.10 of EARL's Sawyer-Door
//! (`earl_benchmark/envs/sawyer_door.py`).
//!
//! * **Door**: a dynamic body (0.2 kg) with its origin at the hinge H = (−0.085, 0.85),
//!   angle θ, on a revolute joint with limits [−1.4, 0] (0 = closed). The hinge damping
//!   of 2 N·m·s/rad is a force-based velocity motor (target 0, factor 2, max 100); there
//!   is **no spring**, so the door stays where it is left. Colliders in the door frame
//!   (u along the panel, v normal): panel, post and bar ([`PANEL`], [`POST`], [`BAR`]);
//!   between the bar and the panel is the pocket, open towards +u. The door collides
//!   with the hand only.
//! * **Safe**: three static walls ([`SAFE_WALLS`]) that block the hand only.
//! * **Hand**: a palm disc (r 0.02 m, 0.5 kg, rotation locked, no gravity) joined to a
//!   fixed anchor by a generic joint whose `LIN_X`/`LIN_Y` axes carry force-based position
//!   motors towards the mocap point p* (stiffness 5000 N/m, damping 100 N·s/m, target
//!   velocity Δp*/dt_env, max force 30 N). The mocap accumulates:
//!   `p* ← clip(p* + 0.01·a[0:2], workspace)`.
//! * **Grip**: `grip_open` follows `1 − 0.8·clip(a[2], 0, 1)` as a first-order lag with
//!   τ = 0.05 s (no finger colliders), so the observation keeps EARL's layout.
//! * Control step 12.5 ms = 5 substeps of 2.5 ms (80 Hz), `length_unit` 0.1, 8 solver
//!   iterations.
//!
//! Observation (14) = `[hand_x, hand_y, 0.10, grip_open, handle_x, handle_y, 0.10 | goal(7)]`
//! with the handle point at door-frame (0.376, −0.107). Success, sparse and dense rewards
//! are pure functions of `state ⊕ goal` ([`success`], [`sparse_reward`], [`dense_reward`]).
//!
//! As the rapier tabletop does, the world is rebuilt from the task's plain state at every
//! control step, so the task is a serialisable value and each step a pure function of it.
//! Angles go through rapier's rotation type, which uses `libm` under
//! `enhanced-determinism`, so native and wasm agree bit for bit.
//!
//! [`scripted_demos`] drives it with the seeded waypoint controllers of [`Script`].

use super::Direction;
use super::RewardType;
use super::demos::{DemoSet, DemoTransition, Demos};
use super::hand2d::{dist, mocap_drive, palm_body, tolerance, track};
use super::scripted::{ScriptedSteps, unreached};
use crate::error::Result;
use crate::seed::{Rng, SeedStream};
use rand::Rng as _;
use rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// State width `[hand_x, hand_y, 0.10, grip_open, handle_x, handle_y, 0.10]`.
pub const STATE_DIM: usize = 7;
/// Goal width (a state).
pub const GOAL_DIM: usize = 7;
/// Observation width.
pub const OBS_DIM: usize = STATE_DIM + GOAL_DIM;
/// Action width `(dx, dy, grip)`.
pub const ACTION_DIM: usize = 3;
/// The dropped coordinate (handle height), written as a constant.
pub const Z: f32 = 0.10;
/// Hinge position.
pub const HINGE: [f32; 2] = [-0.085, 0.85];
/// Hinge limits (rad); 0 is closed.
pub const ANGLE_LIMITS: [f32; 2] = [-1.4, 0.0];
/// Hinge damping (N·m·s/rad).
pub const HINGE_DAMPING: f32 = 2.0;
/// Door mass (kg).
pub const DOOR_MASS: f32 = 0.2;
/// Panel collider: door-frame centre and half-extents.
pub const PANEL: ([f32; 2], [f32; 2]) = ([0.185, 0.0], [0.18, 0.01]);
/// Post collider: door-frame centre and half-extents.
pub const POST: ([f32; 2], [f32; 2]) = ([0.33, -0.0525], [0.01, 0.0425]);
/// Bar collider: door-frame centre and half-extents.
pub const BAR: ([f32; 2], [f32; 2]) = ([0.376, -0.107], [0.075, 0.012]);
/// The observed handle point in the door frame.
pub const HANDLE: [f32; 2] = [0.376, -0.107];
/// Safe walls (static): centre and half-extents.
pub const SAFE_WALLS: [([f32; 2], [f32; 2]); 3] = [
    ([-0.104, 0.95], [0.016, 0.106]),
    ([0.304, 0.95], [0.016, 0.106]),
    ([0.1, 1.044], [0.188, 0.012]),
];
/// The safe body position (used by the dense reward's margin).
pub const SAFE_POS: [f32; 2] = [0.1, 0.95];
/// Palm radius (m).
pub const HAND_RADIUS: f32 = 0.02;
/// Palm mass (kg).
pub const HAND_MASS: f32 = 0.5;
/// Home hand position (EARL's (0, 0.40) is 1.2 cm from the bar once z is dropped).
pub const HOME: [f32; 2] = [0.0, 0.35];
/// Mocap workspace: x range.
pub const WORKSPACE_X: [f32; 2] = [-0.5, 0.5];
/// Mocap workspace: y range.
pub const WORKSPACE_Y: [f32; 2] = [0.30, 1.0];
pub use super::hand2d::{
    ACTION_SCALE, CONTROL_DT, DRIVE_DAMPING, DRIVE_MAX_FORCE, DRIVE_STIFFNESS, SUBSTEP_DT, SUBSTEPS,
};
/// Grip lag per control step, `1 − exp(−0.0125/0.05)` (τ = 0.05 s), as a literal so it
/// does not depend on the platform's `exp`.
pub const GRIP_LAG: f32 = 0.221_199_22;
/// Success radius on the handle (m).
pub const SUCCESS_RADIUS: f32 = 0.02;
/// ρ0: θ0 = [`RHO0_ANGLE`] + U(0, [`RHO0_SPREAD`]).
pub const RHO0_ANGLE: f32 = -std::f32::consts::FRAC_PI_3;
/// ρ0 spread (π/20).
pub const RHO0_SPREAD: f32 = std::f32::consts::PI / 20.0;
/// Evaluation horizon (EARL eval_horizon).
pub const EVAL_HORIZON: usize = 300;
/// Steps between interventions (EARL train_horizon).
pub const TRAIN_HORIZON: u64 = 200_000;

/// The initial state (backward goal): hand home, grip open, handle at −π/3.
pub const INITIAL_STATE: [f32; STATE_DIM] = [0.0, 0.35, Z, 1.0, 0.0101, 0.4710, Z];
/// The goal state (door closed); the hand part copies the handle, as in EARL.
pub const GOAL_STATE: [f32; STATE_DIM] = [0.2907, 0.7429, Z, 1.0, 0.2907, 0.7429, Z];

fn v2(p: [f32; 2]) -> Vector {
    Vector::new(p[0], p[1])
}

/// World position of door-frame point `p` at door angle `theta`.
pub fn door_point(theta: f32, p: [f32; 2]) -> [f32; 2] {
    let w = Rotation::new(theta).transform_vector(v2(p));
    [HINGE[0] + w.x, HINGE[1] + w.y]
}

/// Door-frame coordinates of world point `w` at door angle `theta`.
pub fn to_door_frame(theta: f32, w: [f32; 2]) -> [f32; 2] {
    let p = Rotation::new(theta)
        .inverse_transform_vector(Vector::new(w[0] - HINGE[0], w[1] - HINGE[1]));
    [p.x, p.y]
}

/// The door angle whose handle point is nearest `handle` (clamped to the limits).
pub fn angle_of_handle(handle: [f32; 2]) -> f32 {
    let to = Vector::new(handle[0] - HINGE[0], handle[1] - HINGE[1]);
    let theta = Rotation::from_rotation_arc(v2(HANDLE).normalize(), to.normalize()).angle();
    theta.clamp(ANGLE_LIMITS[0], ANGLE_LIMITS[1])
}

/// `success(s', g)`: the handle is within [`SUCCESS_RADIUS`] of the goal's handle.
pub fn success(state: &[f32], goal: &[f32]) -> bool {
    dist([state[4], state[5]], [goal[4], goal[5]]) <= SUCCESS_RADIUS
}

/// Sparse reward `1[success]`.
pub fn sparse_reward(state: &[f32], goal: &[f32]) -> f32 {
    if success(state, goal) { 1.0 } else { 0.0 }
}

/// Dense reward (EARL's override of door-close in `earl_benchmark/envs/sawyer_door.py`, in
/// 2D): `3·tol(‖hand − handle‖, (0, 0.0125), ‖hand_init − handle‖ + 0.1) +
/// 6·tol(‖handle − target‖, (0, 0.05), ‖safe − target‖)`, and 10 once
/// `‖handle − target‖ < 0.05`; `hand_init` = [`HOME`], `safe` = [`SAFE_POS`], target = the
/// goal's handle.
pub fn dense_reward(state: &[f32], goal: &[f32]) -> f32 {
    let hand = [state[0], state[1]];
    let handle = [state[4], state[5]];
    let target = [goal[4], goal[5]];
    let to_target = dist(handle, target);
    if to_target < 0.05 {
        return 10.0;
    }
    let reach = tolerance(dist(hand, handle), 0.0125, dist(HOME, handle) + 0.1);
    let place = tolerance(to_target, 0.05, dist(SAFE_POS, target));
    3.0 * reach + 6.0 * place
}

/// `reward(s', g)` of the given kind.
pub fn reward(kind: RewardType, state: &[f32], goal: &[f32]) -> f32 {
    match kind {
        RewardType::Sparse => sparse_reward(state, goal),
        RewardType::Dense => dense_reward(state, goal),
    }
}

/// Door2D (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Door {
    hand: [f32; 2],
    hand_vel: [f32; 2],
    mocap: [f32; 2],
    angle: f32,
    angvel: f32,
    grip: f32,
    goal: [f32; GOAL_DIM],
    /// Draws ρ0's door angle.
    rho0: Rng,
}

impl Default for Door {
    /// At [`INITIAL_STATE`], at rest, with [`GOAL_STATE`]; ρ0 stream `door/rho0` of seed 0.
    fn default() -> Self {
        Self::new(&SeedStream::new(0))
    }
}

impl Door {
    /// At [`INITIAL_STATE`] with ρ0 draws from stream `door/rho0` of `seeds`.
    pub fn new(seeds: &SeedStream) -> Self {
        let mut d = Self {
            hand: HOME,
            hand_vel: [0.0; 2],
            mocap: HOME,
            angle: 0.0,
            angvel: 0.0,
            grip: 1.0,
            goal: GOAL_STATE,
            rho0: seeds.rng("door/rho0"),
        };
        d.set_state(&INITIAL_STATE);
        d
    }

    /// A ρ0 draw: θ0 = −π/3 + U(0, π/20), hand at home (at rest), grip open; returns the
    /// state.
    pub fn reset_random(&mut self) -> [f32; STATE_DIM] {
        let u: f32 = self.rho0.random();
        self.place(HOME, RHO0_ANGLE + RHO0_SPREAD * u, 1.0);
        self.state()
    }

    /// A ρ0 draw from `rng` instead of the door's own stream (evaluation episodes draw
    /// from the run's `eval` stream, so each episode and each seed gets its own angle).
    pub fn reset_with(&mut self, rng: &mut Rng) -> [f32; STATE_DIM] {
        let u: f32 = rng.random();
        self.place(HOME, RHO0_ANGLE + RHO0_SPREAD * u, 1.0);
        self.state()
    }

    /// Places the hand (clipped to the workspace, mocap on it), the door at the angle
    /// whose handle is nearest `state[4..6]`, and `grip_open = state[3]`, all at rest.
    ///
    /// # Panics
    /// If `state` has fewer than 6 entries.
    pub fn set_state(&mut self, state: &[f32]) {
        let theta = angle_of_handle([state[4], state[5]]);
        self.place([state[0], state[1]], theta, state[3].clamp(0.0, 1.0));
    }

    /// Places hand, door angle and grip at rest.
    pub fn place(&mut self, hand: [f32; 2], angle: f32, grip: f32) {
        self.hand = clip_workspace(hand);
        self.mocap = self.hand;
        self.hand_vel = [0.0; 2];
        self.angle = angle.clamp(ANGLE_LIMITS[0], ANGLE_LIMITS[1]);
        self.angvel = 0.0;
        self.grip = grip;
    }

    /// Replaces the goal.
    pub fn set_goal(&mut self, goal: [f32; GOAL_DIM]) {
        self.goal = goal;
    }

    /// The current goal.
    pub fn goal(&self) -> [f32; GOAL_DIM] {
        self.goal
    }

    /// Door angle θ (rad).
    pub fn angle(&self) -> f32 {
        self.angle
    }

    /// Door angular velocity (rad/s).
    pub fn angvel(&self) -> f32 {
        self.angvel
    }

    /// Hand centre.
    pub fn hand(&self) -> [f32; 2] {
        self.hand
    }

    /// The mocap target p*.
    pub fn mocap(&self) -> [f32; 2] {
        self.mocap
    }

    /// The handle point in the world.
    pub fn handle(&self) -> [f32; 2] {
        door_point(self.angle, HANDLE)
    }

    /// The state part of the observation.
    pub fn state(&self) -> [f32; STATE_DIM] {
        let h = self.handle();
        [self.hand[0], self.hand[1], Z, self.grip, h[0], h[1], Z]
    }

    /// The observation state ⊕ goal.
    pub fn observation(&self) -> [f32; OBS_DIM] {
        let mut o = [0.0; OBS_DIM];
        o[..STATE_DIM].copy_from_slice(&self.state());
        o[STATE_DIM..].copy_from_slice(&self.goal);
        o
    }

    /// Every float of the dynamic state (for digests): hand, hand velocity, mocap, angle,
    /// angular velocity, grip.
    pub fn raw_state(&self) -> [f32; 9] {
        [
            self.hand[0],
            self.hand[1],
            self.hand_vel[0],
            self.hand_vel[1],
            self.mocap[0],
            self.mocap[1],
            self.angle,
            self.angvel,
            self.grip,
        ]
    }

    /// One control step; actions are clipped to `[−1, 1]`, missing entries count as 0.
    pub fn step(&mut self, action: &[f32]) -> [f32; OBS_DIM] {
        let mut a = [0.0f32; ACTION_DIM];
        for (d, &x) in a.iter_mut().zip(action) {
            *d = if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) };
        }
        let old = self.mocap;
        self.mocap = clip_workspace([old[0] + ACTION_SCALE * a[0], old[1] + ACTION_SCALE * a[1]]);
        let target_vel = [
            (self.mocap[0] - old[0]) / CONTROL_DT,
            (self.mocap[1] - old[1]) / CONTROL_DT,
        ];
        let grip_target = 1.0 - 0.8 * a[2].clamp(0.0, 1.0);
        self.grip += (grip_target - self.grip) * GRIP_LAG;
        self.simulate(target_vel);
        self.observation()
    }

    /// One control step of rapier substeps on a world rebuilt from the state: the safety
    /// walls, the hinged door and the mocap-driven hand.
    fn simulate(&mut self, target_vel: [f32; 2]) {
        let mut world = world_with_walls();
        let anchor = world.insert_body(RigidBodyBuilder::fixed());
        let door = self.insert_door(&mut world, anchor);
        let (hand, _) = world.insert(
            palm_body(self.hand, self.hand_vel),
            ColliderBuilder::ball(HAND_RADIUS)
                .mass(HAND_MASS)
                .friction(0.5)
                .collision_groups(HAND_CONTACTS),
        );
        world.insert_impulse_joint(anchor, hand, mocap_drive(self.mocap, target_vel));
        for _ in 0..SUBSTEPS {
            world.step();
        }
        if let Some(b) = world.bodies.get(hand) {
            let (p, v) = (b.translation(), b.linvel());
            self.hand = [p.x, p.y];
            self.hand_vel = [v.x, v.y];
        }
        if let Some(b) = world.bodies.get(door) {
            self.angle = b.rotation().angle();
            self.angvel = b.angvel();
        }
    }

    /// The door (panel, post and handle bar, one body) on its damped, limited hinge.
    fn insert_door(&self, world: &mut PhysicsWorld, anchor: RigidBodyHandle) -> RigidBodyHandle {
        let area: f32 = [PANEL, POST, BAR]
            .iter()
            .map(|(_, h)| 4.0 * h[0] * h[1])
            .sum();
        let door = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(v2(HINGE))
                .rotation(self.angle)
                .angvel(self.angvel)
                .can_sleep(false),
        );
        for (c, h) in [PANEL, POST, BAR] {
            world.insert_collider(
                ColliderBuilder::cuboid(h[0], h[1])
                    .translation(v2(c))
                    .density(DOOR_MASS / area)
                    .friction(0.5)
                    .collision_groups(DOOR_CONTACTS),
                Some(door),
            );
        }
        world.insert_impulse_joint(
            anchor,
            door,
            RevoluteJointBuilder::new()
                .local_anchor1(v2(HINGE))
                .local_anchor2(Vector::ZERO)
                .limits(ANGLE_LIMITS)
                .motor_model(MotorModel::ForceBased)
                .motor_velocity(0.0, HINGE_DAMPING)
                .motor_max_force(100.0)
                .contacts_enabled(false),
        );
        door
    }
}

const HAND_GROUP: Group = Group::GROUP_1;
const DOOR_GROUP: Group = Group::GROUP_2;
const SAFE_GROUP: Group = Group::GROUP_3;

/// What each part collides with: the hand touches the door and the safety walls, and they
/// touch the hand only (never each other).
const HAND_CONTACTS: InteractionGroups = InteractionGroups::new(
    HAND_GROUP,
    DOOR_GROUP.union(SAFE_GROUP),
    InteractionTestMode::And,
);
const DOOR_CONTACTS: InteractionGroups =
    InteractionGroups::new(DOOR_GROUP, HAND_GROUP, InteractionTestMode::And);
const SAFE_CONTACTS: InteractionGroups =
    InteractionGroups::new(SAFE_GROUP, HAND_GROUP, InteractionTestMode::And);

/// A gravity-free world with the door's solver settings and the safety walls.
fn world_with_walls() -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::ZERO,
        ..PhysicsWorld::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = SUBSTEP_DT;
    ip.length_unit = 0.1;
    ip.num_solver_iterations = 8;
    for (c, h) in SAFE_WALLS {
        world.insert_collider(
            ColliderBuilder::cuboid(h[0], h[1])
                .translation(v2(c))
                .collision_groups(SAFE_CONTACTS),
            None,
        );
    }
    world
}

fn clip_workspace(p: [f32; 2]) -> [f32; 2] {
    [
        p[0].clamp(WORKSPACE_X[0], WORKSPACE_X[1]),
        p[1].clamp(WORKSPACE_Y[0], WORKSPACE_Y[1]),
    ]
}

/// Episode cap of the scripted controllers (their episodes take about 60–200 steps).
pub const DEMO_MAX_STEPS: usize = 400;
/// Standard deviation of the Gaussian noise on the scripted xy actions.
pub const DEMO_NOISE: f32 = 0.1;
/// A waypoint counts as reached within this distance (m).
const WAYPOINT_TOLERANCE: f32 = 0.01;
/// How the scripts' steps are recorded.
const DEMO_STEPS: ScriptedSteps = ScriptedSteps {
    noise: DEMO_NOISE,
    state_dim: STATE_DIM,
    success,
    reward: sparse_reward,
};

/// Which scripted controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Script {
    /// Close: pre-point, contact point outside the bar, push.
    Close,
    /// Open: around the free edge, into the pocket, pull.
    Open,
}

/// The door-frame waypoints of a script, then its per-step "drive" point (door frame)
/// and the angle bias it is taken at. Opening does not use the first planned numbers
/// (inside point v = −0.05, bias −0.03): with those the 2 cm palm stops 1.3 cm short of
/// the bar's inner face (v = −0.095) and never pulls, so it uses v = −0.06 and −0.06 rad.
fn script_plan(script: Script) -> (&'static [[f32; 2]], [f32; 2], f32) {
    match script {
        Script::Close => (&[[0.376, -0.20], [0.376, -0.149]], [0.376, -0.13], 0.03),
        Script::Open => (
            &[[0.53, -0.25], [0.50, -0.06], [0.40, -0.06]],
            [0.40, -0.06],
            -0.06,
        ),
    }
}

/// Runs a scripted controller from the env's current state with `goal` until the first
/// success: through the waypoints (each re-placed at the current door angle), then every
/// step towards the drive point at θ + 0.03 (close) or θ − 0.06 (open). Noise `N(0, 0.1²)` is added to the xy
/// command, then clipped to `[−1, 1]`; the grip is −1 (open) for closing and +0.5
/// (partly closed) for opening.
///
/// # Errors
/// [`Error::Data`](crate::error::Error::Data) if the episode does not succeed within [`DEMO_MAX_STEPS`].
pub fn scripted_episode(
    env: &mut Door,
    script: Script,
    goal: [f32; GOAL_DIM],
    rng: &mut Rng,
    name: &str,
) -> Result<Vec<DemoTransition>> {
    env.set_goal(goal);
    let (waypoints, drive, bias) = script_plan(script);
    let grip = match script {
        Script::Close => -1.0,
        Script::Open => 0.5,
    };
    let mut next = 0;
    let mut out = Vec::new();
    for _ in 0..DEMO_MAX_STEPS {
        let hand = env.hand();
        while next < waypoints.len()
            && dist(hand, door_point(env.angle(), waypoints[next])) < WAYPOINT_TOLERANCE
        {
            next += 1;
        }
        let w = match waypoints.get(next) {
            Some(&p) => door_point(env.angle(), p),
            None => door_point(env.angle() + bias, drive),
        };
        let obs_step = |a: &[f32]| (env.observation(), env.step(a));
        if DEMO_STEPS.record(&mut out, rng, track(hand, w), grip, obs_step) {
            return Ok(out);
        }
    }
    Err(unreached(
        format!("scripted door demo {name}"),
        DEMO_MAX_STEPS,
    ))
}

/// The start of scripted demo episode `i` of `direction` for `seed`, at rest, with the
/// demo's goal: forward (close) from a ρ0 draw, backward (open) from EARL's reverse-demo
/// start (hand home, grip open, θ ~ U(−π/20, 0)). Also returns the episode's stream
/// (`door/demo/<direction> <i>` of `SeedStream::new(seed)`), which drew θ and then
/// draws the action noise.
pub fn scripted_start(seed: u64, direction: Direction, i: usize) -> (Door, Rng) {
    let seeds = SeedStream::new(seed);
    let mut rng = seeds.rng(&format!("door/demo/{} {i}", direction.as_str()));
    let mut env = Door::new(&seeds);
    let u: f32 = rng.random();
    match direction {
        Direction::Forward => {
            env.place(HOME, RHO0_ANGLE + RHO0_SPREAD * u, 1.0);
            env.set_goal(GOAL_STATE);
        }
        Direction::Backward => {
            env.place(HOME, -RHO0_SPREAD * u, 1.0);
            env.set_goal(INITIAL_STATE);
        }
    }
    (env, rng)
}

/// The seeded scripted demos (EARL's counts): 5 forward episodes (close) and 5 backward
/// episodes (open), each from [`scripted_start`].
///
/// # Errors
/// As [`scripted_episode`].
pub fn scripted_demos(seed: u64) -> Result<DemoSet> {
    let mut set = DemoSet {
        forward: Demos::default(),
        backward: Demos::default(),
    };
    for i in 0..5 {
        for (direction, script, goal) in [
            (Direction::Forward, Script::Close, GOAL_STATE),
            (Direction::Backward, Script::Open, INITIAL_STATE),
        ] {
            let (mut env, mut rng) = scripted_start(seed, direction, i);
            let name = format!("{} {i}", direction.as_str());
            let episode = scripted_episode(&mut env, script, goal, &mut rng, &name)?;
            match direction {
                Direction::Forward => set.forward.push_episode(episode),
                Direction::Backward => set.backward.push_episode(episode),
            }
        }
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn handle_points_match_earl() {
        let c = door_point(0.0, HANDLE);
        assert!(dist(c, [0.2907, 0.7429]) < 1e-3, "{c:?}");
        let o = door_point(RHO0_ANGLE, HANDLE);
        assert!(dist(o, [0.0103, 0.4709]) < 1e-3, "{o:?}");
        assert!((angle_of_handle(c) - 0.0).abs() < 1e-3);
        assert!((angle_of_handle(o) - RHO0_ANGLE).abs() < 1e-3);
        let p = to_door_frame(-0.7, door_point(-0.7, [0.4, -0.05]));
        assert!(dist(p, [0.4, -0.05]) < 1e-5);
    }

    #[test]
    fn rewards_are_pure_functions() {
        assert!(success(&GOAL_STATE, &GOAL_STATE));
        assert!(!success(&INITIAL_STATE, &GOAL_STATE));
        assert_eq!(sparse_reward(&INITIAL_STATE, &INITIAL_STATE), 1.0);
        assert_eq!(dense_reward(&GOAL_STATE, &GOAL_STATE), 10.0);
        let far = dense_reward(&INITIAL_STATE, &GOAL_STATE);
        assert!(far > 0.0 && far < 9.0, "{far}");
        let mut near = INITIAL_STATE;
        (near[0], near[1]) = (near[4], near[5]);
        assert!(dense_reward(&near, &GOAL_STATE) > far);
    }
}
