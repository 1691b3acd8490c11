//! Door2D's seeded scripted demos (EARL's counts): 5 forward (close from ρ0) and 5
//! backward (open from a closed door, θ ~ U(−π/20, 0), hand home), each ending at its
//! first success; replaying every demo's actions through a fresh env reproduces it
//! transition by transition and ends in success.

mod common;

use common::{Labels, assert_replays};
use risc::env::Direction;
use risc::env::demos::DemoTransition;
use risc::env::door::{
    self, GOAL_STATE, HOME, INITIAL_STATE, RHO0_ANGLE, RHO0_SPREAD, STATE_DIM, angle_of_handle,
    scripted_demos, scripted_start,
};

fn replay(episode: &[DemoTransition], direction: Direction, i: usize) {
    let (mut env, _) = scripted_start(0, direction, i);
    let labels = Labels {
        state_dim: STATE_DIM,
        success: door::success,
        reward: door::sparse_reward,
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
    assert_eq!((fwd.len(), bwd.len()), (5, 5));
    for (i, (f, b)) in fwd.iter().zip(&bwd).enumerate() {
        let s = &f[0].obs[..STATE_DIM];
        assert_eq!(&s[..2], &HOME, "forward {i} starts at home");
        let theta = angle_of_handle([s[4], s[5]]);
        assert!(
            (RHO0_ANGLE - 1e-3..=RHO0_ANGLE + RHO0_SPREAD + 1e-3).contains(&theta),
            "forward {i} starts in ρ0: {theta}"
        );
        assert_eq!(&f[0].obs[STATE_DIM..], &GOAL_STATE, "forward {i} goal");
        let s = &b[0].obs[..STATE_DIM];
        let theta = angle_of_handle([s[4], s[5]]);
        assert!(
            (-RHO0_SPREAD - 1e-3..=1e-3).contains(&theta),
            "backward {i} starts closed: {theta}"
        );
        assert_eq!(&b[0].obs[STATE_DIM..], &INITIAL_STATE, "backward {i} goal");
        replay(f, Direction::Forward, i);
        replay(b, Direction::Backward, i);
        eprintln!(
            "forward {i}: {} steps, backward {i}: {} steps",
            f.len(),
            b.len()
        );
        assert!((20..=200).contains(&f.len()), "forward {i}: {}", f.len());
        assert!((20..=300).contains(&b.len()), "backward {i}: {}", b.len());
    }
    assert_eq!(scripted_demos(0).expect("again"), demos);
    assert_ne!(scripted_demos(1).expect("seed 1"), demos);
}
