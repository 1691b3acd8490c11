//! The original code's RLHive YAML configs (`risc/configs/risc_*.yaml`, a copy in
//! `assets/rlhive/`) read as they are: [`from_rlhive_yaml`] maps every key to ours and
//! returns a partial config (what a `--config` TOML file would hold) with one line for each
//! key whose value we run differently. A key with no counterpart is an error naming its
//! path.

use crate::error::{Error, Result};
use yaml_rust2::{Yaml, YamlLoader};

/// A partial config and the notes on what runs differently.
#[derive(Clone, Debug, Default)]
pub struct Converted {
    /// Keys as a `--config` file would write them.
    pub table: toml::Table,
    /// One line per key whose value we run differently, or that we do not need.
    pub notes: Vec<String>,
}

/// Whether `name` is a YAML file name (`.yaml`, `.yml`).
pub fn is_yaml(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.ends_with(".yaml") || n.ends_with(".yml")
}

/// Flattens mappings into dotted paths; a sequence of scalars is one leaf, a sequence of
/// mappings is flattened with indices (`modules.0.name`).
fn flatten(prefix: &str, y: &Yaml, out: &mut Vec<(String, Yaml)>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match y {
        Yaml::Hash(h) => {
            for (k, v) in h {
                let name = match k {
                    Yaml::String(s) => s.clone(),
                    Yaml::Integer(i) => i.to_string(),
                    other => format!("{other:?}"),
                };
                flatten(&key(&name), v, out);
            }
        }
        Yaml::Array(a) if a.iter().any(|v| matches!(v, Yaml::Hash(_))) => {
            for (i, v) in a.iter().enumerate() {
                flatten(&key(&i.to_string()), v, out);
            }
        }
        _ => out.push((prefix.to_string(), y.clone())),
    }
}

fn toml_value(y: &Yaml) -> Option<toml::Value> {
    Some(match y {
        Yaml::Integer(i) => toml::Value::Integer(*i),
        Yaml::Real(_) => toml::Value::Float(y.as_f64()?),
        Yaml::Boolean(b) => toml::Value::Boolean(*b),
        Yaml::String(s) => toml::Value::String(s.clone()),
        Yaml::Array(a) => toml::Value::Array(a.iter().map(toml_value).collect::<Option<_>>()?),
        _ => return None,
    })
}

/// The walk over one file's leaves.
struct Walk<'a> {
    source: &'a str,
    out: Converted,
}

impl Walk<'_> {
    fn err(&self, path: &str, message: String) -> Error {
        Error::ConfigParse {
            source_name: self.source.to_string(),
            message: format!("`{path}`: {message}"),
        }
    }

    fn set(&mut self, path: &str, ours: &str, y: &Yaml) -> Result<()> {
        let v = toml_value(y)
            .ok_or_else(|| self.err(path, "expected a number, flag, string or list".into()))?;
        crate::config::apply_set_value(&mut self.out.table, ours, v);
        Ok(())
    }

    fn expect(&self, path: &str, y: &Yaml, want: &Yaml, what: &str) -> Result<()> {
        if y == want {
            Ok(())
        } else {
            Err(self.err(path, format!("{y:?}: expected {want:?} ({what})")))
        }
    }

    fn note(&mut self, line: String) {
        if !self.out.notes.contains(&line) {
            self.out.notes.push(line);
        }
    }
}

fn s(v: &str) -> Yaml {
    Yaml::String(v.into())
}

/// The task of an `earl_envs` `env_name`.
fn earl_task(name: &str) -> Option<&'static str> {
    Some(match name {
        "tabletop_manipulation" => "tabletop",
        "sawyer_door" => "door",
        "sawyer_peg" => "peg",
        "minitaur" => "minitaur",
        _ => return None,
    })
}

/// Maps one RLHive YAML config (`ResetFreeRunner`) to ours (see the module docs).
///
/// # Errors
/// [`Error::ConfigParse`] naming the file and the key path: YAML syntax, a key with no
/// counterpart, or a value we cannot run.
pub fn from_rlhive_yaml(text: &str, source_name: &str) -> Result<Converted> {
    let docs = YamlLoader::load_from_str(text).map_err(|e| Error::ConfigParse {
        source_name: source_name.into(),
        message: e.to_string(),
    })?;
    let Some(doc) = docs.first() else {
        return Err(Error::ConfigParse {
            source_name: source_name.into(),
            message: "an empty YAML document".into(),
        });
    };
    let mut leaves = Vec::new();
    flatten("", doc, &mut leaves);
    let mut w = Walk {
        source: source_name,
        out: Converted::default(),
    };
    for (path, y) in &leaves {
        runner_key(&mut w, path, y)?;
    }
    Ok(w.out)
}

