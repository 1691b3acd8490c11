//! Door2D physics (`src/env/door.rs`): the door has no spring and stays where it is left;
//! a push on the bar's robot-facing side closes it; hooking the pocket and pulling opens
//! it; the hand cannot get behind the safe; the force-capped drive bounds the wind-up.

use risc::env::door::{self, Door, GOAL_STATE, HOME, INITIAL_STATE, door_point};

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// `clip((w − hand)/0.01, −1, 1)`.
fn toward(d: &Door, w: [f32; 2], grip: f32) -> [f32; 3] {
    let h = d.hand();
    [
        ((w[0] - h[0]) / 0.01).clamp(-1.0, 1.0),
        ((w[1] - h[1]) / 0.01).clamp(-1.0, 1.0),
        grip,
    ]
}

#[test]
fn the_door_stays_where_it_is_left() {
    for theta in [-1.2f32, -0.7, -0.3] {
        let mut d = Door::default();
        d.place(HOME, theta, 1.0);
        for _ in 0..400 {
            d.step(&[0.0, 0.0, 0.0]);
        }
        assert!((d.angle() - theta).abs() < 1e-4, "{theta} → {}", d.angle());
    }
    // Push the bar part way, back off, and wait: the door keeps the angle it was left
    // at (the damping stops the swing; nothing pulls it back).
    let mut d = Door::default();
    d.place(HOME, -0.8, 1.0);
    for k in 0..95 {
        let theta = d.angle();
        let w = match k {
            0..50 => door_point(theta, [0.376, -0.20]),
            50..65 => door_point(theta + 0.03, [0.376, -0.13]),
            _ => door_point(theta, [0.376, -0.26]),
        };
        let a = toward(&d, w, -1.0);
        d.step(&a);
    }
    let left = d.angle();
    assert!(
        left > -0.75 && left < -0.1,
        "the push moved the door: {left}"
    );
    for _ in 0..300 {
        d.step(&[0.0, 0.0, -1.0]);
    }
    assert!((d.angle() - left).abs() < 1e-3, "{left} → {}", d.angle());
}

#[test]
fn pushing_the_bar_closes_the_door() {
    let mut d = Door::default();
    d.place(HOME, -std::f32::consts::FRAC_PI_3, 1.0);
    let mut closed = false;
    for k in 0..400 {
        let theta = d.angle();
        let w = if k < 60 {
            door_point(theta, [0.376, -0.20])
        } else {
            door_point(theta + 0.03, [0.376, -0.13])
        };
        let a = toward(&d, w, -1.0);
        let o = d.step(&a);
        if door::success(&o[..7], &GOAL_STATE) {
            closed = true;
            break;
        }
    }
    assert!(closed, "closed: angle {}", d.angle());
    assert!(d.angle() <= 0.0 && d.angle() > -0.06, "{}", d.angle());
}

#[test]
fn hooking_the_pocket_opens_the_door() {
    let mut d = Door::default();
    d.place(HOME, 0.0, 1.0);
    let plan = [[0.53, -0.25], [0.50, -0.06], [0.40, -0.06]];
    let mut next = 0;
    let mut opened = false;
    for _ in 0..600 {
        let theta = d.angle();
        while next < plan.len() && dist(d.hand(), door_point(theta, plan[next])) < 0.01 {
            next += 1;
        }
        let w = match plan.get(next) {
            Some(&p) => door_point(theta, p),
            None => door_point(theta - 0.06, [0.40, -0.06]),
        };
        let a = toward(&d, w, 0.5);
        let o = d.step(&a);
        if door::success(&o[..7], &INITIAL_STATE) {
            opened = true;
            break;
        }
    }
    assert!(opened, "opened: angle {}, hand {:?}", d.angle(), d.hand());
    // Moving the hand straight back without the pocket does not open a closed door.
    let mut d = Door::default();
    d.place(door_point(0.0, [0.2, -0.05]), 0.0, 1.0);
    for _ in 0..200 {
        d.step(&[0.0, -1.0, 0.5]);
    }
    assert!(
        d.angle() > -0.01,
        "pulled open without hooking: {}",
        d.angle()
    );
}

#[test]
fn the_safe_blocks_the_hand_and_the_drive_is_force_capped() {
    // Drive the mocap far behind the closed door: the hand stays in front of the panel.
    let mut d = Door::default();
    d.place(door_point(0.0, [0.2, -0.05]), 0.0, 1.0);
    for _ in 0..300 {
        d.step(&[0.0, 1.0, 0.0]);
    }
    assert!(d.mocap()[1] >= 0.99, "mocap wound up: {:?}", d.mocap());
    let hand_v = door::to_door_frame(d.angle(), d.hand())[1];
    assert!(hand_v < -0.005, "hand passed the panel: {:?}", d.hand());
    assert!(d.angle().abs() < 0.02, "door forced: {}", d.angle());
}
