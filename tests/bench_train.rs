//! `risc bench train`'s per-step breakdown: its rows add up, and it charges each method for
//! what that method does (RISC's switch rule and success critic, MEDAL's discriminator),
//! not for what it does not. Speed itself is measured by the benchmark, not asserted here.

use std::collections::BTreeMap;
use std::process::Command;

/// Zone → ms per step, per `(env, method)`, from the benchmark's CSV.
type Rows = BTreeMap<(String, String), BTreeMap<String, f64>>;

fn bench(name: &str, args: &[&str]) -> (std::process::Output, std::path::PathBuf) {
    let csv = std::env::temp_dir().join(format!(
        "risc-bench-train-{}-{name}.csv",
        std::process::id()
    ));
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args(["bench", "train", "--csv"])
        .arg(&csv)
        .args(args)
        .output()
        .expect("risc runs");
    (out, csv)
}

/// One CSV line as `(env, method, zone, ms_per_step, share)`; the zone is quoted and may
/// hold commas.
fn parse(line: &str) -> (String, String, String, f64, f64) {
    let (head, rest) = line.split_once(",\"").expect("a quoted zone");
    let (zone, tail) = rest.split_once("\",").expect("a closing quote");
    let (env, method) = head.split_once(',').expect("env,method");
    let nums: Vec<f64> = tail
        .split(',')
        .map(|v| v.parse().expect("a number"))
        .collect();
    assert_eq!(nums.len(), 3, "{line}");
    (env.into(), method.into(), zone.into(), nums[0], nums[1])
}

fn read(csv: &std::path::Path) -> Rows {
    let mut rows = Rows::new();
    let text = std::fs::read_to_string(csv).expect("the CSV is written");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("env,method,zone,ms_per_step,share,calls")
    );
    let mut shares: BTreeMap<(String, String), f64> = BTreeMap::new();
    for line in lines {
        let (env, method, zone, ms, share) = parse(line);
        assert!(ms >= 0.0 && share >= 0.0, "{line}");
        *shares.entry((env.clone(), method.clone())).or_default() += share;
        rows.entry((env, method)).or_default().insert(zone, ms);
    }
    for (k, s) in shares {
        assert!((s - 1.0).abs() < 1e-4, "{k:?}: shares sum to {s}");
    }
    rows
}

const SMALL_GRID: &[&str] = &[
    "--set",
    "agent.representation_net.channels=[4]",
    "--set",
    "agent.representation_net.mlp_layers=[8]",
    "--set",
    "agent.batch_size=16",
    "--set",
    "agent.min_replay_history=100",
];

#[test]
fn four_rooms_rows_charge_risc_for_its_success_critic() {
    let mut args = vec![
        "--env",
        "four-rooms",
        "--method",
        "fbrl,risc",
        "--steps",
        "30",
    ];
    args.extend_from_slice(SMALL_GRID);
    let (out, csv) = bench("grid", &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("## summary"), "{stdout}");
    let rows = read(&csv);
    let risc = &rows[&("four-rooms".into(), "risc".into())];
    let fbrl = &rows[&("four-rooms".into(), "fbrl".into())];
    for zone in [
        "act",
        "env step",
        "update: critic",
        "update: replay (add + gather)",
    ] {
        assert!(
            risc[zone] > 0.0 && fbrl[zone] > 0.0,
            "{zone}: {risc:?} {fbrl:?}"
        );
    }
    assert!(risc["update: success critic"] > 0.0, "{risc:?}");
    assert!(!fbrl.contains_key("update: success critic"), "{fbrl:?}");
    assert!(
        risc["switch rule (p(s, g))"] > fbrl.get("switch rule (p(s, g))").copied().unwrap_or(0.0)
    );
    assert!(risc.keys().any(|z| z.starts_with("evaluation")), "{risc:?}");
    assert!(
        risc.keys().any(|z| z.starts_with("Figure 3 maps")),
        "{risc:?}"
    );
    let _ = std::fs::remove_file(csv);
}

#[test]
fn medal_pays_for_its_discriminator_on_the_sac_rows() {
    let args = [
        "--env",
        "tabletop",
        "--method",
        "medal",
        "--steps",
        "12",
        "--set",
        "sac.min_replay_history=64",
        "--set",
        "sac.hidden_units=[16, 16]",
        "--set",
        "sac.batch_size=16",
        "--set",
        "sac.trunk_dim=8",
        "--set",
        "medal.train_interval=1",
        "--set",
        "medal.batch_size=16",
        "--set",
        "test_episodes=2",
        "--set",
        "test_max_steps=10",
    ];
    let (out, csv) = bench("medal", &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = read(&csv);
    let medal = &rows[&("tabletop".into(), "medal".into())];
    for zone in [
        "update: actor",
        "update: α",
        "update: critic",
        "backward reward model",
    ] {
        assert!(medal[zone] > 0.0, "{zone}: {medal:?}");
    }
    assert!(
        medal.keys().any(|z| z.starts_with("evaluation: env steps")),
        "{medal:?}"
    );
    let _ = std::fs::remove_file(csv);
}

#[test]
fn a_bad_csv_path_fails_before_measuring_and_names_the_file() {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args([
            "bench",
            "train",
            "--csv",
            "/nonexistent-dir/x.csv",
            "--steps",
            "1000000",
        ])
        .output()
        .expect("risc runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent-dir/x.csv"), "{err}");
}

#[test]
fn a_window_longer_than_the_run_is_an_error_naming_the_task() {
    let mut args = vec!["--env", "four-rooms", "--method", "risc", "--steps", "1000"];
    args.extend_from_slice(SMALL_GRID);
    args.extend_from_slice(&["--set", "train_steps=500"]);
    let (out, _) = bench("too-long", &args);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("four-rooms") && err.contains("train_steps"),
        "{err}"
    );
}
