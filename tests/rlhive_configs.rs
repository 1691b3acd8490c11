//! The original code's RLHive YAML configs (`assets/rlhive/`, copies of chandar-lab/RISC's
//! `risc/configs/risc_*.yaml`) read as they are: each becomes exactly its task's `paper`
//! preset, the values we run differently get their line, and a key with no counterpart or a
//! value we cannot run is an error naming its path.
#![allow(clippy::unwrap_used)]

use risc::config::rlhive::from_rlhive_yaml;
use risc::config::{ConfigSources, EnvName, ExperimentConfig};
use std::process::Command;

const FILES: [(&str, EnvName); 5] = [
    ("risc_4r.yaml", EnvName::FourRooms),
    ("risc_tm.yaml", EnvName::Tabletop),
    ("risc_sd.yaml", EnvName::Door),
    ("risc_sp.yaml", EnvName::Peg),
    ("risc_minitaur.yaml", EnvName::Minitaur),
];

fn text(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/assets/rlhive/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn from_yaml(name: &str, yaml: String) -> risc::Result<ExperimentConfig> {
    ExperimentConfig::resolve(&ConfigSources {
        file: Some((yaml, name.to_string())),
        ..Default::default()
    })
}

#[test]
fn each_original_config_becomes_its_tasks_paper_preset() {
    for (name, env) in FILES {
        let cfg = from_yaml(name, text(name)).unwrap();
        let preset = ExperimentConfig::resolve(&ConfigSources {
            env: Some(env),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(cfg, preset, "{name}");
        let notes = from_rlhive_yaml(&text(name), name).unwrap().notes;
        assert!(
            notes.iter().any(|n| n.contains("wandb")),
            "{name}: {notes:?}"
        );
        assert!(
            notes.iter().any(|n| n.contains("cuda")),
            "{name}: {notes:?}"
        );
        let ablation = notes
            .iter()
            .any(|n| n.contains("trunc_as_terminal: true is the paper's Fig. 6 ablation"));
        assert_eq!(ablation, env != EnvName::FourRooms, "{name}: {notes:?}");
    }
}

#[test]
fn unknown_keys_and_values_we_cannot_run_name_their_path() {
    let tm = text("risc_tm.yaml");
    let unknown = tm.replace(
        "          policy_update_frequency: 1\n",
        "          policy_update_frequency: 1\n          n_step: 3\n",
    );
    let e = from_yaml("x.yaml", unknown).unwrap_err().to_string();
    assert!(
        e.contains("x.yaml")
            && e.contains("kwargs.agent.kwargs.base_agent.kwargs.n_step")
            && e.contains("no counterpart"),
        "{e}"
    );
    let cases = [
        (
            "policy_update_frequency: 1",
            "policy_update_frequency: 2",
            "policy_update_frequency",
        ),
        (
            "env_name: tabletop_manipulation",
            "env_name: kitchen",
            "env_fn.kwargs.env_name",
        ),
        (
            "name: SuccessProbabilityGoalSwitcher",
            "name: MagicSwitcher",
            "goal_switcher.name",
        ),
        (
            "init_fn:\n            name: xavier_uniform",
            "init_fn:\n            name: orthogonal",
            "init_fn.name",
        ),
    ];
    for (from, to, key) in cases {
        assert!(tm.contains(from), "{from}");
        let e = from_yaml("y.yml", tm.replace(from, to))
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{to}: {e}");
    }
    let e = from_yaml("z.yaml", "kwargs: [1, 2\n".into())
        .unwrap_err()
        .to_string();
    assert!(e.contains("z.yaml"), "{e}");
    // A value the method fixes differently is an error from the usual checks.
    let e = from_yaml(
        "w.yaml",
        tm.replace("minimum_steps: 100", "minimum_steps: 900"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("switcher.minimum_steps"), "{e}");
}

#[test]
fn risc_train_check_prints_the_config_a_yaml_becomes() {
    let out = Command::new(env!("CARGO_BIN_EXE_risc"))
        .args(["train", "--check", "--config"])
        .arg(format!(
            "{}/assets/rlhive/risc_4r.yaml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let toml = String::from_utf8(out.stdout).unwrap();
    let cfg = ExperimentConfig::from_toml(&toml, "stdout").unwrap();
    assert_eq!((cfg.env, cfg.train_steps), (EnvName::FourRooms, 100_000));
    assert!(String::from_utf8_lossy(&out.stderr).contains("video_period"));
}
