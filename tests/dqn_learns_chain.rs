//! Contract: the goal-conditioned DQN with its success critic solves a 5-state chain in
//! seconds, and the success critic's estimate at the start approaches the discounted
//! success probability of the optimal policy, γ^(d−1) for d = 4 steps to the goal (the
//! reward-1 transition into the goal is terminal, so the state next to the goal has p = 1).
//!
//! Runs natively under `cargo test` and, unchanged, in headless Chromium
//! (`cargo test --target wasm32-unknown-unknown --test dqn_learns_chain`, see `tests/web.rs`).

use risc::agent::{ConvQNetConfig, DqnConfig, EpsilonSchedule, GridDqn, GridInput, GridTransition};
use risc::env::{FourRooms, FourRoomsLayout};
use risc::seed::SeedStream;
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

fn chain() -> FourRoomsLayout {
    let mut rows = vec!["###################"; 19];
    rows[9] = "#A...G#############";
    FourRoomsLayout::from_ascii(&rows).expect("valid layout")
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn dqn_and_success_critic_solve_a_five_state_chain() {
    let layout = chain();
    assert_eq!(layout.free_cells().len(), 5);
    let cfg = DqnConfig {
        batch_size: 32,
        min_replay_history: 200,
        target_net_update_period: 100,
        epsilon_schedule: EpsilonSchedule {
            init_value: 1.0,
            end_value: 0.1,
            steps: 1_000,
        },
        representation_net: ConvQNetConfig {
            channels: vec![8],
            mlp_layers: vec![32],
            ..Default::default()
        },
        ..DqnConfig::default()
    };
    let seeds = SeedStream::new(3);
    let mut agent = GridDqn::new(
        &cfg,
        layout.walls(),
        true,
        &mut seeds.rng("init"),
        seeds.rng("act"),
        seeds.rng("replay"),
    );
    let mut env = FourRooms::new(layout.clone());
    let goal = layout.goal();
    let input = |agent| GridInput { agent, goal };
    let mut t = 0;
    for _ in 0..8_000 {
        let s = env.agent();
        let a = agent.act(input(s));
        let (s2, _) = env.step(a);
        t += 1;
        let terminated = FourRooms::success(s2, goal);
        let truncated = !terminated && t >= 20;
        agent.update(GridTransition {
            obs: s,
            action: a as u8,
            reward: FourRooms::reward(s2, goal),
            next_obs: s2,
            goal,
            terminated,
            truncated,
        });
        if terminated || truncated {
            env.reset();
            t = 0;
        }
    }
    // Greedy policy: right from every non-goal state.
    let start = layout.start();
    let cells: Vec<_> = layout
        .free_cells()
        .iter()
        .copied()
        .filter(|&c| c != goal)
        .collect();
    let q = agent.q_values(&cells.iter().map(|&c| input(c)).collect::<Vec<_>>());
    for (c, row) in cells.iter().zip(q.chunks_exact(4)) {
        assert_eq!(
            risc::agent::dqn_argmax(row),
            0,
            "greedy action at {c:?}: {row:?}"
        );
    }
    // Q(start, right) ≈ γ³ and the success critic's p(start) ≈ γ³.
    let gamma: f32 = 0.95;
    let want = gamma.powi(3);
    let p = agent.success_prob(input(start));
    assert!(
        (q[0] - want).abs() < 0.05,
        "Q(start, right) = {} vs {want}",
        q[0]
    );
    assert!((p - want).abs() < 0.05, "p(start) = {p} vs {want}");
    // Every state: p ≈ γ^(d−1), d its distance to the goal, and p rises towards the goal.
    // (σ(x − 2) saturates slowly near 1, so the state next to the goal lags most.)
    let dist = layout.distances_to(goal);
    let mut last = 0.0;
    for &c in &cells {
        let want = gamma.powi(dist[c.index()] as i32 - 1);
        let p = agent.success_prob(input(c));
        assert!((p - want).abs() < 0.15, "p({c:?}) = {p} vs {want}");
        assert!(
            p > last,
            "p must increase towards the goal: {p} after {last}"
        );
        last = p;
    }
}
