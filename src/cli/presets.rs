//! `risc presets`: every task × preset the config accepts, one aligned table each with a
//! row per method that runs on it: the switcher values that method reads, how its Q
//! target treats truncations, the network, batch, learning rates and steps (and the whole
//! resolved TOML of every row with `--full`).

use risc::config::{
    Bootstrap, ConfigSources, ExperimentConfig, Method, MethodParts, PRESETS, SwitchRule, ZetaGate,
};

/// The table's columns.
const HEADER: [&str; 7] = [
    "method",
    "switching",
    "truncations",
    "network",
    "batch",
    "lr",
    "steps",
];

/// Prints every task × preset as a table of its methods.
pub fn print(full: bool) {
    for (i, p) in PRESETS.iter().enumerate() {
        let configs: Vec<ExperimentConfig> = Method::ALL
            .into_iter()
            .filter_map(|m| {
                let src = ConfigSources {
                    env: Some(p.env),
                    preset: Some(p.name.into()),
                    method: Some(m),
                    ..Default::default()
                };
                // Methods that do not apply to a task (rc on tabletop) are left out.
                ExperimentConfig::resolve(&src).ok()
            })
            .collect();
        if i > 0 {
            println!();
        }
        println!("{} --preset {}: {}", p.env.as_str(), p.name, p.description);
        let rows: Vec<[String; 7]> = configs.iter().map(row).collect();
        print!("{}", aligned(&rows));
        if full {
            for c in &configs {
                println!(
                    "\n# {} {} {}\n{}",
                    p.env.as_str(),
                    c.method.as_str(),
                    p.name,
                    c.to_toml()
                );
            }
        }
    }
}

/// One method's row.
fn row(c: &ExperimentConfig) -> [String; 7] {
    let grid = c.env.task_kind().is_none();
    let (network, batch, lr) = if grid {
        let net = &c.agent.representation_net;
        (
            format!("conv {:?} → MLP {:?}", net.channels, net.mlp_layers),
            c.agent.batch_size,
            number(c.agent.lr),
        )
    } else {
        let s = &c.sac;
        let lrs = [s.actor_lr, s.critic_lr, s.success_critic_lr, s.alpha_lr];
        let lr = if lrs.iter().all(|&l| l == lrs[0]) {
            number(lrs[0])
        } else {
            format!(
                "actor {}, critic {}, success {}, α {}",
                number(s.actor_lr),
                number(s.critic_lr),
                number(s.success_critic_lr),
                number(s.alpha_lr)
            )
        };
        (
            format!("trunk {} → MLP {:?}", s.trunk_dim, s.hidden_units),
            s.batch_size,
            lr,
        )
    };
    [
        c.method.as_str().into(),
        switching(c),
        match c.bootstrap() {
            Bootstrap::Nonterminal => "bootstrap".into(),
            Bootstrap::Terminal => "terminal".into(),
        },
        network,
        batch.to_string(),
        lr,
        c.train_steps.to_string(),
    ]
}

/// The switcher values the method reads: RISC's β, m, ζ and its gate, the reverse
/// curriculum's threshold, and the phase limit M every method has.
fn switching(c: &ExperimentConfig) -> String {
    let s = &c.switcher;
    let limit = format!("M={}", s.phase_step_limit);
    match MethodParts::of(c.method, c.env.task_kind().is_some()).switch {
        SwitchRule::Risc => format!(
            "RISC {limit} β={} m={} ζ={} ({})",
            s.conservative_factor,
            s.minimum_steps,
            s.trajectory_proportion,
            match s.zeta_gate {
                ZetaGate::PerPhase => "per phase",
                ZetaGate::PerStep => "per step",
            }
        ),
        SwitchRule::ReverseCurriculum => format!("RC {limit} threshold={}", s.success_threshold),
        SwitchRule::Never => format!("never; {limit}"),
    }
}

/// `0.001` as `1e-3`, `0.0003` as `3e-4`.
fn number(x: f32) -> String {
    format!("{x:e}")
}

/// The header and `rows` as columns padded to their widest cell, two spaces apart.
fn aligned(rows: &[[String; 7]]) -> String {
    let header = HEADER.map(String::from);
    let all: Vec<&[String; 7]> = std::iter::once(&header).chain(rows).collect();
    let widths: Vec<usize> = (0..HEADER.len())
        .map(|i| all.iter().map(|r| r[i].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for r in all {
        let cells: Vec<String> = r
            .iter()
            .zip(&widths)
            .map(|(cell, &w)| format!("{cell:<w$}"))
            .collect();
        out.push_str("  ");
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_in_the_configs() {
        assert_eq!(number(1e-3), "1e-3");
        assert_eq!(number(3e-4), "3e-4");
    }

    #[test]
    fn columns_line_up_whatever_the_cell_widths() {
        let cells = |m: &str, s: &str| [m, s, "a", "b", "1", "2", "3"].map(String::from);
        let text = aligned(&[cells("risc", "β=0.95 ζ=1"), cells("episodic", "x")]);
        // "  " + the widest first cell ("episodic") + "  ": the second column starts at 12.
        for line in text.lines() {
            let chars: Vec<char> = line.chars().collect();
            assert!(chars[11] == ' ' && chars[12] != ' ', "{text}");
        }
        assert_eq!(text.lines().count(), 3);
    }
}
