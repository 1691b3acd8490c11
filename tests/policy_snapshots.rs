//! Policy snapshots (`snapshots/` of a run directory): written at step 0, every
//! `snapshot_frequency` steps and at the end; the same bytes with or without an
//! interruption and a resume from an older checkpoint; loaded into a fresh run of the same
//! config they act like the run they were taken from (within half precision's rounding);
//! a snapshot of another configuration, or a damaged file, is refused with its name.
#![allow(clippy::unwrap_used)]

use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::metrics::{Outcome, RunDir};
use risc::run::{Run, Snapshot};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

fn sac_small(env: EnvName, steps: u64, extra: &[&str]) -> ExperimentConfig {
    let mut sets: Vec<String> = [
        "sac.min_replay_history=100",
        "sac.hidden_units=[16, 16]",
        "sac.batch_size=16",
        "sac.trunk_dim=8",
        "test_frequency=100",
        "test_episodes=2",
        "test_max_steps=30",
        "checkpoint_frequency=0",
        "snapshot_frequency=100",
    ]
    .map(String::from)
    .to_vec();
    sets.extend(extra.iter().map(|s| (*s).to_string()));
    ExperimentConfig::resolve(&ConfigSources {
        env: Some(env),
        train_steps: Some(steps),
        sets,
        ..Default::default()
    })
    .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("risc-snap-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Drives the run in `dir` until it finishes or `stop_at` steps are done.
fn drive(dir: &Path, stop_at: Option<u64>) -> Outcome {
    let mut rd = RunDir::open(dir).unwrap();
    let stop = AtomicBool::new(false);
    rd.drive(&stop, &mut |run: &Run, _| {
        if Some(run.steps_done()) == stop_at {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap()
}

/// Every file under `snapshots/`, name → bytes.
fn snapshot_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn snapshots_are_indexed_and_identical_across_interruptions_and_an_old_checkpoint() {
    let cfg = sac_small(EnvName::Tabletop, 350, &["checkpoint_frequency=1000"]);
    let whole = scratch("whole");
    drop(RunDir::create(cfg.clone(), &whole).unwrap());
    assert!(matches!(drive(&whole, None), Outcome::Finished(_)));
    let files = snapshot_files(&whole);
    let names: Vec<&str> = files.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "index.csv",
            "step-000000000.bin",
            "step-000000100.bin",
            "step-000000200.bin",
            "step-000000300.bin",
            "step-000000350.bin"
        ]
    );
    let index = String::from_utf8(files[0].1.clone()).unwrap();
    let mut rows = index.lines();
    assert_eq!(rows.next(), Some("step,file,bytes"));
    for ((row, (name, bytes)), step) in rows.zip(&files[1..]).zip([0, 100, 200, 300, 350]) {
        assert_eq!(row, format!("{step},{name},{}", bytes.len()));
        let snap = Snapshot::from_bytes(bytes, name).unwrap();
        assert_eq!(
            (snap.step, snap.env.as_str(), snap.method.as_str()),
            (step, "tabletop", "risc")
        );
        assert_eq!(
            snap.tensors
                .iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>(),
            ["forward/actor", "forward/success"],
            "tabletop RISC shares one agent: its actor and its success critic"
        );
    }
    assert_ne!(
        files[1].1, files[2].1,
        "the networks learn between snapshots"
    );

    // Interrupted at 150 (checkpoint there), driven on to 320, then put back to the 150
    // checkpoint as if killed at 320: the rows after 150 are rewritten once, the same.
    let split = scratch("split");
    drop(RunDir::create(cfg, &split).unwrap());
    assert!(matches!(
        drive(&split, Some(150)),
        Outcome::Interrupted(150)
    ));
    let at_150 = std::fs::read(split.join("checkpoint.bin")).unwrap();
    assert!(matches!(
        drive(&split, Some(320)),
        Outcome::Interrupted(320)
    ));
    std::fs::write(split.join("checkpoint.bin"), at_150).unwrap();
    assert!(matches!(drive(&split, None), Outcome::Finished(_)));
    assert_eq!(snapshot_files(&split), files);
    for d in [whole, split] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Largest absolute difference between two equally long vectors.
fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Deterministic actions and success-critic values of the forward agent at `n` states.
fn sac_outputs(run: &mut Run, n: usize) -> (Vec<f32>, Vec<f32>) {
    let t = run.continuous_mut().unwrap();
    let dims = t.forward_agent().dims();
    let w = dims.obs + dims.goal;
    let x: Vec<f32> = (0..n * w)
        .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
        .collect();
    let (obs, goals): (Vec<f32>, Vec<f32>) = {
        let mut o = Vec::new();
        let mut g = Vec::new();
        for row in x.chunks_exact(w) {
            o.extend_from_slice(&row[..dims.obs]);
            g.extend_from_slice(&row[dims.obs..]);
        }
        (o, g)
    };
    let (_, agent, _) = t.task_and_agents();
    let actions = agent.act_deterministic_batch(&obs, &goals, n);
    let values = agent.success_map(&x, n).unwrap();
    (actions, values)
}

#[test]
fn a_loaded_sac_snapshot_acts_like_its_run_within_half_precision() {
    let cfg = sac_small(EnvName::Tabletop, 5_000, &[]);
    let mut trained = Run::new(cfg.clone()).unwrap();
    for _ in 0..600 {
        trained.step();
    }
    let snap = trained.snapshot();
    let bytes = snap.to_bytes();
    let mut viewer = Run::new(cfg).unwrap();
    let (a0, v0) = sac_outputs(&mut viewer, 64);
    let (a, v) = sac_outputs(&mut trained, 64);
    assert!(
        max_diff(&a0, &a) > 0.05,
        "the untrained actor acts otherwise"
    );
    viewer
        .load_snapshot(&Snapshot::from_bytes(&bytes, "mem").unwrap())
        .unwrap();
    let (a1, v1) = sac_outputs(&mut viewer, 64);
    // Half precision rounds each parameter by ≤ 2⁻¹¹ relative; through the trunk, two
    // hidden layers and the tanh that moved these actions by 3.6e-4 and the success values
    // by 4.6e-5 (the untrained actor is 0.34 away).
    assert!(max_diff(&a1, &a) < 2e-3, "actions {}", max_diff(&a1, &a));
    assert!(
        max_diff(&v1, &v) < 2e-3,
        "success values {}",
        max_diff(&v1, &v)
    );
    assert!(max_diff(&v0, &v) > max_diff(&v1, &v));
}

#[test]
fn a_loaded_grid_snapshot_gives_its_q_values_and_both_controllers() {
    let cfg = ExperimentConfig::resolve(&ConfigSources {
        method: Some(Method::Risc),
        train_steps: Some(5_000),
        sets: vec![
            "agent.representation_net.channels=[4]".into(),
            "agent.representation_net.mlp_layers=[8]".into(),
            "agent.batch_size=16".into(),
            "agent.min_replay_history=100".into(),
        ],
        ..Default::default()
    })
    .unwrap();
    let mut trained = Run::new(cfg.clone()).unwrap();
    for _ in 0..500 {
        trained.step();
    }
    let snap = trained.snapshot();
    let names: Vec<&str> = snap.tensors.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "forward/q",
            "forward/success",
            "backward/q",
            "backward/success"
        ]
    );
    let mut viewer = Run::new(cfg).unwrap();
    viewer.load_snapshot(&snap).unwrap();
    let inputs: Vec<risc::agent::GridInput> = (0..40)
        .map(|i| risc::agent::GridInput {
            agent: risc::env::Cell::from_index(20 + i),
            goal: risc::env::Cell::from_index(300 - i),
        })
        .collect();
    let q = |r: &mut Run| {
        let t = r.grid_mut().unwrap();
        let (_, f, b) = t.task_and_agents();
        let mut out = f.q_values(&inputs);
        out.extend(b.unwrap().success_probs(&inputs));
        out
    };
    let (qt, qv) = (q(&mut trained), q(&mut viewer));
    assert!(max_diff(&qt, &qv) < 1e-2, "{}", max_diff(&qt, &qv));
}

#[test]
fn snapshots_of_other_configurations_and_damaged_files_are_refused_by_name() {
    let snap = Run::new(sac_small(EnvName::Tabletop, 500, &[]))
        .unwrap()
        .snapshot();
    let mut door = Run::new(sac_small(EnvName::Door, 500, &[])).unwrap();
    let err = door.load_snapshot(&snap).unwrap_err().to_string();
    assert!(err.contains("tabletop") && err.contains("door"), "{err}");
    let mut wider = Run::new(sac_small(
        EnvName::Tabletop,
        500,
        &["sac.hidden_units=[32, 32]"],
    ))
    .unwrap();
    let err = wider.load_snapshot(&snap).unwrap_err().to_string();
    assert!(
        err.contains("forward/actor") && err.contains("another configuration"),
        "{err}"
    );
    let bytes = snap.to_bytes();
    let err = Snapshot::from_bytes(&bytes[..bytes.len() / 2], "step-000000500.bin")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("step-000000500.bin") && err.contains("truncated"),
        "{err}"
    );
}

#[test]
fn snapshot_frequency_zero_writes_no_snapshots() {
    let dir = scratch("off");
    drop(
        RunDir::create(
            sac_small(EnvName::Tabletop, 120, &["snapshot_frequency=0"]),
            &dir,
        )
        .unwrap(),
    );
    assert!(matches!(drive(&dir, None), Outcome::Finished(_)));
    assert!(!dir.join("snapshots").exists());
    let _ = std::fs::remove_dir_all(dir);
}
