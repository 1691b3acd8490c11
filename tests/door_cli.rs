//! `risc train --env door` runs through the CLI with the door preset: the ρ0 draws, the
//! scripted demos in the replay, the lock-step evaluation at the end, and a summary that
//! names the task.

use std::process::Command;

#[test]
fn smoke_train_door_through_the_cli() {
    let dir = std::env::temp_dir().join(format!("risc-door-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args([
            "train", "--env", "door", "--steps", "300", "--device", "cpu", "--out",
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
    assert_eq!(summary["env"], "door");
    assert_eq!(summary["steps"], 300);
    assert_eq!(summary["method"], "risc");
    let config = std::fs::read_to_string(dir.join("config.toml")).expect("config.toml");
    assert!(config.contains("phase_step_limit = 300"), "{config}");
    assert!(config.contains("minimum_steps = 225"), "{config}");
    let _ = std::fs::remove_dir_all(&dir);
}
