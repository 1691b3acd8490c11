//! Contract of `risc train` run directories: the same config and seed give byte-identical
//! `eval.csv`, `phases.csv`, `fig3.jsonl` and `summary.json` (wall-clock fields aside) and
//! the same TensorBoard events in `tb/` (wall times aside), also
//! with `--threads 2`; a run killed with SIGKILL or interrupted with Ctrl-C and resumed
//! gives the same bytes as an uninterrupted one; corrupt checkpoints and bad config values
//! are refused with errors that name the problem, and nothing already written is lost; a
//! run whose learning diverges stops at that step with an error naming it.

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

/// The events of a run's `tb/` (one file) without their wall times: what two runs of one
/// seed share.
fn tensorboard_events(dir: &Path) -> Vec<risc::metrics::tensorboard::Event> {
    use risc::metrics::tensorboard::{event_files, read_events};
    let files = event_files(&dir.join("tb")).expect("tb/");
    assert_eq!(files.len(), 1, "one event file in {}", dir.display());
    let mut events = read_events(&files[0]).expect("events decode");
    for e in &mut events {
        e.wall_time = 0.0;
    }
    events
}

fn assert_same_outputs(a: &Path, b: &Path) {
    let (x, y) = (tensorboard_events(a), tensorboard_events(b));
    assert!(x.len() > 50, "{} events", x.len());
    assert!(
        x == y,
        "tb/ differs between {} and {} ({} and {} events)",
        a.display(),
        b.display(),
        x.len(),
        y.len()
    );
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
        ("tensorboard_frequency=0", "tensorboard_frequency"),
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
    // A count of 0 (threads, workers) is refused by name, before anything is written.
    for args in [
        &["train", "--threads", "0", "--steps", "10"][..],
        &["bench", "train", "--threads", "0"],
        &[
            "sweep",
            "assets/sweeps/slurm-demo.toml",
            "--workers",
            "0",
            "--dry-run",
        ],
    ] {
        let out = risc().args(args).output().expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("at least 1") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn tensorboard_off_writes_no_event_file_and_refuses_its_frequency() {
    let dir = scratch("tb-off");
    assert_success(train(&dir, 300, &["--set", "tensorboard=false"]));
    assert!(dir.join("eval.csv").exists() && !dir.join("tb").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let out = train(
        &dir,
        300,
        &[
            "--set",
            "tensorboard=false",
            "--set",
            "tensorboard_frequency=500",
        ],
    )
    .output()
    .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("tensorboard_frequency"),
        "{err}"
    );
    assert!(!dir.exists(), "nothing written for a rejected config");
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
    // Each row shows the switcher values its method reads: RC its threshold and no β,
    // FBRL only the phase limit; the tuned preset's rows its learning rate.
    let group = |name: &str| {
        let start = text
            .find(name)
            .unwrap_or_else(|| panic!("{name} missing:\n{text}"));
        text[start..]
            .split("\n\n")
            .next()
            .unwrap_or_default()
            .to_string()
    };
    let row = |group: &str, method: &str| {
        let prefix = format!("  {method} ");
        group
            .lines()
            .find(|l| l.starts_with(&prefix))
            .unwrap_or_else(|| panic!("no {method} row in\n{group}"))
            .to_string()
    };
    let paper = group("four-rooms --preset paper");
    let rc = row(&paper, "rc");
    assert!(rc.contains("threshold=0.2") && !rc.contains('β'), "{rc}");
    assert!(row(&paper, "risc").contains("β=0.95"), "{paper}");
    assert!(row(&paper, "fbrl").contains("never; M=100"), "{paper}");
    let tuned = group("four-rooms --preset tuned");
    assert!(row(&tuned, "rc").contains("3e-4"), "{tuned}");
    // Columns line up: every row of a table has its second column at the same character.
    let starts: Vec<usize> = paper
        .lines()
        .skip(1)
        .map(|l| {
            let chars: Vec<char> = l.chars().collect();
            (3..chars.len())
                .find(|&i| chars[i - 1] == ' ' && chars[i - 2] == ' ' && chars[i] != ' ')
                .unwrap_or(0)
        })
        .collect();
    assert!(starts.windows(2).all(|w| w[0] == w[1]), "{paper}");
}

/// Writes `text` over the run's `config.toml` and returns what was there.
fn swap_config(dir: &Path, text: &str) -> Vec<u8> {
    let path = dir.join("config.toml");
    let before = std::fs::read(&path).expect("config.toml");
    std::fs::write(&path, text).expect("write");
    before
}

#[test]
fn sigterm_and_kill_before_the_first_checkpoint_resume_to_the_same_bytes() {
    let reference = scratch("ref-term");
    assert_success(train(&reference, 1500, &[]));

    // SIGTERM (a scheduler's preemption): a checkpoint is written and the run exits.
    let dir = scratch("sigterm");
    let mut child = train(&dir, 1500, &[]).spawn().expect("spawn");
    wait_for_checkpoint(&dir);
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill -TERM");
    assert!(status.success());
    let status = child.wait().expect("wait");
    if !dir.join("summary.json").exists() {
        assert_eq!(status.code(), Some(130), "a signalled run exits with 130");
    }
    // The kind of run comes from the checkpoint, not from config.toml.
    let config = swap_config(&dir, "not a config");
    let mut resume = risc();
    resume.args(["train", "--resume"]).arg(&dir);
    assert_success(resume);
    std::fs::write(dir.join("config.toml"), config).expect("restore");
    assert_same_outputs(&reference, &dir);

    // SIGKILL before the first checkpoint: --resume starts again from step 0 and says so.
    let dir = scratch("early-kill");
    let mut child = train(&dir, 1500, &["--set", "checkpoint_frequency=100000"])
        .spawn()
        .expect("spawn");
    let t0 = Instant::now();
    while std::fs::read_to_string(dir.join("phases.csv")).map_or(0, |t| t.lines().count()) < 3 {
        assert!(t0.elapsed() < Duration::from_secs(60), "no phases appeared");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    assert!(!dir.join("checkpoint.bin").exists());
    let out = risc()
        .args(["train", "--resume"])
        .arg(&dir)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("starts again from step 0"), "{err}");
    // The same run but for its checkpoint frequency, so compare the outputs only.
    for f in ["eval.csv", "phases.csv", "fig3.jsonl"] {
        assert_eq!(
            std::fs::read(reference.join(f)).expect("ref"),
            std::fs::read(dir.join(f)).expect("resumed"),
            "{f}"
        );
    }
    assert_eq!(
        deterministic_summary(&reference),
        deterministic_summary(&dir)
    );
    for d in [reference, dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn settings_a_run_would_ignore_are_errors_naming_them() {
    for (args, needle) in [
        (
            "--env tabletop --method risc --set sac.compute_success_probability=false",
            "sac.compute_success_probability",
        ),
        (
            "--env tabletop --method fbrl --set sac.trunc_as_terminal=false",
            "sac.trunc_as_terminal",
        ),
        (
            "--env four-rooms --method risc-no-switching",
            "same run as fbrl",
        ),
        ("--env four-rooms --set sac.batch_size=8", "sac.batch_size"),
        ("--env door --set agent.batch_size=8", "agent.batch_size"),
        (
            "--env door --method fbrl --set switcher.conservative_factor=0.5",
            "switcher.conservative_factor",
        ),
        (
            "--env four-rooms --method fbrl --set switcher.success_threshold=0.3",
            "switcher.success_threshold",
        ),
        (
            "--env four-rooms --method naive --set separate_agents=false",
            "separate_agents",
        ),
        ("--env four-rooms --set train_horizon=100", "train_horizon"),
        (
            "--env tabletop --set peg.assist_grasp=false",
            "peg.assist_grasp",
        ),
    ] {
        let dir = scratch("ignored");
        let out = risc()
            .arg("train")
            .args(args.split(' '))
            .args(["--steps", "10", "--out"])
            .arg(&dir)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args} accepted");
        assert!(err.contains(needle), "{args}: {err}");
        assert!(!err.contains("panicked"), "{args}: {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_run_directory_records_the_config_that_ran() {
    let dir = scratch("effective");
    let mut c = risc();
    c.args([
        "train",
        "--env",
        "point-mass",
        "--method",
        "fbrl",
        "--steps",
        "60",
    ])
    .args(["--set", "test_frequency=30", "--out"])
    .arg(&dir);
    assert_success(c);
    let text = std::fs::read_to_string(dir.join("config.toml")).expect("config.toml");
    let cfg: toml::Table = text.parse().expect("toml");
    let sac = cfg["sac"].as_table().expect("sac");
    assert_eq!(sac["trunc_as_terminal"].as_bool(), Some(true), "{text}");
    assert_eq!(
        sac["compute_success_probability"].as_bool(),
        Some(false),
        "{text}"
    );
    assert!(text.contains("(risc 0.1.0 ("), "names the build: {text}");
    // The SAC tasks have no Figure 3 maps: no fig3.jsonl, no optimal-Q gap figure.
    assert!(!dir.join("fig3.jsonl").exists());
    assert!(!dir.join("figures/optimal_q_gap.svg").exists());
    assert!(dir.join("figures/eval_success.svg").exists());
    // The recorded config runs again as it is, and gives the same run.
    let again = scratch("effective-again");
    let mut c = risc();
    c.args(["train", "--config"])
        .arg(dir.join("config.toml"))
        .arg("--out")
        .arg(&again);
    assert_success(c);
    for f in ["eval.csv", "phases.csv", "config.toml"] {
        assert_eq!(
            std::fs::read(dir.join(f)).expect("a"),
            std::fs::read(again.join(f)).expect("b"),
            "{f}"
        );
    }
    for d in [dir, again] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn two_threads_give_a_sac_run_the_same_bytes() {
    let run = |threads: &str, name: &str| {
        let dir = scratch(name);
        let mut c = risc();
        c.args([
            "train", "--env", "tabletop", "--seed", "2", "--steps", "500",
        ])
        .args(["--threads", threads, "--out"])
        .arg(&dir);
        for s in [
            "sac.min_replay_history=300",
            "sac.hidden_units=[128, 128]",
            "sac.batch_size=128",
            "test_frequency=250",
            "test_episodes=2",
            "test_max_steps=50",
        ] {
            c.args(["--set", s]);
        }
        assert_success(c);
        dir
    };
    let one = run("1", "sac-threads-1");
    let two = run("2", "sac-threads-2");
    for f in ["eval.csv", "phases.csv", "config.toml"] {
        assert_eq!(
            std::fs::read(one.join(f)).expect("one"),
            std::fs::read(two.join(f)).expect("two"),
            "{f}"
        );
    }
    assert_eq!(deterministic_summary(&one), deterministic_summary(&two));
    for d in [one, two] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The step `risc train` says diverged, from its error message.
fn diverged_step(stderr: &str) -> u64 {
    let rest = stderr
        .split("training diverged at step ")
        .nth(1)
        .unwrap_or_else(|| panic!("no divergence reported: {stderr}"));
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().expect("a step number")
}

#[test]
fn a_diverging_run_stops_at_the_step_with_an_error_naming_it() {
    // A learning rate of 1e20 overflows the parameters at the first gradient steps: SAC
    // on the point mass (learning from step 500) and DQN on 4rooms (from step 200).
    for (args, learns_from) in [
        (
            "--env point-mass --method risc --set sac.critic_lr=1e20",
            500,
        ),
        (
            "--env four-rooms --method risc --set agent.lr=1e20 --set agent.min_replay_history=200",
            200,
        ),
    ] {
        let dir = scratch("diverged");
        let run = |c: &mut Command| {
            let out = c.env("RUST_BACKTRACE", "0").output().expect("runs");
            assert!(!out.status.success(), "{args}: a diverging run succeeded");
            String::from_utf8_lossy(&out.stderr).into_owned()
        };
        let mut first = risc();
        first
            .arg("train")
            .args(args.split(' '))
            .args(["--steps", "3000", "--set", "checkpoint_frequency=100"])
            .args(["--set", "test_frequency=100"])
            .arg("--out")
            .arg(&dir);
        let err = run(&mut first);
        assert!(!err.contains("panicked"), "{args}: {err}");
        let step = diverged_step(&err);
        assert!(step > learns_from && step < 3000, "{args}: {err}");
        assert!(err.contains("is NaN or infinite"), "{args}: {err}");
        assert!(err.contains("lower the learning rates"), "{args}: {err}");
        let kept = (step - 1) / 100 * 100;
        assert!(
            err.contains(&format!("checkpoint.bin is of step {kept} ")),
            "{args}: {err}"
        );
        assert!(
            !dir.join("summary.json").exists(),
            "{args}: summary written"
        );
        // The eval records through the diverged step are on disk.
        let evals = std::fs::read_to_string(dir.join("eval.csv")).expect("eval.csv");
        assert!(evals.lines().count() > 1, "{args}: {evals}");
        // Resuming from the kept checkpoint diverges again at the same step.
        let again = run(risc().args(["train", "--resume"]).arg(&dir));
        assert_eq!(diverged_step(&again), step, "{args}: {again}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
