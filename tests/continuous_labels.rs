//! Exact phase and episode-end labelling of the continuous reset-free trainer (as in
//! `risc/agents/gc_rf_agent.py` and `risc/runners/reset_free_runner.py`), checked
//! transition by transition against what the agent stored in its replay:
//! * reward and `terminated` are the task's pure functions of `(s', g)` with the phase goal;
//! * a phase ends exactly at its stored `terminated ∨ truncated` transition, with the label
//!   `success` iff terminated, `env_horizon` iff the intervention period was reached,
//!   `phase_limit` iff `t = M`, `switch` otherwise (and only once `t ≥ m`);
//! * goals stay fixed within a phase and come from the goal states (forward) or the
//!   initial states (backward); directions alternate, and after an intervention the env is
//!   back at the initial state and the next phase is forward;
//! * naive stays forward, episodic resets after every phase, fbrl never switches, and the
//!   ablations configure the agent as documented.
#![allow(clippy::unwrap_used)]

use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method, MethodParts, SwitchRule};
use risc::env::point_mass;
use risc::env::{Direction, EpisodeEnd, Truncation};
use risc::metrics::PhaseRecord;
use risc::run::ContinuousTrainer;

const HORIZON: u64 = 700;

fn config(method: Method) -> ExperimentConfig {
    let mut sets = vec![
        format!("train_horizon={HORIZON}"),
        "sac.min_replay_history=300".into(),
        "sac.hidden_units=[16, 16]".into(),
        "sac.batch_size=16".into(),
        "test_frequency=1000".into(),
    ];
    // Only RISC's switch rule reads m (a key a run would ignore is an error).
    if MethodParts::of(method, true).switch == SwitchRule::Risc {
        sets.push("switcher.minimum_steps=3".into());
    }
    ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::PointMass),
        method: Some(method),
        train_steps: Some(2500),
        sets,
        ..Default::default()
    })
    .unwrap()
}

fn run(method: Method) -> (ContinuousTrainer, Vec<PhaseRecord>) {
    let mut t = ContinuousTrainer::new(config(method)).unwrap();
    let mut phases = Vec::new();
    while !t.finished() {
        if let Some(p) = t.step().phase_end {
            phases.push(p);
        }
    }
    (t, phases)
}

fn check(method: Method) -> Vec<PhaseRecord> {
    let (t, phases) = run(method);
    let cfg = t.config().clone();
    let (m_limit, m_min) = (cfg.switcher.phase_step_limit, cfg.switcher.minimum_steps);
    let items = t.agent().replay().items();
    assert_eq!(
        items.len() as u64,
        cfg.train_steps,
        "no demos for the point mass"
    );
    let goals = t.env().goal_states();
    let start = t.env().initial_states()[0].clone();
    let mut p_iter = phases.iter();
    let mut phase_start = 0usize;
    let mut direction = Direction::Forward;
    for (i, tr) in items.iter().enumerate() {
        let step = i as u64 + 1;
        assert_eq!(
            tr.terminated,
            point_mass::success(&tr.next_obs, &tr.goal),
            "{step}"
        );
        assert_eq!(
            tr.reward,
            point_mass::reward(&tr.next_obs, &tr.goal),
            "{step}"
        );
        let pool_ok = match direction {
            Direction::Forward => goals.contains(&tr.goal),
            Direction::Backward => tr.goal == start,
        };
        assert!(pool_ok, "step {step}: goal {:?} for {direction:?}", tr.goal);
        assert_eq!(
            tr.goal, items[phase_start].goal,
            "goal fixed within a phase"
        );
        let t_phase = (i - phase_start + 1) as u32;
        assert!(t_phase <= m_limit, "phase longer than M at {step}");
        if tr.terminated || tr.truncated {
            let rec = p_iter.next().expect("a phase record for every phase end");
            assert_eq!(rec.step, step);
            assert_eq!(rec.length, t_phase);
            assert_eq!(rec.direction, direction);
            let horizon = step.is_multiple_of(HORIZON);
            let expected = if tr.terminated {
                EpisodeEnd::Terminated
            } else if horizon {
                EpisodeEnd::Truncated(Truncation::EnvHorizon)
            } else if t_phase == m_limit {
                EpisodeEnd::Truncated(Truncation::PhaseLimit)
            } else {
                assert!(t_phase >= m_min, "switch before m at {step}");
                EpisodeEnd::Truncated(Truncation::Switch)
            };
            assert_eq!(rec.end, expected, "step {step}");
            let reset = horizon || method == Method::Episodic;
            if let Some(next) = items.get(i + 1) {
                if reset {
                    assert_eq!(next.obs, start, "reset to the initial state after {step}");
                } else {
                    assert_eq!(next.obs, tr.next_obs, "continuous after {step}");
                }
            }
            direction = match method {
                _ if reset => Direction::Forward,
                Method::Naive | Method::Episodic => Direction::Forward,
                _ => direction.flip(),
            };
            phase_start = i + 1;
        } else {
            assert!(
                !step.is_multiple_of(HORIZON),
                "the horizon always ends a phase"
            );
            if let Some(next) = items.get(i + 1) {
                assert_eq!(next.obs, tr.next_obs, "reset-free within a phase at {step}");
            }
        }
    }
    assert!(
        p_iter.next().is_none(),
        "no phase record without a stored end"
    );
    assert_eq!(t.counters().phases, phases.len() as u64);
    let horizons = phases
        .iter()
        .filter(|p| p.end == EpisodeEnd::Truncated(Truncation::EnvHorizon))
        .count() as u64;
    let ends_at_horizon = phases
        .iter()
        .filter(|p| p.step.is_multiple_of(HORIZON))
        .count() as u64;
    assert_eq!(
        ends_at_horizon,
        cfg.train_steps / HORIZON,
        "every period ends a phase"
    );
    if method != Method::Episodic {
        // Interventions are counted (a success exactly at the horizon is labelled success).
        assert_eq!(t.counters().resets, cfg.train_steps / HORIZON);
        assert!(horizons <= t.counters().resets);
    }
    phases
}

