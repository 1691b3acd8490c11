//! `Minitaur`: Minitaur2D, the sagittal-plane quadruped analog of EARL's Minitaur-Pen
//! (`earl_benchmark/envs/minitaur_gym_env.py`), on rapier2d.
//!
//! * **Ground and pen**: a static ground with its top at y = 0 (friction 1) and two walls
//!   whose inner faces are at x = ±1.5 ([`PEN_X`]), 0.5 m tall, so they collide.
//! * **Body**: a cuboid of half-extents (0.165, 0.035), 5.2 kg (base, rails and motors
//!   lumped), friction 0.8; hips at body-local (±0.21, 0) (front, back).
//! * **Legs** FL, BL, FR, BR, serial: a thigh (0.11 m, 0.1 kg) on a revolute hip and a
//!   shank (0.20 m, 0.1 kg, with a foot ball r = 0.01 of friction 1) on a revolute knee
//!   with flexion limits [0.1, 2.8] rad. Knees point inward ("> <"): the front knees flex
//!   backwards and the back knees forwards, so walking +x and −x are equally hard. Left and
//!   right legs overlap in the plane; legs collide only with the ground and the walls, the
//!   body only with the ground and the walls.
//! * **Leg model action (8)** ∈ [−1, 1]: `a[0:4]` extension of [FL, BL, FR, BR], `a[4:8]`
//!   swing. Swing ψ = (π/4)·a_swing from vertical (positive moves the foot to +x), leg length
//!   ℓ = 0.205 + 0.085·a_ext; two-link IK gives the hip and knee targets ([`leg_ik`]). The
//!   targets are rate-limited to 150 rad/s around the current motor angles.
//! * **Motors**: `motor.py`'s accurate model, every substep ([`motor_torque`]): `pwm =
//!   clip(−1.0·(q − q*) − 0.02·q̇, ±1)`, observed torque `clip(0.0954·pwm·V/0.186, ±5.7)`,
//!   actual torque from the current `(pwm·V − (0.0954 + b)·q̇)/0.186` through the table
//!   [0, 10, …, 60 A] → [0, 1, 1.9, 2.45, 3.0, 3.25, 3.5] N·m, so at most 3.5 N·m; each
//!   joint torque is applied as an equal and opposite pair on child and parent.
//!   **Overheat protection** ([`MinitaurOptions::overheat_protection`], on): a motor whose
//!   actual torque stays above 2.45 N·m for more than 1 s of consecutive substeps is off
//!   until the next reset ([`Minitaur::shutdowns`] counts the firings).
//! * **Reset randomizer** ([`MinitaurOptions::randomize`], on, as EARL): link masses ±20 %,
//!   battery 14.8–16.8 V, motor viscous damping 0–0.01, foot friction 0.8–1.5, drawn at
//!   every reset. The reset spawns the body at y = 0.22 with the neutral leg pose and lets
//!   it settle for 100 substeps under neutral commands, as the original does.
//! * 10 ms control step = 5 substeps of 2 ms (100 Hz), 8 solver iterations, gravity −9.81.
//!
//! Observation (32, EARL's layout) = `[q(8), q̇(8), τ_obs(8), (0, sin φ/2, 0, cos φ/2),
//! base_x, 0 | goal_x, 0]`, joints ordered [FL_hip, FL_knee, BL_hip, BL_knee, FR_hip,
//! FR_knee, BR_hip, BR_knee], φ the pitch. The reward is dense, `2·(−|x − gx| − |y − gy|) −
//! 0.005·|τ_obs·q̇|·0.002`, success is `‖base_xy − goal‖ < 0.1`, and a fall (cos φ < 0.85 or
//! base y < 0.13, [`fallen`]) is never terminal: a robot on its back cannot get up, so it
//! lies there until the next intervention.
//!
//! Forward goals are x ∈ {0.4, 0.2, −0.2, −0.4}; the backward goal is the start x = 0, or,
//! with [`MinitaurOptions::backward_goal_quirk`], one forward goal drawn once per run, as
//! RISC's adapter does (`risc/envs/earl.py` keeps the goal part of one reset observation
//! as the backward goal).
//!
//! As the other rapier tasks, the world is rebuilt from the task's plain state (every
//! body's pose and velocity, the motor state) at every control step, so the task is a
//! serialisable value and each step a pure function of it. Trigonometry goes through
//! `libm`, so native and wasm agree bit for bit. There are no demonstrations (as in EARL);
//! [`trot_action`] is a scripted open-loop trot for tests and for the "oracle" return.

