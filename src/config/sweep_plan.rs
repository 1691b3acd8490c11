//! Sweep plans (`risc sweep PLAN.toml`): groups of runs over tasks × methods × seeds ×
//! settings, expanded into one `risc train` argument list per run with a stable, readable
//! directory name (`<env>-<method>-<preset>[-<label>][-<key>=<value>…]-s<seed>`). What a
//! plan means lives here; [`crate::sweep`] executes one.

use super::{ConfigSources, SlurmOptions};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A sweep plan.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepPlan {
    /// Sweep name (the default output directory is `runs/sweeps/<name>`).
    pub name: String,
    /// Output directory.
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// Groups of runs.
    #[serde(rename = "group")]
    pub groups: Vec<SweepGroup>,
    /// Settings of `risc sweep --slurm` (read only there: the same plan runs locally too).
    #[serde(default)]
    pub slurm: Option<SlurmOptions>,
}

/// One group: the product of methods × seeds × grid, with shared settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepGroup {
    /// Task (default `four-rooms`).
    #[serde(default = "default_env")]
    pub env: String,
    /// Methods.
    pub methods: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Train steps per run.
    pub steps: u64,
    /// Preset (default `paper`).
    #[serde(default = "default_preset")]
    pub preset: String,
    /// `key=value` overrides shared by the group.
    #[serde(default)]
    pub set: Vec<String>,
    /// Extra name part that tells this group's runs apart (needed when `set` differs
    /// between groups that share method, preset and grid).
    #[serde(default)]
    pub label: Option<String>,
    /// Settings to sweep: each key with its list of values (cartesian product).
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<toml::Value>>,
}

/// The most runs one plan may expand to: a grid typo (a list of 1 000 values instead of
/// 10) is refused before it is expanded, not run.
pub const MAX_RUNS: u64 = 100_000;

fn default_env() -> String {
    "four-rooms".into()
}

fn default_preset() -> String {
    "paper".into()
}

/// One expanded run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RunSpec {
    /// Directory name.
    pub name: String,
    /// Arguments after `risc train`.
    pub args: Vec<String>,
}

