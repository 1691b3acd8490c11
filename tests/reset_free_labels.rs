//! Contract (`GCResetFree.update` in `risc/agents/gc_rf_agent.py`): every phase end is
//! labelled exactly — success ⇒ stored `terminated`, switch or phase limit ⇒ stored
//! `truncated`, never both, and every other transition of a phase neither; rewards and
//! terminals are recomputed from the phase goal; forward phases use the goal state and
//! backward phases the initial state; directions alternate (RISC, FBRL, RC) or stay forward
//! (naive, episodic); the RISC switcher decides on the *pre-action* state.

use risc::agent::{GridInput, GridTransition};
use risc::config::{ConfigSources, ExperimentConfig, Method};
use risc::env::{Cell, Direction, EpisodeEnd, Truncation};
use risc::metrics::PhaseRecord;
use risc::run::Trainer;

fn config(method: Method, sets: &[&str]) -> ExperimentConfig {
    let mut all = vec![
        "agent.representation_net.channels=[4]",
        "agent.representation_net.mlp_layers=[8]",
        "agent.batch_size=16",
        "agent.min_replay_history=200",
        "test_frequency=1000",
        "vis_frequency=1000",
    ];
    all.extend_from_slice(sets);
    ExperimentConfig::resolve(&ConfigSources {
        method: Some(method),
        train_steps: Some(2_000),
        sets: all.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    })
    .expect("valid config")
}

fn run(cfg: ExperimentConfig) -> (Trainer, Vec<PhaseRecord>) {
    let mut t = Trainer::new(cfg).expect("builds");
    let mut phases = Vec::new();
    while !t.finished() {
        if let Some(p) = t.step().phase_end {
            phases.push(p);
        }
    }
    (t, phases)
}

fn check_labels(method: Method) {
    let cfg = config(method, &[]);
    let m = cfg.switcher.phase_step_limit;
    let (t, phases) = run(cfg);
    let start = Cell::new(1, 1);
    let goal = Cell::new(17, 17);
    let mut replays: Vec<(&[GridTransition], usize)> =
        vec![(t.forward_agent().replay().items(), 0)];
    if let Some(b) = t.backward_agent() {
        replays.push((b.replay().items(), 0));
    }
    let total: usize = replays.iter().map(|r| r.0.len()).sum();
    assert_eq!(
        total as u64,
        t.steps_done(),
        "one stored transition per step"
    );
    for (k, p) in phases.iter().enumerate() {
        let expected_dir = match method {
            Method::Naive | Method::Episodic => Direction::Forward,
            _ if k % 2 == 0 => Direction::Forward,
            _ => Direction::Backward,
        };
        assert_eq!(p.direction, expected_dir, "phase {k} direction");
        let r = &mut replays[usize::from(p.direction == Direction::Backward)];
        let tr = &r.0[r.1..r.1 + p.length as usize];
        r.1 += p.length as usize;
        let want_goal = if p.direction == Direction::Forward {
            goal
        } else {
            start
        };
        for (i, x) in tr.iter().enumerate() {
            assert_eq!(x.goal, want_goal, "phase {k} goal");
            assert_eq!(
                x.terminated,
                x.next_obs == x.goal,
                "terminated = success(s', g)"
            );
            assert_eq!(
                x.reward,
                if x.terminated { 1.0 } else { 0.0 },
                "reward_fn(s', g)"
            );
            assert!(!(x.terminated && x.truncated), "never both");
            if i + 1 < tr.len() {
                assert!(
                    !x.terminated && !x.truncated,
                    "phase {k} step {i} is not an end"
                );
                assert_eq!(tr[i + 1].obs, x.next_obs, "continuity within a phase");
            }
        }
        let last = tr[tr.len() - 1];
        match p.end {
            EpisodeEnd::Terminated => assert!(last.terminated),
            EpisodeEnd::Truncated(Truncation::PhaseLimit) => {
                assert!(last.truncated && p.length == m, "phase limit at M");
            }
            EpisodeEnd::Truncated(Truncation::Switch) => {
                assert!(last.truncated && p.length < m);
                assert!(
                    matches!(method, Method::Risc | Method::Rc),
                    "{method:?} never switches"
                );
            }
            EpisodeEnd::Truncated(Truncation::EnvHorizon) => panic!("4rooms has no horizon"),
        }
        assert!(p.length <= m);
        if method == Method::Episodic {
            assert_eq!(tr[0].obs, start, "episodic phases start at the start");
        }
        if method == Method::Rc && p.end == EpisodeEnd::Truncated(Truncation::Switch) {
            assert_eq!(
                p.direction,
                Direction::Backward,
                "RC switches only backward"
            );
            assert!(p.success_prob.is_some_and(|v| v < 0.2));
        }
    }
}

#[test]
fn labels_risc() {
    check_labels(Method::Risc);
}

#[test]
fn labels_fbrl() {
    check_labels(Method::Fbrl);
}

#[test]
fn labels_naive() {
    check_labels(Method::Naive);
}

#[test]
fn labels_rc() {
    check_labels(Method::Rc);
}

#[test]
fn labels_episodic() {
    check_labels(Method::Episodic);
}

#[test]
fn risc_switch_reads_the_pre_action_state() {
    // No learning, so the success nets keep their initial parameters and the logged p can
    // be recomputed exactly.
    let cfg = config(Method::Risc, &["agent.min_replay_history=1000000"]);
    let (mut t, phases) = run(cfg);
    let fwd: Vec<GridTransition> = t.forward_agent().replay().items().to_vec();
    let bwd: Vec<GridTransition> = t
        .backward_agent()
        .expect("risc has one")
        .replay()
        .items()
        .to_vec();
    let (mut i_f, mut i_b) = (0, 0);
    let mut differs = 0;
    for p in &phases {
        let (list, i) = match p.direction {
            Direction::Forward => (&fwd, &mut i_f),
            Direction::Backward => (&bwd, &mut i_b),
        };
        *i += p.length as usize;
        let last = list[*i - 1];
        let logged = p.success_prob.expect("risc logs p");
        let agent = t.agent_for(p.direction);
        let pre = agent.success_prob(GridInput {
            agent: last.obs,
            goal: last.goal,
        });
        let post = agent.success_prob(GridInput {
            agent: last.next_obs,
            goal: last.goal,
        });
        assert_eq!(logged, pre, "p(s_(t-1), g), bit for bit");
        if pre != post {
            differs += 1;
        }
    }
    assert!(
        differs > 10,
        "the check must be able to tell s from s' ({differs})"
    );
}