use crate::seed::{Rng, SeedStream};
use rand::Rng as _;
use rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// State width: q(8), q̇(8), τ_obs(8), quaternion(4), base xy(2).
pub const STATE_DIM: usize = 30;
/// Goal width (base xy).
pub const GOAL_DIM: usize = 2;
/// Observation width.
pub const OBS_DIM: usize = STATE_DIM + GOAL_DIM;
/// Action width (leg model: 4 extensions, 4 swings).
pub const ACTION_DIM: usize = 8;
/// Motors (two per leg).
pub const MOTORS: usize = 8;
/// Legs, in the action's order [FL, BL, FR, BR].
pub const LEGS: usize = 4;
/// Body half-extents (m).
pub const BODY_HALF: [f32; 2] = [0.165, 0.035];
/// Body mass (kg): base 3, rails 0.2, motors 2.0.
pub const BODY_MASS: f32 = 5.2;
/// Hip x in the body frame (front legs +, back legs −).
pub const HIP_X: f32 = 0.21;
/// Thigh length (m).
pub const THIGH: f32 = 0.11;
/// Shank length (m), hip-less: knee to foot centre.
pub const SHANK: f32 = 0.20;
/// Link half-width (m).
pub const LINK_HALF_WIDTH: f32 = 0.005;
/// Thigh and shank mass (kg).
pub const LINK_MASS: f32 = 0.1;
/// Foot ball radius (m).
pub const FOOT_RADIUS: f32 = 0.01;
/// Knee flexion limits (rad).
pub const KNEE_LIMITS: [f32; 2] = [0.1, 2.8];
/// Neutral leg length ℓ at zero extension (m).
pub const LEG_NEUTRAL: f32 = 0.205;
/// Leg length per unit extension (m).
pub const LEG_RANGE: f32 = 0.085;
/// Swing per unit action (rad).
pub const SWING_SCALE: f32 = std::f32::consts::FRAC_PI_4;
/// Spawn height of the body centre (m).
pub const SPAWN_Y: f32 = 0.22;
/// Settling substeps after a reset.
pub const SETTLE_SUBSTEPS: usize = 100;
/// Inner faces of the pen walls (m).
pub const PEN_X: f32 = 1.5;
/// Pen wall height (m).
pub const PEN_HEIGHT: f32 = 0.5;
/// The pen's static boxes as (centre, half-extents), in the order they enter the world:
/// the ground (1 m deep, its top at y = 0) and the walls at x = −[`PEN_X`] and +[`PEN_X`]
/// (0.1 m thick). The physics and the playground's scene both read them.
pub const PEN_BOXES: [([f32; 2], [f32; 2]); 3] = [
    ([0.0, -0.5], [PEN_X + 1.0, 0.5]),
    (
        [-(PEN_X + 0.05), 0.5 * PEN_HEIGHT],
        [0.05, 0.5 * PEN_HEIGHT],
    ),
    ([PEN_X + 0.05, 0.5 * PEN_HEIGHT], [0.05, 0.5 * PEN_HEIGHT]),
];
/// Substep length (s).
pub const SUBSTEP_DT: f32 = 0.002;
/// Substeps per control step.
pub const SUBSTEPS: usize = 5;
/// Control step length (s).
pub const CONTROL_DT: f32 = SUBSTEP_DT * SUBSTEPS as f32;
/// Motor command rate limit (rad/s).
pub const MOTOR_VELOCITY_LIMIT: f32 = 150.0;
/// Position gain in pwm units per rad.
pub const MOTOR_KP: f32 = 1.0;
/// Velocity gain in pwm units per rad/s.
pub const MOTOR_KD: f32 = 0.02;
/// Motor torque constant (N·m/A).
pub const TORQUE_CONSTANT: f32 = 0.0954;
/// Motor resistance (Ω).
pub const RESISTANCE: f32 = 0.186;
/// Nominal battery voltage (V).
pub const VOLTAGE: f32 = 16.0;
/// Net voltage clip of the motor driver (V).
pub const VOLTAGE_CLIP: f32 = 50.0;
/// Observed torque clip (N·m).
pub const OBSERVED_TORQUE_LIMIT: f32 = 5.7;
/// Current (A) → torque (N·m) table.
pub const CURRENT_TABLE: [f32; 7] = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0];
/// Torque at [`CURRENT_TABLE`]'s currents (N·m).
pub const TORQUE_TABLE: [f32; 7] = [0.0, 1.0, 1.9, 2.45, 3.0, 3.25, 3.5];
/// Overheat threshold on the actual torque (N·m).
pub const OVERHEAT_TORQUE: f32 = 2.45;
/// Consecutive substeps above [`OVERHEAT_TORQUE`] after which a motor shuts down (1 s).
pub const OVERHEAT_SUBSTEPS: u32 = 500;
/// Success radius on the base position (m).
pub const SUCCESS_RADIUS: f32 = 0.1;
/// Forward goals (base xy).
pub const GOAL_STATES: [[f32; GOAL_DIM]; 4] = [[0.4, 0.0], [0.2, 0.0], [-0.2, 0.0], [-0.4, 0.0]];
/// The start (the backward goal unless the quirk is on).
pub const START: [f32; GOAL_DIM] = [0.0, 0.0];
/// Evaluation horizon (EARL eval_horizon).
pub const EVAL_HORIZON: usize = 1000;
/// Steps between interventions (EARL train_horizon).
pub const TRAIN_HORIZON: u64 = 100_000;