const BASE: &str = "kwargs.agent.kwargs.base_agent.kwargs.";

fn runner_key(w: &mut Walk, path: &str, y: &Yaml) -> Result<()> {
    if let Some(k) = path.strip_prefix(BASE) {
        return base_agent_key(w, path, k, y);
    }
    if let Some(k) = path.strip_prefix("kwargs.env_fn.kwargs.") {
        return env_key(w, path, k, y);
    }
    if let Some(k) = path.strip_prefix("kwargs.agent.kwargs.goal_switcher.kwargs.") {
        return switcher_key(w, path, k, y);
    }
    if path.starts_with("kwargs.experiment_manager.") {
        w.note("experiment_manager: the run directory is --out (default runs/<env>-<method>-s<seed>), checkpoints every checkpoint_frequency steps".into());
        return Ok(());
    }
    if path.starts_with("kwargs.loggers.") {
        w.note("loggers (WandbLogger): no wandb; the run writes eval.csv, phases.csv and summary.json, and logs through RUST_LOG".into());
        return Ok(());
    }
    match path {
        "name" => w.expect(path, y, &s("ResetFreeRunner"), "the reset-free runner"),
        "kwargs.train_steps"
        | "kwargs.test_frequency"
        | "kwargs.test_episodes"
        | "kwargs.test_max_steps"
        | "kwargs.seed" => {
            let ours = &path["kwargs.".len()..];
            w.set(path, ours, y)
        }
        "kwargs.stack_size" => w.expect(path, y, &Yaml::Integer(1), "no frame stacking"),
        "kwargs.eval_every" => w.set(path, "eval_every_state", y),
        "kwargs.early_terminal" => w.expect(
            path,
            y,
            &Yaml::Boolean(true),
            "terminated = success, as the controller labels it",
        ),
        "kwargs.send_truncation" => w.expect(
            path,
            y,
            &Yaml::Boolean(false),
            "truncations reach the agent as truncations",
        ),
        "kwargs.env_fn.name" => match y.as_str() {
            Some("minigrid_envs") => w.set(path, "env", &s("four-rooms")),
            Some("earl_envs") => Ok(()),
            _ => Err(w.err(path, format!("{y:?}: expected minigrid_envs or earl_envs"))),
        },
        "kwargs.agent.name" => w.expect(
            path,
            y,
            &s("GCResetFree"),
            "the goal-conditioned reset-free agent",
        ),
        "kwargs.agent.kwargs.base_agent.name" => match y.as_str() {
            Some("GoalConditionedDQNAgent" | "GoalConditionedSACAgent") => Ok(()),
            _ => Err(w.err(
                path,
                format!("{y:?}: expected GoalConditionedDQNAgent or GoalConditionedSACAgent"),
            )),
        },
        "kwargs.agent.kwargs.goal_generator.name" => w.expect(
            path,
            y,
            &s("FBGoalGenerator"),
            "forward goals from the goal states, backward from the initial states",
        ),
        "kwargs.agent.kwargs.goal_switcher.name" => {
            let method = match y.as_str() {
                Some("SuccessProbabilityGoalSwitcher") => "risc",
                Some("ReverseCurriculumGoalSwitcher") => "rc",
                Some("BasicGoalSwitcher") => "fbrl",
                _ => return Err(w.err(path, format!("{y:?}: expected SuccessProbabilityGoalSwitcher, ReverseCurriculumGoalSwitcher or BasicGoalSwitcher"))),
            };
            w.set(path, "method", &s(method))
        }
        "kwargs.agent.kwargs.phase_step_limit" => w.set(path, "switcher.phase_step_limit", y),
        "kwargs.agent.kwargs.separate_agents" => w.set(path, "separate_agents", y),
        "kwargs.agent.kwargs.replay_buffer.name" => {
            w.expect(path, y, &s("CircularReplayBuffer"), "the circular replay")
        }
        "kwargs.agent.kwargs.replay_buffer.kwargs.capacity" => {
            w.note("agent.kwargs.replay_buffer: the wrapper's buffer is the base agent's (its capacity is read there)".into());
            Ok(())
        }
        _ => Err(w.err(path, "has no counterpart in risc".into())),
    }
}

