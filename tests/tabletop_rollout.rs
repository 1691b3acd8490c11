//! `risc rollout`: replaying an EARL demo's actions from the default start state writes the
//! recorded observations (one row per step, with reward and success), `--start-state`
//! starts elsewhere, and malformed inputs are refused with errors naming the file, line and
//! field.

use risc::env::demos::earl_tabletop;
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("risc-rollout-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn rollout(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .arg("rollout")
        .args(args)
        .output()
        .expect("risc runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn rows(path: &PathBuf) -> Vec<Vec<f32>> {
    let text = std::fs::read_to_string(path).expect("output written");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(header.starts_with("step,obs_0,") && header.ends_with(",obs_11,reward,success"));
    lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}

#[test]
fn replays_an_earl_demo_to_its_recorded_observations() {
    let demos = earl_tabletop().expect("embedded demos");
    let dir = scratch("demo");
    for (name, episode, start) in [
        ("fwd3", demos.forward.episodes()[3], None),
        ("rev5", demos.backward.episodes()[5], Some(5)),
    ] {
        let actions = dir.join(format!("{name}.txt"));
        let text: String = episode
            .iter()
            .map(|t| {
                let a: Vec<String> = t.action.iter().map(f32::to_string).collect();
                a.join(" ") + "\n"
            })
            .collect();
        std::fs::write(&actions, text).expect("write actions");
        let goal = &episode[0].obs[6..];
        let gi = risc::env::tabletop::GOAL_STATES
            .iter()
            .position(|g| g.as_slice() == goal);
        let out = dir.join(format!("{name}.csv"));
        let mut args = vec![
            "--env".to_string(),
            "tabletop".into(),
            "--actions".into(),
            actions.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(gi) = gi {
            args.extend(["--goal-index".into(), gi.to_string()]);
        }
        if start.is_some() {
            let s: Vec<String> = episode[0].obs[..6].iter().map(f32::to_string).collect();
            args.extend(["--start-state".into(), s.join(" ")]);
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, err) = rollout(&refs);
        assert!(ok, "{err}");
        let rows = rows(&out);
        assert_eq!(rows.len(), episode.len());
        for (k, (r, t)) in rows.iter().zip(episode).enumerate() {
            assert_eq!(r[0] as usize, k + 1);
            // Forward: exact; reverse starts from the f32 copy of its state, within an ulp.
            for (a, b) in r[1..7].iter().zip(&t.next_obs[..6]) {
                assert!(
                    (a - b).abs() <= f32::EPSILON * b.abs().max(1.0),
                    "{name} {k}"
                );
            }
            if gi.is_some() {
                assert_eq!(r[13], t.reward, "{name} {k} reward");
                assert_eq!(r[14] == 1.0, t.terminal, "{name} {k} success");
            }
        }
    }
}

#[test]
fn bad_inputs_name_file_line_and_field() {
    let dir = scratch("bad");
    let actions = dir.join("a.txt");
    let out = dir.join("o.csv");
    let a = actions.display().to_string();
    let o = out.display().to_string();
    std::fs::write(&actions, "0.1 0.2 1\n# comment\n0.1 zz 1\n").expect("write");
    let (ok, err) = rollout(&["--env", "tabletop", "--actions", &a, "--out", &o]);
    assert!(!ok);
    assert!(
        err.contains("a.txt:3") && err.contains("action") && err.contains("zz"),
        "{err}"
    );
    std::fs::write(&actions, "0.1 0.2\n").expect("write");
    let (ok, err) = rollout(&["--env", "tabletop", "--actions", &a, "--out", &o]);
    assert!(
        !ok && err.contains("a.txt:1") && err.contains("expected 3"),
        "{err}"
    );
    std::fs::write(&actions, "0.1 0.2 1\n").expect("write");
    let (ok, err) = rollout(&[
        "--env",
        "tabletop",
        "--start-state",
        "1 2",
        "--actions",
        &a,
        "--out",
        &o,
    ]);
    assert!(
        !ok && err.contains("start_state") && err.contains("expected 6"),
        "{err}"
    );
    let (ok, err) = rollout(&[
        "--env",
        "tabletop",
        "--goal-index",
        "9",
        "--actions",
        &a,
        "--out",
        &o,
    ]);
    assert!(!ok && err.contains("goal-index"), "{err}");
    let (ok, err) = rollout(&["--env", "point-mass", "--actions", &a, "--out", &o]);
    assert!(!ok && err.contains("expected 2"), "{err}");
}
