//! `risc presets`: every task × method × preset the config accepts, one line each with its
//! switcher and network values (and the whole resolved TOML with `--full`).

use risc::config::{Bootstrap, ConfigSources, ExperimentConfig, Method, PRESETS};

/// Prints every task × method × preset.
pub fn print(full: bool) {
    for p in PRESETS {
        for m in Method::ALL {
            let src = ConfigSources {
                env: Some(p.env),
                preset: Some(p.name.into()),
                method: Some(m),
                ..Default::default()
            };
            // Methods that do not apply to a task (e.g. rc on tabletop) are skipped.
            let Ok(c) = ExperimentConfig::resolve(&src) else {
                continue;
            };
            println!(
                "{:<11} {:<9} {:<6} M={} beta={} m={} zeta={} ({:?}) bootstrap={:?} net={:?}/{:?} steps={}  -- {}",
                p.env.as_str(),
                m.as_str(),
                p.name,
                c.switcher.phase_step_limit,
                c.switcher.conservative_factor,
                c.switcher.minimum_steps,
                c.switcher.trajectory_proportion,
                c.switcher.zeta_gate,
                if c.env.task_kind().is_none() {
                    c.agent.bootstrap
                } else if c.sac.trunc_as_terminal {
                    Bootstrap::Terminal
                } else {
                    Bootstrap::Nonterminal
                },
                if c.env.task_kind().is_none() {
                    c.agent.representation_net.channels.clone()
                } else {
                    vec![c.sac.trunk_dim]
                },
                if c.env.task_kind().is_none() {
                    c.agent.representation_net.mlp_layers.clone()
                } else {
                    c.sac.hidden_units.clone()
                },
                c.train_steps,
                p.description
            );
            if full {
                println!("{}", c.to_toml());
            }
        }
    }
}