fn env_key(w: &mut Walk, path: &str, k: &str, y: &Yaml) -> Result<()> {
    let cell = |v: [i64; 2]| Yaml::Array(v.iter().map(|&i| Yaml::Integer(i)).collect());
    match k {
        "env_name" => match y.as_str() {
            Some("MiniGrid-FourRooms-v1") => Ok(()),
            Some(n) => match earl_task(n) {
                Some(t) => w.set(path, "env", &s(t)),
                None => Err(w.err(path, format!("`{n}`: expected MiniGrid-FourRooms-v1, tabletop_manipulation, sawyer_door, sawyer_peg or minitaur"))),
            },
            None => Err(w.err(path, "expected a string".into())),
        },
        "agent_pos" => w.expect(path, y, &cell([1, 1]), "the paper's start cell"),
        "goal_pos" => w.expect(path, y, &cell([17, 17]), "the paper's goal cell"),
        "eval_max_steps" => {
            w.note("env_fn.eval_max_steps: evaluation episodes run test_max_steps steps".into());
            Ok(())
        }
        "local_vis_period" | "vis_frequency" => w.set(path, "vis_frequency", y),
        "video_period" => {
            w.note("env_fn.video_period: no videos; `risc report` draws the figures and the playground shows the run".into());
            Ok(())
        }
        "reset_free" => w.expect(path, y, &Yaml::Boolean(true), "reset-free training"),
        "symbolic" => w.expect(path, y, &Yaml::Boolean(true), "the symbolic 4rooms observation"),
        "train_max_steps" => {
            w.note("env_fn.train_max_steps: 4rooms has no interventions (the yaml's 100 000 is the whole run)".into());
            Ok(())
        }
        "reward_type" => w.set(path, "reward_type", y),
        "reset_train_env_at_goal" => w.expect(path, y, &Yaml::Boolean(false), "no reset at the goal"),
        "setup_as_lifelong_learning" => w.expect(path, y, &Yaml::Boolean(false), "EARL's standard setting"),
        "distance_type" => {
            w.note("env_fn.distance_type (l2_cluster): only a logged distance in the original; not computed".into());
            Ok(())
        }
        _ => Err(w.err(path, "has no counterpart in risc".into())),
    }
}

fn switcher_key(w: &mut Walk, path: &str, k: &str, y: &Yaml) -> Result<()> {
    match k {
        "conservative_factor" | "minimum_steps" | "trajectory_proportion" => {
            if k == "trajectory_proportion" {
                w.set(path, "switcher.zeta_gate", &s("per_step"))?;
                w.note("goal_switcher.trajectory_proportion: ζ drawn at every step (switcher.zeta_gate = \"per_step\"), as the original does".into());
            }
            w.set(path, &format!("switcher.{k}"), y)
        }
        "success_threshold" => w.set(path, "switcher.success_threshold", y),
        "switching_probability" | "start" | "end" | "num_steps" => {
            w.note("goal_switcher.switching_probability/start/end/num_steps: ignored, as the original's SuccessProbabilityGoalSwitcher swallows them".into());
            Ok(())
        }
        _ => Err(w.err(path, "has no counterpart in risc".into())),
    }
}

/// A trunk `Linear(out) → LayerNorm(out) → Tanh`; its width.
fn trunk_key(w: &mut Walk, path: &str, k: &str, y: &Yaml) -> Result<()> {
    match k {
        "name" => w.expect(path, y, &s("Sequential"), "Linear → LayerNorm → Tanh"),
        "kwargs.modules.0.name" => w.expect(path, y, &s("Linear"), "the trunk's first module"),
        "kwargs.modules.1.name" => w.expect(path, y, &s("LayerNorm"), "the trunk's second module"),
        "kwargs.modules.2.name" => w.expect(path, y, &s("Tanh"), "the trunk's third module"),
        "kwargs.modules.0.kwargs.out_features" | "kwargs.modules.1.kwargs.normalized_shape" => {
            w.set(path, "sac.trunk_dim", y)
        }
        _ => Err(w.err(path, "has no counterpart in risc".into())),
    }
}