#[test]
fn risc_labels_every_phase_end_exactly() {
    let phases = check(Method::Risc);
    let ends = |e: EpisodeEnd| phases.iter().filter(|p| p.end == e).count();
    assert!(
        ends(EpisodeEnd::Truncated(Truncation::Switch)) > 0,
        "RISC switches"
    );
    assert!(ends(EpisodeEnd::Truncated(Truncation::PhaseLimit)) > 0);
    assert!(phases.iter().any(|p| p.direction == Direction::Backward));
    assert!(phases.iter().all(|p| p.success_prob.is_some()));
}

#[test]
fn baselines_label_their_phases_exactly() {
    for method in [
        Method::Fbrl,
        Method::Naive,
        Method::Episodic,
        Method::RiscNoSwitching,
    ] {
        let phases = check(method);
        assert!(
            phases
                .iter()
                .all(|p| p.end != EpisodeEnd::Truncated(Truncation::Switch)),
            "{method:?} never switches"
        );
        assert!(phases.iter().all(|p| p.success_prob.is_none()));
        let backward = phases.iter().any(|p| p.direction == Direction::Backward);
        assert_eq!(
            backward,
            MethodParts::of(method, true).has_backward(),
            "{method:?}"
        );
    }
    check(Method::RiscNoBootstrap);
}

#[test]
fn methods_configure_bootstrapping_and_the_success_critic() {
    for (method, terminal, critic) in [
        (Method::Risc, false, true),
        (Method::RiscNoBootstrap, true, true),
        (Method::RiscNoSwitching, false, false),
        (Method::Fbrl, true, false),
        (Method::Naive, false, false),
    ] {
        let t = ContinuousTrainer::new(config(method)).unwrap();
        let sac = t.agent().config();
        assert_eq!(sac.trunc_as_terminal, terminal, "{method:?}");
        assert_eq!(t.agent().success_critic().is_some(), critic, "{method:?}");
    }
    let e = ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::Tabletop),
        method: Some(Method::Rc),
        ..Default::default()
    })
    .expect_err("rc is a 4rooms method");
    assert!(e.to_string().contains("method"), "{e}");
}

#[test]
fn tabletop_loads_every_demo_into_the_shared_replay() {
    let cfg = ExperimentConfig::resolve(&ConfigSources {
        env: Some(EnvName::Tabletop),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(cfg.train_horizon, 200_000);
    assert_eq!(cfg.switcher.phase_step_limit, 200);
    let t = ContinuousTrainer::new(cfg.clone()).unwrap();
    assert_eq!(t.demo_transitions(), 1278 + 1256);
    let items = t.agent().replay().items();
    assert_eq!(items.len(), 1278 + 1256);
    assert_eq!(items.iter().filter(|t| t.terminated).count(), 24);
    assert!(items.iter().all(|t| !t.truncated));
    assert_eq!(t.agent().update_calls(), 0, "demos are not update calls");
    let no_demo = ExperimentConfig {
        use_demo: false,
        ..cfg
    };
    let t = ContinuousTrainer::new(no_demo).unwrap();
    assert!(t.agent().replay().is_empty());
}
