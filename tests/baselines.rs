//! The paper's other baselines on the one controller: MEDAL, VaPRL and R3L.
//!
//! - Each runs, reports its diagnostics, and continues bit for bit across a checkpoint.
//! - MEDAL on a 1-D toy: the backward reward rises towards the demo states and a backward
//!   policy trained on it alone learns to reach them.
//! - R3L on a 2-D box without resets: the perturbation policy spreads its visits wider than a
//!   uniformly random walk (entropy of the visited cells).
//! - Their configs: the method overlays, forced settings, refused keys, and backward phases
//!   without a goal that never terminate.
#![allow(clippy::unwrap_used)]

use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTransition};
use risc::agent::{Discriminator, Intrinsic, MedalConfig, Novelty, R3lConfig};
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::env::{Direction, EpisodeEnd, tabletop};
use risc::metrics::FileOffsets;
use risc::run::{ContinuousTrainer, load_checkpoint_as, save_checkpoint};
use risc::seed::SeedStream;

fn small(method: Method, steps: u64) -> ExperimentConfig {
    small_with(method, steps, &[])
}

/// [`small`] with more `--set`s.
fn small_with(method: Method, steps: u64, extra: &[&str]) -> ExperimentConfig {
    let mut sets: Vec<String> = [
        "sac.min_replay_history=200",
        "sac.hidden_units=[16, 16]",
        "sac.batch_size=16",
        "sac.trunk_dim=8",
        "switcher.phase_step_limit=120",
        "test_frequency=250",
        "test_episodes=3",
        "test_max_steps=40",
        "train_horizon=400",
    ]
    .map(String::from)
    .to_vec();
    sets.extend(extra.iter().map(|s| (*s).to_string()));
    ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::Tabletop),
        method: Some(method),
        train_steps: Some(steps),
        sets,
        ..Default::default()
    })
    .unwrap()
}

/// Phase ends and evaluations as CSV lines, and how many backward phases terminated.
fn transcript(t: &mut ContinuousTrainer, until: u64) -> (String, usize) {
    let (mut out, mut backward_terminated) = (String::new(), 0);
    while t.steps_done() < until {
        let r = t.step();
        if let Some(p) = r.phase_end {
            out.push_str(&p.csv());
            backward_terminated +=
                usize::from(p.direction == Direction::Backward && p.end == EpisodeEnd::Terminated);
        }
        if let Some(e) = r.eval {
            out.push_str(&e.csv());
        }
    }
    (out, backward_terminated)
}

#[test]
fn each_baseline_reports_itself_and_continues_bit_for_bit_across_a_checkpoint() {
    for method in [Method::Medal, Method::Vaprl, Method::R3l] {
        let cfg = small(method, 900);
        let mut whole = ContinuousTrainer::new(cfg.clone()).unwrap();
        let (full, backward_terminated) = transcript(&mut whole, 900);
        let diag = whole.baseline().expect("a baseline reports");
        match method {
            Method::Medal => {
                assert!(diag.discriminator_accuracy.is_some(), "{diag:?}");
                // One step every 10 env steps from step 210 on.
                assert_eq!(diag.model_steps, Some(70), "{diag:?}");
                assert_eq!(
                    backward_terminated, 0,
                    "MEDAL's backward phases have no goal"
                );
            }
            Method::R3l => {
                assert!(diag.mean_novelty.unwrap() > 0.0, "{diag:?}");
                assert_eq!(diag.model_steps, Some(700), "{diag:?}");
                assert_eq!(backward_terminated, 0, "R3L's backward phases have no goal");
            }
            _ => {
                let d = diag.subgoal_distance.expect("a subgoal was picked");
                assert!(d <= 130, "a demo timestep: {d}");
                assert!(diag.mean_subgoal_distance.is_some());
            }
        }
        let mut first = ContinuousTrainer::new(cfg.clone()).unwrap();
        let (mut split, _) = transcript(&mut first, 450);
        let path = std::env::temp_dir().join(format!(
            "risc-baseline-{}-{}.ckpt",
            method.as_str(),
            std::process::id()
        ));
        save_checkpoint(&path, &first, FileOffsets::default()).unwrap();
        drop(first);
        let mut loaded = load_checkpoint_as::<ContinuousTrainer>(&path)
            .unwrap()
            .trainer;
        split.push_str(&transcript(&mut loaded, 900).0);
        let _ = std::fs::remove_file(&path);
        assert_eq!(
            full, split,
            "{method:?}: a checkpointed run continues bit for bit"
        );
        assert_eq!(Some(diag), loaded.baseline(), "{method:?}");
    }
}

