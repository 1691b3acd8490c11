//! `Peg`: Peg2D, the rapier2d side slice at y = 0.6 of EARL's Sawyer-Peg
//! (`earl_benchmark/envs/sawyer_peg.py`).
//!
//! x is horizontal and EARL's z is rapier's "up"; gravity is (0, −9.81).
//!
//! * **Table**: static, top at z = 0 over x ∈ [−0.6, 0.6], with 5 cm rim walls whose inner
//!   faces are at x = ±0.55 ([`RIM_X`]), so a peg against a rim keeps its knob in reach.
//! * **Block**: static, x ∈ [−0.40, −0.20], a lower part from the table up to the slot and
//!   an upper part from the slot up to z = 0.20. The slot is centred at z = 0.13 and is
//!   6 cm tall ([`Slot::Standard`], EARL's tunnel) or 4.5 cm ([`Slot::Hard`]); it is open
//!   at both ends.
//! * **Peg**: dynamic, rotation locked (EARL's 1e5 inertia), 0.1 kg, friction 1,
//!   restitution 0: a shaft of half-extents (0.12, 0.015) and a knob of half-extents
//!   (0.01, 0.0175) at local (+0.04, +0.0325). Shaft plus knob is 6.5 cm tall, more than
//!   the slot, so the peg cannot be pushed through the block. The observed `pegHead` is
//!   local (−0.1, 0).
//! * **Hand**: the planar Sawyer of [`super::hand2d`] with fingers: a palm cuboid of half-extents
//!   (0.03, 0.01), 0.5 kg, rotation locked, no gravity, joined to a fixed anchor by a
//!   generic joint whose `LIN_X`/`LIN_Y` axes carry force-based position motors towards the
//!   mocap point p* (stiffness 5000 N/m, damping 100 N·s/m, target velocity Δp*/dt_env,
//!   max force 30 N); `p* ← clip(p* + 0.01·a[0:2], workspace)`. Two fingers (half-extents
//!   (0.005, 0.0175), hanging 0.01–0.045 m below the palm centre) slide on prismatic joints
//!   along world x at offsets s ∈ [0.010, 0.050] m, each driven by a force-based position
//!   motor towards `s* = 0.05 − 0.04·clip(a_grip, 0, 1)` (stiffness 1000 N/m, damping 20,
//!   max force 10 N). `grip_open` = mean(s)/0.05.
//! * **Assisted grasp** (`assist_grasp`, on): a fixed joint palm↔peg at their current
//!   relative pose is inserted when `a_grip > 0`, **both** fingers have an active contact
//!   with the knob with a non-zero impulse, and s ≤ 0.02 for both fingers; it is removed
//!   when `a_grip ≤ 0` or either s > 0.025. The condition is checked after every substep.
//! * Control step 12.5 ms = 5 substeps of 2.5 ms (80 Hz), `length_unit` 0.1, 12 solver
//!   iterations.
//!
//! Observation (14) = `[hand_x, 0.6, hand_z, grip_open, head_x, 0.6, head_z | goal(7)]`.
//! Success, sparse and dense rewards are pure functions of `state ⊕ goal` ([`success`],
//! [`sparse_reward`], [`dense_reward`]).
//!
//! As the door does, the world is rebuilt from the task's plain state at every control
//! step (the weld is part of that state: the peg's offset from the palm), so the task is a
//! serialisable value and each step a pure function of it.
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

