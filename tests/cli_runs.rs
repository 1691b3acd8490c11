//! Contract of `risc train` run directories: the same config and seed give byte-identical
//! `eval.csv`, `phases.csv`, `fig3.jsonl` and `summary.json` (wall-clock fields aside), also
//! with `--threads 2`; a run killed with SIGKILL or interrupted with Ctrl-C and resumed
//! gives the same bytes as an uninterrupted one; corrupt checkpoints and bad config values
//! are refused with errors that name the problem, and nothing already written is lost.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SMALL: &[&str] = &[
    "--set",
    "agent.representation_net.channels=[4]",
    "--set",
    "agent.representation_net.mlp_layers=[8]",
    "--set",
    "agent.batch_size=32",
    "--set",
    "agent.min_replay_history=200",
    "--set",
    "test_frequency=250",
    "--set",
    "vis_frequency=500",
    "--set",
    "checkpoint_frequency=250",
];

fn risc() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_risc"));
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("risc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn train(dir: &Path, steps: u32, extra: &[&str]) -> Command {
    let mut c = risc();
    c.args([
        "train",
        "--method",
        "risc",
        "--seed",
        "3",
        "--steps",
        &steps.to_string(),
    ])
    .arg("--out")
    .arg(dir)
    .args(SMALL)
    .args(extra);
    c
}

fn assert_success(mut c: Command) {
    let out = c.output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn wait_for_checkpoint(dir: &Path) {
    let t0 = Instant::now();
    while !dir.join("checkpoint.bin").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn deterministic_summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v.as_object_mut().expect("object").remove("timing");
    v
}

fn assert_same_outputs(a: &Path, b: &Path) {
    for f in ["eval.csv", "phases.csv", "fig3.jsonl", "config.toml"] {
        let x = std::fs::read(a.join(f)).expect("read a");
        let y = std::fs::read(b.join(f)).expect("read b");
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    assert_eq!(deterministic_summary(a), deterministic_summary(b));
}

#[test]
fn same_seed_same_bytes_and_resume_after_sigkill_and_ctrl_c() {
    let reference = scratch("ref");
    assert_success(train(&reference, 2500, &[]));
    let evals = std::fs::read_to_string(reference.join("eval.csv")).expect("eval");
    assert_eq!(
        evals.lines().count(),
        1 + 10 + 1,
        "header, 10 evals, final eval"
    );
    assert!(
        evals.lines().last().is_some_and(|l| l.starts_with("2501,")),
        "final eval at T+1"
    );

    // Same seed again, and with two threads: identical bytes.
    let again = scratch("again");
    assert_success(train(&again, 2500, &["--threads", "2"]));
    assert_same_outputs(&reference, &again);

    // SIGKILL after the first checkpoint, at two different moments, then resume.
    for delay_ms in [0u64, 700] {
        let dir = scratch(&format!("kill{delay_ms}"));
        let mut child = train(&dir, 2500, &[]).spawn().expect("spawn");
        wait_for_checkpoint(&dir);
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().expect("SIGKILL");
        let _ = child.wait();
        let mut resume = risc();
        resume.args(["train", "--resume"]).arg(&dir);
        assert_success(resume);
        assert_same_outputs(&reference, &dir);
    }

    // Ctrl-C (SIGINT): a checkpoint is written and the exit code is 130.
    let dir = scratch("sigint");
    let mut child = train(&dir, 2500, &[]).spawn().expect("spawn");
    wait_for_checkpoint(&dir);
    // A second process may not drive the same run directory at the same time.
    let busy = risc()
        .args(["train", "--resume"])
        .arg(&dir)
        .output()
        .expect("runs");
    if !dir.join("summary.json").exists() {
        assert_eq!(
            busy.status.code(),
            Some(75),
            "{}",
            String::from_utf8_lossy(&busy.stderr)
        );
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let status = child.wait().expect("wait");
    if !dir.join("summary.json").exists() {
        assert_eq!(status.code(), Some(130), "interrupted runs exit with 130");
    }
    let mut resume = risc();
    resume.args(["train", "--resume"]).arg(&dir);
    assert_success(resume);
    assert_same_outputs(&reference, &dir);

    // A finished run refuses to be overwritten and resumes as "already finished".
    let out = train(&reference, 2500, &[]).output().expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("already holds a run"));
    for d in [reference, again, dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn corrupt_checkpoints_are_refused_and_outputs_kept() {
    let dir = scratch("corrupt");
    assert_success(train(&dir, 600, &["--set", "checkpoint_frequency=250"]));
    let ckpt = dir.join("checkpoint.bin");
    let before = std::fs::read(dir.join("eval.csv")).expect("eval");
    let mut bytes = std::fs::read(&ckpt).expect("ckpt");
    let n = bytes.len();
    bytes[n / 2] ^= 0x55;
    std::fs::write(&ckpt, &bytes).expect("write");
    std::fs::remove_file(dir.join("summary.json")).expect("rm summary");
    let mut resume = risc();
    let out = resume
        .args(["train", "--resume"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("checksum"), "{err}");
    std::fs::write(&ckpt, &bytes[..n / 3]).expect("truncate");
    let out = risc()
        .args(["train", "--resume"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(String::from_utf8_lossy(&out.stderr).contains("truncated"));
    assert_eq!(
        std::fs::read(dir.join("eval.csv")).expect("eval"),
        before,
        "outputs untouched"
    );
    let out = risc()
        .args(["train", "--resume", "/nonexistent/risc-run"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/risc-run"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_config_values_name_the_key() {
    for (set, needle) in [
        (
            "switcher.conservative_factor=1.5",
            "switcher.conservative_factor",
        ),
        (
            "switcher.trajectory_proportion=-0.1",
            "switcher.trajectory_proportion",
        ),
        ("switcher.minimum_steps=500", "minimum_steps"),
        ("switcher.beta=0.9", "beta"),
        ("agent.batch_size=0", "agent.batch_size"),
        ("agent.representation_net.channels=[]", "channels"),
        ("method=dqn", "method"),
    ] {
        let dir = scratch("bad");
        let out = risc()
            .args(["train", "--steps", "10", "--set", set])
            .arg("--out")
            .arg(&dir)
            .output()
            .expect("runs");
        assert!(!out.status.success(), "{set} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{set}: {err}");
        assert!(!err.contains("panicked"), "{set}: {err}");
        assert!(!dir.exists(), "nothing written for a rejected config");
    }
    let out = risc()
        .args(["train", "--steps", "0"])
        .output()
        .expect("runs");
    assert!(String::from_utf8_lossy(&out.stderr).contains("train_steps"));
}

#[test]
fn presets_list_every_method() {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .arg("presets")
        .output()
        .expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for m in ["risc", "fbrl", "naive", "rc", "episodic"] {
        assert!(text.contains(&format!(" {m} ")), "{m} missing:\n{text}");
    }
}
