//! The planar hand both rapier manipulation tasks share (a 2D stand-in for Meta-World's
//! mocap-driven Sawyer): the palm's body and its mocap drive (a spring-damper with a
//! per-axis force cap, `mocap_drive`), the control and substep timing, the action scale,
//! the scripted controllers' waypoint tracking, and dm_control's gaussian `tolerance` their
//! dense rewards use. Door2D and Peg2D re-export the constants, so `door::ACTION_SCALE` and
//! `peg::ACTION_SCALE` are the same value.

use rapier2d::prelude::{
    GenericJointBuilder, JointAxesMask, JointAxis, MotorModel, RigidBodyBuilder, Vector,
};

/// Mocap displacement per unit action (m).
pub const ACTION_SCALE: f32 = 0.01;
/// Drive stiffness (N/m).
pub const DRIVE_STIFFNESS: f32 = 5000.0;
/// Drive damping (N·s/m).
pub const DRIVE_DAMPING: f32 = 100.0;
/// Drive force cap per axis (N).
pub const DRIVE_MAX_FORCE: f32 = 30.0;
/// Substeps per control step.
pub const SUBSTEPS: usize = 5;
/// Substep length (s).
pub const SUBSTEP_DT: f32 = 0.0025;
/// Control step length (s).
pub const CONTROL_DT: f32 = SUBSTEP_DT * SUBSTEPS as f32;

/// Euclidean distance of two plane points.
pub(crate) fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// dm_control's `tolerance(x, bounds = (0, upper), margin, sigmoid = "gaussian")` with
/// value 0.1 at one margin past the bound.
pub(crate) fn tolerance(x: f32, upper: f32, margin: f32) -> f32 {
    if x <= upper {
        return 1.0;
    }
    // s = √(−2 ln 0.1)
    let scale = 2.145_966_f32;
    let d = (x - upper) / margin.max(1e-6) * scale;
    (-0.5 * d * d).exp()
}

/// The scripted controllers' action towards waypoint `w`: `clip((w − hand)/0.01, −1, 1)`.
pub(crate) fn track(hand: [f32; 2], w: [f32; 2]) -> [f32; 2] {
    [
        ((w[0] - hand[0]) / ACTION_SCALE).clamp(-1.0, 1.0),
        ((w[1] - hand[1]) / ACTION_SCALE).clamp(-1.0, 1.0),
    ]
}

/// The mocap drive of the palm: per plane axis a force-based motor towards the mocap
/// target `mocap` at `target_vel`, with the drive's stiffness, damping and force cap;
/// rotation locked by the joint, no contacts between the two bodies.
pub(crate) fn mocap_drive(mocap: [f32; 2], target_vel: [f32; 2]) -> GenericJointBuilder {
    let mut drive = GenericJointBuilder::new(JointAxesMask::ANG_X).contacts_enabled(false);
    for (axis, i) in [(JointAxis::LinX, 0), (JointAxis::LinY, 1)] {
        drive = drive
            .motor_model(axis, MotorModel::ForceBased)
            .set_motor(
                axis,
                mocap[i],
                target_vel[i],
                DRIVE_STIFFNESS,
                DRIVE_DAMPING,
            )
            .motor_max_force(axis, DRIVE_MAX_FORCE);
    }
    drive
}

/// The palm's body at `at` moving at `vel`: dynamic, rotation locked, no gravity (the
/// mocap drive holds it), never asleep.
pub(crate) fn palm_body(at: [f32; 2], vel: [f32; 2]) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .translation(Vector::new(at[0], at[1]))
        .linvel(Vector::new(vel[0], vel[1]))
        .lock_rotations()
        .gravity_scale(0.0)
        .can_sleep(false)
}
