//! `risc bench gpu` end to end on whatever adapter the machine has (lavapipe in CI): both
//! networks' tables with the adapter named, and a clear refusal of `--device cpu`. Speed
//! itself is the benchmark's to measure, not this test's.
//!
//! Needs a GPU adapter, software ones included. Without one the run test prints why and
//! passes — unless `RISC_REQUIRE_GPU=1` (the README's test command sets it after installing
//! lavapipe), when it fails.

#![cfg(not(target_arch = "wasm32"))]

#[path = "common/gpu.rs"]
mod gpu;

use std::process::Command;

fn bench(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args(["bench", "gpu"])
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("risc runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn both_tables_name_the_adapter_and_every_batch_of_the_plan() {
    let args = [
        "--device",
        "gpu",
        "--max-batch",
        "16",
        "--budget",
        "0.01",
        "--max-seeds",
        "1",
    ];
    let (ok, out, err) = bench(&args);
    if !ok && err.contains("no usable GPU adapter") {
        gpu::no_adapter("the GPU benchmark", &err);
        return;
    }
    assert!(ok, "{err}");
    assert!(out.contains("adapter: "), "{out}");
    for title in ["## 4rooms conv Q-net", "## SAC twin critic"] {
        let rest = out.split(title).nth(1).expect(title);
        let table = rest.split("\n\n").next().unwrap_or(rest);
        let rows: Vec<&str> = table
            .lines()
            .filter(|l| l.starts_with("| ") && l.as_bytes()[2].is_ascii_digit())
            .collect();
        let batches: Vec<&str> = rows
            .iter()
            .map(|l| l.split('|').nth(1).unwrap_or("").trim())
            .collect();
        assert_eq!(batches, ["1", "4", "16"], "{title}: {table}");
        // States/s are positive numbers in every column.
        for row in &rows {
            for cell in row.split('|').skip(2).filter(|c| !c.trim().is_empty()) {
                let v: f64 = cell.trim().parse().unwrap_or(-1.0);
                assert!(v > 0.0, "{title}: {row}");
            }
        }
    }
}

#[test]
fn the_sac_update_table_of_the_same_run() {
    let args = [
        "--device",
        "gpu",
        "--max-batch",
        "1",
        "--budget",
        "0.01",
        "--max-seeds",
        "1",
    ];
    let (ok, out, err) = bench(&args);
    if !ok && err.contains("no usable GPU adapter") {
        return; // the other test says whether that is allowed
    }
    assert!(ok, "{err}");
    let rest = out
        .split("## SAC update as a training tape")
        .nth(1)
        .expect("the SAC update table");
    assert!(rest.contains("updates/s on 1 core"), "{rest}");
    let row = rest
        .lines()
        .find(|l| l.starts_with("| 1 |"))
        .expect("the K = 1 row");
    let rate: f64 = row
        .split('|')
        .nth(2)
        .unwrap_or("")
        .trim()
        .parse()
        .unwrap_or(-1.0);
    assert!(rate > 0.0, "{row}");
    assert!(rest.contains("tape adapter: gpu: "), "{rest}");
}

#[test]
fn the_cpu_is_refused_with_what_to_ask_for() {
    let (ok, _, err) = bench(&["--device", "cpu"]);
    assert!(!ok);
    assert!(
        err.contains("--device auto") && err.contains("--device gpu"),
        "{err}"
    );
}