fn base_agent_key(w: &mut Walk, path: &str, k: &str, y: &Yaml) -> Result<()> {
    let sac = w.out.table.get("env").and_then(|v| v.as_str()) != Some("four-rooms");
    let ns = if sac { "sac" } else { "agent" };
    if let Some(t) = k
        .strip_prefix("actor_trunk_net.")
        .or_else(|| k.strip_prefix("critic_trunk_net."))
    {
        return trunk_key(w, path, t, y);
    }
    match k {
        "device" => {
            w.note(format!("base_agent.device ({}): CPU training; `--device` picks where maps and evaluations run", y.as_str().unwrap_or("?")));
            Ok(())
        }
        "batch_size" | "discount_rate" | "min_replay_history" => {
            w.set(path, &format!("{ns}.{k}"), y)
        }
        "replay_buffer.name" => {
            w.expect(path, y, &s("CircularReplayBuffer"), "the circular replay")
        }
        "replay_buffer.kwargs.capacity" => w.set(path, &format!("{ns}.replay_capacity"), y),
        // DQN.
        "epsilon_schedule.name" => w.expect(path, y, &s("LinearSchedule"), "ε decays linearly"),
        "epsilon_schedule.kwargs.init_value"
        | "epsilon_schedule.kwargs.end_value"
        | "epsilon_schedule.kwargs.steps" => w.set(
            path,
            &format!(
                "agent.epsilon_schedule.{}",
                &k["epsilon_schedule.kwargs.".len()..]
            ),
            y,
        ),
        "loss_fn.name" => w.expect(path, y, &s("MSELoss"), "the TD loss"),
        "representation_net.name" => {
            w.expect(path, y, &s("ConvNetwork"), "the conv representation")
        }
        "representation_net.kwargs.channels" | "representation_net.kwargs.mlp_layers" => w.set(
            path,
            &format!(
                "agent.representation_net.{}",
                &k["representation_net.kwargs.".len()..]
            ),
            y,
        ),
        "representation_net.kwargs.kernel_sizes" => {
            w.expect(path, y, &Yaml::Integer(3), "3×3 kernels")
        }
        "target_net_update_schedule.name" => {
            w.expect(path, y, &s("PeriodicSchedule"), "a periodic hard copy")
        }
        "target_net_update_schedule.kwargs.period" => {
            w.set(path, "agent.target_net_update_period", y)
        }
        "target_net_update_schedule.kwargs.on_value" => {
            w.expect(path, y, &Yaml::Boolean(true), "RLHive's PeriodicSchedule")
        }
        "target_net_update_schedule.kwargs.off_value" => {
            w.expect(path, y, &Yaml::Boolean(false), "RLHive's PeriodicSchedule")
        }
        // SAC.
        "actor_net.name" | "critic_net.name" => w.expect(path, y, &s("MLPNetwork"), "ReLU MLPs"),
        "actor_net.kwargs.hidden_units" | "critic_net.kwargs.hidden_units" => {
            w.set(path, "sac.hidden_units", y)
        }
        "actor_optimizer_fn.name" | "critic_optimizer_fn.name" | "alpha_optimizer_fn.name" => {
            w.expect(path, y, &s("Adam"), "Adam")
        }
        "actor_optimizer_fn.kwargs.lr" => w.set(path, "sac.actor_lr", y),
        "critic_optimizer_fn.kwargs.lr" => {
            w.set(path, "sac.success_critic_lr", y)?;
            w.set(path, "sac.critic_lr", y)
        }
        "alpha_optimizer_fn.kwargs.lr" => w.set(path, "sac.alpha_lr", y),
        "init_fn.name" => w.expect(path, y, &s("xavier_uniform"), "xavier-uniform weights"),
        "policy_update_frequency" => {
            w.expect(path, y, &Yaml::Integer(1), "an actor step every update")
        }
        "target_entropy_scale"
        | "reward_scale_factor"
        | "critic_loss_weight"
        | "soft_update_fraction" => w.set(path, &format!("sac.{k}"), y),
        // The method fixes both (`MethodParts`): RISC trains the success critic and
        // bootstraps through truncations.
        "compute_success_probability" => Ok(()),
        "trunc_as_terminal" => {
            if y.as_bool() == Some(true) {
                w.note("base_agent.trunc_as_terminal: true is the paper's Fig. 6 ablation, not RISC: this runs RISC's timeout-aware bootstrapping (false); `--method risc_no_bootstrap` runs the yaml's value".into());
            }
            Ok(())
        }
        _ => Err(w.err(path, "has no counterpart in risc".into())),
    }
}