/// Task options (the `[minitaur]` table of a config).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MinitaurOptions {
    /// Shut a motor down until the next reset after 1 s above 2.45 N·m (default true, as
    /// EARL).
    pub overheat_protection: bool,
    /// Draw masses, battery voltage, motor damping and foot friction at every reset
    /// (default true, as EARL).
    pub randomize: bool,
    /// The backward goal is one forward goal drawn once per run instead of the start x = 0,
    /// as RISC's adapter does (default false; `risc/envs/earl.py`).
    pub backward_goal_quirk: bool,
}

impl Default for MinitaurOptions {
    fn default() -> Self {
        Self {
            overheat_protection: true,
            randomize: true,
            backward_goal_quirk: false,
        }
    }
}

/// What the reset randomizer draws.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Physical {
    /// Mass scale of the body and of each link (thigh, shank per leg), in [0.8, 1.2].
    pub mass_scale: [f32; 1 + 2 * LEGS],
    /// Battery voltage (V).
    pub voltage: f32,
    /// Motor viscous damping (N·m·s/rad).
    pub viscous_damping: f32,
    /// Foot friction.
    pub foot_friction: f32,
}

impl Default for Physical {
    /// The nominal robot.
    fn default() -> Self {
        Self {
            mass_scale: [1.0; 1 + 2 * LEGS],
            voltage: VOLTAGE,
            viscous_damping: 0.0,
            foot_friction: 1.0,
        }
    }
}

impl Physical {
    fn draw(rng: &mut Rng) -> Self {
        let mut p = Self::default();
        for m in &mut p.mass_scale {
            *m = rng.random_range(0.8..1.2);
        }
        p.voltage = rng.random_range(14.8..16.8);
        p.viscous_damping = rng.random_range(0.0..0.01);
        p.foot_friction = rng.random_range(0.8..1.5);
        p
    }
}

/// Pose and velocity of one rigid body.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    /// Position of the body origin.
    pub pos: [f32; 2],
    /// Rotation angle (rad, counter-clockwise).
    pub angle: f32,
    /// Linear velocity.
    pub linvel: [f32; 2],
    /// Angular velocity (rad/s).
    pub angvel: f32,
}

/// Leg `k`'s hip x in the body frame and whether its knee flexes positively (front legs).
fn leg_side(k: usize) -> (f32, bool) {
    // [FL, BL, FR, BR]
    if k.is_multiple_of(2) {
        (HIP_X, true)
    } else {
        (-HIP_X, false)
    }
}

/// `p` rotated by `angle` (counter-clockwise), through `libm`.
fn rotate(angle: f32, p: [f32; 2]) -> [f32; 2] {
    let (s, c) = (libm::sinf(angle), libm::cosf(angle));
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// The bodies motor `i` acts between, `(parent, child)` indices into the body list: a hip
/// (even `i`) between the body and the thigh, a knee (odd `i`) between thigh and shank.
fn motor_bodies(i: usize) -> (usize, usize) {
    (if i.is_multiple_of(2) { 0 } else { i }, i + 1)
}

/// Two-link IK: the (hip, knee) joint angles that put leg `k`'s foot at swing `psi` from
/// vertical and distance `len` from the hip, knee pointing inward.
pub fn leg_ik(k: usize, psi: f32, len: f32) -> [f32; 2] {
    let c = ((len * len - THIGH * THIGH - SHANK * SHANK) / (2.0 * THIGH * SHANK)).clamp(-1.0, 1.0);
    let kappa = libm::acosf(c);
    let alpha = libm::atan2f(SHANK * libm::sinf(kappa), THIGH + SHANK * libm::cosf(kappa));
    if leg_side(k).1 {
        [psi - alpha, kappa]
    } else {
        [psi + alpha, -kappa]
    }
}

/// The motor targets of a leg-model action (missing entries count as 0, NaN as 0).
pub fn motor_targets(action: &[f32]) -> [f32; MOTORS] {
    let mut a = [0.0f32; ACTION_DIM];
    for (d, &x) in a.iter_mut().zip(action) {
        *d = if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) };
    }
    let mut q = [0.0; MOTORS];
    for k in 0..LEGS {
        let [h, n] = leg_ik(k, SWING_SCALE * a[4 + k], LEG_NEUTRAL + LEG_RANGE * a[k]);
        q[2 * k] = h;
        q[2 * k + 1] = n;
    }
    q
}

