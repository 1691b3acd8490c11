//! SAC learns the `PointMass` sanity task, its success critic tracks the empirical
//! discounted success, runs are bit-for-bit reproducible (also across a checkpoint), and
//! `macs_per_update` counts exactly the GEMM work of an update.
//!
//! The test configuration differs from the paper's on purpose: small nets (`[64, 64]`,
//! batch 64, learning after 500 updates), lr 1e-3 instead of 3e-4 (to learn within a few
//! thousand steps), and γ = 0.95 instead of 0.99, so that the discounted success from the
//! start (about 0.95⁵ ≈ 0.77) is far from both 0 and 1 and a broken success critic cannot
//! match it by accident. Training episodes start anywhere in the box (exploring starts;
//! the reward is sparse), evaluation starts at the task's start state.
#![allow(clippy::unwrap_used)]

#[path = "common/point_mass.rs"]
mod episodes;

use episodes::{DIMS, Episodes, HORIZON, sac_config};
use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTransition};
use risc::env::point_mass::{self, PointMass};
use risc::seed::SeedStream;

fn new_agent(seeds: &SeedStream) -> SacAgent {
    SacAgent::new(&sac_config(), DIMS, seeds, "forward").unwrap()
}

/// Trains `agent` on `steps` steps of the episodic loop.
fn run(episodes: &mut Episodes, agent: &mut SacAgent, steps: usize) {
    for _ in 0..steps {
        let tr = episodes.step(|obs, goal| agent.act(obs, goal));
        agent.update(tr);
    }
}

/// Steps to success of the deterministic policy from `start` to `goal` (None: not within
/// the horizon).
fn greedy_steps(agent: &mut SacAgent, start: [f32; 2], goal: [f32; 2]) -> Option<usize> {
    let mut env = PointMass::new(start, vec![goal], 0.0);
    (1..=HORIZON).find(|_| {
        let a = agent.act_deterministic(&env.position(), &goal);
        point_mass::success(&env.step(&a), &goal)
    })
}

/// Monte-Carlo `E[γ^(T−1)·1{success}]` of the stochastic policy from `start`: what the
/// success critic estimates (`y = term + (1 − term)·γ·S̄(s', a' ~ π)`).
fn discounted_success(agent: &mut SacAgent, start: [f32; 2], goal: [f32; 2], n: usize) -> f32 {
    let gamma = agent.config().discount_rate;
    let mut total = 0.0;
    for _ in 0..n {
        let mut env = PointMass::new(start, vec![goal], 0.0);
        if let Some(t) = (1..=HORIZON).find(|_| {
            let a = agent.act(&env.position(), &goal);
            point_mass::success(&env.step(&a), &goal)
        }) {
            total += gamma.powi(t as i32 - 1);
        }
    }
    total / n as f32
}

