//! Continuous reset-free runs: the same seed gives byte-identical outputs (also across a
//! checkpoint written and loaded mid-run, and through the CLI, where a resumed run
//! matches an uninterrupted one); `risc train --env tabletop` runs end to end with the
//! EARL demos in the replay; and RISC learns the point mass within seconds.
#![allow(clippy::unwrap_used)]

#[path = "common/continuous.rs"]
mod continuous;

use continuous::{small, transcript};
use risc::config::{ConfigSources, EnvName, ExperimentConfig};
use risc::metrics::FileOffsets;
use risc::run::{ContinuousTrainer, load_checkpoint_as, save_checkpoint};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn same_seed_same_bytes_also_across_a_checkpoint() {
    let cfg = small(EnvName::Tabletop, 900);
    let full = transcript(&mut ContinuousTrainer::new(cfg.clone()).unwrap(), 900);
    let again = transcript(&mut ContinuousTrainer::new(cfg.clone()).unwrap(), 900);
    assert_eq!(full, again);
    let mut first = ContinuousTrainer::new(cfg.clone()).unwrap();
    let mut split = transcript(&mut first, 450);
    let path = std::env::temp_dir().join(format!("risc-cont-{}.ckpt", std::process::id()));
    save_checkpoint(&path, &first, FileOffsets::default()).unwrap();
    drop(first);
    let mut loaded = load_checkpoint_as::<ContinuousTrainer>(&path)
        .unwrap()
        .trainer;
    split.push_str(&transcript(&mut loaded, 900));
    let _ = std::fs::remove_file(&path);
    assert_eq!(full, split, "a checkpointed run continues bit for bit");
    let other = ExperimentConfig { seed: 1, ..cfg };
    assert_ne!(
        full,
        transcript(&mut ContinuousTrainer::new(other).unwrap(), 900)
    );
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("risc-cont-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn train(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .arg("train")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

const CLI_SMALL: &[&str] = &[
    "--env",
    "tabletop",
    "--steps",
    "600",
    "--set",
    "sac.min_replay_history=100",
    "--set",
    "sac.hidden_units=[16,16]",
    "--set",
    "sac.batch_size=16",
    "--set",
    "test_frequency=200",
    "--set",
    "test_episodes=2",
    "--set",
    "checkpoint_frequency=200",
];

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap()
}

fn summary_without_timing(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&read(dir, "summary.json")).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn cli_smoke_run_is_deterministic_and_resumable() {
    let (a, b) = (scratch("a"), scratch("b"));
    let a_s = a.display().to_string();
    let b_s = b.display().to_string();
    let mut args = CLI_SMALL.to_vec();
    args.extend(["--out", &a_s]);
    train(&args);
    let mut args = CLI_SMALL.to_vec();
    args.extend(["--out", &b_s]);
    train(&args);
    for f in ["eval.csv", "phases.csv", "config.toml"] {
        assert_eq!(read(&a, f), read(&b, f), "{f}");
    }
    assert_eq!(summary_without_timing(&a), summary_without_timing(&b));
    let eval = read(&a, "eval.csv");
    assert_eq!(
        eval.lines().count(),
        1 + 3 + 1,
        "header, 3 evals, the final one"
    );
    assert!(read(&a, "config.toml").contains("env = \"tabletop\""));
    // SIGKILL after the first checkpoint, then resume: the same bytes as uninterrupted.
    let c = scratch("c");
    let c_s = c.display().to_string();
    let mut args = CLI_SMALL.to_vec();
    args.extend(["--out", &c_s]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_risc"))
        .arg("train")
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !c.join("checkpoint.bin").exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    let _ = child.wait();
    train(&["--resume", &c_s]);
    for f in ["eval.csv", "phases.csv", "config.toml"] {
        assert_eq!(read(&a, f), read(&c, f), "{f} after resume");
    }
    assert_eq!(summary_without_timing(&a), summary_without_timing(&c));
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
    let _ = std::fs::remove_dir_all(&c);
}

/// RISC learns the point mass within seconds, on every one of three seeds.
///
/// One seed is not evidence here: at this budget (8 000 steps, the preset's) the last-5
/// success of single seeds ranges from 0.2 to 1.0 and moves that much with a few ulp of
/// arithmetic (a vectorised tanh once took seed 0 from 1.0 to 0.7). So each seed must go
/// from no success before learning to at least 0.5 in some evaluation, switch, and come
/// back; and the seeds' mean last-5 success must be at least 0.3 (measured 0.69 and 0.42 on
/// two builds; an agent that does not learn stays at 0).
#[test]
fn risc_learns_the_point_mass_in_seconds() {
    let mut last5 = Vec::new();
    for seed in 0..3 {
        let cfg = ExperimentConfig::resolve(&ConfigSources {
            env: Some(EnvName::PointMass),
            seed: Some(seed),
            ..Default::default()
        })
        .unwrap();
        let mut t = ContinuousTrainer::new(cfg).unwrap();
        while !t.finished() {
            t.step();
        }
        let evals = t.evals();
        assert!(
            evals[0].1 < 0.5,
            "seed {seed}: solved before learning: {evals:?}"
        );
        let best = evals.iter().map(|e| e.1).fold(0.0, f64::max);
        assert!(
            best >= 0.5,
            "seed {seed}: RISC learns the point mass: {evals:?}"
        );
        let c = t.counters();
        assert!(
            c.switches > 0 && c.backward_successes > 0,
            "seed {seed}: {c:?}"
        );
        last5.push(evals[evals.len() - 5..].iter().map(|e| e.1).sum::<f64>() / 5.0);
    }
    let mean = last5.iter().sum::<f64>() / last5.len() as f64;
    assert!(mean >= 0.3, "mean last-5 success over seeds 0–2: {last5:?}");
}
