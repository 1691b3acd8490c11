//! A method made of existing parts, added in one place (the [`NewMethod`] below, nothing
//! else in the tree), runs, resumes its config, reports and draws like a built-in one; which
//! tasks refuse it comes from its parts, not its name.
#![cfg(not(target_arch = "wasm32"))] // `risc::figures` is native
#![allow(clippy::unwrap_used)]

use risc::config::{
    ConfigSources, EnvName, ExperimentConfig, Method, MethodParts, NewMethod, PartOverrides, Parts,
    Sharing, SwitchRule,
};
use risc::figures::{RunsOptions, write_runs_report};
use risc::metrics::{Outcome, RunDir};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// RISC with one agent for both directions (the built-in RISC has two on 4rooms).
fn risc_one_agent() -> NewMethod {
    NewMethod {
        name: "risc_one_agent".into(),
        colour: [0x12, 0x9e, 0x5c],
        parts: Parts::Of(|continuous| MethodParts {
            sharing: Sharing::Shared,
            ..MethodParts::of(Method::Risc, continuous)
        }),
    }
}

/// Trains `method` in `dir` to its end; the names of its agents' scalars
/// (`shared/…`, `forward/…`, `backward/…`).
fn train(method: &str, dir: &Path) -> Vec<String> {
    let src = ConfigSources {
        env: Some(EnvName::FourRooms),
        method: Some(method.parse().unwrap()),
        seed: Some(1),
        train_steps: Some(1500),
        sets: [
            "agent.representation_net.channels=[4]",
            "agent.representation_net.mlp_layers=[8]",
            "agent.min_replay_history=200",
            "test_frequency=500",
            "vis_frequency=500",
        ]
        .map(String::from)
        .to_vec(),
        ..ConfigSources::default()
    };
    let _ = std::fs::remove_dir_all(dir);
    let mut run = RunDir::create(ExperimentConfig::resolve(&src).unwrap(), dir).unwrap();
    let outcome = run.drive(&AtomicBool::new(false), &mut |_, _| {}).unwrap();
    assert!(matches!(outcome, Outcome::Finished(_)));
    run.run().agent_scalars().into_iter().map(|s| s.0).collect()
}

#[test]
fn a_method_of_existing_parts_added_in_one_place_runs_reports_and_draws() {
    let method = Method::register(risc_one_agent()).unwrap();
    assert_eq!(method.as_str(), "risc_one_agent");
    assert!(Method::all().contains(&method) && !Method::ALL.contains(&method));

    // Runs: one agent acts in both directions, and the run directory names the method.
    let scratch = std::env::temp_dir().join(format!("risc-registry-{}", std::process::id()));
    // Named as `risc train` and the sweeps name run directories: the report's label.
    let ours = scratch.join("four-rooms-risc_one_agent-s1");
    let builtin = scratch.join("four-rooms-risc-s1");
    let agents = train("risc_one_agent", &ours);
    assert!(
        agents.iter().all(|a| a.starts_with("shared/")),
        "{agents:?}"
    );
    let agents = train("risc", &builtin);
    assert!(
        agents.iter().any(|a| a.starts_with("backward/")),
        "{agents:?}"
    );
    let summary = std::fs::read_to_string(ours.join("summary.json")).unwrap();
    assert!(summary.contains("\"method\": \"risc_one_agent\""));
    assert_eq!(
        ExperimentConfig::from_run_dir(&ours).unwrap().method,
        method
    );

    // Reports and draws: its rows beside RISC's, its curve in its colour.
    let out = scratch.join("report");
    let opts = RunsOptions {
        gap_step: 1500,
        upto: u64::MAX,
        base: Some("risc"),
        window: None,
        compare_paper: None,
    };
    let report = write_runs_report(&[ours, builtin], &out, &opts).unwrap();
    assert!(
        report.markdown.contains("| four-rooms | risc_one_agent |"),
        "{}",
        report.markdown
    );
    let curves = std::fs::read_to_string(out.join("figures/curves-four-rooms.svg")).unwrap();
    assert!(curves.contains("#129E5C") && curves.contains("#1F77B4"));
    let _ = std::fs::remove_dir_all(&scratch);
}

#[test]
fn a_registered_methods_refusals_come_from_its_parts_and_names_are_unique() {
    let rc_on_grid = Method::register(NewMethod {
        name: "rc_twice".into(),
        colour: [1, 2, 3],
        parts: Parts::Of(|c| {
            MethodParts::reset_free(
                risc::config::Directions::ForwardBackward,
                SwitchRule::ReverseCurriculum,
                c.then_some(risc::config::Bootstrap::Terminal),
            )
        }),
    })
    .unwrap();
    assert_eq!(rc_on_grid.refusal_on(EnvName::FourRooms), None);
    let why = rc_on_grid.refusal_on(EnvName::Tabletop).unwrap();
    assert!(why.contains("for tabletop"), "{why}");
    // Parts as data: another method's parts with some replaced (what Python registers).
    let with: PartOverrides = serde_json::from_str(r#"{"sharing": "shared"}"#).unwrap();
    let based = Method::register(NewMethod {
        name: "fbrl_one_agent".into(),
        colour: [4, 5, 6],
        parts: Parts::Based {
            base: Method::Fbrl,
            with,
        },
    })
    .unwrap();
    for continuous in [false, true] {
        let fbrl = MethodParts::of(Method::Fbrl, continuous);
        let expected = MethodParts {
            sharing: Sharing::Shared,
            ..fbrl
        };
        assert_eq!(MethodParts::of(based, continuous), expected);
    }
    let unknown = serde_json::from_str::<PartOverrides>(r#"{"sharing": "both"}"#);
    assert!(
        unknown
            .unwrap_err()
            .to_string()
            .contains("unknown variant `both`")
    );
    let taken = Method::register(NewMethod {
        name: "risc".into(),
        ..risc_one_agent()
    });
    assert!(
        taken
            .unwrap_err()
            .to_string()
            .contains("no other method has")
    );
    let bad = Method::register(NewMethod {
        name: "Not A Name".into(),
        ..risc_one_agent()
    });
    assert!(bad.unwrap_err().to_string().contains("lower-case"));
}
