//! The rapier2d tasks (door, peg, walker) simulate the same physics bit for bit on every target: a short
//! scripted rollout of each task hashes its full dynamic state after every step, and the
//! digest equals a committed golden produced natively (rapier2d's `enhanced-determinism`
//! routes its trigonometry through `libm`, as do the tasks' own angles). The same test runs
//! natively under `cargo test` and in headless Chromium:
//!
//! ```text
//! CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner \
//! CHROMEDRIVER=/usr/bin/chromedriver cargo test --target wasm32-unknown-unknown --test rapier_determinism
//! ```

use risc::env::Direction;
use risc::env::door::{self, Door, Script, scripted_episode, scripted_start};
use risc::env::minitaur::{self, Minitaur};
use risc::env::peg::{self, Peg};

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

/// FNV-1a over the bits of `values`, continuing from `h`.
fn fnv(mut h: u64, values: &[f32]) -> u64 {
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Runs `digest` twice and asserts it reproduces and equals `golden`; the failure message
/// names the task, the digest it got and the final pose `at`.
fn assert_golden<T: std::fmt::Debug>(task: &str, digest: fn() -> (u64, T), golden: u64) {
    let (d, at) = digest();
    assert_eq!(digest().0, d, "{task}: reproducible within a run");
    assert_eq!(d, golden, "{task} digest {d:#018x} (final {at:?})");
}

/// Door2D: the first scripted close and open demos (seed 0), then 120 open-loop steps
/// that sweep the hand through the door's swing, hashing every transition's next
/// observation and the full dynamic state at each open-loop step.
fn door_digest() -> (u64, f32) {
    let mut h = FNV_OFFSET;
    for (direction, script, goal) in [
        (Direction::Forward, Script::Close, door::GOAL_STATE),
        (Direction::Backward, Script::Open, door::INITIAL_STATE),
    ] {
        let (mut env, mut rng) = scripted_start(0, direction, 0);
        let episode = scripted_episode(&mut env, script, goal, &mut rng, "digest")
            .expect("the demo succeeds");
        for t in &episode {
            h = fnv(h, &t.next_obs);
        }
    }
    let mut env = Door::default();
    env.reset_random();
    for k in 0..120u16 {
        let phase = f32::from(k % 40) / 40.0;
        let a = [1.0 - 2.0 * phase, if k < 60 { 1.0 } else { -1.0 }, 0.5];
        env.step(&a);
        h = fnv(h, &env.raw_state());
    }
    (h, env.angle())
}

/// Golden digest of [`door_digest`] (native, `enhanced-determinism`).
const DOOR_DIGEST: u64 = 0x88fd_e591_e690_1024;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn door_rollout_matches_the_golden_digest() {
    assert_golden("door", door_digest, DOOR_DIGEST);
}

/// Peg2D: the first scripted insert and remove demos (seed 0), then 160 open-loop steps
/// that sweep the hand down onto the table and across the peg while opening and closing
/// the gripper, hashing every transition's next observation and the full dynamic state
/// (fingers, peg, weld) at each open-loop step.
fn peg_digest() -> (u64, [f32; 2]) {
    let mut h = FNV_OFFSET;
    for (direction, script, goal) in [
        (Direction::Forward, peg::Script::Insert, peg::GOAL_STATE),
        (
            Direction::Backward,
            peg::Script::Remove,
            peg::backward_demo_goal(0),
        ),
    ] {
        let (mut env, mut rng) = peg::scripted_start(0, direction, 0);
        let episode = peg::scripted_episode(&mut env, script, goal, &mut rng, "digest")
            .expect("the demo succeeds");
        for t in &episode {
            h = fnv(h, &t.next_obs);
        }
    }
    let mut env = Peg::default();
    env.reset_random();
    for k in 0..160u16 {
        let phase = f32::from(k % 40) / 40.0;
        let a = [
            1.0 - 2.0 * phase,
            if k % 80 < 40 { -1.0 } else { 0.5 },
            if k % 20 < 10 { 1.0 } else { -1.0 },
        ];
        env.step(&a);
        h = fnv(h, &env.raw_state());
    }
    (h, env.head())
}

/// Golden digest of [`peg_digest`] (native, `enhanced-determinism`).
const PEG_DIGEST: u64 = 0x1219_6565_e7e5_9baa;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn peg_rollout_matches_the_golden_digest() {
    assert_golden("peg", peg_digest, PEG_DIGEST);
}

/// Minitaur2D: a randomized reset (seed 0), 150 steps of the scripted trot, then 150 steps
/// of a bang-bang gait that flips the walker over (contacts of feet, shanks and body, knee
/// limits, the motor model at its torque cap), hashing the full dynamic state (every body's
/// pose and velocity, q, q̇, observed torques) after every step.
fn minitaur_digest() -> (u64, [f32; 2]) {
    let mut h = FNV_OFFSET;
    let mut env = Minitaur::default();
    h = fnv(h, &env.raw_state());
    for k in 0..300usize {
        let a = if k < 150 {
            minitaur::trot_action(k as f32 * minitaur::CONTROL_DT, 1.0)
        } else {
            let g = if (k / 25) % 2 == 0 { 1.0 } else { -1.0 };
            [g, -g, g, -g, g, g, g, g]
        };
        env.step(&a);
        h = fnv(h, &env.raw_state());
    }
    (h, env.base())
}

/// Golden digest of [`minitaur_digest`] (native, `enhanced-determinism`).
const MINITAUR_DIGEST: u64 = 0x42b0_5659_07c0_03e1;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn minitaur_rollout_matches_the_golden_digest() {
    assert_golden("minitaur", minitaur_digest, MINITAUR_DIGEST);
}
