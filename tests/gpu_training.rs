//! `risc train --device gpu` trains a continuous task's SAC agents on the GPU (the update as
//! a training tape, `agent::sac::tape`): the run says where each agent trains, two runs of
//! one seed write the same bytes, and a run interrupted with Ctrl-C and resumed writes the
//! bytes of an uninterrupted one (the checkpoint holds the device's targets and optimiser
//! state, read back before it is written), on the GPU without being told again
//! (`devices.toml`), or on the CPU when told, which is recorded; `--seeds 1-2` batches two
//! seeds in one process, each writing the bytes of its run alone, interrupted and resumed
//! or not. R3L's backward agent, which learns a reward model, stays on the CPU and says so.
//!
//! Needs a GPU adapter, software ones included. Without one the tests print why and pass —
//! unless `RISC_REQUIRE_GPU=1` (the README's test command sets it after installing
//! lavapipe), when they fail.

#![cfg(not(target_arch = "wasm32"))]

#[path = "common/gpu.rs"]
mod gpu;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Small networks, so that lavapipe trains 600 steps in seconds.
const SMALL: &[&str] = &[
    "--set",
    "sac.hidden_units=[32, 32]",
    "--set",
    "sac.trunk_dim=8",
    "--set",
    "sac.batch_size=32",
    "--set",
    "sac.min_replay_history=100",
    "--set",
    "test_frequency=200",
    "--set",
    "checkpoint_frequency=200",
];

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("risc-gpu-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn train(dir: &Path, method: &str) -> Command {
    train_seeds(dir, method, &["--seed", "2", "--device", "gpu"])
}

/// `risc train` of the point-mass with `seeds` (and any other arguments) into `dir`.
fn train_seeds(dir: &Path, method: &str, seeds: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_risc"));
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "info")
        .args(["train", "--env", "point-mass", "--method", method])
        .args(seeds)
        .args(["--steps", "600", "--out"])
        .arg(dir)
        .args(SMALL);
    c
}

/// Runs `c`; `None` (after saying why) when there is no adapter and none is required.
fn run(mut c: Command) -> Option<Output> {
    let out = c.output().expect("risc runs");
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && err.contains("no usable GPU adapter") {
        gpu::no_adapter("GPU training", &err);
        return None;
    }
    assert!(out.status.success(), "{err}");
    Some(out)
}

fn same_files(a: &Path, b: &Path) {
    for f in ["eval.csv", "phases.csv", "config.toml"] {
        let x = std::fs::read(a.join(f)).expect("read a");
        let y = std::fs::read(b.join(f)).expect("read b");
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn a_gpu_run_is_reproducible_and_resumes_to_the_same_bytes() {
    let a = scratch("a");
    let Some(out) = run(train(&a, "risc")) else {
        return;
    };
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("the forward agent trains on gpu"), "{log}");
    let b = scratch("b");
    run(train(&b, "risc"));
    same_files(&a, &b);

    // Ctrl-C after the first checkpoint, then the command the interrupted run prints
    // (no `--device`): it continues on the GPU, as its devices.toml says.
    let c = scratch("c");
    interrupt_after_checkpoints(train(&c, "risc"), std::slice::from_ref(&c));
    let out = run(resume(&c, &[])).expect("the adapter of the first run");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("continuing on the GPU"), "{log}");
    same_files(&a, &c);
    let devices = std::fs::read_to_string(c.join("devices.toml")).expect("devices.toml");
    assert_eq!(devices.matches("[[segment]]").count(), 1, "{devices}");
    assert!(devices.contains("step = 0\nagents = [\"gpu"), "{devices}");

    // Moved to the CPU on request: warned about, and recorded from the checkpoint's step.
    let d = scratch("d");
    interrupt_after_checkpoints(train(&d, "risc"), std::slice::from_ref(&d));
    let out = run(resume(&d, &["--device", "cpu"])).expect("the adapter");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("they run on the CPU"), "{log}");
    let devices = std::fs::read_to_string(d.join("devices.toml")).expect("devices.toml");
    assert_eq!(devices.matches("[[segment]]").count(), 2, "{devices}");
    assert!(devices.ends_with("agents = [\"cpu\"]\n"), "{devices}");

    // Seeds 1 and 2 batched in one process: seed 2 writes the bytes of its run alone.
    let m = scratch("seeds");
    let out = run(train_seeds(
        &m,
        "risc",
        &["--seeds", "1-2", "--device", "gpu"],
    ))
    .expect("the adapter of the first run");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("the forward agents of the 2 seeds train on gpu"),
        "{log}"
    );
    same_files(&a, &m.join("point-mass-risc-s2"));
    assert!(m.join("point-mass-risc-s1/summary.json").exists());

    // The batched seeds, Ctrl-C after their first checkpoints and the command rerun: each
    // seed's replay now holds what its own phases gave each agent, yet they share tapes.
    let r = scratch("seeds-resumed");
    let seeds = ["point-mass-risc-s1", "point-mass-risc-s2"].map(|s| r.join(s));
    let batched = ["--seeds", "1-2", "--device", "gpu"];
    interrupt_after_checkpoints(train_seeds(&r, "risc", &batched), &seeds);
    // Rerun without `--device`: both seeds' devices.toml say the GPU.
    let out = run(train_seeds(&r, "risc", &batched[..2])).expect("the adapter");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("resuming from its checkpoint"), "{log}");
    assert!(log.contains("continuing on the GPU"), "{log}");
    same_files(&a, &seeds[1]);
    same_files(&m.join("point-mass-risc-s1"), &seeds[0]);
    for x in [a, b, c, d, m, r] {
        let _ = std::fs::remove_dir_all(x);
    }
}

/// `risc train --resume dir` with `args`, logging at `info`.
fn resume(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_risc"));
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "info")
        .args(["train", "--resume"])
        .arg(dir)
        .args(args);
    c
}

/// Spawns `c` and sends it Ctrl-C once every run directory of `dirs` holds a checkpoint.
fn interrupt_after_checkpoints(mut c: Command, dirs: &[PathBuf]) {
    let mut child = c.spawn().expect("spawns");
    let t0 = Instant::now();
    while !dirs.iter().all(|d| d.join("checkpoint.bin").exists()) {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let _ = child.wait();
}

#[test]
fn r3l_trains_its_forward_agent_on_the_gpu_and_its_backward_agent_on_the_cpu() {
    let d = scratch("r3l");
    let Some(out) = run(train(&d, "r3l")) else {
        return;
    };
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("the forward agent trains on gpu"), "{log}");
    assert!(
        log.contains("the backward agent trains on cpu (a learned reward model)"),
        "{log}"
    );
    let _ = std::fs::remove_dir_all(d);
}
