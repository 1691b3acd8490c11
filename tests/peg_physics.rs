//! Peg2D physics (`src/env/peg.rs`): the peg cannot pass the block outside the slot and
//! cannot be pushed through it (the knob jams at the face, the palm stops at the hard
//! stop inside the success ball); the assisted weld engages only with both fingers on the
//! knob and lets go when the gripper opens; success detection; the observation layout;
//! the 4.5 cm "hard" slot; ρ0 and the 15 backward goals through `ContinuousTask`.

use risc::env::RewardType;
use risc::env::continuous::{ContinuousTask, TaskKind};
use risc::env::peg::{
    self, BLOCK_X, GOAL_STATE, HOME, INITIAL_HEAD_X, OBS_DIM, Peg, REST_HEAD_Z, STATE_DIM, Slot, Y,
    grasp_point, initial_state,
};
use risc::seed::SeedStream;

/// `clip((w − hand)/0.01, −1, 1)`.
fn toward(p: &Peg, w: [f32; 2], grip: f32) -> [f32; 3] {
    let h = p.hand();
    [
        ((w[0] - h[0]) / 0.01).clamp(-1.0, 1.0),
        ((w[1] - h[1]) / 0.01).clamp(-1.0, 1.0),
        grip,
    ]
}

/// Drives the hand to `w` (within 2 mm, at most `steps` steps) with the given grip.
fn go(p: &mut Peg, w: [f32; 2], grip: f32, steps: usize) {
    for _ in 0..steps {
        let a = toward(p, w, grip);
        p.step(&a);
        let h = p.hand();
        if (h[0] - w[0]).abs() < 0.002 && (h[1] - w[1]).abs() < 0.002 {
            return;
        }
    }
}

/// Holds the hand where it is for `n` steps with the given grip.
fn hold(p: &mut Peg, grip: f32, n: usize) {
    let at = p.hand();
    for _ in 0..n {
        let a = toward(p, at, grip);
        p.step(&a);
    }
}

/// A peg resting with its head at `head_x`, the hand above its knob at the grasp height,
/// gripper open.
fn at_the_knob(head_x: f32) -> Peg {
    let mut p = Peg::default();
    p.place(HOME, 1.0, [head_x, REST_HEAD_Z]);
    let g = grasp_point(p.head());
    go(&mut p, [g[0], 0.15], -1.0, 100);
    go(&mut p, g, -1.0, 100);
    p
}

/// A peg resting with its head at `head_x`, grasped (welded) and lifted to palm z `z`.
fn held_at(head_x: f32, z: f32) -> Peg {
    let mut p = at_the_knob(head_x);
    hold(&mut p, 1.0, 8);
    assert!(p.welded(), "the aligned grasp welds");
    let x = p.hand()[0];
    go(&mut p, [x, z], 1.0, 100);
    p
}

#[test]
fn the_observation_has_earls_layout() {
    let mut p = Peg::default();
    p.set_goal(GOAL_STATE);
    p.place([0.1, 0.3], 1.0, [0.05, REST_HEAD_Z]);
    let o = p.observation();
    assert_eq!(o.len(), OBS_DIM);
    let want = [0.1, Y, 0.3, 1.0, 0.05, Y, REST_HEAD_Z];
    for (k, (a, b)) in o[..STATE_DIM].iter().zip(want).enumerate() {
        assert!((a - b).abs() < 1e-6, "obs[{k}] = {a}, want {b}");
    }
    assert_eq!(o[STATE_DIM..], GOAL_STATE);
    // The head is the peg's local (−0.1, 0); the knob is over local +0.04.
    assert!((p.peg()[0] - 0.15).abs() < 1e-6 && (p.knob()[0] - 0.19).abs() < 1e-6);
    // After a step the constants stay, and the resting peg stays put.
    let o = p.step(&[0.0, 0.0, -1.0]);
    assert_eq!((o[1], o[5]), (Y, Y));
    assert!(
        (o[4] - 0.05).abs() < 1e-3 && (o[6] - REST_HEAD_Z).abs() < 1e-3,
        "{o:?}"
    );
    // grip_open: 0.2 fully closed in free air, ≈ 0.3 closed on the 2 cm knob.
    let mut air = Peg::default();
    air.place([0.3, 0.3], 1.0, [-0.05, REST_HEAD_Z]);
    hold(&mut air, 1.0, 20);
    let g = air.observation()[3];
    assert!((g - 0.2).abs() < 0.01, "closed in air: {g}");
    let mut knob = at_the_knob(0.0);
    hold(&mut knob, 1.0, 20);
    let g = knob.observation()[3];
    eprintln!("grip_open closed on the knob: {g}");
    assert!((g - 0.3).abs() < 0.03, "closed on the knob: {g}");
}