/// State width `[hand_x, 0.6, hand_z, grip_open, head_x, 0.6, head_z]`.
pub const STATE_DIM: usize = 7;
/// Goal width (a state).
pub const GOAL_DIM: usize = 7;
/// Observation width.
pub const OBS_DIM: usize = STATE_DIM + GOAL_DIM;
/// Action width `(dx, dz, grip)`.
pub const ACTION_DIM: usize = 3;
/// The dropped coordinate (the hole's centre line), written as a constant.
pub const Y: f32 = 0.6;
/// Gravity (m/s², along −z).
pub const GRAVITY: f32 = -9.81;
/// Table half-extents; its top is at z = 0, centred on x = 0.
pub const TABLE_HALF: [f32; 2] = [0.6, 0.05];
/// Inner faces of the rim walls at x = ±`RIM_X`.
pub const RIM_X: f32 = 0.55;
/// Rim wall height (m).
pub const RIM_HEIGHT: f32 = 0.05;
/// Block x range.
pub const BLOCK_X: [f32; 2] = [-0.40, -0.20];
/// Block top (m).
pub const BLOCK_TOP: f32 = 0.20;
/// Slot centre line (m).
pub const SLOT_CENTRE: f32 = 0.13;
/// Peg mass (kg).
pub const PEG_MASS: f32 = 0.1;
/// Peg shaft half-extents.
pub const SHAFT_HALF: [f32; 2] = [0.12, 0.015];
/// Knob: local centre and half-extents.
pub const KNOB: ([f32; 2], [f32; 2]) = ([0.04, 0.0325], [0.01, 0.0175]);
/// `pegHead` in the peg frame.
pub const HEAD: [f32; 2] = [-0.1, 0.0];
/// Palm half-extents.
pub const PALM_HALF: [f32; 2] = [0.03, 0.01];
/// Palm mass (kg).
pub const HAND_MASS: f32 = 0.5;
/// Finger half-extents.
pub const FINGER_HALF: [f32; 2] = [0.005, 0.0175];
/// Finger centre below the palm centre (the fingers hang 0.01–0.045 m below it).
pub const FINGER_DROP: f32 = 0.0275;
/// Finger mass (kg, each; our choice, small against the palm).
pub const FINGER_MASS: f32 = 0.02;
/// Finger offset range s (m).
pub const FINGER_RANGE: [f32; 2] = [0.010, 0.050];
/// Finger motor stiffness (N/m).
pub const FINGER_STIFFNESS: f32 = 1000.0;
/// Finger motor damping (N·s/m).
pub const FINGER_DAMPING: f32 = 20.0;
/// Finger motor force cap (N).
pub const FINGER_MAX_FORCE: f32 = 10.0;
/// The weld engages only with both fingers at s ≤ this (m).
pub const WELD_ENGAGE_S: f32 = 0.02;
/// The weld is released once a finger opens past this (m).
pub const WELD_RELEASE_S: f32 = 0.025;
/// Home hand position.
pub const HOME: [f32; 2] = [0.0, 0.20];
/// Mocap workspace: x range.
pub const WORKSPACE_X: [f32; 2] = [-0.5, 0.5];
/// Mocap workspace: z range.
pub const WORKSPACE_Z: [f32; 2] = [0.05, 0.5];
pub use super::hand2d::{
    ACTION_SCALE, CONTROL_DT, DRIVE_DAMPING, DRIVE_MAX_FORCE, DRIVE_STIFFNESS, SUBSTEP_DT, SUBSTEPS,
};
/// Success radius on the peg head, in x–z (m).
pub const SUCCESS_RADIUS: f32 = 0.05;
/// ρ0: head x ~ U[−`RHO0_HEAD_X`, `RHO0_HEAD_X`].
pub const RHO0_HEAD_X: f32 = 0.1;
/// Head height of a peg resting on the table.
pub const REST_HEAD_Z: f32 = 0.015;
/// Evaluation horizon (EARL eval_horizon).
pub const EVAL_HORIZON: usize = 200;
/// Steps between interventions (EARL train_horizon).
pub const TRAIN_HORIZON: u64 = 100_000;

/// The head x of EARL's 15 `initial_states` (`earl_benchmark/envs/sawyer_peg.py`).
pub const INITIAL_HEAD_X: [f32; 15] = [
    0.00313, -0.04035, 0.02531, 0.05957, -0.07566, -0.01177, 0.02780, 0.01835, 0.02691, 0.01766,
    0.05602, -0.03951, -0.03217, 0.01266, 0.05077,
];

/// Initial state `i` (backward goal): hand home, grip open, the peg resting with its head
/// at [`INITIAL_HEAD_X`]`[i]`.
///
/// # Panics
/// If `i ≥ 15`.
pub const fn initial_state(i: usize) -> [f32; STATE_DIM] {
    [HOME[0], Y, HOME[1], 1.0, INITIAL_HEAD_X[i], Y, REST_HEAD_Z]
}

/// The goal state (head 6.6 cm inside the slot); the hand part is EARL's.
pub const GOAL_STATE: [f32; STATE_DIM] = [0.0, Y, 0.20, 1.0, -0.27, Y, 0.13];

/// Peg2D's options (the `[peg]` table of a config).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PegOptions {
    /// The slot: `standard` (6 cm, EARL's, default) or `hard` (4.5 cm).
    pub slot: Slot,
    /// The contact-gated weld grasp (default true); false: only friction holds the peg.
    pub assist_grasp: bool,
}

impl Default for PegOptions {
    fn default() -> Self {
        Self {
            slot: Slot::Standard,
            assist_grasp: true,
        }
    }
}

/// The slot height.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Slot {
    /// 6 cm, EARL's tunnel (1.5 cm clearance above and below the 3 cm shaft).
    #[default]
    Standard,
    /// 4.5 cm, the "hard" option (0.75 cm clearance).
    Hard,
}

impl Slot {
    /// Slot height (m).
    pub fn height(self) -> f32 {
        match self {
            Slot::Standard => 0.06,
            Slot::Hard => 0.045,
        }
    }

    /// Bottom and top of the slot (m).
    pub fn range(self) -> [f32; 2] {
        let h = 0.5 * self.height();
        [SLOT_CENTRE - h, SLOT_CENTRE + h]
    }
}

/// The static colliders (centre, half-extents): table, the two rims, the block's lower and
/// upper parts.
pub fn static_boxes(slot: Slot) -> [([f32; 2], [f32; 2]); 5] {
    let [lo, hi] = slot.range();
    let bx = 0.5 * (BLOCK_X[0] + BLOCK_X[1]);
    let bh = 0.5 * (BLOCK_X[1] - BLOCK_X[0]);
    let rim_half = [0.01, 0.5 * RIM_HEIGHT];
    [
        ([0.0, -TABLE_HALF[1]], TABLE_HALF),
        ([-(RIM_X + rim_half[0]), rim_half[1]], rim_half),
        ([RIM_X + rim_half[0], rim_half[1]], rim_half),
        ([bx, 0.5 * lo], [bh, 0.5 * lo]),
        ([bx, 0.5 * (hi + BLOCK_TOP)], [bh, 0.5 * (BLOCK_TOP - hi)]),
    ]
}

fn v2(p: [f32; 2]) -> Vector {
    Vector::new(p[0], p[1])
}