/// 16 000 steps, not 8 000: the success head `(1 − cos x)/2` is flat where it reads 0, so
/// where the critic first learned "no success" from the start state it climbs back only
/// slowly as the bootstrapped targets reach it. At 8 000 steps 2 of 7 seeds still read
/// 0.03–0.22 at one or two goals whose Monte-Carlo value was 0.77; at 16 000 the same
/// seeds are within 0.03 at every goal, so the 0.15 tolerance below has a wide margin.
#[test]
fn sac_reaches_every_goal_and_its_success_critic_tracks_discounted_success() {
    let seeds = SeedStream::new(1);
    let mut agent = new_agent(&seeds);
    let mut episodes = Episodes::new(&seeds);
    let t0 = std::time::Instant::now();
    run(&mut episodes, &mut agent, 16_000);
    println!(
        "16000 steps ({} episodes) in {:.1}s, α = {:.3}",
        episodes.episodes,
        t0.elapsed().as_secs_f64(),
        agent.alpha()
    );
    let task = PointMass::default();
    let start = task.start();
    let gamma = agent.config().discount_rate;
    let (mut reached, mut sum_p, mut sum_mc) = (0, 0.0, 0.0);
    for &goal in task.goals() {
        let steps = greedy_steps(&mut agent, start, goal);
        let p = agent.success_prob(&start, &goal).unwrap();
        let mc = discounted_success(&mut agent, start, goal, 50);
        let greedy = steps.map_or(0.0, |k| gamma.powi(k as i32 - 1));
        // One step from the goal: the next state succeeds.
        let near = [goal[0] - 0.15f32.copysign(goal[0]), goal[1]];
        let p_near = agent.success_prob(&near, &goal).unwrap();
        println!(
            "goal {goal:?}: greedy steps {steps:?} (γ^(k−1) = {greedy:.3}), \
             success critic {p:.3} vs Monte Carlo {mc:.3}; one step away {p_near:.3}"
        );
        reached += usize::from(steps.is_some());
        // The twin minimum biases the estimate low, and it is a 5-sample mean.
        assert!(
            (p - mc).abs() < 0.15,
            "success critic {p} vs Monte Carlo {mc}"
        );
        assert!(
            (p - greedy).abs() < 0.15,
            "success critic {p} vs greedy {greedy}"
        );
        assert!(p_near > 0.85 && p_near > p + 0.1, "one step away: {p_near}");
        (sum_p, sum_mc) = (sum_p + p, sum_mc + mc);
    }
    let n = task.goals().len() as f32;
    assert!(
        (sum_p - sum_mc).abs() / n < 0.1,
        "mean {} vs {}",
        sum_p / n,
        sum_mc / n
    );
    assert!(reached as f32 / n >= 0.9);
}

#[test]
fn same_seed_same_parameters_also_through_a_checkpoint() {
    let seeds = SeedStream::new(5);
    let run = |steps: &[usize]| {
        let mut agent = new_agent(&seeds);
        let mut episodes = Episodes::new(&seeds);
        for &n in steps {
            run(&mut episodes, &mut agent, n);
            // A checkpoint round trip between the legs.
            let bytes = bincode::serialize(&agent).unwrap();
            agent = bincode::deserialize(&bytes).unwrap();
        }
        agent
    };
    let a = run(&[800]);
    let b = run(&[800]);
    let c = run(&[450, 350]); // the checkpoint falls before learning starts ...
    let d = run(&[650, 150]); // ... and after
    assert!(a.is_learning() && a.update_calls() == 800);
    for other in [&b, &c, &d] {
        assert_eq!(a.actor_params(), other.actor_params());
        assert_eq!(a.critic_params(), other.critic_params());
        assert_eq!(a.q_target_params(), other.q_target_params());
        assert_eq!(a.success_target_params(), other.success_target_params());
        assert_eq!(a.alpha().to_bits(), other.alpha().to_bits());
        assert_eq!(a.replay(), other.replay());
    }
    // A different seed gives different weights.
    let e = new_agent(&SeedStream::new(6));
    assert_ne!(new_agent(&seeds).actor_params(), e.actor_params());
}

#[test]
fn initial_state_matches_the_original() {
    let agent = new_agent(&SeedStream::new(7));
    // α₀ = exp(0) = 1; target entropy −|A|/2.
    assert_eq!(agent.alpha(), 1.0);
    assert_eq!(agent.target_entropy(), -1.0);
    // The success critic's initialisation re-initialised the shared trunk after the Q
    // target was copied: the Q target's heads equal the online heads but its trunk does
    // not; the success target equals the online success critic.
    let q = agent.q_critic();
    let (heads, trunk) = (q.heads_range(), q.trunk_range());
    let (online, target) = (agent.q_critic_params(), agent.q_target_params());
    assert_eq!(online[heads.clone()], target[heads]);
    assert_ne!(online[trunk.clone()], target[trunk]);
    assert_eq!(agent.success_critic_params(), agent.success_target_params());
    // The two critics share the trunk: the success critic's leading parameters.
    let s = agent.success_critic().unwrap();
    assert_eq!(
        agent.success_critic_params()[s.trunk_range()],
        agent.q_critic_params()[q.trunk_range()]
    );
    // Zero biases, LayerNorm gain 1 and bias 0.
    let ln = q.trunk.norm_offset;
    assert!(online[ln..ln + 50].iter().all(|&g| g == 1.0));
    assert!(online[ln + 50..ln + 100].iter().all(|&b| b == 0.0));
    let l = &agent.actor().mean;
    let bias = l.offset + l.in_dim * l.out_dim;
    assert!(
        agent.actor_params()[bias..bias + 2]
            .iter()
            .all(|&b| b == 0.0)
    );
}

