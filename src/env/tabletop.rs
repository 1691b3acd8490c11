//! `Tabletop`: EARL's `tabletop_manipulation` ("Tabletop-Organization"), reproduced exactly
//! (`earl_benchmark/envs/tabletop_manipulation.py`).
//!
//! There is no physics in the original: the gripper and the mug are teleported.
//! * An action `a ∈ [−1, 1]³` (clipped) is rescaled to `Δ = −0.2 + (a + 1)·0.5·0.4` (the
//!   original's `lb + (a + 1)·0.5·(ub − lb)`, so `Δ ≈ 0.2·a`).
//! * Before the move: if `Δ₂ > 0` and nothing is held, the mug is attached when the
//!   gripper–mug distance is `< 0.4`; if `Δ₂ ≤ 0` it is released.
//! * The gripper moves by `Δ₀₁`, clipped to `[−2.8, 2.8]²`; a held mug moves by the same
//!   (clipped) displacement and is clipped again.
//!
//! Positions are kept in `f64` (MuJoCo's `qpos`), and the observation is their `f32`
//! cast, so EARL's recorded demonstrations replay to their recorded observations bit for
//! bit (`tests/tabletop_earl_demos.rs`).
//!
//! Observation (12) = state `[grip_x, grip_y, mug_x, mug_y, att, att]` ⊕ goal (6), with
//! `att = 0` while the mug is held and `−1` otherwise; a goal is
//! `[0, 0, mug_goal_x, mug_goal_y, −1, −1]`. Success is `‖s[0:4] − g[0:4]‖ ≤ 0.2`: the mug
//! placed **and** the gripper back home; the attach flags are ignored.

use super::RewardType;
use serde::{Deserialize, Serialize};

/// State width (gripper xy, mug xy, two attach flags).
pub const STATE_DIM: usize = 6;
/// Goal width (same layout as the state).
pub const GOAL_DIM: usize = 6;
/// Observation width: state ⊕ goal.
pub const OBS_DIM: usize = STATE_DIM + GOAL_DIM;
/// Action width: gripper dx, dy and grasp.
pub const ACTION_DIM: usize = 3;
/// Positions are clipped to `[−BOUND, BOUND]²`.
pub const BOUND: f64 = 2.8;
/// The mug is attached when the gripper is closer than this (`threshold`).
pub const GRASP_RADIUS: f64 = 0.4;
/// Largest displacement per step (`move_distance`).
pub const MOVE_DISTANCE: f64 = 0.2;
/// Success radius on the joint gripper + mug 4-vector.
pub const SUCCESS_RADIUS: f32 = 0.2;
/// Steps between interventions (EARL's `train_horizon`).
pub const TRAIN_HORIZON: u64 = 200_000;
/// Evaluation episode length and phase step limit (EARL's `eval_horizon`).
pub const EVAL_HORIZON: usize = 200;

/// The one initial state (`initial_states` of the original): gripper at the origin, mug
/// at (2.5, 0), nothing held. It is also the backward goal.
pub const INITIAL_STATE: [f32; STATE_DIM] = [0.0, 0.0, 2.5, 0.0, -1.0, -1.0];

/// The four goal states: the mug at (−2.5, −1), (−2.5, 1), (0, 2) or (0, −2), the gripper
/// back at the origin.
pub const GOAL_STATES: [[f32; GOAL_DIM]; 4] = [
    [0.0, 0.0, -2.5, -1.0, -1.0, -1.0],
    [0.0, 0.0, -2.5, 1.0, -1.0, -1.0],
    [0.0, 0.0, 0.0, 2.0, -1.0, -1.0],
    [0.0, 0.0, 0.0, -2.0, -1.0, -1.0],
];

fn norm_f32(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// `‖s[0:4] − g[0:4]‖ ≤ 0.2`, in `f32` as the original computes it on its `float32`
/// observation.
///
/// # Panics
/// If `state` or `goal` has fewer than 4 entries.
pub fn success(state: &[f32], goal: &[f32]) -> bool {
    norm_f32(&state[..4], &goal[..4]) <= SUCCESS_RADIUS
}

/// `1[success]`.
///
/// # Panics
/// As [`success`].
pub fn sparse_reward(state: &[f32], goal: &[f32]) -> f32 {
    f32::from(u8::from(success(state, goal)))
}

/// EARL's dense reward with `m` the mug, `g_m` its goal, `p` the gripper and
/// `d = ½‖p − m‖`: `−‖m − g_m‖ + 2·exp(−‖m − g_m‖²/0.01) − d + 0.5·exp(−d²/0.01)`
/// (`earl_benchmark/envs/tabletop_manipulation.py: compute_reward`, task `rc_o`, at the EARL
/// commit RISC pins).
///
/// # Panics
/// As [`success`].
pub fn dense_reward(state: &[f32], goal: &[f32]) -> f32 {
    let to_goal = f64::from(norm_f32(&state[2..4], &goal[2..4]));
    let d = 0.5 * f64::from(norm_f32(&state[0..2], &state[2..4]));
    let r =
        -to_goal + 2.0 * (-(to_goal * to_goal) / 0.01).exp() - d + 0.5 * (-(d * d) / 0.01).exp();
    r as f32
}

/// The reward of `kind` for `state ⊕ goal`.
///
/// # Panics
/// As [`success`].
pub fn reward(kind: RewardType, state: &[f32], goal: &[f32]) -> f32 {
    match kind {
        RewardType::Sparse => sparse_reward(state, goal),
        RewardType::Dense => dense_reward(state, goal),
    }
}

/// The exact EARL tabletop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tabletop {
    grip: [f64; 2],
    mug: [f64; 2],
    attached: bool,
    goal: [f32; GOAL_DIM],
}