/// `success(s', g)`: the head is within [`SUCCESS_RADIUS`] of the goal's head (x–z).
pub fn success(state: &[f32], goal: &[f32]) -> bool {
    dist([state[4], state[6]], [goal[4], goal[6]]) <= SUCCESS_RADIUS
}

/// Sparse reward `1[success]`.
pub fn sparse_reward(state: &[f32], goal: &[f32]) -> f32 {
    if success(state, goal) { 1.0 } else { 0.0 }
}

/// The palm position that grasps a peg whose head is at `head`: x = head + 0.14 (over the
/// knob), z = head + 0.063 (the fingers around the knob).
pub fn grasp_point(head: [f32; 2]) -> [f32; 2] {
    [head[0] + KNOB.0[0] - HEAD[0], head[1] + GRASP_DZ]
}

/// Palm height above the peg centre when grasping (palm z 0.078 for a resting peg).
pub const GRASP_DZ: f32 = 0.063;

/// Dense reward, a pure function of `state ⊕ goal` (our design; Meta-World's action-
/// and hidden-state-dependent reward is not ported): 10 at success, else
/// `3·tol(‖hand − grasp_point(head)‖, (0, 0.01), 0.3) + 6·tol(‖head − goal_head‖, (0, 0),
/// 0.3)`, with the weights of the door's dense reward.
pub fn dense_reward(state: &[f32], goal: &[f32]) -> f32 {
    if success(state, goal) {
        return 10.0;
    }
    let hand = [state[0], state[2]];
    let head = [state[4], state[6]];
    let reach = tolerance(dist(hand, grasp_point(head)), 0.01, 0.3);
    let place = tolerance(dist(head, [goal[4], goal[6]]), 0.0, 0.3);
    3.0 * reach + 6.0 * place
}

/// `reward(s', g)` of the given kind.
pub fn reward(kind: RewardType, state: &[f32], goal: &[f32]) -> f32 {
    match kind {
        RewardType::Sparse => sparse_reward(state, goal),
        RewardType::Dense => dense_reward(state, goal),
    }
}

/// Peg2D (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Peg {
    hand: [f32; 2],
    hand_vel: [f32; 2],
    mocap: [f32; 2],
    /// Finger offsets (left, right).
    fingers: [f32; 2],
    /// Finger offset rates (left, right).
    finger_vel: [f32; 2],
    /// Peg centre.
    peg: [f32; 2],
    peg_vel: [f32; 2],
    /// The assisted grasp: the peg centre's offset from the palm centre while welded.
    weld: Option<[f32; 2]>,
    slot: Slot,
    assist_grasp: bool,
    goal: [f32; GOAL_DIM],
    /// Draws ρ0's head x.
    rho0: Rng,
}

impl Default for Peg {
    /// At initial state 0, at rest, with [`GOAL_STATE`]; ρ0 stream `peg/rho0` of seed 0.
    fn default() -> Self {
        Self::new(&SeedStream::new(0))
    }
}

impl Peg {
    /// At initial state 0 with the 6 cm slot, the assisted grasp on, and ρ0 draws from
    /// stream `peg/rho0` of `seeds`.
    pub fn new(seeds: &SeedStream) -> Self {
        let mut p = Self {
            hand: HOME,
            hand_vel: [0.0; 2],
            mocap: HOME,
            fingers: [FINGER_RANGE[1]; 2],
            finger_vel: [0.0; 2],
            peg: [0.0; 2],
            peg_vel: [0.0; 2],
            weld: None,
            slot: Slot::Standard,
            assist_grasp: true,
            goal: GOAL_STATE,
            rho0: seeds.rng("peg/rho0"),
        };
        p.set_state(&initial_state(0));
        p
    }

    /// The same task with another slot height.
    pub fn with_slot(mut self, slot: Slot) -> Self {
        self.slot = slot;
        self
    }

    /// The same task with the assisted grasp on or off (off: only friction holds the peg).
    pub fn with_assist_grasp(mut self, on: bool) -> Self {
        self.assist_grasp = on;
        if !on {
            self.weld = None;
        }
        self
    }

    /// The slot.
    pub fn slot(&self) -> Slot {
        self.slot
    }

    /// The same task with `options` (slot and assisted grasp).
    pub fn with_options(self, options: PegOptions) -> Self {
        self.with_slot(options.slot)
            .with_assist_grasp(options.assist_grasp)
    }

    /// The slot and the assisted grasp.
    pub fn options(&self) -> PegOptions {
        PegOptions {
            slot: self.slot,
            assist_grasp: self.assist_grasp,
        }
    }

    /// A ρ0 draw: head x ~ U[−0.1, 0.1] with the peg resting, hand at home (at rest),
    /// gripper open; returns the state.
    pub fn reset_random(&mut self) -> [f32; STATE_DIM] {
        let u: f32 = self.rho0.random();
        self.place_rho0(u);
        self.state()
    }

    /// A ρ0 draw from `rng` instead of the task's own stream (evaluation episodes draw
    /// from the run's `eval` stream).
    pub fn reset_with(&mut self, rng: &mut Rng) -> [f32; STATE_DIM] {
        let u: f32 = rng.random();
        self.place_rho0(u);
        self.state()
    }

