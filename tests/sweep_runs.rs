//! Contract of `risc sweep`: a plan expands to stable run directories; all runs finish on
//! the worker pool; a rerun skips finished runs without touching them; a failing run is
//! recorded without stopping the others; `--dry-run` lists the runs and their state and
//! checks every run's config (`risc train --check`), so every committed plan must pass it.

use std::process::Command;

fn risc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_risc"))
}

#[test]
fn sweep_runs_skips_finished_and_records_failures() {
    let root = std::env::temp_dir().join(format!("risc-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).expect("mkdir");
    let out = root.join("out");
    let plan = root.join("plan.toml");
    let small = r#"["agent.representation_net.channels=[4]", "agent.representation_net.mlp_layers=[8]", "agent.min_replay_history=100", "agent.batch_size=16", "test_frequency=200", "vis_frequency=400"]"#;
    std::fs::write(
        &plan,
        format!(
            "name = \"t\"\nout = {out:?}\n[[group]]\nmethods = [\"risc\", \"fbrl\"]\nseeds = [0, 1]\nsteps = 400\nset = {small}\n[group.grid]\n\"switcher.phase_step_limit\" = [90, 50]\n\n[[group]]\nlabel = \"broken\"\nmethods = [\"naive\"]\nseeds = [0]\nsteps = 400\nset = [\"test_episodes=0\"]\n",
        ),
    )
    .expect("plan");
    let dry = risc()
        .args(["sweep", "--dry-run"])
        .arg(&plan)
        .output()
        .expect("runs");
    // The broken group's config is refused by the dry run already, naming the key.
    assert!(!dry.status.success());
    let listing = String::from_utf8_lossy(&dry.stdout);
    assert!(listing.contains("9 runs"), "{listing}");
    let invalid = listing
        .lines()
        .filter(|l| l.starts_with("invalid "))
        .count();
    assert_eq!(invalid, 1, "{listing}");
    assert!(
        listing.contains("invalid  four-rooms-naive-paper-broken-s0")
            && listing.contains("test_episodes"),
        "{listing}"
    );
    assert!(
        listing.contains("four-rooms-risc-paper-phase_step_limit=90-s1"),
        "{listing}"
    );

    let first = risc()
        .args(["sweep", "--workers", "2"])
        .arg(&plan)
        .output()
        .expect("runs");
    assert!(
        !first.status.success(),
        "the broken run makes the sweep report failure"
    );
    let status = std::fs::read_to_string(out.join("sweep_status.json")).expect("status");
    assert!(
        status.contains("failed") && status.contains("test_episodes"),
        "{status}"
    );
    let done = status.matches("\"done").count();
    assert_eq!(done, 8, "{status}");
    let summary = out.join("four-rooms-fbrl-paper-phase_step_limit=50-s0/summary.json");
    let mtime = std::fs::metadata(&summary)
        .expect("summary")
        .modified()
        .expect("mtime");

    // Rerun: nothing that finished is recomputed.
    let second = risc()
        .args(["sweep", "--workers", "2"])
        .arg(&plan)
        .output()
        .expect("runs");
    assert!(!second.status.success());
    assert_eq!(
        std::fs::metadata(&summary)
            .expect("summary")
            .modified()
            .expect("mtime"),
        mtime,
        "finished runs are skipped"
    );

    // `risc report SWEEP_DIR` reads every run of the sweep (not its logs or status file).
    let report = risc()
        .arg("report")
        .arg(&out)
        .arg("--out")
        .arg(root.join("report"))
        .output()
        .expect("runs");
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let long = std::fs::read_to_string(root.join("report/runs_long.csv")).expect("long csv");
    for run in ["risc", "fbrl"] {
        assert!(long.contains(&format!("four-rooms,{run}")), "{run} missing");
    }
    for figure in ["curves-four-rooms", "iqm-progress", "gap-four-rooms"] {
        for ext in ["svg", "png"] {
            let f = root.join(format!("report/figures/{figure}.{ext}"));
            assert!(f.is_file(), "{} missing", f.display());
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn every_committed_plan_passes_the_dry_run() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sweeps");
    let mut plans: Vec<_> = std::fs::read_dir(&dir)
        .expect("assets/sweeps")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    plans.sort();
    assert!(plans.len() >= 8, "{plans:?}");
    for plan in plans {
        let out = risc()
            .args(["sweep", "--dry-run"])
            .arg(&plan)
            .output()
            .expect("runs");
        let listing = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && !listing.lines().any(|l| l.starts_with("invalid ")),
            "{}: {listing}{}",
            plan.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
