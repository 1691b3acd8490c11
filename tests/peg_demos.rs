//! Peg2D's seeded scripted demos (EARL's counts): 10 forward (insert from ρ0) and 20
//! backward (remove an inserted peg and set it down at `initial_states[i mod 15]`), each
//! ending at its first success; replaying every demo's actions through a fresh env
//! reproduces it transition by transition and ends in success.

mod common;

use common::{Labels, assert_replays};
use risc::env::Direction;
use risc::env::demos::DemoTransition;
use risc::env::peg::{
    self, GOAL_STATE, HOME, INITIAL_HEAD_X, REST_HEAD_Z, RHO0_HEAD_X, STATE_DIM,
    backward_demo_goal, scripted_demos, scripted_start,
};

fn replay(episode: &[DemoTransition], direction: Direction, i: usize) {
    let (mut env, _) = scripted_start(0, direction, i);
    let labels = Labels {
        state_dim: STATE_DIM,
        success: peg::success,
        reward: peg::sparse_reward,
    };
    let name = format!("{} {i}", direction.as_str());
    let start = env.observation();
    assert_replays(&name, episode, &start, |a| env.step(a).to_vec(), &labels);
}

#[test]
fn every_scripted_demo_replays_and_succeeds() {
    let demos = scripted_demos(0).expect("the controllers succeed");
    let fwd = demos.forward.episodes();
    let bwd = demos.backward.episodes();
    assert_eq!((fwd.len(), bwd.len()), (10, 20));
    for (i, f) in fwd.iter().enumerate() {
        let s = &f[0].obs[..STATE_DIM];
        assert_eq!([s[0], s[2]], HOME, "forward {i} starts at home");
        assert_eq!(s[3], 1.0, "forward {i} starts open");
        assert!(
            (-RHO0_HEAD_X..=RHO0_HEAD_X).contains(&s[4]) && s[6] == REST_HEAD_Z,
            "forward {i} starts in ρ0: {s:?}"
        );
        assert_eq!(&f[0].obs[STATE_DIM..], &GOAL_STATE, "forward {i} goal");
        replay(f, Direction::Forward, i);
        let last = &f[f.len() - 1].next_obs;
        eprintln!(
            "forward {i}: {} steps, head ({:.4}, {:.4})",
            f.len(),
            last[4],
            last[6]
        );
        assert!((40..=120).contains(&f.len()), "forward {i}: {}", f.len());
        assert!(
            last[4] < -0.2,
            "forward {i}: the head is in the slot: {last:?}"
        );
    }
    let mut goals = std::collections::BTreeSet::new();
    for (i, b) in bwd.iter().enumerate() {
        let s = &b[0].obs[..STATE_DIM];
        assert_eq!([s[0], s[2]], HOME, "backward {i} starts at home");
        assert!(
            (s[4] + 0.27).abs() <= 0.02 + 1e-6 && (s[6] - 0.13).abs() <= 0.015 + 1e-6,
            "backward {i} starts inserted: {s:?}"
        );
        let g = &b[0].obs[STATE_DIM..];
        assert_eq!(g, &backward_demo_goal(i), "backward {i} goal");
        assert_eq!(g[4], INITIAL_HEAD_X[i % 15]);
        goals.insert(i % 15);
        replay(b, Direction::Backward, i);
        let last = &b[b.len() - 1].next_obs;
        eprintln!(
            "backward {i}: {} steps, head ({:.4}, {:.4})",
            b.len(),
            last[4],
            last[6]
        );
        assert!((30..=160).contains(&b.len()), "backward {i}: {}", b.len());
        assert!(last[4] > -0.2, "backward {i}: the peg is out: {last:?}");
    }
    assert_eq!(goals.len(), 15, "every initial state is a backward goal");
    assert_eq!(scripted_demos(0).expect("again"), demos);
    assert_ne!(scripted_demos(1).expect("seed 1"), demos);
}
