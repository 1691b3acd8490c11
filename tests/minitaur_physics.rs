//! Minitaur2D physics (`src/env/minitaur.rs`): the walker stands under neutral commands; the
//! scripted trot reaches every goal on both sides (and its closed-loop "oracle" return beats
//! standing still); a bad gait flips it onto its back, where it stays whatever the legs do;
//! an overheated motor stays off until the next reset, and never shuts down with the
//! protection off; the reset randomizer is seeded; the observation layout, the backward
//! goal (and its quirk) and the dense reward through `ContinuousTask`.

use rand::Rng as _;
use risc::env::RewardType;
use risc::env::continuous::{ContinuousTask, TaskKind, TaskOptions};
use risc::env::minitaur::{
    self, CONTROL_DT, EVAL_HORIZON, GOAL_STATES, MOTORS, Minitaur, MinitaurOptions, STATE_DIM,
    TrotOracle, trot_action,
};
use risc::seed::SeedStream;

fn robot(seed: u64) -> Minitaur {
    Minitaur::new(MinitaurOptions::default(), &SeedStream::new(seed))
}

#[test]
fn it_stands_under_neutral_commands() {
    for seed in 0..3 {
        let mut m = robot(seed);
        let start = m.base();
        assert!(!m.is_fallen(), "seed {seed}: fallen after settling");
        for t in 0..EVAL_HORIZON {
            m.step(&[0.0; 8]);
            assert!(!m.is_fallen(), "seed {seed}: fell at step {t}");
        }
        let b = m.base();
        assert!((b[0] - start[0]).abs() < 0.01, "seed {seed}: drifted {b:?}");
        assert!((0.18..0.23).contains(&b[1]), "seed {seed}: height {b:?}");
        assert!(
            m.base_pitch().abs() < 0.02,
            "seed {seed}: pitch {}",
            m.base_pitch()
        );
        assert_eq!(m.shutdowns(), 0, "seed {seed}: a standing motor overheated");
    }
}

/// The return of one evaluation episode (EVAL_HORIZON steps) under `policy`.
fn episode_return(
    m: &mut Minitaur,
    goal: [f32; 2],
    mut policy: impl FnMut(&[f32], usize) -> [f32; 8],
) -> (f32, Option<usize>) {
    m.set_goal(goal);
    let mut s = m.state().to_vec();
    let (mut ret, mut first) = (0.0, None);
    for t in 0..EVAL_HORIZON {
        let o = m.step(&policy(&s, t));
        s = o[..STATE_DIM].to_vec();
        ret += minitaur::reward(&s, &goal);
        if first.is_none() && minitaur::success(&s, &goal) {
            first = Some(t);
        }
    }
    (ret, first)
}

#[test]
fn the_scripted_trot_reaches_every_goal_and_the_oracle_beats_standing() {
    let mut oracle_mean = 0.0;
    let mut standing_mean = 0.0;
    for (i, goal) in GOAL_STATES.into_iter().enumerate() {
        let dir = goal[0].signum();
        let (_, first) = episode_return(&mut robot(i as u64), goal, |_, t| {
            trot_action(t as f32 * CONTROL_DT, dir)
        });
        let first = first.unwrap_or_else(|| panic!("the open-loop trot never reached {goal:?}"));
        assert!(first < 600, "{goal:?} reached late, at {first}");
        let mut o = TrotOracle::default();
        let (oracle, reached) = episode_return(&mut robot(i as u64), goal, |s, _| o.act(s, &goal));
        assert!(reached.is_some(), "the oracle never reached {goal:?}");
        let (standing, _) = episode_return(&mut robot(i as u64), goal, |_, _| [0.0; 8]);
        println!(
            "goal {goal:?}: trot first success {first}, oracle return {oracle:.1}, standing {standing:.1}"
        );
        assert!(
            oracle > 0.5 * standing,
            "{goal:?}: oracle {oracle} vs standing {standing}"
        );
        oracle_mean += oracle / 4.0;
        standing_mean += standing / 4.0;
    }
    println!("mean oracle return {oracle_mean:.1}, standing still {standing_mean:.1}");
    // Standing at the origin costs 2·|gx| per step: −600 on average over the four goals.
    assert!((standing_mean + 600.0).abs() < 10.0, "{standing_mean}");
}

/// A bang-bang gait that throws the walker over backwards within a second.
fn bad_gait(t: usize) -> [f32; 8] {
    let s = (2.0 * std::f32::consts::PI * 2.0 * t as f32 * CONTROL_DT).sin();
    let g = if s > 0.0 { 1.0 } else { -1.0 };
    [g, -g, g, -g, g, g, g, g]
}

#[test]
fn a_bad_gait_flips_it_and_it_stays_on_its_back() {
    let mut m = robot(0);
    let mut flipped_at = None;
    for t in 0..200 {
        m.step(&bad_gait(t));
        if m.is_flipped() {
            flipped_at = Some(t);
            break;
        }
    }
    let at = flipped_at.expect("the bad gait did not flip the walker");
    assert!(m.is_fallen());
    let mut rng = SeedStream::new(1).rng("flail");
    for t in 0..2000 {
        let a: Vec<f32> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        m.step(&a);
        assert!(
            m.is_fallen() && m.is_flipped(),
            "it got up {t} steps after flipping at {at}: pitch {}",
            m.base_pitch()
        );
    }
    // Falls are not terminal: success and reward still depend only on the position.
    let s = m.state();
    let g = [minitaur::base_x(&s), 0.0];
    assert!(minitaur::success(&s, &g));
    m.reset_random();
    assert!(!m.is_fallen(), "the intervention stands it up again");
}

