//! Pinned outputs of short seeded runs of **every (task, method) pair**, through the CLI.
//!
//! Each pair trains a few hundred steps with small networks (learning, switches, phase
//! limits, evaluations, Figure 3 maps on 4rooms, interventions and demos on the continuous
//! tasks) and the SHA-256 of `eval.csv`, `phases.csv`, `fig3.jsonl` (where the task writes
//! one) and `summary.json` without its `timing` is compared with `tests/golden/runs.json`.
//!
//! The goldens were written by commit 4685c79's binary, before the controller was rewritten
//! as one type, and are the proof that the rewrite computes what the two trainers computed.
//! They are never regenerated to fit a change: a change that moves a number on purpose says
//! so in its commit:
//! - cee80af moved the VaPRL entries: every VaPRL `summary.json` gained
//!   `baseline.qualified_subgoal_share`, and the four-goal tabletops' evaluations moved
//!   because a goal's subgoals now come from that goal's demos (door and peg kept their
//!   `eval.csv` and `phases.csv`);
//! - the commit that relabels VaPRL's demonstrations with hindsight goals moved every VaPRL
//!   pair again (its replay holds `relabel_goals` more copies of each demo); no other pair
//!   changed;
//! - the next one gave every VaPRL `summary.json` `baseline.subgoal_max_value` and
//!   `mean_subgoal_max_value` (nothing else moved).
//!
//! `RISC_WRITE_GOLDENS=1 cargo test --test golden_runs` writes the file
//! anew (for a new pair); a mismatch keeps the run directory under
//! `target/golden-mismatch/` for a diff.
#![allow(clippy::unwrap_used)]

use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// 4rooms: a small conv net that learns from step 200 on; evaluations every 250 steps,
/// Figure 3 maps every 500.
const GRID: &[&str] = &[
    "agent.representation_net.channels=[4]",
    "agent.representation_net.mlp_layers=[8]",
    "agent.batch_size=16",
    "agent.min_replay_history=200",
    "test_frequency=250",
    "test_episodes=4",
    "test_max_steps=40",
    "vis_frequency=500",
    "switcher.phase_step_limit=60",
];
const GRID_STEPS: u64 = 1200;

/// The SAC tasks: small networks learning from step 200, phases of at most 250 steps (every
/// preset's `minimum_steps` is at most that), an intervention every 700 steps, evaluations
/// every 500 steps; the dense reward where the task has both, so that evaluation returns
/// depend on every action.
const SAC: &[&str] = &[
    "sac.min_replay_history=200",
    "sac.hidden_units=[16, 16]",
    "sac.batch_size=16",
    "sac.trunk_dim=8",
    "test_frequency=500",
    "test_episodes=2",
    "test_max_steps=50",
    "train_horizon=700",
    "switcher.phase_step_limit=250",
];
const SAC_STEPS: u64 = 2000;
const SEED: u64 = 5;

const GOLDEN: &str = "tests/golden/runs.json";

type Digests = BTreeMap<String, BTreeMap<String, String>>;

fn sets(env: EnvName) -> Vec<&'static str> {
    match env {
        EnvName::FourRooms => GRID.to_vec(),
        EnvName::Tabletop | EnvName::TabletopPhysics | EnvName::Door | EnvName::Peg => {
            [SAC, &["reward_type=\"dense\""]].concat()
        }
        EnvName::PointMass | EnvName::Minitaur => SAC.to_vec(),
    }
}

fn steps(env: EnvName) -> u64 {
    if env.task_kind().is_some() {
        SAC_STEPS
    } else {
        GRID_STEPS
    }
}

/// Every pair the config accepts.
fn pairs() -> Vec<(EnvName, Method)> {
    let mut out = Vec::new();
    for env in EnvName::ALL {
        for method in Method::ALL {
            let src = ConfigSources {
                env: Some(env),
                method: Some(method),
                sets: sets(env).iter().map(|s| s.to_string()).collect(),
                ..Default::default()
            };
            if ExperimentConfig::resolve(&src).is_ok() {
                out.push((env, method));
            }
        }
    }
    out
}

fn key(env: EnvName, method: Method) -> String {
    format!("{}/{}", env.as_str(), method.as_str())
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The digests of a finished run directory's deterministic outputs.
fn digests(dir: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for f in ["eval.csv", "phases.csv", "fig3.jsonl"] {
        if let Ok(bytes) = std::fs::read(dir.join(f)) {
            out.insert(f.to_string(), hex(&bytes));
        }
    }
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    out.insert(
        "summary.json without timing".to_string(),
        hex(serde_json::to_string(&v).unwrap().as_bytes()),
    );
    out
}

fn run(env: EnvName, method: Method, dir: &Path) -> BTreeMap<String, String> {
    let _ = std::fs::remove_dir_all(dir);
    let mut c = Command::new(env!("CARGO_BIN_EXE_risc"));
    let cli_method = method.as_str().replace('_', "-");
    c.args(["train", "--env", env.as_str(), "--method", &cli_method])
        .args([
            "--seed",
            &SEED.to_string(),
            "--steps",
            &steps(env).to_string(),
        ])
        .args(["--device", "cpu", "--out"])
        .arg(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for s in sets(env) {
        c.args(["--set", s]);
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{}: {}",
        key(env, method),
        String::from_utf8_lossy(&out.stderr)
    );
    digests(dir)
}

fn scratch() -> PathBuf {
    std::env::temp_dir().join(format!("risc-golden-{}", std::process::id()))
}

#[test]
fn every_task_and_method_reproduces_its_golden_outputs() {
    let pairs = pairs();
    assert!(pairs.len() >= 40, "{} pairs", pairs.len());
    let root = scratch();
    let next = AtomicUsize::new(0);
    let got = Mutex::new(Digests::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                while let Some(&(env, method)) = pairs.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let dir = root.join(key(env, method).replace('/', "-"));
                    let d = run(env, method, &dir);
                    got.lock().unwrap().insert(key(env, method), d);
                }
            });
        }
    });
    let got = got.into_inner().unwrap();
    if std::env::var_os("RISC_WRITE_GOLDENS").is_some() {
        std::fs::create_dir_all("tests/golden").unwrap();
        std::fs::write(GOLDEN, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
        let _ = std::fs::remove_dir_all(&root);
        return;
    }
    let text = std::fs::read_to_string(GOLDEN).unwrap();
    let want: Digests = serde_json::from_str(&text).unwrap();
    let mut problems = Vec::new();
    for k in want.keys().filter(|k| !got.contains_key(*k)) {
        problems.push(format!("{k}: in {GOLDEN} but no longer a valid pair"));
    }
    for (k, files) in &got {
        let Some(expected) = want.get(k) else {
            problems.push(format!(
                "{k}: no golden (a new pair: write it, see the docs)"
            ));
            continue;
        };
        if files != expected {
            let keep = Path::new("target/golden-mismatch").join(k.replace('/', "-"));
            let _ = std::fs::remove_dir_all(&keep);
            let _ = std::fs::create_dir_all(keep.parent().unwrap());
            let _ = std::fs::rename(root.join(k.replace('/', "-")), &keep);
            for name in expected.keys().chain(files.keys()) {
                if expected.get(name) != files.get(name) {
                    problems.push(format!(
                        "{k}: {name} {:?} != golden {:?} (kept in {})",
                        files.get(name),
                        expected.get(name),
                        keep.display()
                    ));
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&root);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