/// `motor.py`'s accurate model: `(actual, observed)` torque of a motor at angle `q` and
/// velocity `qd` commanded to `target`.
pub fn motor_torque(q: f32, qd: f32, target: f32, physical: &Physical) -> (f32, f32) {
    let pwm = (-MOTOR_KP * (q - target) - MOTOR_KD * qd).clamp(-1.0, 1.0);
    let observed = (TORQUE_CONSTANT * pwm * physical.voltage / RESISTANCE)
        .clamp(-OBSERVED_TORQUE_LIMIT, OBSERVED_TORQUE_LIMIT);
    let net = (pwm * physical.voltage - (TORQUE_CONSTANT + physical.viscous_damping) * qd)
        .clamp(-VOLTAGE_CLIP, VOLTAGE_CLIP);
    let current = net / RESISTANCE;
    let actual = interp(current.abs(), &CURRENT_TABLE, &TORQUE_TABLE);
    (if current < 0.0 { -actual } else { actual }, observed)
}

/// `np.interp` on a sorted table (clamped at the ends).
fn interp(x: f32, xs: &[f32], ys: &[f32]) -> f32 {
    if x <= xs[0] {
        return ys[0];
    }
    for i in 1..xs.len() {
        if x <= xs[i] {
            let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            return ys[i - 1] + t * (ys[i] - ys[i - 1]);
        }
    }
    ys[ys.len() - 1]
}

/// The base x of a state.
pub fn base_x(state: &[f32]) -> f32 {
    state[28]
}

/// The pitch φ of a state (from its quaternion).
pub fn pitch(state: &[f32]) -> f32 {
    2.0 * libm::atan2f(state[25], state[27])
}

/// `success(s', g)`: `‖base_xy − goal‖ < 0.1`.
pub fn success(state: &[f32], goal: &[f32]) -> bool {
    let (dx, dy) = (state[28] - goal[0], state[29] - goal[1]);
    (dx * dx + dy * dy).sqrt() < SUCCESS_RADIUS
}

/// The dense reward `2·(−|x − gx| − |y − gy|) − 0.005·|τ_obs·q̇|·0.002`.
pub fn reward(state: &[f32], goal: &[f32]) -> f32 {
    let dot: f32 = (0..MOTORS).map(|i| state[16 + i] * state[8 + i]).sum();
    2.0 * (-(state[28] - goal[0]).abs() - (state[29] - goal[1]).abs()) - 0.005 * dot.abs() * 0.002
}

/// The fall diagnostic on a base pitch φ and height y: cos φ < 0.85 or y < 0.13.
pub fn fallen(pitch: f32, base_y: f32) -> bool {
    libm::cosf(pitch) < 0.85 || base_y < 0.13
}

/// Minitaur2D (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Minitaur {
    /// Body, then thigh and shank of each leg in [FL, BL, FR, BR] order.
    bodies: [BodyState; 1 + 2 * LEGS],
    /// Motor angles, unwrapped (the joint's relative rotation, continuous).
    q: [f32; MOTORS],
    /// Motor velocities.
    qd: [f32; MOTORS],
    /// Observed torques of the last substep.
    torque: [f32; MOTORS],
    /// Consecutive substeps above the overheat torque.
    overheat: [u32; MOTORS],
    /// Motors still on.
    enabled: [bool; MOTORS],
    /// Overheat shutdowns since construction.
    shutdowns: u64,
    physical: Physical,
    options: MinitaurOptions,
    goal: [f32; GOAL_DIM],
    backward_goal: [f32; GOAL_DIM],
    /// Draws the randomizer of [`Minitaur::reset_random`].
    rho0: Rng,
}

impl Default for Minitaur {
    /// Default options, streams of seed 0, reset.
    fn default() -> Self {
        Self::new(MinitaurOptions::default(), &SeedStream::new(0))
    }
}

impl Minitaur {
    /// A robot with `options`, reset (a randomizer draw from stream `minitaur/rho0` of
    /// `seeds` when randomizing) and settled, goal x = 0.4; with the quirk, the backward
    /// goal is drawn from stream `minitaur/backward_goal`.
    pub fn new(options: MinitaurOptions, seeds: &SeedStream) -> Self {
        let backward_goal = if options.backward_goal_quirk {
            let mut r = seeds.rng("minitaur/backward_goal");
            GOAL_STATES[r.random_range(0..GOAL_STATES.len())]
        } else {
            START
        };
        let mut m = Self {
            bodies: [BodyState::default(); 1 + 2 * LEGS],
            q: [0.0; MOTORS],
            qd: [0.0; MOTORS],
            torque: [0.0; MOTORS],
            overheat: [0; MOTORS],
            enabled: [true; MOTORS],
            shutdowns: 0,
            physical: Physical::default(),
            options,
            goal: GOAL_STATES[0],
            backward_goal,
            rho0: seeds.rng("minitaur/rho0"),
        };
        m.reset_random();
        m
    }

    /// The options.
    pub fn options(&self) -> MinitaurOptions {
        self.options
    }

    /// The backward goals (one: the start, or the quirk's forward goal).
    pub fn backward_goal(&self) -> [f32; GOAL_DIM] {
        self.backward_goal
    }

    /// An intervention: a randomizer draw from the task's own stream (if randomizing),
    /// spawn and settle; returns the state.
    pub fn reset_random(&mut self) -> [f32; STATE_DIM] {
        let mut rng = self.rho0.clone();
        let s = self.reset_with(&mut rng);
        self.rho0 = rng;
        s
    }