#[test]
fn an_aligned_grasp_welds_lifts_and_opening_releases() {
    let mut p = at_the_knob(0.02);
    assert!(!p.welded());
    hold(&mut p, 1.0, 8);
    assert!(p.welded(), "fingers {:?}", p.fingers());
    let x = p.hand()[0];
    go(&mut p, [x, 0.3], 1.0, 100);
    let lifted = p.head()[1];
    assert!(lifted > 0.2, "the welded peg lifts: head z {lifted}");
    // Opening the gripper removes the weld at once and the peg falls back to the table.
    p.step(&[0.0, 0.0, -1.0]);
    assert!(!p.welded());
    hold(&mut p, -1.0, 80);
    assert!(
        (p.head()[1] - REST_HEAD_Z).abs() < 2e-3,
        "dropped: {:?}",
        p.head()
    );
    // a_grip = 0 also releases.
    let mut p = held_at(0.0, 0.25);
    p.step(&[0.0, 0.0, 0.0]);
    assert!(!p.welded());
}

#[test]
fn the_weld_needs_both_fingers_on_the_knob() {
    // Closing in free air: both fingers close to s = 0.01, nothing to weld.
    let mut p = Peg::default();
    p.place([0.3, 0.3], 1.0, [-0.05, REST_HEAD_Z]);
    hold(&mut p, 1.0, 30);
    assert!(!p.welded());
    // Off-centre by 2 cm in free space, the far finger pushes the knob to the middle and
    // then both fingers hold it: that grasp welds.
    for side in [-1.0f32, 1.0] {
        let mut p = Peg::default();
        p.place(HOME, 1.0, [0.0, REST_HEAD_Z]);
        let g = grasp_point(p.head());
        let w = [g[0] + side * 0.02, g[1]];
        go(&mut p, [w[0], 0.15], -1.0, 100);
        go(&mut p, w, -1.0, 100);
        hold(&mut p, 1.0, 30);
        assert!(
            p.welded(),
            "centring grasp (side {side}): {:?}",
            p.fingers()
        );
        let off = p.knob()[0] - p.hand()[0];
        assert!(off.abs() < 0.004, "centred: {off}");
    }
    // One finger only: the peg against the right rim and the hand 2 cm to the right of
    // the knob. The left finger pushes the knob into the rim, the right one closes on air:
    // no weld.
    let mut p = Peg::default();
    let head_x = peg::RIM_X - 0.12 - 0.1;
    p.place(HOME, 1.0, [head_x, REST_HEAD_Z]);
    let g = grasp_point(p.head());
    let w = [g[0] + 0.02, g[1]];
    go(&mut p, [w[0], 0.15], -1.0, 100);
    go(&mut p, w, -1.0, 100);
    hold(&mut p, 1.0, 30);
    assert!(!p.welded(), "one finger welded: {:?}", p.fingers());
    let f = p.fingers();
    assert!(
        f[0] > 0.025 && f[1] < 0.0105,
        "left on the knob, right closed: {f:?}"
    );
    hold(&mut p, 1.0, 60);
    assert!(!p.welded(), "one finger welded later: {:?}", p.fingers());
    // (Lifted above the 5 cm rim, the peg is free again and the far finger centres the
    // knob, as in free space.)
    // Too high: the fingers close above the knob (palm 3 cm over the grasp height).
    let mut p = Peg::default();
    p.place(HOME, 1.0, [0.0, REST_HEAD_Z]);
    let g = grasp_point(p.head());
    go(&mut p, [g[0], g[1] + 0.05], -1.0, 100);
    hold(&mut p, 1.0, 30);
    assert!(!p.welded(), "welded above the knob");
    // The assisted grasp switched off: the same aligned grasp never welds.
    let mut p = at_the_knob(0.0).with_assist_grasp(false);
    hold(&mut p, 1.0, 30);
    assert!(!p.welded());
}