/// `sac.demo_batch_share` (a deviation, off by default): the demos and their relabels are
/// what it draws from, a run with it differs from one without and continues bit for bit
/// across a checkpoint, and a setting it could not honour is an error naming the key.
#[test]
fn a_demo_share_is_counted_resumed_and_refused_where_it_cannot_hold() {
    let cfg = small_with(Method::Vaprl, 600, &["sac.demo_batch_share=0.5"]);
    let k = cfg.vaprl.relabel_goals;
    let mut whole = ContinuousTrainer::new(cfg.clone()).unwrap();
    let demos = whole.demo_transitions() as usize;
    assert_eq!(whole.forward_agent().demo_items(), demos * (1 + k));
    let (full, _) = transcript(&mut whole, 600);
    let mut plain = ContinuousTrainer::new(small(Method::Vaprl, 600)).unwrap();
    transcript(&mut plain, 600);
    assert_ne!(
        whole.forward_agent().critic_params(),
        plain.forward_agent().critic_params(),
        "the share changes what the critics learn"
    );
    let mut first = ContinuousTrainer::new(cfg).unwrap();
    let (mut split, _) = transcript(&mut first, 300);
    let path = std::env::temp_dir().join(format!("risc-demo-share-{}.ckpt", std::process::id()));
    save_checkpoint(&path, &first, FileOffsets::default()).unwrap();
    let mut loaded = load_checkpoint_as::<ContinuousTrainer>(&path)
        .unwrap()
        .trainer;
    let _ = std::fs::remove_file(&path);
    assert_eq!(loaded.forward_agent().demo_items(), demos * (1 + k));
    split.push_str(&transcript(&mut loaded, 600).0);
    assert_eq!(full, split, "a checkpointed run continues bit for bit");
    assert_eq!(
        whole.forward_agent().critic_params(),
        loaded.forward_agent().critic_params()
    );

    let refused = |env: EnvName, sets: &[&str], key: &str| {
        let e = ExperimentConfig::resolve(&ConfigSources {
            env: Some(env),
            method: Some(Method::Risc),
            train_steps: Some(1000),
            sets: sets.iter().map(|s| (*s).to_string()).collect(),
            ..Default::default()
        })
        .and_then(ContinuousTrainer::new)
        .err()
        .unwrap_or_else(|| panic!("{sets:?} is refused"))
        .to_string();
        assert!(e.contains(key), "{sets:?}: {e}");
    };
    refused(
        EnvName::Tabletop,
        &["sac.demo_batch_share=1"],
        "sac.demo_batch_share",
    );
    refused(
        EnvName::Minitaur,
        &["sac.demo_batch_share=0.25"],
        "sac.demo_batch_share",
    );
    refused(
        EnvName::Tabletop,
        &["use_demo=false", "sac.demo_batch_share=0.25"],
        "sac.demo_batch_share",
    );
    refused(
        EnvName::Tabletop,
        &["sac.demo_batch_share=0.25", "sac.replay_capacity=1500"],
        "sac.replay_capacity",
    );
}

/// VaPRL relabels the demonstrations too: after the demos themselves, the replay holds
/// `relabel_goals` copies of each, in order, every copy's goal a state reached at or after
/// it in its own demo episode, with the reward and terminal of that goal. RISC (no
/// hindsight) holds the demos alone.
#[test]
fn vaprl_relabels_each_demonstration_with_goals_from_its_own_episode() {
    let cfg = small(Method::Vaprl, 100);
    let k = cfg.vaprl.relabel_goals;
    let t = ContinuousTrainer::new(cfg).unwrap();
    let items = t.forward_agent().replay().items();
    let demos = t.demo_transitions() as usize;
    assert!(demos > 1000, "EARL's tabletop demos: {demos}");
    assert_eq!(
        items.len(),
        demos * (1 + k),
        "the demos and {k} relabels of each"
    );
    let (demo, relabels) = items.split_at(demos);
    let mut mid_episode_goals = 0;
    for (i, tr) in demo.iter().enumerate() {
        let end = i + demo[i..].iter().position(|d| d.terminated).unwrap();
        for copy in &relabels[i * k..(i + 1) * k] {
            assert_eq!(
                (&copy.obs, &copy.action, &copy.next_obs),
                (&tr.obs, &tr.action, &tr.next_obs)
            );
            assert!(
                (i..=end).any(|j| demo[j].next_obs == copy.goal),
                "transition {i}: a goal reached later in the same episode"
            );
            let success = tabletop::success(&copy.next_obs, &copy.goal);
            assert_eq!(copy.terminated, success, "transition {i}");
            assert_eq!(
                copy.reward,
                f32::from(u8::from(success)),
                "sparse reward, {i}"
            );
            assert!(!copy.truncated);
            mid_episode_goals += usize::from(!success);
        }
    }
    assert!(
        mid_episode_goals > demos,
        "most goals lie further along: {mid_episode_goals}"
    );
    let risc = ContinuousTrainer::new(small(Method::Risc, 100)).unwrap();
    assert_eq!(
        risc.forward_agent().replay().len() as u64,
        risc.demo_transitions()
    );
}

