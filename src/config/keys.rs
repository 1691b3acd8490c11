//! [`WrittenKeys`]: the keys a user wrote (in a `--config` file or a `--set`), and the two
//! checks that make a run's `config.toml` say what ran: a written key that the chosen task
//! or method would not read is an error naming it, and a key the method fixes (FBRL's
//! terminal truncations, the success critic of the methods that switch on one) is set to
//! the method's value, or is an error if the user wrote another.

use super::method::{MethodParts, Sharing, SwitchRule};
use super::{Bootstrap, EnvName, ExperimentConfig, Method};
use crate::env::Direction;
use crate::error::{Error, Result};
use std::collections::BTreeSet;

/// Keys (dotted paths to leaves) that a user wrote, and those of them whose value differs
/// from what the preset and the defaults give.
#[derive(Clone, Debug, Default)]
pub struct WrittenKeys {
    /// Every written leaf key.
    pub written: BTreeSet<String>,
    /// The written keys whose resolved value differs from the preset's.
    pub changed: BTreeSet<String>,
}

/// Adds the dotted paths of every leaf under `value` (itself when it is not a table).
pub(super) fn leaves(prefix: &str, value: &toml::Value, out: &mut BTreeSet<String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&key, v, out);
            }
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

/// The value at dotted path `key` in `table`.
pub(super) fn lookup<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = table.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

impl WrittenKeys {
    /// The first changed key at or under `prefix`.
    fn changed_under(&self, prefix: &str) -> Option<&String> {
        self.changed
            .iter()
            .find(|k| *k == prefix || k.starts_with(&format!("{prefix}.")))
    }
}

/// The keys this run does not read, each with the reason.
fn unread(cfg: &ExperimentConfig, parts: &MethodParts) -> Vec<(&'static str, String)> {
    let method = cfg.method.as_str();
    let env = cfg.env.as_str();
    let mut out: Vec<(&'static str, String)> = Vec::new();
    if cfg.env.task_kind().is_some() {
        let why = format!("{env} trains goal-conditioned SAC (the `sac` table)");
        out.push(("agent", why));
        for k in ["vis_frequency", "visitation_window", "eval_every_state"] {
            out.push((
                k,
                "only four-rooms has Figure 3 maps and per-cell evaluation".into(),
            ));
        }
    } else {
        out.push((
            "sac",
            "four-rooms trains goal-conditioned DQN (the `agent` table)".into(),
        ));
        out.push(("train_horizon", "four-rooms has no interventions".into()));
        out.push(("use_demo", "four-rooms has no demonstrations".into()));
        out.push(("reward_type", "four-rooms' reward is sparse only".into()));
    }
    if !cfg.env.has_demos() {
        let why = format!("{env} has no demonstrations to draw batch rows from");
        out.push(("sac.demo_batch_share", why));
    } else if !cfg.use_demo {
        let why = "use_demo = false leaves no demonstrations in the replay".to_string();
        out.push(("sac.demo_batch_share", why));
    }
    if cfg.env != EnvName::Minitaur {
        out.push((
            "minitaur",
            format!("only the minitaur task reads it, not {env}"),
        ));
    }
    if cfg.env != EnvName::Peg {
        out.push(("peg", format!("only the peg task reads it, not {env}")));
    }
    if parts.switch != SwitchRule::Risc {
        for k in [
            "switcher.conservative_factor",
            "switcher.minimum_steps",
            "switcher.trajectory_proportion",
            "switcher.zeta_gate",
            "switcher.switch_on_forward",
            "switcher.switch_on_backward",
        ] {
            out.push((
                k,
                format!("only RISC's switch rule reads it, and {method} has none"),
            ));
        }
    }
    if parts.switch != SwitchRule::ReverseCurriculum {
        out.push((
            "switcher.success_threshold",
            format!("only the reverse curriculum (rc) reads it, not {method}"),
        ));
    }
    if !parts.has_backward() {
        out.push((
            "separate_agents",
            format!("{method} has no backward controller"),
        ));
    }
    for m in Method::with_own_table() {
        if cfg.method != m {
            out.push((
                m.as_str(),
                format!("only --method {} reads it, not {method}", m.as_str()),
            ));
        }
    }
    out
}

impl ExperimentConfig {
    /// Refuses written keys this run would not read, then applies what the method fixes
    /// (see the module docs).
    ///
    /// # Errors
    /// [`Error::Config`] naming the key.
    pub(super) fn settle(&mut self, keys: &WrittenKeys) -> Result<()> {
        let parts = self.method_parts();
        for (prefix, why) in unread(self, &parts) {
            if let Some(k) = keys.changed_under(prefix) {
                return Err(Error::UnreadKey {
                    key: k.clone(),
                    reason: why,
                });
            }
        }
        self.apply_method(&parts, keys)
    }

    fn apply_method(&mut self, parts: &MethodParts, keys: &WrittenKeys) -> Result<()> {
        let method = self.method.as_str();
        let continuous = self.env.task_kind().is_some();
        if let Some(b) = parts.bootstrap {
            if continuous {
                let want = b == Bootstrap::Terminal;
                if keys.written.contains("sac.trunc_as_terminal")
                    && self.sac.trunc_as_terminal != want
                {
                    return Err(Error::config(
                        "sac.trunc_as_terminal",
                        self.sac.trunc_as_terminal,
                        &format!(
                            "{want} for {method}, which treats truncations as terminal \
                             (risc_no_switching is forward-backward without switching that \
                             bootstraps through them)"
                        ),
                    ));
                }
                self.sac.trunc_as_terminal = want;
            } else {
                if keys.written.contains("agent.bootstrap") && self.agent.bootstrap != b {
                    return Err(Error::config(
                        "agent.bootstrap",
                        format!("{:?}", self.agent.bootstrap),
                        &format!("{b:?} for {method}"),
                    ));
                }
                self.agent.bootstrap = b;
            }
        }
        if parts.sharing != Sharing::FromConfig {
            let want = parts.sharing == Sharing::Separate;
            if keys.written.contains("separate_agents") && self.separate_agents != want {
                let why = if want {
                    "its backward controller has its own reward and replay"
                } else {
                    "one goal-conditioned agent practises every goal"
                };
                return Err(Error::config(
                    "separate_agents",
                    self.separate_agents,
                    &format!("{want} for {method}: {why}"),
                ));
            }
            self.separate_agents = want;
        }
        if continuous {
            let needed = parts.needs_success_critic(Direction::Forward);
            let have = self.sac.compute_success_probability;
            if keys.written.contains("sac.compute_success_probability") && have != needed {
                let why = if needed {
                    "its switch rule or curriculum reads the success critic"
                } else {
                    "its switch rule reads no success critic, so none is trained"
                };
                return Err(Error::config(
                    "sac.compute_success_probability",
                    have,
                    &format!("{needed} for {method}: {why}"),
                ));
            }
            self.sac.compute_success_probability = needed;
        }
        Ok(())
    }
}
