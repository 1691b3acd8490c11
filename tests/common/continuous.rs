//! Small continuous runs and their transcripts, for tests that compare runs byte for byte
//! (`#[path = "common/continuous.rs"] mod continuous;` in each).

use risc::config::{ConfigSources, EnvName, ExperimentConfig};
use risc::run::ContinuousTrainer;

/// A run of `env` small enough for a test: [16, 16] networks, batch 16, learning from
/// step 200, an evaluation of 3 short episodes every 250 steps.
pub fn small(env: EnvName, steps: u64) -> ExperimentConfig {
    ExperimentConfig::resolve(&ConfigSources {
        env: Some(env),
        train_steps: Some(steps),
        sets: vec![
            "sac.min_replay_history=200".into(),
            "sac.hidden_units=[16, 16]".into(),
            "sac.batch_size=16".into(),
            "sac.trunk_dim=8".into(),
            "test_frequency=250".into(),
            "test_episodes=3".into(),
            "test_max_steps=40".into(),
            "train_horizon=400".into(),
        ],
        ..Default::default()
    })
    .unwrap()
}

/// Every phase end and evaluation of `t` up to step `until`, as their CSV lines.
pub fn transcript(t: &mut ContinuousTrainer, until: u64) -> String {
    let mut out = String::new();
    while t.steps_done() < until {
        let r = t.step();
        if let Some(p) = r.phase_end {
            out.push_str(&p.csv());
        }
        if let Some(e) = r.eval {
            out.push_str(&e.csv());
        }
    }
    out
}
