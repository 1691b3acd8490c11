//! The rapier2d tabletop's seeded scripted demos: 12 forward (3 per goal) and 12 backward,
//! forward ones from the initial state, backward ones from a forward demo's end state, each
//! ending at its first success; replaying every demo's actions through a fresh env
//! reproduces it and ends in success.

mod common;

use common::{Labels, assert_replays};
use risc::env::demos::DemoTransition;
use risc::env::tabletop::{self, GOAL_STATES, INITIAL_STATE, STATE_DIM};
use risc::env::tabletop_physics::{TabletopPhysics, scripted_demos};

fn replay(episode: &[DemoTransition], name: &str) {
    let mut env = TabletopPhysics::default();
    env.set_state(&episode[0].obs[..STATE_DIM]);
    let mut goal = [0.0; 6];
    goal.copy_from_slice(&episode[0].obs[STATE_DIM..]);
    env.set_goal(goal);
    let labels = Labels {
        state_dim: STATE_DIM,
        success: tabletop::success,
        reward: tabletop::sparse_reward,
    };
    let start = env.observation();
    assert_replays(name, episode, &start, |a| env.step(a).to_vec(), &labels);
}

#[test]
fn every_scripted_demo_replays_and_succeeds() {
    let demos = scripted_demos(0).expect("the controller succeeds");
    let fwd = demos.forward.episodes();
    let bwd = demos.backward.episodes();
    assert_eq!((fwd.len(), bwd.len()), (12, 12));
    for (i, (f, b)) in fwd.iter().zip(&bwd).enumerate() {
        assert_eq!(
            &f[0].obs[..STATE_DIM],
            &INITIAL_STATE,
            "forward {i} starts at ρ0"
        );
        assert_eq!(
            &f[0].obs[STATE_DIM..],
            &GOAL_STATES[i % 4],
            "forward {i} goal"
        );
        let end = &f[f.len() - 1].next_obs[..STATE_DIM];
        assert_eq!(
            &b[0].obs[..STATE_DIM],
            end,
            "backward {i} starts at forward end"
        );
        assert_eq!(&b[0].obs[STATE_DIM..], &INITIAL_STATE, "backward {i} goal");
        // Episodes start from rest, so a fresh env set to the start state replays them.
        replay(f, &format!("forward {i}"));
        replay(b, &format!("backward {i}"));
        assert!(
            (60..=200).contains(&f.len()),
            "forward {i}: {} steps",
            f.len()
        );
    }
    // Same seed, same demos; another seed, other noise.
    assert_eq!(scripted_demos(0).expect("again"), demos);
    assert_ne!(scripted_demos(1).expect("seed 1"), demos);
}