    fn place_rho0(&mut self, u: f32) {
        let head_x = -RHO0_HEAD_X + 2.0 * RHO0_HEAD_X * u;
        self.place(HOME, 1.0, [head_x, REST_HEAD_Z]);
    }

    /// Places the hand (clipped to the workspace, mocap on it), the fingers at
    /// `grip_open = state[3]` and the peg with its head at `(state[4], state[6])`, all at
    /// rest and unwelded.
    ///
    /// # Panics
    /// If `state` has fewer than 7 entries.
    pub fn set_state(&mut self, state: &[f32]) {
        self.place([state[0], state[2]], state[3], [state[4], state[6]]);
    }

    /// Places hand, fingers (`grip_open`, clamped to the finger range) and peg head, at
    /// rest and unwelded.
    pub fn place(&mut self, hand: [f32; 2], grip_open: f32, head: [f32; 2]) {
        self.hand = clip_workspace(hand);
        self.mocap = self.hand;
        self.hand_vel = [0.0; 2];
        let s = (grip_open * FINGER_RANGE[1]).clamp(FINGER_RANGE[0], FINGER_RANGE[1]);
        self.fingers = [s; 2];
        self.finger_vel = [0.0; 2];
        self.peg = [head[0] - HEAD[0], head[1] - HEAD[1]];
        self.peg_vel = [0.0; 2];
        self.weld = None;
    }

    /// Replaces the goal.
    pub fn set_goal(&mut self, goal: [f32; GOAL_DIM]) {
        self.goal = goal;
    }

    /// The current goal.
    pub fn goal(&self) -> [f32; GOAL_DIM] {
        self.goal
    }

    /// Palm centre (x, z).
    pub fn hand(&self) -> [f32; 2] {
        self.hand
    }

    /// The mocap target p*.
    pub fn mocap(&self) -> [f32; 2] {
        self.mocap
    }

    /// Peg centre (x, z).
    pub fn peg(&self) -> [f32; 2] {
        self.peg
    }

    /// Peg velocity.
    pub fn peg_vel(&self) -> [f32; 2] {
        self.peg_vel
    }

    /// `pegHead` (x, z).
    pub fn head(&self) -> [f32; 2] {
        [self.peg[0] + HEAD[0], self.peg[1] + HEAD[1]]
    }

    /// Knob centre (x, z).
    pub fn knob(&self) -> [f32; 2] {
        [self.peg[0] + KNOB.0[0], self.peg[1] + KNOB.0[1]]
    }

    /// Finger offsets s (left, right).
    pub fn fingers(&self) -> [f32; 2] {
        self.fingers
    }

    /// Whether the assisted-grasp weld holds the peg.
    pub fn welded(&self) -> bool {
        self.weld.is_some()
    }

    /// `grip_open` = mean(s)/0.05.
    pub fn grip_open(&self) -> f32 {
        0.5 * (self.fingers[0] + self.fingers[1]) / FINGER_RANGE[1]
    }

    /// The state part of the observation.
    pub fn state(&self) -> [f32; STATE_DIM] {
        let h = self.head();
        [
            self.hand[0],
            Y,
            self.hand[1],
            self.grip_open(),
            h[0],
            Y,
            h[1],
        ]
    }

    /// The observation state ⊕ goal.
    pub fn observation(&self) -> [f32; OBS_DIM] {
        let mut o = [0.0; OBS_DIM];
        o[..STATE_DIM].copy_from_slice(&self.state());
        o[STATE_DIM..].copy_from_slice(&self.goal);
        o
    }

    /// Every float of the dynamic state (for digests): hand, hand velocity, mocap, finger
    /// offsets and rates, peg, peg velocity, and the weld offset (NaN-free: 9 when unwelded).
    pub fn raw_state(&self) -> [f32; 16] {
        let w = self.weld.unwrap_or([9.0; 2]);
        [
            self.hand[0],
            self.hand[1],
            self.hand_vel[0],
            self.hand_vel[1],
            self.mocap[0],
            self.mocap[1],
            self.fingers[0],
            self.fingers[1],
            self.finger_vel[0],
            self.finger_vel[1],
            self.peg[0],
            self.peg[1],
            self.peg_vel[0],
            self.peg_vel[1],
            w[0],
            w[1],
        ]
    }