impl Default for Tabletop {
    /// At the initial state with the first goal state.
    fn default() -> Self {
        let mut t = Self {
            grip: [0.0; 2],
            mug: [0.0; 2],
            attached: false,
            goal: GOAL_STATES[0],
        };
        t.set_state(&INITIAL_STATE);
        t
    }
}

impl Tabletop {
    /// Puts the gripper and mug back at [`INITIAL_STATE`], nothing held, with `goal`.
    pub fn reset(&mut self, goal: [f32; GOAL_DIM]) -> [f32; OBS_DIM] {
        self.set_state(&INITIAL_STATE);
        self.goal = goal;
        self.observation()
    }

    /// Places the task at a state `[grip_x, grip_y, mug_x, mug_y, att, att]` (positions
    /// clipped to the table; held iff the first flag is `0`, as the observation encodes it).
    ///
    /// # Panics
    /// If `state` has fewer than 5 entries.
    pub fn set_state(&mut self, state: &[f32]) {
        let c = |v: f32| f64::from(v).clamp(-BOUND, BOUND);
        self.grip = [c(state[0]), c(state[1])];
        self.mug = [c(state[2]), c(state[3])];
        self.attached = state[4] == 0.0;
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
        self.attached
    }

    /// The state part of the observation.
    pub fn state(&self) -> [f32; STATE_DIM] {
        let flag = if self.attached { 0.0 } else { -1.0 };
        [
            self.grip[0] as f32,
            self.grip[1] as f32,
            self.mug[0] as f32,
            self.mug[1] as f32,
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

    /// Applies one action (see the module docs) and returns the new observation.
    /// Missing action entries count as 0 (whose displacement is exactly 0).
    pub fn step(&mut self, action: &[f32]) -> [f32; OBS_DIM] {
        let mut delta = [0.0f64; ACTION_DIM];
        for (d, &a) in delta.iter_mut().zip(action) {
            let a = f64::from(a).clamp(-1.0, 1.0);
            // `lb + (a + 1)·0.5·(ub − lb)` with lb = −0.2, ub = 0.2, in this order.
            *d = -MOVE_DISTANCE + (a + 1.0) * 0.5 * (MOVE_DISTANCE - -MOVE_DISTANCE);
        }
        if delta[2] > 0.0 {
            if !self.attached {
                let dx = self.grip[0] - self.mug[0];
                let dy = self.grip[1] - self.mug[1];
                if (dx * dx + dy * dy).sqrt() < GRASP_RADIUS {
                    self.attached = true;
                }
            }
        } else {
            self.attached = false;
        }
        let old = self.grip;
        let new = [
            (old[0] + delta[0]).clamp(-BOUND, BOUND),
            (old[1] + delta[1]).clamp(-BOUND, BOUND),
        ];
        if self.attached {
            for i in 0..2 {
                self.mug[i] = (self.mug[i] + (new[i] - old[i])).clamp(-BOUND, BOUND);
            }
        }
        self.grip = new;
        self.observation()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grasp_needs_the_radius_and_happens_before_the_move() {
        let mut t = Tabletop::default();
        // 2.5 m away: no attach, the gripper moves 0.2.
        let o = t.step(&[1.0, 0.0, 1.0]);
        assert!(!t.attached());
        assert_eq!(o[0], 0.2);
        t.set_state(&[2.2, 0.0, 2.5, 0.0, -1.0, -1.0]);
        t.step(&[1.0, 0.0, 1.0]);
        assert!(t.attached(), "0.3 < 0.4 attaches");
        let o = t.step(&[1.0, 1.0, 1.0]);
        assert_eq!(o[4], 0.0, "attached flag");
        assert!((o[2] - 2.8).abs() < 1e-6, "mug clipped at 2.8: {o:?}");
        // Release before moving: the mug stays.
        let before = t.state();
        let o = t.step(&[-1.0, -1.0, -1.0]);
        assert_eq!(&o[2..4], &before[2..4]);
        assert_eq!(o[4], -1.0);
    }

    #[test]
    fn success_uses_gripper_and_mug() {
        let g = GOAL_STATES[2];
        assert!(success(&[0.1, 0.1, 0.0, 2.0, -1.0, -1.0], &g));
        assert!(
            !success(&[1.0, 0.0, 0.0, 2.0, -1.0, -1.0], &g),
            "gripper not home"
        );
        assert!(success(&INITIAL_STATE, &INITIAL_STATE));
        assert_eq!(sparse_reward(&INITIAL_STATE, &g), 0.0);
        let at_goal = dense_reward(&[0.0, 2.0, 0.0, 2.0, 0.0, 0.0], &g);
        assert!((at_goal - 2.5).abs() < 1e-6, "{at_goal}");
        // Gripper home, 2 m from the placed mug: the gripper term is −½·2.
        let home = dense_reward(&[0.0, 0.0, 0.0, 2.0, -1.0, -1.0], &g);
        assert!((home - 1.0).abs() < 1e-6, "{home}");
    }
}