/// A 1-D segment `x ∈ [−1, 1]`, `x' = clip(x + 0.1·a)`; the goal input is a constant 0.
fn toy_agent(seed: u64, obs: usize) -> SacAgent {
    let cfg = SacConfig {
        hidden_units: vec![64, 64],
        trunk_dim: 16,
        batch_size: 64,
        min_replay_history: 500,
        replay_capacity: 100_000,
        discount_rate: 0.95,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        alpha_lr: 1e-3,
        compute_success_probability: false,
        ..SacConfig::default()
    };
    let dims = SacDims {
        obs,
        goal: 1,
        action: obs,
    };
    SacAgent::new(&cfg, dims, &SeedStream::new(seed), "backward").unwrap()
}

fn stored(s: &[f32], a: Vec<f32>, s2: &[f32]) -> SacTransition {
    SacTransition {
        obs: s.to_vec(),
        goal: vec![0.0],
        action: a,
        reward: 0.0,
        next_obs: s2.to_vec(),
        terminated: false,
        truncated: false,
    }
}

fn clip_step(s: &[f32], a: &[f32], size: f32) -> Vec<f32> {
    s.iter()
        .zip(a)
        .map(|(x, d)| (x + size * d).clamp(-1.0, 1.0))
        .collect()
}

#[test]
fn medal_rewards_the_demo_states_and_its_backward_policy_learns_to_reach_them() {
    let seeds = SeedStream::new(5);
    let mut demo_rng = seeds.rng("demos");
    let positives: Vec<Vec<f32>> = (0..300)
        .map(|_| vec![0.7 + 0.2 * rand::Rng::random::<f32>(&mut demo_rng)])
        .collect();
    let medal = MedalConfig {
        batch_size: 128,
        ..MedalConfig::default()
    };
    let mut agent = toy_agent(5, 1);
    let d = Discriminator::new(&medal, 1, positives, seeds.rng("d")).unwrap();
    agent.set_intrinsic(Intrinsic::Discriminator(d));
    let start = [-0.8f32];
    let mut s = start.to_vec();
    for step in 1..=6000u64 {
        if step % 50 == 1 {
            s = start.to_vec();
        }
        let a = agent.act(&s, &[0.0]);
        let s2 = clip_step(&s, &a, 0.1);
        agent.after_env_step(step, &s2, true);
        agent.update(stored(&s, a, &s2));
        s = s2;
    }
    let Some(Intrinsic::Discriminator(d)) = agent.intrinsic().cloned() else {
        panic!("kept its discriminator")
    };
    let mut d = d;
    let xs = [-0.8f32, 0.0, 0.8];
    let mut r = [0.0f32; 3];
    d.rewards(&xs, 3, &mut r);
    assert!(
        r[2] > r[0] && r[2] > r[1],
        "reward rises towards the demos: {r:?}"
    );
    let mut x = start.to_vec();
    for _ in 0..50 {
        let a = agent.act_deterministic(&x, &[0.0]);
        x = clip_step(&x, &a, 0.1);
    }
    assert!(
        x[0] > 0.6,
        "the backward policy reaches the demo states: {x:?}"
    );
}