#[test]
fn the_peg_cannot_pass_the_block_outside_the_slot() {
    let face = BLOCK_X[1];
    // Carried with the shaft against the lower part (peg centre at z 0.06 and 0.085) or
    // the upper part (0.18) of the block, the held peg stops at the block face and never
    // reaches the success ball.
    for centre_z in [0.06f32, 0.085, 0.18] {
        let palm_z = centre_z + 0.063;
        let mut p = held_at(0.0, palm_z);
        for _ in 0..150 {
            let a = toward(&p, [-0.5, palm_z], 1.0);
            let o = p.step(&a);
            assert!(!peg::success(&o[..7], &GOAL_STATE), "{:?}", p.head());
        }
        assert!(p.welded());
        assert!(
            p.peg()[0] - 0.12 > face - 0.002,
            "the peg passed the block at z {centre_z}: peg {:?}",
            p.peg()
        );
    }
    // Pushed along the table by the fingers' outer faces, the resting peg stops at the
    // lower part of the block.
    let mut p = Peg::default();
    p.place(HOME, 1.0, [0.0, REST_HEAD_Z]);
    let right_end = p.peg()[0] + 0.12;
    go(&mut p, [right_end + 0.04, 0.1], 0.5, 100);
    go(&mut p, [right_end + 0.04, 0.06], 0.5, 100);
    for _ in 0..150 {
        let a = toward(&p, [-0.5, 0.06], 0.5);
        p.step(&a);
    }
    assert!(p.peg()[0] - 0.12 > face - 0.002, "pushed in: {:?}", p.peg());
    assert!(p.head()[1] < 0.03, "{:?}", p.head());
}

#[test]
fn the_peg_cannot_be_pushed_through_the_slot() {
    let face = BLOCK_X[1];
    // Held at the slot's centre line and pushed −x far past the goal: the hard stop
    // (the fingers, then the palm, at the block face) holds it inside the success ball.
    let mut p = held_at(0.0, 0.193);
    let mut first = None;
    for k in 0..250 {
        let a = toward(&p, [-0.5, 0.193], 1.0);
        let o = p.step(&a);
        if first.is_none() && peg::success(&o[..7], &GOAL_STATE) {
            first = Some((k, p.head()[0]));
        }
    }
    let (_, x_first) = first.expect("the push succeeds");
    assert!(
        (-0.235..=-0.215).contains(&x_first),
        "success at head x {x_first}"
    );
    let head = p.head();
    assert!(head[0] > -0.34, "overshoot: {head:?}");
    assert!(peg::success(&p.state(), &GOAL_STATE), "{head:?}");
    assert!(
        p.knob()[0] - 0.01 > face - 0.002,
        "knob passed the face: {:?}",
        p.knob()
    );
    assert!(p.mocap()[0] <= -0.49, "the mocap wound up: {:?}", p.mocap());
    // Released inside the slot and pushed −x by the open hand, coming down behind it: the
    // knob (taller than the slot's upper edge) jams at the face.
    p.step(&[0.0, 0.0, -1.0]);
    assert!(!p.welded());
    let end = p.peg()[0] + 0.12;
    let x = p.hand()[0];
    go(&mut p, [x, 0.26], -1.0, 100);
    go(&mut p, [end + 0.035, 0.26], -1.0, 100);
    go(&mut p, [end + 0.035, 0.14], -1.0, 100);
    for _ in 0..200 {
        let a = toward(&p, [-0.5, 0.14], -1.0);
        p.step(&a);
    }
    let knob_left = p.knob()[0] - 0.01;
    assert!(
        knob_left > face - 0.002 && p.peg()[0] - 0.12 > -0.4,
        "pushed through: peg {:?}",
        p.peg()
    );
    assert!(
        knob_left < face + 0.003,
        "the push reached the face: knob {:?}",
        p.knob()
    );
}