    /// [`Minitaur::reset_random`] with the randomizer drawing from `rng`.
    pub fn reset_with(&mut self, rng: &mut Rng) -> [f32; STATE_DIM] {
        self.physical = if self.options.randomize {
            Physical::draw(rng)
        } else {
            Physical::default()
        };
        let neutral = motor_targets(&[]);
        self.spawn(0.0, SPAWN_Y, 0.0, neutral);
        self.enabled = [true; MOTORS];
        self.overheat = [0; MOTORS];
        self.torque = [0.0; MOTORS];
        self.simulate(neutral, SETTLE_SUBSTEPS);
        self.state()
    }

    /// Places the robot at rest: body centre (x, y), pitch φ, joint angles `q` (bodies
    /// placed by forward kinematics). Motors and their counters are untouched.
    pub fn spawn(&mut self, x: f32, y: f32, pitch: f32, q: [f32; MOTORS]) {
        let body = BodyState {
            pos: [x, y],
            angle: pitch,
            ..BodyState::default()
        };
        self.bodies[0] = body;
        for k in 0..LEGS {
            let hip_local = [leg_side(k).0, 0.0];
            let h = rotate(pitch, hip_local);
            let hip = [x + h[0], y + h[1]];
            let thigh_angle = pitch + q[2 * k];
            let kn = rotate(thigh_angle, [0.0, -THIGH]);
            let knee = [hip[0] + kn[0], hip[1] + kn[1]];
            self.bodies[1 + 2 * k] = BodyState {
                pos: hip,
                angle: thigh_angle,
                ..BodyState::default()
            };
            self.bodies[2 + 2 * k] = BodyState {
                pos: knee,
                angle: thigh_angle + q[2 * k + 1],
                ..BodyState::default()
            };
        }
        self.q = q;
        self.qd = [0.0; MOTORS];
    }

    /// Places the robot at the pose of `state` (joint angles, pitch, base x), at rest,
    /// with its lowest foot touching the ground; the observed torques are taken from
    /// `state`, the motors are on.
    ///
    /// # Panics
    /// If `state` is shorter than [`STATE_DIM`].
    pub fn set_state(&mut self, state: &[f32]) {
        let mut q = [0.0; MOTORS];
        q.copy_from_slice(&state[..MOTORS]);
        let phi = pitch(state);
        self.spawn(state[28], SPAWN_Y, phi, q);
        let lowest = self
            .feet()
            .iter()
            .map(|f| f[1])
            .fold(f32::INFINITY, f32::min);
        let lift = FOOT_RADIUS + 1e-3 - lowest;
        for b in &mut self.bodies {
            b.pos[1] += lift;
        }
        self.torque.copy_from_slice(&state[16..24]);
        self.enabled = [true; MOTORS];
        self.overheat = [0; MOTORS];
    }

    /// Replaces the goal.
    pub fn set_goal(&mut self, goal: [f32; GOAL_DIM]) {
        self.goal = goal;
    }

    /// The current goal.
    pub fn goal(&self) -> [f32; GOAL_DIM] {
        self.goal
    }

    /// Every body's pose and velocity (body, then thigh and shank per leg).
    pub fn bodies(&self) -> &[BodyState; 1 + 2 * LEGS] {
        &self.bodies
    }

    /// The foot centres in the world, in [FL, BL, FR, BR] order.
    pub fn feet(&self) -> [[f32; 2]; LEGS] {
        std::array::from_fn(|k| {
            let s = self.bodies[2 + 2 * k];
            let f = rotate(s.angle, [0.0, -SHANK]);
            [s.pos[0] + f[0], s.pos[1] + f[1]]
        })
    }

    /// Every link's rod as `(world centre, half-extents, angle)`, thigh then shank per leg
    /// in [FL, BL, FR, BR] order (the colliders of the simulation, for drawing).
    pub fn links(&self) -> [([f32; 2], [f32; 2], f32); 2 * LEGS] {
        std::array::from_fn(|i| {
            let b = self.bodies[1 + i];
            let len = if i.is_multiple_of(2) { THIGH } else { SHANK };
            let mid = rotate(b.angle, [0.0, -0.5 * len]);
            (
                [b.pos[0] + mid[0], b.pos[1] + mid[1]],
                [LINK_HALF_WIDTH, 0.5 * len],
                b.angle,
            )
        })
    }

    /// Base centre.
    pub fn base(&self) -> [f32; 2] {
        self.bodies[0].pos
    }

    /// Base pitch φ (rad).
    pub fn base_pitch(&self) -> f32 {
        self.bodies[0].angle
    }

    /// Whether the robot has fallen ([`fallen`]).
    pub fn is_fallen(&self) -> bool {
        fallen(self.bodies[0].angle, self.bodies[0].pos[1])
    }