    /// One control step; actions are clipped to `[−1, 1]`, missing or NaN entries count as
    /// 0.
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
        if a[2] <= 0.0 || !self.assist_grasp {
            self.weld = None;
        }
        self.simulate(target_vel, a[2]);
        self.observation()
    }

    /// One control step of rapier substeps on a world rebuilt from the state: the slot's
    /// static boxes, the peg, the mocap-driven palm and its two fingers, and the assisted
    /// grasp's weld (engaged and released between substeps).
    fn simulate(&mut self, target_vel: [f32; 2], grip: f32) {
        let mut world = world_with_statics(self.slot);
        let anchor = world.insert_body(RigidBodyBuilder::fixed());
        let (peg, knob) = self.insert_peg(&mut world);
        let hand = self.insert_hand(&mut world, anchor, target_vel);
        let fingers = self.insert_fingers(&mut world, hand, grip);
        let scene = PegScene {
            hand,
            peg,
            knob,
            fingers,
        };
        let mut weld = self
            .weld
            .map(|w| world.insert_impulse_joint(hand, peg, weld_joint(w)));
        for _ in 0..SUBSTEPS {
            world.step();
            if self.assist_grasp {
                weld = self.update_weld(&mut world, &scene, grip, weld);
            }
        }
        self.read_back(&world, &scene);
    }

    /// The peg (shaft and knob, one locked-rotation body); returns it and the knob.
    fn insert_peg(&self, world: &mut PhysicsWorld) -> (RigidBodyHandle, ColliderHandle) {
        let area = 4.0 * (SHAFT_HALF[0] * SHAFT_HALF[1] + KNOB.1[0] * KNOB.1[1]);
        let peg_collider = |half: [f32; 2], at: [f32; 2]| {
            ColliderBuilder::cuboid(half[0], half[1])
                .translation(v2(at))
                .density(PEG_MASS / area)
                .friction(1.0)
                .restitution(0.0)
                .collision_groups(PEG_CONTACTS)
        };
        let peg = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(v2(self.peg))
                .linvel(v2(self.peg_vel))
                .lock_rotations()
                .can_sleep(false),
        );
        world.insert_collider(peg_collider(SHAFT_HALF, [0.0, 0.0]), Some(peg));
        let knob = world.insert_collider(peg_collider(KNOB.1, KNOB.0), Some(peg));
        (peg, knob)
    }

    /// The palm, driven towards the mocap target by a force-capped spring-damper per axis.
    fn insert_hand(
        &self,
        world: &mut PhysicsWorld,
        anchor: RigidBodyHandle,
        target_vel: [f32; 2],
    ) -> RigidBodyHandle {
        let (hand, _) = world.insert(
            palm_body(self.hand, self.hand_vel),
            ColliderBuilder::cuboid(PALM_HALF[0], PALM_HALF[1])
                .mass(HAND_MASS)
                .friction(0.5)
                .collision_groups(HAND_CONTACTS),
        );
        world.insert_impulse_joint(anchor, hand, mocap_drive(self.mocap, target_vel));
        hand
    }

    /// The two fingers (left, right), each on a prismatic joint under the palm whose motor
    /// closes them as far as `grip` asks.
    fn insert_fingers(
        &self,
        world: &mut PhysicsWorld,
        hand: RigidBodyHandle,
        grip: f32,
    ) -> [(RigidBodyHandle, ColliderHandle); 2] {
        let s_target = FINGER_RANGE[1] - 0.04 * grip.clamp(0.0, 1.0);
        let mut fingers = [(RigidBodyHandle::invalid(), ColliderHandle::invalid()); 2];
        for (k, side) in [-1.0f32, 1.0].into_iter().enumerate() {
            let at = [
                self.hand[0] + side * self.fingers[k],
                self.hand[1] - FINGER_DROP,
            ];
            fingers[k] = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v2(at))
                    .linvel(Vector::new(
                        self.hand_vel[0] + side * self.finger_vel[k],
                        self.hand_vel[1],
                    ))
                    .lock_rotations()
                    .gravity_scale(0.0)
                    .can_sleep(false),
                ColliderBuilder::cuboid(FINGER_HALF[0], FINGER_HALF[1])
                    .mass(FINGER_MASS)
                    .friction(1.0)
                    .collision_groups(HAND_CONTACTS),
            );
            world.insert_impulse_joint(
                hand,
                fingers[k].0,
                PrismaticJointBuilder::new(Vector::new(side, 0.0))
                    .local_anchor1(Vector::new(0.0, -FINGER_DROP))
                    .local_anchor2(Vector::ZERO)
                    .limits(FINGER_RANGE)
                    .motor_model(MotorModel::ForceBased)
                    .set_motor(s_target, 0.0, FINGER_STIFFNESS, FINGER_DAMPING)
                    .motor_max_force(FINGER_MAX_FORCE)
                    .contacts_enabled(false),
            );
        }
        fingers
    }

    /// The assisted grasp between substeps: releases the weld by [`grasp_releases`], or
    /// welds the peg where it is by [`grasp_engages`]; returns the weld now in place.
    fn update_weld(
        &mut self,
        world: &mut PhysicsWorld,
        scene: &PegScene,
        grip: f32,
        weld: Option<ImpulseJointHandle>,
    ) -> Option<ImpulseJointHandle> {
        let (Some(palm), Some(body)) = (world.bodies.get(scene.hand), world.bodies.get(scene.peg))
        else {
            return weld;
        };
        let (pp, bp) = (palm.translation(), body.translation());
        let fingers = scene.fingers;
        let s = finger_offsets(world, scene.hand, [fingers[0].0, fingers[1].0]);
        match weld {
            Some(j) if grasp_releases(grip, s) => {
                world.remove_impulse_joint(j);
                self.weld = None;
                None
            }
            None if grasp_engages(
                grip,
                s,
                [0, 1].map(|k| pressing(world, fingers[k].1, scene.knob)),
            ) =>
            {
                let offset = [bp.x - pp.x, bp.y - pp.y];
                self.weld = Some(offset);
                Some(world.insert_impulse_joint(scene.hand, scene.peg, weld_joint(offset)))
            }
            _ => weld,
        }
    }

    /// Reads the palm, fingers and peg back into the state after a step.
    fn read_back(&mut self, world: &PhysicsWorld, scene: &PegScene) {
        if let Some(b) = world.bodies.get(scene.hand) {
            let (p, v) = (b.translation(), b.linvel());
            self.hand = [p.x, p.y];
            self.hand_vel = [v.x, v.y];
        }
        let fingers = scene.fingers;
        self.fingers = finger_offsets(world, scene.hand, [fingers[0].0, fingers[1].0]);
        for (k, side) in [-1.0f32, 1.0].into_iter().enumerate() {
            if let Some(f) = world.bodies.get(fingers[k].0) {
                self.finger_vel[k] = side * (f.linvel().x - self.hand_vel[0]);
            }
        }
        if let Some(b) = world.bodies.get(scene.peg) {
            let (p, v) = (b.translation(), b.linvel());
            self.peg = [p.x, p.y];
            self.peg_vel = [v.x, v.y];
        }
    }
}

