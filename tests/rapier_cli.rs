//! `risc train --env {door, peg, minitaur}` runs through the CLI with each task's preset (the
//! ρ0 draws or the reset randomizer, the scripted demos in the replay where the task has
//! them, the lock-step evaluation at the end) and writes a summary that names the task and a
//! config with the preset's switcher; `risc rollout --env peg` replays a scripted insertion's
//! actions from its start state and ends in success.

use std::path::PathBuf;
use std::process::Command;

/// Trains `env` for 300 steps through the CLI and returns the run directory, its
/// `summary.json` and its `config.toml`; asserts the summary names the run and the config
/// holds every line of `config_lines`.
fn smoke_train(env: &str, config_lines: &[&str]) -> (PathBuf, serde_json::Value) {
    let dir = std::env::temp_dir().join(format!("risc-{env}-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args([
            "train", "--env", env, "--steps", "300", "--device", "cpu", "--out",
        ])
        .arg(&dir)
        .output()
        .expect("risc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(summary["env"], env);
    assert_eq!(summary["steps"], 300);
    assert_eq!(summary["method"], "risc");
    let config = std::fs::read_to_string(dir.join("config.toml")).expect("config.toml");
    for line in config_lines {
        assert!(config.contains(line), "{env}: no `{line}` in\n{config}");
    }
    (dir, summary)
}

#[test]
fn smoke_train_door_through_the_cli() {
    let (dir, summary) = smoke_train("door", &["phase_step_limit = 300", "minimum_steps = 225"]);
    assert!(summary.get("walker").is_none(), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn smoke_train_peg_through_the_cli() {
    let (dir, _) = smoke_train(
        "peg",
        &[
            "phase_step_limit = 200",
            "minimum_steps = 100",
            "trajectory_proportion = 0.5",
            "train_horizon = 100000",
            "test_max_steps = 200",
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn smoke_train_minitaur_through_the_cli() {
    let (dir, summary) = smoke_train(
        "minitaur",
        &[
            "phase_step_limit = 1000",
            "conservative_factor = 0.95",
            "minimum_steps = 250",
            "trajectory_proportion = 0.25",
            "train_horizon = 100000",
            "test_max_steps = 1000",
            "reward_type = \"dense\"",
            "overheat_protection = true",
            "randomize = true",
            "backward_goal_quirk = false",
        ],
    );
    // 300 uniform random actions: the walker's diagnostics are in the summary, and the
    // dense 1000-step return of a policy that has not learned is far below zero.
    let walker = &summary["walker"];
    let fallen = walker["fallen_fraction"].as_f64().expect("fallen_fraction");
    assert!((0.0..=1.0).contains(&fallen), "{walker}");
    let flipped = walker["flipped_fraction"]
        .as_f64()
        .expect("flipped_fraction");
    assert!((0.0..=fallen).contains(&flipped), "{walker}");
    assert!(walker["motor_shutdowns"].as_u64().is_some(), "{walker}");
    let ret = summary["final_eval_return"].as_f64().expect("return");
    assert!(ret < -50.0, "{summary}");
    let eval = std::fs::read_to_string(dir.join("eval.csv")).expect("eval.csv");
    assert_eq!(
        eval.lines().count(),
        2,
        "header + the final evaluation:\n{eval}"
    );
    // A sparse walker is refused with the key and what is expected.
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args([
            "train",
            "--env",
            "minitaur",
            "--steps",
            "10",
            "--set",
            "reward_type=\"sparse\"",
            "--out",
        ])
        .arg(dir.join("sparse"))
        .output()
        .expect("risc runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("reward_type") && err.contains("dense"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rollout_replays_a_scripted_insertion_through_the_cli() {
    use risc::env::peg::{STATE_DIM, scripted_demos};
    let demos = scripted_demos(0).expect("the demos succeed");
    let episode = demos.forward.episodes()[0].to_vec();
    let dir = std::env::temp_dir().join(format!("risc-peg-rollout-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let actions: String = episode
        .iter()
        .map(|t| {
            let a: Vec<String> = t.action.iter().map(f32::to_string).collect();
            a.join(" ") + "\n"
        })
        .collect();
    std::fs::write(dir.join("actions.txt"), actions).expect("actions");
    let start: Vec<String> = episode[0].obs[..STATE_DIM]
        .iter()
        .map(f32::to_string)
        .collect();
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args(["rollout", "--env", "peg", "--start-state"])
        .arg(start.join(" "))
        .arg("--actions")
        .arg(dir.join("actions.txt"))
        .arg("--out")
        .arg(dir.join("rollout.csv"))
        .output()
        .expect("risc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("rollout.csv")).expect("rollout.csv");
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), episode.len() + 1, "header + one row per action");
    assert!(rows[0].starts_with("step,obs_0,"), "{}", rows[0]);
    let last: Vec<&str> = rows[rows.len() - 1].split(',').collect();
    assert_eq!(last.len(), 1 + 14 + 2);
    assert_eq!(
        last[last.len() - 1],
        "1",
        "the insertion succeeds: {last:?}"
    );
    assert_eq!(last[last.len() - 2], "1", "sparse reward 1: {last:?}");
    let head_x: f32 = last[5].parse().expect("head x");
    assert!(head_x < -0.2, "head in the slot: {head_x}");
    let _ = std::fs::remove_dir_all(&dir);
}
