//! Helpers shared by the demo tests of the rapier tasks (`mod common;` in each).

use risc::env::demos::DemoTransition;

/// The pure labels of a task: `success(s', g)` and the sparse `reward(s', g)`.
pub struct Labels {
    /// State width (the observation is `state ⊕ goal`).
    pub state_dim: usize,
    /// `success(s', g)`.
    pub success: fn(&[f32], &[f32]) -> bool,
    /// The sparse reward.
    pub reward: fn(&[f32], &[f32]) -> f32,
}

/// Replays `episode`'s actions through an env whose observation is `start` and whose step
/// is `step`, and asserts that it reproduces every transition bit for bit, that the stored
/// success and reward are the task's labels of each next observation, that success comes
/// only at the last step (which has reward 1), that the transitions chain and that every
/// action is in `[−1, 1]`.
pub fn assert_replays(
    name: &str,
    episode: &[DemoTransition],
    start: &[f32],
    mut step: impl FnMut(&[f32]) -> Vec<f32>,
    labels: &Labels,
) {
    assert_eq!(start, episode[0].obs.as_slice(), "{name} start");
    for (k, t) in episode.iter().enumerate() {
        let next = step(&t.action);
        assert_eq!(next.as_slice(), t.next_obs.as_slice(), "{name} step {k}");
        let (s, g) = next.split_at(labels.state_dim);
        assert_eq!((labels.success)(s, g), t.terminal, "{name} step {k}");
        assert_eq!((labels.reward)(s, g), t.reward, "{name} step {k}");
        if k + 1 < episode.len() {
            assert!(!t.terminal, "{name}: success only at the last step");
            assert_eq!(t.next_obs, episode[k + 1].obs, "{name}: chained at {k}");
        }
        assert!(
            t.action.iter().all(|a| (-1.0..=1.0).contains(a)),
            "{name} step {k}"
        );
    }
    assert!(
        episode
            .last()
            .is_some_and(|t| t.terminal && t.reward == 1.0),
        "{name} succeeds"
    );
}