#[test]
fn random_actions_until_learning_then_policy_samples() {
    let seeds = SeedStream::new(8);
    let mut agent = new_agent(&seeds);
    let mut episodes = Episodes::new(&seeds);
    run(&mut episodes, &mut agent, 500);
    assert!(!agent.is_learning());
    let before = agent.actor_params().to_vec();
    run(&mut episodes, &mut agent, 1);
    // Update call 501 is the first gradient step.
    assert!(agent.is_learning());
    assert_ne!(agent.actor_params(), &before[..]);
    let a = agent.act(&[0.0, 0.0], &[0.6, 0.6]);
    assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
    let g1 = agent.act_deterministic(&[0.0, 0.0], &[0.6, 0.6]);
    let g2 = agent.act_deterministic(&[0.0, 0.0], &[0.6, 0.6]);
    assert_eq!(g1, g2);
    let batch = agent.act_deterministic_batch(&[0.0, 0.0, 0.3, 0.3], &[0.6, 0.6, 0.6, 0.6], 2);
    // Batch 1 runs a GEMV, batch 2 a GEMM: equal up to summation order.
    assert!(
        batch[..2]
            .iter()
            .zip(&g1)
            .all(|(a, b)| (a - b).abs() < 1e-5)
    );
}

#[test]
fn macs_per_update_counts_every_gemm_of_an_update() {
    let seeds = SeedStream::new(9);
    let mut agent = new_agent(&seeds);
    let mut episodes = Episodes::new(&seeds);
    run(&mut episodes, &mut agent, 501);
    assert!(agent.is_learning());
    let tr = agent.replay().items()[0].clone();
    let before = risc::nn::gemm::macs_done();
    let stats = agent.update(tr);
    let done = risc::nn::gemm::macs_done() - before;
    assert!(stats.learned);
    assert_eq!(done, agent.macs_per_update());
}

/// Wall time of one update at the paper's sizes (`[256, 256]`, batch 256) on a 17-dim
/// observation, 9-dim goal and 6-dim action (EARL sawyer-door-like widths). Run with
/// `cargo test --release --test sac_learns_point_mass -- --ignored --nocapture`.
#[test]
#[ignore = "timing; run in release"]
fn time_paper_sized_update() {
    let dims = SacDims {
        obs: 17,
        goal: 9,
        action: 6,
    };
    let config = SacConfig {
        min_replay_history: 300,
        ..SacConfig::default()
    };
    let mut agent = SacAgent::new(&config, dims, &SeedStream::new(0), "bench").unwrap();
    let mut rng = SeedStream::new(1).rng("data");
    let mut v = |n: usize| -> Vec<f32> {
        use rand::Rng as _;
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    };
    let mut transition = || SacTransition {
        obs: v(17),
        goal: v(9),
        action: v(6),
        reward: 0.0,
        next_obs: v(17),
        terminated: false,
        truncated: false,
    };
    for _ in 0..310 {
        agent.update(transition());
    }
    let n = 50;
    let trs: Vec<SacTransition> = (0..n).map(|_| transition()).collect();
    let t0 = std::time::Instant::now();
    for tr in trs {
        agent.update(tr);
    }
    let per = t0.elapsed().as_secs_f64() / f64::from(n);
    let macs = agent.macs_per_update() as f64;
    println!(
        "update: {:.2} ms, {:.0} M multiply-adds, {:.1} GFLOP/s",
        per * 1e3,
        macs / 1e6,
        2.0 * macs / per / 1e9
    );
}