impl RunSpec {
    /// What `risc train <args>` resolves its config from: the run's task, method, seed,
    /// steps, preset and `--set`s.
    ///
    /// # Errors
    /// [`Error::Config`] naming an argument that is not one of those or does not parse.
    pub fn sources(&self) -> Result<ConfigSources> {
        let mut src = ConfigSources::default();
        let mut args = self.args.iter();
        let bad = |key: &str, value: &str, why: &str| Error::config(key, value, why);
        while let Some(flag) = args.next() {
            let Some(value) = args.next() else {
                return Err(bad("args", flag, "a value after it"));
            };
            let number = |key| value.parse().map_err(|_| bad(key, value, "an integer"));
            match flag.as_str() {
                "--env" => {
                    src.env = Some(value.parse().map_err(|e: String| bad("env", value, &e))?)
                }
                "--method" => {
                    src.method = Some(
                        value
                            .parse()
                            .map_err(|e: String| bad("method", value, &e))?,
                    );
                }
                "--seed" => src.seed = Some(number("seed")?),
                "--steps" => src.train_steps = Some(number("steps")?),
                "--preset" => src.preset = Some(value.clone()),
                "--set" => src.sets.push(value.clone()),
                other => {
                    return Err(bad(
                        "args",
                        other,
                        "--env, --method, --seed, --steps, --preset or --set",
                    ));
                }
            }
        }
        Ok(src)
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '=' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl SweepPlan {
    /// Parses a plan and checks it: every group has methods, seeds and steps, the
    /// `[slurm]` table is valid, and no two runs share a directory name.
    ///
    /// # Errors
    /// [`Error::ConfigParse`] naming `source` and what is wrong.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let bad = |message: String| Error::ConfigParse {
            source_name: format!("sweep plan {source}"),
            message,
        };
        let plan: SweepPlan = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        if plan.groups.is_empty() {
            return Err(bad("a plan needs at least one [[group]]".into()));
        }
        for (i, g) in plan.groups.iter().enumerate() {
            if g.methods.is_empty() || g.seeds.is_empty() || g.steps == 0 {
                return Err(bad(format!("group {i} needs methods, seeds and steps > 0")));
            }
        }
        if let Some(opts) = &plan.slurm {
            opts.validate().map_err(|e| bad(e.to_string()))?;
        }
        let count = plan.run_count();
        if count.is_none_or(|n| n > MAX_RUNS) {
            return Err(bad(format!(
                "it expands to {} runs; a plan holds at most {MAX_RUNS}",
                count.map_or_else(|| "more than 2^64".into(), |n| n.to_string())
            )));
        }
        let runs = plan.expand();
        let mut names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(format!(
                "two runs are both named `{}`; give one group a `label`",
                w[0]
            )));
        }
        Ok(plan)
    }

    /// How many runs the plan expands to (`None` past `u64`).
    pub fn run_count(&self) -> Option<u64> {
        self.groups.iter().try_fold(0u64, |total, g| {
            let grid = g
                .grid
                .values()
                .try_fold(1u64, |n, vals| n.checked_mul(vals.len() as u64))?;
            let group = (g.methods.len() as u64)
                .checked_mul(g.seeds.len() as u64)?
                .checked_mul(grid)?;
            total.checked_add(group)
        })
    }

    /// Every run of the plan, in a stable order.
    pub fn expand(&self) -> Vec<RunSpec> {
        let mut runs = Vec::new();
        for g in &self.groups {
            let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
            for (k, vals) in &g.grid {
                combos = combos
                    .into_iter()
                    .flat_map(|c| {
                        vals.iter().map(move |v| {
                            let mut c = c.clone();
                            c.push((k.clone(), value_text(v)));
                            c
                        })
                    })
                    .collect();
            }
            for m in &g.methods {
                for combo in &combos {
                    for &seed in &g.seeds {
                        let mut name = format!("{}-{}-{}", g.env, m, g.preset);
                        if let Some(l) = &g.label {
                            name.push_str(&format!("-{}", slug(l)));
                        }
                        for (k, v) in combo {
                            let short = k.rsplit('.').next().unwrap_or(k);
                            name.push_str(&format!("-{}", slug(&format!("{short}={v}"))));
                        }
                        name.push_str(&format!("-s{seed}"));
                        let mut args = vec![
                            "--env".into(),
                            g.env.clone(),
                            "--method".into(),
                            m.clone(),
                            "--seed".into(),
                            seed.to_string(),
                            "--steps".into(),
                            g.steps.to_string(),
                            "--preset".into(),
                            g.preset.clone(),
                        ];
                        for s in &g.set {
                            args.push("--set".into());
                            args.push(s.clone());
                        }
                        for (k, v) in combo {
                            args.push("--set".into());
                            args.push(format!("{k}={v}"));
                        }
                        runs.push(RunSpec { name, args });
                    }
                }
            }
        }
        runs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_are_checked_before_they_are_expanded() {
        let group = "[[group]]\nmethods = [\"risc\", \"rc\"]\nseeds = [0, 1]\nsteps = 10\n";
        let plan = SweepPlan::parse(&format!("name = \"x\"\n{group}"), "x.toml").expect("plan");
        assert_eq!(plan.run_count(), Some(4));
        let names: Vec<String> = plan.expand().into_iter().map(|r| r.name).collect();
        assert_eq!(
            names,
            [
                "four-rooms-risc-paper-s0",
                "four-rooms-risc-paper-s1",
                "four-rooms-rc-paper-s0",
                "four-rooms-rc-paper-s1"
            ]
        );
        let err = |text: &str| {
            SweepPlan::parse(text, "x.toml")
                .expect_err(text)
                .to_string()
        };
        assert!(err("name = \"x\"").contains("missing field `group`"));
        assert!(err("name = \"x\"\ngroup = []").contains("at least one [[group]]"));
        let twice = format!("name = \"x\"\n{group}{group}");
        assert!(
            err(&twice).contains("both named `four-rooms-rc-paper-s0`"),
            "{}",
            err(&twice)
        );
        let values: Vec<String> = (0..1000).map(|v| v.to_string()).collect();
        let huge = format!(
            "name = \"x\"\n{group}[group.grid]\n\"sac.batch_size\" = [{0}]\n\"seed\" = [{0}]\n",
            values.join(", ")
        );
        let e = err(&huge);
        assert!(
            e.contains("expands to 4000000 runs; a plan holds at most 100000"),
            "{e}"
        );
        let e = err(&format!("name = \"x\"\n[slurm]\ncpus_per_run = 0\n{group}"));
        assert!(e.contains("slurm.cpus_per_run"), "{e}");
    }
}