    /// Whether it lies on its back (cos φ < 0), from where it cannot get up.
    pub fn is_flipped(&self) -> bool {
        libm::cosf(self.bodies[0].angle) < 0.0
    }

    /// Motors still on.
    pub fn enabled(&self) -> [bool; MOTORS] {
        self.enabled
    }

    /// Overheat shutdowns so far.
    pub fn shutdowns(&self) -> u64 {
        self.shutdowns
    }

    /// The randomizer's current draw.
    pub fn physical(&self) -> Physical {
        self.physical
    }

    /// The state part of the observation.
    pub fn state(&self) -> [f32; STATE_DIM] {
        let mut s = [0.0; STATE_DIM];
        s[..8].copy_from_slice(&self.q);
        s[8..16].copy_from_slice(&self.qd);
        s[16..24].copy_from_slice(&self.torque);
        let half = 0.5 * self.bodies[0].angle;
        s[25] = libm::sinf(half);
        s[27] = libm::cosf(half);
        s[28] = self.bodies[0].pos[0];
        s
    }

    /// The observation state ⊕ goal.
    pub fn observation(&self) -> [f32; OBS_DIM] {
        let mut o = [0.0; OBS_DIM];
        o[..STATE_DIM].copy_from_slice(&self.state());
        o[STATE_DIM..].copy_from_slice(&self.goal);
        o
    }

    /// Every float of the dynamic state (for digests): the bodies, q, q̇, observed torques.
    pub fn raw_state(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(6 * self.bodies.len() + 3 * MOTORS);
        for b in &self.bodies {
            v.extend_from_slice(&[b.pos[0], b.pos[1], b.angle]);
            v.extend_from_slice(&[b.linvel[0], b.linvel[1], b.angvel]);
        }
        v.extend_from_slice(&self.q);
        v.extend_from_slice(&self.qd);
        v.extend_from_slice(&self.torque);
        v
    }

    /// One control step of a leg-model action; returns the observation.
    pub fn step(&mut self, action: &[f32]) -> [f32; OBS_DIM] {
        let mut target = motor_targets(action);
        let limit = MOTOR_VELOCITY_LIMIT * CONTROL_DT;
        for (t, &q) in target.iter_mut().zip(&self.q) {
            *t = t.clamp(q - limit, q + limit);
        }
        self.simulate(target, SUBSTEPS);
        self.observation()
    }

    /// `substeps` rapier substeps towards the motor targets on a world rebuilt from the
    /// state: the pen, the body and four two-link legs, the motors' torques applied before
    /// each substep and the state read back after it.
    fn simulate(&mut self, target: [f32; MOTORS], substeps: usize) {
        let mut world = world_with_pen();
        let mut handles = [RigidBodyHandle::invalid(); 1 + 2 * LEGS];
        handles[0] = world
            .insert(
                body_builder(&self.bodies[0]),
                ColliderBuilder::cuboid(BODY_HALF[0], BODY_HALF[1])
                    .mass(BODY_MASS * self.physical.mass_scale[0])
                    .friction(0.8)
                    .collision_groups(BODY_CONTACTS),
            )
            .0;
        for k in 0..LEGS {
            let (thigh, shank) = self.insert_leg(&mut world, handles[0], k);
            handles[1 + 2 * k] = thigh;
            handles[2 + 2 * k] = shank;
        }
        for _ in 0..substeps {
            let torques = self.motor_torques(&target);
            for (h, &t) in handles.iter().zip(&torques) {
                if let Some(b) = world.bodies.get_mut(*h) {
                    b.reset_torques(false);
                    b.add_torque(t, false);
                }
            }
            world.step();
            self.read_back(&world, &handles);
        }
    }