/// Every leg at full extension and full forward swing: the hips strain against the
/// body's weight until some overheat.
const STRAIN: [f32; 8] = [1.0; 8];

#[test]
fn an_overheated_motor_stays_off_until_the_next_reset() {
    let mut m = robot(0);
    let mut when = None;
    for t in 0..300 {
        m.step(&STRAIN);
        if when.is_none() && m.shutdowns() > 0 {
            when = Some(t);
        }
    }
    let when = when.expect("no motor overheated under the strain");
    // More than 1 s (100 control steps) of consecutive overload first.
    assert!(when >= 100, "shut down after {when} steps");
    let off = m.enabled();
    let n_off = off.iter().filter(|&&e| !e).count();
    assert_eq!(n_off as u64, m.shutdowns());
    for _ in 0..500 {
        m.step(&[0.0; 8]);
        assert_eq!(m.enabled(), off, "a shut-down motor came back on");
    }
    m.reset_random();
    assert_eq!(m.enabled(), [true; MOTORS]);
    // Without the protection the same strain never shuts a motor down.
    let mut m = Minitaur::new(
        MinitaurOptions {
            overheat_protection: false,
            ..MinitaurOptions::default()
        },
        &SeedStream::new(0),
    );
    for _ in 0..300 {
        m.step(&STRAIN);
    }
    assert_eq!((m.shutdowns(), m.enabled()), (0, [true; MOTORS]));
}

#[test]
fn the_reset_randomizer_is_seeded() {
    let a = robot(0);
    let b = robot(1);
    assert_ne!(a.physical(), b.physical(), "two seeds, one robot");
    assert_eq!(robot(1), b, "not reproducible");
    let p = a.physical();
    assert!(p.mass_scale.iter().all(|m| (0.8..1.2).contains(m)));
    assert!((14.8..16.8).contains(&p.voltage) && (0.8..1.5).contains(&p.foot_friction));
    let mut r = robot(0);
    let first = r.physical();
    r.reset_random();
    assert_ne!(r.physical(), first, "every intervention draws again");
    let plain = Minitaur::new(
        MinitaurOptions {
            randomize: false,
            ..MinitaurOptions::default()
        },
        &SeedStream::new(0),
    );
    assert_eq!(plain.physical(), minitaur::Physical::default());
}

#[test]
fn observation_goals_and_reward_come_through_the_task() {
    let mut t =
        ContinuousTask::with_seeds(TaskKind::Minitaur, RewardType::Dense, &SeedStream::new(0));
    let d = t.dims();
    assert_eq!((d.obs, d.goal, d.action), (30, 2, 8));
    let s = t.reset();
    assert_eq!(s.len(), 30);
    // quaternion (0, sin φ/2, 0, cos φ/2), base (x, 0)
    assert_eq!((s[24], s[26], s[29]), (0.0, 0.0, 0.0));
    assert!(s[27] > 0.999 && s[28].abs() < 1e-3, "{s:?}");
    assert_eq!(t.goal_states().len(), 4);
    assert_eq!(t.initial_states(), vec![vec![0.0, 0.0]]);
    assert!(t.demos().expect("no demos to build").is_none());
    // Standing at the start: reward −2·|gx|, success only at the backward goal.
    assert!((t.reward(&s, &[0.4, 0.0]) + 0.8).abs() < 1e-2);
    assert!(t.success(&s, &[0.0, 0.0]) && !t.success(&s, &[0.2, 0.0]));
    // set_state places the pose it is given.
    let mut u =
        ContinuousTask::with_seeds(TaskKind::Minitaur, RewardType::Dense, &SeedStream::new(1));
    let mut moved = s.clone();
    moved[28] = -0.7;
    u.set_state(&moved);
    let back = u.state();
    assert_eq!(&back[..8], &moved[..8]);
    assert!((back[28] + 0.7).abs() < 1e-6);
    // The quirk: the backward goal is one forward goal, drawn once per run.
    let quirky = |seed| {
        ContinuousTask::with_options(
            TaskKind::Minitaur,
            RewardType::Dense,
            TaskOptions {
                minitaur: MinitaurOptions {
                    backward_goal_quirk: true,
                    ..MinitaurOptions::default()
                },
                ..TaskOptions::default()
            },
            &SeedStream::new(seed),
        )
        .initial_states()
    };
    let goals: Vec<Vec<Vec<f32>>> = (0..8).map(quirky).collect();
    for g in &goals {
        assert_eq!(g.len(), 1);
        assert!(
            GOAL_STATES.iter().any(|f| f.as_slice() == g[0].as_slice()),
            "{g:?}"
        );
    }
    assert!(
        goals.iter().any(|g| g != &goals[0]),
        "every seed drew the same goal"
    );
    assert_eq!(quirky(3), goals[3]);
    // Evaluation envs keep the options.
    let q = ContinuousTask::with_options(
        TaskKind::Minitaur,
        RewardType::Dense,
        TaskOptions {
            minitaur: MinitaurOptions {
                overheat_protection: false,
                ..MinitaurOptions::default()
            },
            ..TaskOptions::default()
        },
        &SeedStream::new(0),
    );
    assert!(!q.sibling().options().minitaur.overheat_protection);
}