const HAND_GROUP: Group = Group::GROUP_1;
const PEG_GROUP: Group = Group::GROUP_2;
const STATIC_GROUP: Group = Group::GROUP_3;

/// What each part collides with: the hand (palm and fingers), the peg and the static boxes
/// (`static_boxes`) each touch the other two groups.
const HAND_CONTACTS: InteractionGroups = InteractionGroups::new(
    HAND_GROUP,
    PEG_GROUP.union(STATIC_GROUP),
    InteractionTestMode::And,
);
const PEG_CONTACTS: InteractionGroups = InteractionGroups::new(
    PEG_GROUP,
    HAND_GROUP.union(STATIC_GROUP),
    InteractionTestMode::And,
);
const STATIC_CONTACTS: InteractionGroups = InteractionGroups::new(
    STATIC_GROUP,
    HAND_GROUP.union(PEG_GROUP),
    InteractionTestMode::And,
);

/// The handles of one step's bodies.
struct PegScene {
    hand: RigidBodyHandle,
    peg: RigidBodyHandle,
    knob: ColliderHandle,
    fingers: [(RigidBodyHandle, ColliderHandle); 2],
}

/// A world with the peg task's solver settings and the slot's static boxes.
fn world_with_statics(slot: Slot) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, GRAVITY),
        ..PhysicsWorld::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = SUBSTEP_DT;
    ip.length_unit = 0.1;
    ip.num_solver_iterations = 12;
    // Dynamic–dynamic contacts as stiff as rapier's static ones (60 Hz instead of 30):
    // the squeezed knob then sinks about 1 mm into the fingers instead of 2.
    ip.contact_softness = ip.static_contact_softness;
    for (c, h) in static_boxes(slot) {
        world.insert_collider(
            ColliderBuilder::cuboid(h[0], h[1])
                .translation(v2(c))
                .friction(0.5)
                .collision_groups(STATIC_CONTACTS),
            None,
        );
    }
    world
}

/// The weld of the assisted grasp: the peg fixed to the palm at `offset`.
fn weld_joint(offset: [f32; 2]) -> FixedJointBuilder {
    FixedJointBuilder::new()
        .local_anchor1(v2(offset))
        .local_anchor2(Vector::ZERO)
        .contacts_enabled(false)
}

/// The assisted grasp's engage rule: `a_grip > 0`, both fingers at s ≤ 0.02 and
/// **both** pressing the knob (`on_knob`: an active contact with a non-zero impulse).
pub fn grasp_engages(grip: f32, s: [f32; 2], on_knob: [bool; 2]) -> bool {
    grip > 0.0 && s.iter().all(|&x| x <= WELD_ENGAGE_S) && on_knob.iter().all(|&c| c)
}

/// The assisted grasp's release rule: `a_grip ≤ 0` or either finger at s > 0.025.
pub fn grasp_releases(grip: f32, s: [f32; 2]) -> bool {
    grip <= 0.0 || s.iter().any(|&x| x > WELD_RELEASE_S)
}

/// The finger offsets s (left, right) from the bodies' x positions.
fn finger_offsets(
    world: &PhysicsWorld,
    hand: RigidBodyHandle,
    f: [RigidBodyHandle; 2],
) -> [f32; 2] {
    let x = |h| world.bodies.get(h).map(|b| b.translation().x);
    match (x(hand), x(f[0]), x(f[1])) {
        (Some(p), Some(l), Some(r)) => [p - l, r - p],
        _ => [FINGER_RANGE[1]; 2],
    }
}

/// Whether collider `a` has an active contact with `b` that carries a non-zero impulse.
fn pressing(world: &PhysicsWorld, a: ColliderHandle, b: ColliderHandle) -> bool {
    world
        .contact_pair(a, b)
        .is_some_and(|p| p.has_any_active_contact() && p.total_impulse_magnitude() > 0.0)
}

fn clip_workspace(p: [f32; 2]) -> [f32; 2] {
    [
        p[0].clamp(WORKSPACE_X[0], WORKSPACE_X[1]),
        p[1].clamp(WORKSPACE_Z[0], WORKSPACE_Z[1]),
    ]
}

/// Episode cap of the scripted controllers (their episodes take about 45–85 steps).
pub const DEMO_MAX_STEPS: usize = 300;
/// Standard deviation of the Gaussian noise on the scripted xz actions.
pub const DEMO_NOISE: f32 = 0.1;
/// How the scripts' steps are recorded.
const DEMO_STEPS: ScriptedSteps = ScriptedSteps {
    noise: DEMO_NOISE,
    state_dim: STATE_DIM,
    success,
    reward: sparse_reward,
};
/// Steps the scripts hold the gripper closed before moving.
pub const CLOSE_STEPS: usize = 8;
/// Palm height while carrying the peg through the slot (the peg centre at 0.13).
pub const INSERT_Z: f32 = 0.193;