    /// Leg `k`: the thigh on a hip joint of `body`, the shank (with its foot) on a knee
    /// joint within the knee limits (mirrored for the hind legs); returns both bodies.
    fn insert_leg(
        &self,
        world: &mut PhysicsWorld,
        body: RigidBodyHandle,
        k: usize,
    ) -> (RigidBodyHandle, RigidBodyHandle) {
        let scale = self.physical.mass_scale;
        let (hip_x, front) = leg_side(k);
        let thigh = world
            .insert(
                body_builder(&self.bodies[1 + 2 * k]),
                ColliderBuilder::cuboid(LINK_HALF_WIDTH, 0.5 * THIGH)
                    .translation(Vector::new(0.0, -0.5 * THIGH))
                    .mass(LINK_MASS * scale[1 + 2 * k])
                    .friction(0.8)
                    .collision_groups(LEG_CONTACTS),
            )
            .0;
        let shank_mass = LINK_MASS * scale[2 + 2 * k];
        let shank = world.insert_body(body_builder(&self.bodies[2 + 2 * k]));
        world.insert_collider(
            ColliderBuilder::cuboid(LINK_HALF_WIDTH, 0.5 * SHANK)
                .translation(Vector::new(0.0, -0.5 * SHANK))
                .mass(0.9 * shank_mass)
                .friction(0.8)
                .collision_groups(LEG_CONTACTS),
            Some(shank),
        );
        world.insert_collider(
            ColliderBuilder::ball(FOOT_RADIUS)
                .translation(Vector::new(0.0, -SHANK))
                .mass(0.1 * shank_mass)
                .friction(self.physical.foot_friction)
                .collision_groups(LEG_CONTACTS),
            Some(shank),
        );
        world.insert_impulse_joint(
            body,
            thigh,
            RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(hip_x, 0.0))
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false),
        );
        let limits = if front {
            KNEE_LIMITS
        } else {
            [-KNEE_LIMITS[1], -KNEE_LIMITS[0]]
        };
        world.insert_impulse_joint(
            thigh,
            shank,
            RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(0.0, -THIGH))
                .local_anchor2(Vector::ZERO)
                .limits(limits)
                .contacts_enabled(false),
        );
        (thigh, shank)
    }

    /// One substep's torque on every body from the motor model (each motor's torque on its
    /// child, the reaction on its parent), after the overheat protection's bookkeeping;
    /// records the observed torques.
    fn motor_torques(&mut self, target: &[f32; MOTORS]) -> [f32; 1 + 2 * LEGS] {
        let mut torques = [0.0f32; 1 + 2 * LEGS];
        for (i, &t) in target.iter().enumerate() {
            let (mut actual, observed) = motor_torque(self.q[i], self.qd[i], t, &self.physical);
            self.torque[i] = observed;
            if self.options.overheat_protection && self.enabled[i] {
                if actual.abs() > OVERHEAT_TORQUE {
                    self.overheat[i] += 1;
                } else {
                    self.overheat[i] = 0;
                }
                if self.overheat[i] > OVERHEAT_SUBSTEPS {
                    self.enabled[i] = false;
                    self.shutdowns += 1;
                }
            }
            if !self.enabled[i] {
                actual = 0.0;
            }
            let (parent, child) = motor_bodies(i);
            torques[child] += actual;
            torques[parent] -= actual;
        }
        torques
    }

    fn read_back(&mut self, world: &PhysicsWorld, handles: &[RigidBodyHandle; 1 + 2 * LEGS]) {
        for (s, h) in self.bodies.iter_mut().zip(handles) {
            if let Some(b) = world.bodies.get(*h) {
                let (p, v) = (b.translation(), b.linvel());
                *s = BodyState {
                    pos: [p.x, p.y],
                    angle: b.rotation().angle(),
                    linvel: [v.x, v.y],
                    angvel: b.angvel(),
                };
            }
        }
        for i in 0..MOTORS {
            let (parent, child) = motor_bodies(i);
            let (p, c) = (self.bodies[parent], self.bodies[child]);
            let rel = c.angle - p.angle;
            let d = wrap(rel - self.q[i]);
            self.q[i] += d;
            self.qd[i] = c.angvel - p.angvel;
        }
    }
}

const GROUND_GROUP: Group = Group::GROUP_1;
const BODY_GROUP: Group = Group::GROUP_2;
const LEG_GROUP: Group = Group::GROUP_3;

/// What each part collides with: the body and the legs touch the ground (the pen's boxes)
/// only, never each other.
const GROUND_CONTACTS: InteractionGroups = InteractionGroups::new(
    GROUND_GROUP,
    BODY_GROUP.union(LEG_GROUP),
    InteractionTestMode::And,
);
const BODY_CONTACTS: InteractionGroups =
    InteractionGroups::new(BODY_GROUP, GROUND_GROUP, InteractionTestMode::And);
const LEG_CONTACTS: InteractionGroups =
    InteractionGroups::new(LEG_GROUP, GROUND_GROUP, InteractionTestMode::And);

/// A world with the walker's solver settings and the pen's boxes.
fn world_with_pen() -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, -9.81),
        ..PhysicsWorld::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = SUBSTEP_DT;
    ip.num_solver_iterations = 8;
    for (c, h) in PEN_BOXES {
        world.insert_collider(
            ColliderBuilder::cuboid(h[0], h[1])
                .translation(Vector::new(c[0], c[1]))
                .friction(1.0)
                .collision_groups(GROUND_CONTACTS),
            None,
        );
    }
    world
}

/// A dynamic body at a recorded state.
fn body_builder(b: &BodyState) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .translation(Vector::new(b.pos[0], b.pos[1]))
        .rotation(b.angle)
        .linvel(Vector::new(b.linvel[0], b.linvel[1]))
        .angvel(b.angvel)
        .can_sleep(false)
}

/// `x` wrapped to (−π, π].
fn wrap(x: f32) -> f32 {
    use std::f32::consts::PI;
    let mut y = libm::fmodf(x + PI, 2.0 * PI);
    if y <= 0.0 {
        y += 2.0 * PI;
    }
    y - PI
}

/// Trot frequency (Hz), not the 1.5 Hz first planned: at 1.5 Hz the direction the
/// trot walks flips with the randomizer's foot friction, at 2 Hz it walks the commanded
/// way (0.6–1.3 m in 4 s) on every randomized robot tried.
pub const TROT_HZ: f32 = 2.0;