#[test]
fn the_hard_slot_admits_only_a_centred_peg() {
    // Peg centre 1.2 cm above the centre line: inside the 6 cm slot's clearance, not the
    // 4.5 cm one's.
    for (slot, passes) in [(Slot::Standard, true), (Slot::Hard, false)] {
        let mut p = Peg::default().with_slot(slot);
        assert_eq!(p.slot(), slot);
        p.place(HOME, 1.0, [0.0, REST_HEAD_Z]);
        let g = grasp_point(p.head());
        go(&mut p, [g[0], 0.15], -1.0, 100);
        go(&mut p, g, -1.0, 100);
        hold(&mut p, 1.0, 8);
        assert!(p.welded());
        let z = 0.193 + 0.012;
        let x = p.hand()[0];
        go(&mut p, [x, z], 1.0, 100);
        let mut ok = false;
        for _ in 0..200 {
            let a = toward(&p, [-0.5, z], 1.0);
            let o = p.step(&a);
            ok |= peg::success(&o[..7], &GOAL_STATE);
        }
        assert_eq!(ok, passes, "{slot:?}: head {:?}", p.head());
    }
    // The centred peg goes into the hard slot too.
    let mut p = held_at(0.0, 0.193).with_slot(Slot::Hard);
    let mut ok = false;
    for _ in 0..200 {
        let a = toward(&p, [-0.5, 0.193], 1.0);
        let o = p.step(&a);
        ok |= peg::success(&o[..7], &GOAL_STATE);
    }
    assert!(ok, "hard slot, centred: {:?}", p.head());
}

#[test]
fn success_is_the_head_within_five_centimetres() {
    let mut s = GOAL_STATE;
    s[4] += 0.049;
    assert!(peg::success(&s, &GOAL_STATE));
    s[4] = GOAL_STATE[4] + 0.03;
    s[6] = GOAL_STATE[6] + 0.041;
    assert!(!peg::success(&s, &GOAL_STATE), "x–z distance, not per axis");
    // The hand, the grip and the constant y are ignored.
    let mut s = GOAL_STATE;
    (s[0], s[2], s[3]) = (0.4, 0.45, 0.2);
    assert!(peg::success(&s, &GOAL_STATE));
    // Backward goals: the peg set down near its initial position.
    let g = initial_state(4);
    let mut s = g;
    s[6] = 0.064;
    assert!(peg::success(&s, &g));
    s[6] = 0.066;
    assert!(!peg::success(&s, &g));
    assert_eq!(peg::sparse_reward(&g, &g), 1.0);
    assert_eq!(peg::sparse_reward(&GOAL_STATE, &g), 0.0);
}

#[test]
fn rho0_and_the_backward_goals_come_through_the_task() {
    let task = |seed| {
        ContinuousTask::with_seeds(TaskKind::Peg, RewardType::Sparse, &SeedStream::new(seed))
    };
    let starts: Vec<Vec<f32>> = (0..20).map(|s| task(s).reset()).collect();
    for s in &starts {
        assert_eq!((s[0], s[2], s[3]), (HOME[0], HOME[1], 1.0));
        assert!((-0.1..=0.1).contains(&s[4]) && s[6] == REST_HEAD_Z, "{s:?}");
    }
    assert_ne!(starts[1], starts[2], "two seeds, one start");
    assert_eq!(task(3).reset(), starts[3], "not reproducible");
    let mut rng = SeedStream::new(4).rng("eval");
    let a = task(0).reset_with(&mut rng);
    let b = task(0).reset_with(&mut rng);
    assert_ne!(a, b, "evaluation episodes share their start");
    let t = task(0);
    assert_eq!(t.goal_states(), vec![GOAL_STATE.to_vec()]);
    let init = t.initial_states();
    assert_eq!(init.len(), 15);
    for (s, x) in init.iter().zip(INITIAL_HEAD_X) {
        assert_eq!(s.as_slice(), &[0.0, Y, 0.2, 1.0, x, Y, REST_HEAD_Z]);
    }
    let d = t.dims();
    assert_eq!((d.obs, d.goal, d.action), (7, 7, 3));
    // A resting peg from every initial state stays where it is put.
    for s in &init {
        let mut t = task(0);
        t.set_state(s);
        let mut last = Vec::new();
        for _ in 0..40 {
            last = t.step(&[0.0, 0.0, -1.0]);
        }
        assert!(t.success(&last, s), "{s:?} → {last:?}");
    }
}