/// Which scripted controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Script {
    /// Insert: over the knob, descend, close, lift, push −x into the slot.
    Insert,
    /// Remove: over the knob of the inserted peg, descend, close, pull +x, carry over the
    /// goal's head x and lower it onto the table.
    Remove,
}

/// One phase of a script.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Over the knob (the current grasp x) at this palm height, within 1 cm.
    Above(f32),
    /// To the grasp point of the peg where it is now, within 3 mm.
    Grasp,
    /// Close the gripper and hold the position for this many more steps.
    Close(usize),
    /// Up or down to this palm height over the held x, within 5 mm.
    Lift(f32),
    /// Pull +x at the held height until the head x reaches the value.
    PullTo(f32),
    /// Over this palm x at the held height, within 5 mm.
    Carry(f32),
    /// Towards the point every step until the episode succeeds.
    Drive([f32; 2]),
}

/// Runs a scripted controller from the env's current state with `goal` until the first
/// success. Noise `N(0, 0.1²)` is added to the xz command, then clipped to `[−1, 1]`; the
/// grip is −1 (open; +0.5, half closed, for removing) until the close phase and +1 from
/// then on.
///
/// Insert: over the knob at z 0.15; descend to the grasp point (knob x, head z + 0.063)
/// within 3 mm; close for 8 steps; lift to palm z 0.193; drive −x at that height.
/// Remove: over the knob at z 0.25; descend to the grasp point; close for 8 steps; pull +x
/// until head x ≥ −0.17; carry over the goal's head x (palm x = x_g + 0.14); drive down to
/// the resting grasp height there.
///
/// # Errors
/// [`Error::Data`](crate::error::Error::Data) if the episode does not succeed within [`DEMO_MAX_STEPS`].
pub fn scripted_episode(
    env: &mut Peg,
    script: Script,
    goal: [f32; GOAL_DIM],
    rng: &mut Rng,
    name: &str,
) -> Result<Vec<DemoTransition>> {
    env.set_goal(goal);
    let goal_grasp = grasp_point([goal[4], REST_HEAD_Z]);
    let mut plan: Vec<Phase> = match script {
        Script::Insert => vec![
            Phase::Above(0.15),
            Phase::Grasp,
            Phase::Close(CLOSE_STEPS),
            Phase::Lift(INSERT_Z),
            Phase::Drive([WORKSPACE_X[0], INSERT_Z]),
        ],
        Script::Remove => vec![
            Phase::Above(0.25),
            Phase::Grasp,
            Phase::Close(CLOSE_STEPS),
            Phase::PullTo(-0.17),
            Phase::Carry(goal_grasp[0]),
            Phase::Drive(goal_grasp),
        ],
    };
    let mut next = 0;
    // Removing reaches down next to the block top, so the fingers approach half closed
    // (s* = 0.03: 1.5 cm clearance either side of the knob, the outer faces 3.5 cm out).
    let mut grip = match script {
        Script::Insert => -1.0f32,
        Script::Remove => 0.5,
    };
    let mut hold = env.hand();
    let mut out = Vec::new();
    for _ in 0..DEMO_MAX_STEPS {
        let hand = env.hand();
        let target = |phase: &Phase, hold: [f32; 2]| {
            let grasp = grasp_point(env.head());
            match *phase {
                Phase::Above(z) => ([grasp[0], z], 0.01),
                Phase::Grasp => (grasp, 0.003),
                Phase::Close(_) => (hold, 0.0),
                Phase::Lift(z) => ([hold[0], z], 0.005),
                Phase::PullTo(_) => ([hand[0] + 0.05, hold[1]], 0.0),
                Phase::Carry(x) => ([x, hold[1]], 0.005),
                Phase::Drive(w) => (w, 0.0),
            }
        };
        while let Some(phase) = plan.get(next) {
            let (w, tol) = target(phase, hold);
            let done = match *phase {
                Phase::Close(n) => n == 0,
                Phase::PullTo(x) => env.head()[0] >= x,
                Phase::Drive(_) => false,
                _ => dist(hand, w) < tol,
            };
            if !done {
                break;
            }
            next += 1;
            hold = hand;
        }
        let w = match plan.get_mut(next) {
            Some(Phase::Close(n)) => {
                grip = 1.0;
                *n -= 1;
                hold
            }
            Some(phase) => target(phase, hold).0,
            None => hand,
        };
        let obs_step = |a: &[f32]| (env.observation(), env.step(a));
        if DEMO_STEPS.record(&mut out, rng, track(hand, w), grip, obs_step) {
            return Ok(out);
        }
    }
    Err(unreached(
        format!("scripted peg demo {name}"),
        DEMO_MAX_STEPS,
    ))
}

/// The goal of backward demo `i`: `initial_states[i mod 15]`.
pub fn backward_demo_goal(i: usize) -> [f32; GOAL_DIM] {
    initial_state(i % INITIAL_HEAD_X.len())
}