/// A scripted open-loop trot at time `t` (s) walking towards `direction` (+1 or −1):
/// `a_swing = direction·0.5·sin(2π·f·t + φ_k)`, `a_ext = 0.4·cos(2π·f·t + φ_k)` with
/// f = [`TROT_HZ`], diagonal pairs (FL+BR, BL+FR) in phase.
pub fn trot_action(t: f32, direction: f32) -> [f32; ACTION_DIM] {
    let w = 2.0 * std::f32::consts::PI * TROT_HZ * t;
    let mut a = [0.0; ACTION_DIM];
    // [FL, BL, FR, BR]: FL and BR at phase 0, BL and FR at π.
    for (k, phase) in [0.0, std::f32::consts::PI, std::f32::consts::PI, 0.0]
        .into_iter()
        .enumerate()
    {
        a[k] = 0.4 * libm::cosf(w + phase);
        a[4 + k] = direction * 0.5 * libm::sinf(w + phase);
    }
    a
}

/// The scripted "oracle" of the tests and plots: from a standing start, [`trot_action`]
/// towards the goal until the base is within 3 cm of it, then neutral commands for the rest
/// of the episode (an open-loop trot restarted mid-stride may walk the wrong way, so it
/// never restarts).
#[derive(Clone, Debug, Default)]
pub struct TrotOracle {
    steps: usize,
    arrived: bool,
}

impl TrotOracle {
    /// The action for `state` and `goal`.
    pub fn act(&mut self, state: &[f32], goal: &[f32]) -> [f32; ACTION_DIM] {
        let dx = goal[0] - base_x(state);
        self.arrived |= dx.abs() < 0.03;
        let t = self.steps;
        self.steps += 1;
        if self.arrived {
            [0.0; ACTION_DIM]
        } else {
            trot_action(t as f32 * CONTROL_DT, dx.signum())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_reaches_the_commanded_foot() {
        for k in 0..LEGS {
            for (psi, len) in [(0.0, 0.205), (0.5, 0.12), (-0.7, 0.29)] {
                let [h, n] = leg_ik(k, psi, len);
                let knee = [THIGH * libm::sinf(h), -THIGH * libm::cosf(h)];
                let foot = [
                    knee[0] + SHANK * libm::sinf(h + n),
                    knee[1] - SHANK * libm::cosf(h + n),
                ];
                let want = [len * libm::sinf(psi), -len * libm::cosf(psi)];
                assert!((foot[0] - want[0]).abs() < 1e-5 && (foot[1] - want[1]).abs() < 1e-5);
                // knees point inward: front knees behind the hip-foot line, back ones ahead
                let cross = want[0] * knee[1] - want[1] * knee[0];
                assert_eq!(cross > 0.0, k % 2 == 1, "leg {k} psi {psi} len {len}");
                let flex = n.abs();
                assert!((0.75..2.61).contains(&flex), "{flex}");
            }
        }
    }

    #[test]
    fn motor_model_matches_motor_py() {
        let p = Physical::default();
        // pwm 1 at rest: observed 0.0954·16/0.186 = 8.2 → clipped 5.7; current 86 A → 3.5
        let (a, o) = motor_torque(0.0, 0.0, 2.0, &p);
        assert_eq!(o, OBSERVED_TORQUE_LIMIT);
        assert_eq!(a, 3.5);
        // small error: pwm −0.1, current −8.6 A → −0.86 N·m
        let (a, o) = motor_torque(0.1, 0.0, 0.0, &p);
        assert!((o + 0.820_645).abs() < 1e-4, "{o}");
        assert!((a + 0.860_215).abs() < 1e-4, "{a}");
        // back-EMF opposes motion at zero pwm
        let (a, _) = motor_torque(0.0, 10.0, 0.2, &p);
        assert!(a < 0.0);
        assert_eq!(interp(25.0, &CURRENT_TABLE, &TORQUE_TABLE), 2.175);
        assert_eq!(interp(100.0, &CURRENT_TABLE, &TORQUE_TABLE), 3.5);
    }

    #[test]
    fn rewards_are_pure_functions() {
        let mut s = [0.0f32; STATE_DIM];
        s[27] = 1.0;
        assert_eq!(reward(&s, &[0.4, 0.0]), -0.8);
        assert!(!success(&s, &[0.2, 0.0]));
        s[28] = 0.35;
        assert!(success(&s, &[0.4, 0.0]));
        s[8] = 10.0;
        s[16] = 2.0;
        assert!((reward(&s, &[0.4, 0.0]) - (-0.1 - 0.0002)).abs() < 1e-6);
        assert!(!fallen(0.3, 0.2) && fallen(0.6, 0.2) && fallen(0.0, 0.1));
        assert!((wrap(3.5) - (3.5 - 2.0 * std::f32::consts::PI)).abs() < 1e-6);
    }
}