/// The entropy (nats) of the cells of a 10 × 10 grid over `[−1, 1]²` that `visits` fell in.
fn cell_entropy(visits: &[Vec<f32>]) -> f64 {
    let mut counts = [0u32; 100];
    for v in visits {
        let cell = |x: f32| (((x + 1.0) * 5.0) as usize).min(9);
        counts[cell(v[0]) * 10 + cell(v[1])] += 1;
    }
    let n = visits.len() as f64;
    counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = f64::from(c) / n;
            -p * p.ln()
        })
        .sum()
}

#[test]
fn r3l_perturbation_policy_spreads_visits_wider_than_a_random_walk() {
    const STEPS: u64 = 6000;
    const SIZE: f32 = 0.015;
    let r3l = R3lConfig {
        hidden_units: vec![64, 64],
        output_dim: 16,
        predictor_lr: 1e-3,
        batch_size: 64,
        ..R3lConfig::default()
    };
    let seeds = SeedStream::new(2);
    let mut agent = toy_agent(2, 2);
    agent.set_intrinsic(Intrinsic::Novelty(
        Novelty::new(&r3l, 2, seeds.rng("rnd")).unwrap(),
    ));
    let (mut s, mut visits) = (vec![0.0f32, 0.0], Vec::new());
    for step in 1..=STEPS {
        let a = agent.act(&s, &[0.0]);
        let s2 = clip_step(&s, &a, SIZE);
        agent.after_env_step(step, &s2, true);
        agent.update(stored(&s, a, &s2));
        if step > 1000 {
            visits.push(s2.clone());
        }
        s = s2;
    }
    let mut rng = seeds.rng("walk");
    let (mut w, mut walk) = (vec![0.0f32, 0.0], Vec::new());
    for step in 1..=STEPS {
        let a: Vec<f32> = (0..2)
            .map(|_| rand::Rng::random_range(&mut rng, -1.0f32..1.0))
            .collect();
        w = clip_step(&w, &a, SIZE);
        if step > 1000 {
            walk.push(w.clone());
        }
    }
    let (h, h_walk) = (cell_entropy(&visits), cell_entropy(&walk));
    assert!(
        h > h_walk + 0.3,
        "novelty {h:.3} nats vs random walk {h_walk:.3}"
    );
}

#[test]
fn baseline_settings_are_their_own_and_contradictions_are_errors() {
    let medal = small(Method::Medal, 1000);
    assert_eq!(
        medal.switcher.phase_step_limit, 120,
        "--set beats the overlay"
    );
    let plain = ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::Door),
        method: Some(Method::Medal),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(
        plain.switcher.phase_step_limit, 300,
        "medal.toml's policy_switch_frequency"
    );
    assert!(plain.separate_agents);
    assert!(
        plain.sac.trunc_as_terminal,
        "a MEDAL switch is LAST: not_done = 0"
    );
    assert!(!plain.sac.compute_success_probability);
    assert!(plain.to_toml().contains("[medal]"));
    assert!(!plain.to_toml().contains("[r3l]"));
    let vaprl = small(Method::Vaprl, 1000);
    assert!(!vaprl.separate_agents && vaprl.sac.compute_success_probability);
    let risc = small(Method::Risc, 1000);
    assert!(!risc.to_toml().contains("[medal]") && !risc.to_toml().contains("[vaprl]"));
    let refused = |method: Method, set: &str, key: &str| {
        let e = ExperimentConfig::resolve(&ConfigSources {
            env: Some(EnvName::Tabletop),
            method: Some(method),
            sets: vec![set.into()],
            ..Default::default()
        })
        .expect_err(set)
        .to_string();
        assert!(e.contains(key), "{set}: {e}");
    };
    refused(Method::Medal, "separate_agents=false", "separate_agents");
    refused(Method::Vaprl, "separate_agents=true", "separate_agents");
    refused(Method::Risc, "medal.batch_size=400", "medal.batch_size");
    refused(Method::Medal, "r3l.output_dim=8", "r3l.output_dim");
    refused(Method::Medal, "medal.batch_size=7", "medal.batch_size");
    refused(Method::Vaprl, "vaprl.epsilon=2", "vaprl.epsilon");
    refused(Method::R3l, "r3l.predictor_lr=-1", "r3l.predictor_lr");
    let e = ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::Minitaur),
        method: Some(Method::Vaprl),
        ..Default::default()
    })
    .expect_err("no demos")
    .to_string();
    assert!(e.contains("demonstrations"), "{e}");
}