/// The start of scripted demo episode `i` of `direction` for `seed`, at rest, with the
/// demo's goal: forward (insert) from a ρ0 draw with [`GOAL_STATE`]; backward (remove)
/// with the hand at home, the gripper open and the peg inserted (EARL's `reset_at_goal`:
/// head x = −0.27 + U(−0.02, 0.02), head z = 0.13 + U(−0.015, 0.015), narrowed from
/// ±0.02 so the shaft starts clear of the slot walls; it then settles), towards
/// [`backward_demo_goal`]`(i)`. Also returns the episode's stream
/// (`peg/demo/<direction> <i>` of `SeedStream::new(seed)`), which drew the start and then
/// draws the action noise.
pub fn scripted_start(seed: u64, direction: Direction, i: usize) -> (Peg, Rng) {
    let seeds = SeedStream::new(seed);
    let mut rng = seeds.rng(&format!("peg/demo/{} {i}", direction.as_str()));
    let mut env = Peg::new(&seeds);
    let u: f32 = rng.random();
    match direction {
        Direction::Forward => {
            env.place_rho0(u);
            env.set_goal(GOAL_STATE);
        }
        Direction::Backward => {
            let v: f32 = rng.random();
            let head = [
                GOAL_STATE[4] - 0.02 + 0.04 * u,
                GOAL_STATE[6] - 0.015 + 0.03 * v,
            ];
            env.place(HOME, 1.0, head);
            env.set_goal(backward_demo_goal(i));
        }
    }
    (env, rng)
}

/// Number of forward (insert) demos.
pub const FORWARD_DEMOS: usize = 10;
/// Number of backward (remove) demos.
pub const BACKWARD_DEMOS: usize = 20;

/// The seeded scripted demos (EARL's counts): 10 forward episodes (insert) and 20
/// backward episodes (remove, towards `initial_states[i mod 15]`), each from
/// [`scripted_start`].
///
/// # Errors
/// As [`scripted_episode`].
pub fn scripted_demos(seed: u64) -> Result<DemoSet> {
    let mut set = DemoSet {
        forward: Demos::default(),
        backward: Demos::default(),
    };
    for i in 0..FORWARD_DEMOS {
        let (mut env, mut rng) = scripted_start(seed, Direction::Forward, i);
        let name = format!("forward {i}");
        let episode = scripted_episode(&mut env, Script::Insert, GOAL_STATE, &mut rng, &name)?;
        set.forward.push_episode(episode);
    }
    for i in 0..BACKWARD_DEMOS {
        let (mut env, mut rng) = scripted_start(seed, Direction::Backward, i);
        let name = format!("backward {i}");
        let goal = backward_demo_goal(i);
        let episode = scripted_episode(&mut env, Script::Remove, goal, &mut rng, &name)?;
        set.backward.push_episode(episode);
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_matches_the_spec() {
        let b = static_boxes(Slot::Standard);
        // Lower block part up to the slot at 0.10, upper from 0.16 to 0.20.
        assert!((b[3].0[1] + b[3].1[1] - 0.10).abs() < 1e-6);
        assert!((b[4].0[1] - b[4].1[1] - 0.16).abs() < 1e-6);
        assert!((b[4].0[1] + b[4].1[1] - BLOCK_TOP).abs() < 1e-6);
        let h = static_boxes(Slot::Hard);
        let gap = (h[4].0[1] - h[4].1[1]) - (h[3].0[1] + h[3].1[1]);
        assert!((gap - 0.045).abs() < 1e-6, "{gap}");
        // Peg plus knob is 6.5 cm tall.
        let top = KNOB.0[1] + KNOB.1[1];
        assert!((top + SHAFT_HALF[1] - 0.065).abs() < 1e-6);
        // Resting grasp height 0.078 (fingers around the knob).
        assert!((grasp_point([0.0, REST_HEAD_Z])[1] - 0.078).abs() < 1e-6);
        assert!((grasp_point([0.0, 0.0])[0] - 0.14).abs() < 1e-6);
    }

    #[test]
    fn the_weld_rules_need_both_fingers_and_a_closing_grip() {
        let on = [true, true];
        assert!(grasp_engages(1.0, [0.015, 0.014], on));
        assert!(grasp_engages(0.1, [0.02, 0.02], on));
        assert!(!grasp_engages(1.0, [0.015, 0.014], [true, false]));
        assert!(!grasp_engages(1.0, [0.015, 0.014], [false, true]));
        assert!(!grasp_engages(1.0, [0.015, 0.021], on));
        assert!(!grasp_engages(0.0, [0.015, 0.014], on));
        assert!(!grasp_releases(1.0, [0.015, 0.025]));
        assert!(grasp_releases(1.0, [0.026, 0.015]));
        assert!(grasp_releases(0.0, [0.015, 0.015]));
        assert!(grasp_releases(-1.0, [0.015, 0.015]));
    }

    #[test]
    fn rewards_are_pure_functions() {
        assert!(success(&GOAL_STATE, &GOAL_STATE));
        assert!(!success(&initial_state(0), &GOAL_STATE));
        assert_eq!(sparse_reward(&initial_state(3), &initial_state(3)), 1.0);
        assert_eq!(dense_reward(&GOAL_STATE, &GOAL_STATE), 10.0);
        let far = dense_reward(&initial_state(0), &GOAL_STATE);
        assert!(far > 0.0 && far < 9.0, "{far}");
        let mut near = initial_state(0);
        let g = grasp_point([near[4], near[6]]);
        (near[0], near[2]) = (g[0], g[1]);
        assert!(dense_reward(&near, &GOAL_STATE) > far);
    }
}
