//! `risc train --env peg` runs through the CLI with the peg preset: the ρ0 draws, the
//! scripted demos (10 + 20) in the replay, the lock-step evaluation at the end, and a summary that
//! names the task; `risc rollout --env peg` replays a scripted insertion's actions from its
//! start state and ends in success.

use std::process::Command;

#[test]
fn smoke_train_peg_through_the_cli() {
    let dir = std::env::temp_dir().join(format!("risc-peg-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args([
            "train", "--env", "peg", "--steps", "300", "--device", "cpu", "--out",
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
    assert_eq!(summary["env"], "peg");
    assert_eq!(summary["steps"], 300);
    assert_eq!(summary["method"], "risc");
    let config = std::fs::read_to_string(dir.join("config.toml")).expect("config.toml");
    assert!(config.contains("phase_step_limit = 200"), "{config}");
    assert!(config.contains("minimum_steps = 100"), "{config}");
    assert!(config.contains("trajectory_proportion = 0.5"), "{config}");
    assert!(config.contains("train_horizon = 100000"), "{config}");
    assert!(config.contains("test_max_steps = 200"), "{config}");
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
