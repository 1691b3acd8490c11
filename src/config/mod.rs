//! Typed experiment configuration: TOML in, validated values out.
//!
//! Every field has a documented default equal to the paper's setting for 4rooms
//! (`risc/configs/risc_4r.yaml`, and the class defaults of `risc/agents/dqn.py` and
//! `risc/agents/goal_generators.py` where the yaml is silent), and keys keep the original
//! YAML's names where one exists, so presets diff line by line against `risc_4r.yaml`.
//! Unknown keys are rejected; [`ExperimentConfig::validate`] names the offending key, the
//! value and what is allowed.

mod keys;
mod method;
mod method_row;
pub mod rlhive;
mod slurm_options;
mod sweep_plan;

pub use keys::WrittenKeys;
pub use method::{
    BackwardReward, Directions, GoalChoice, MethodParts, Need, PartOverrides, Parts, Relabel,
    Resets, Sharing, SwitchRule,
};
pub use method_row::{METHODS, MethodRow, NewMethod};
pub use slurm_options::{SlurmOptions, check_sbatch_word};
pub use sweep_plan::{RunSpec, SweepGroup, SweepPlan};

use crate::agent::sac::SacConfig;
use crate::agent::{DqnConfig, MedalConfig, R3lConfig};
pub use crate::env::EnvName;
use crate::env::RewardType;
use crate::env::minitaur::MinitaurOptions;
use crate::env::peg::PegOptions;
use crate::error::{Error, Result};
use crate::switcher::VaprlConfig;
use serde::{Deserialize, Serialize};

/// Training methods (one `--method` each): the built-in ones, and those added at run time
/// with [`Method::register`]. Configs, checkpoints and reports name a method by its name
/// (`"risc"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// RISC: forward/backward controllers with the success-probability switcher.
    Risc,
    /// Forward-backward RL: phases end only on success or at `phase_step_limit`.
    Fbrl,
    /// Forward controller only; a phase that ends starts a new forward phase in place.
    Naive,
    /// Reverse curriculum (`goal_generators.py`): leave a backward phase as soon as the forward
    /// agent's success probability drops below `success_threshold`.
    Rc,
    /// The episodic oracle: forward only, the env is reset at the start after every phase
    /// (success or `phase_step_limit` steps).
    Episodic,
    /// "RISC w/o switching" (Fig. 6, `gc_fb_sac_trunk`): forward/backward phases that end
    /// only on success or at `phase_step_limit`, bootstrapping through truncations, no
    /// success critic. On the continuous tasks `fbrl` differs from it only in treating
    /// truncations as terminal (EARL's FBRL, `buggy_gc_fb_sac`).
    RiscNoSwitching,
    /// "RISC w/o timeout-aware bootstrapping" (Fig. 6, `gc_fb_sac_term_is_*` = the released
    /// EARL yamls): RISC with truncations terminal in the Q target (continuous tasks only;
    /// for 4rooms use `agent.bootstrap = "terminal"`).
    RiscNoBootstrap,
    /// MEDAL (Sharma, Ahmad, Finn, ICML 2022): the backward controller is rewarded for
    /// reaching states a discriminator cannot tell from the forward demos' states
    /// ([`crate::agent::Discriminator`]); phases switch every
    /// `switcher.phase_step_limit` = 300 steps or on forward success. Tasks with demos.
    Medal,
    /// VaPRL (Sharma, Gupta, Levine, Hausman, Finn, NeurIPS 2021): one goal-conditioned
    /// agent practises the task goal from a curriculum of demo-state subgoals
    /// ([`crate::switcher::SubgoalCurriculum`]), with hindsight relabelling. Tasks with
    /// demos.
    Vaprl,
    /// R3L (Zhu et al., ICLR 2020): the backward ("perturbation") controller maximises state
    /// novelty by random network distillation ([`crate::agent::Novelty`]); the forward
    /// controller learns the task reward.
    R3l,
    /// A method added with [`Method::register`] (row `i` of the registered methods).
    Registered(u16),
}

impl Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Method::all()
            .into_iter()
            .find(|m| m.as_str() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Method::all().into_iter().map(Method::as_str).collect();
                serde::de::Error::custom(format!(
                    "unknown method `{name}`: expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

impl Method {
    /// Every built-in method, in the method table's order ([`METHODS`]).
    pub const ALL: [Method; METHODS.len()] = method_row::ALL;

    /// Every method: the built-in ones, then those registered in this process.
    pub fn all() -> Vec<Method> {
        let mut all = Self::ALL.to_vec();
        all.extend(method_row::registered());
        all
    }

    /// Adds a method made of existing parts to the method table, for this process: it
    /// then parses from its name (configs, `--method`, run directories), runs, reports and
    /// draws like a built-in one. It has no config table of its own and no paper names.
    ///
    /// ```
    /// use risc::config::{Method, NewMethod, PartOverrides, Parts, Sharing};
    /// let shared = Method::register(NewMethod {
    ///     name: "risc_doc_example".into(),
    ///     colour: [10, 20, 30],
    ///     parts: Parts::Based {
    ///         base: Method::Risc,
    ///         with: PartOverrides { sharing: Some(Sharing::Shared), ..Default::default() },
    ///     },
    /// })?;
    /// assert_eq!("risc_doc_example".parse::<Method>(), Ok(shared));
    /// # Ok::<(), risc::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`crate::Error::Config`] for a name that is taken or not lower case, digits and `_`.
    pub fn register(new: NewMethod) -> Result<Method> {
        method_row::register(new)
    }

    /// The method's row of the method table.
    pub fn row(self) -> &'static MethodRow {
        method_row::row_of(self)
    }

    /// The CLI name.
    pub fn as_str(self) -> &'static str {
        self.row().name
    }

    /// Why this method does not run on task `env` (what is expected instead), or `None`
    /// when it does: the one place that pairs methods with tasks. Two ablations are names
    /// of other runs on 4rooms; every other refusal comes from the method's parts
    /// ([`MethodParts::unmet_on`]), not from its name.
    pub fn refusal_on(self, env: EnvName) -> Option<String> {
        let continuous = env.task_kind().is_some();
        if let Some(why) = self.alias_on(continuous) {
            return Some(why.into());
        }
        match MethodParts::of(self, continuous).unmet_on(env)? {
            Need::GridTask => {
                // Not through `refusal_on`: two methods needing a grid would recurse.
                let runs: Vec<&str> = Self::all()
                    .into_iter()
                    .filter(|&m| {
                        m.alias_on(continuous).is_none()
                            && MethodParts::of(m, continuous).unmet_on(env).is_none()
                    })
                    .map(Method::as_str)
                    .collect();
                Some(format!("one of {} for {}", runs.join(", "), env.as_str()))
            }
            Need::SacTask => Some(format!(
                "a continuous task: {}'s backward reward is a learned model that only the SAC \
                 trainer runs",
                self.as_str()
            )),
            Need::Demonstrations => {
                let with: Vec<&str> = EnvName::ALL
                    .into_iter()
                    .filter(|e| e.has_demos())
                    .map(EnvName::as_str)
                    .collect();
                Some(format!(
                    "a task with demonstrations ({}): {} learns from the forward demos' states",
                    with.join(", "),
                    self.as_str()
                ))
            }
        }
    }

    /// Why this method's name is refused on 4rooms (`continuous` false): there the two
    /// ablations name runs that other methods already are.
    fn alias_on(self, continuous: bool) -> Option<&'static str> {
        match self {
            Method::RiscNoBootstrap if !continuous => {
                Some("a continuous task (for four-rooms use agent.bootstrap = \"terminal\")")
            }
            Method::RiscNoSwitching if !continuous => Some(
                "a continuous task: on four-rooms it is the same run as fbrl (phases end only on \
                 success or the phase limit and bootstrap as agent.bootstrap says), so use fbrl",
            ),
            _ => None,
        }
    }

    /// The settings a method brings over any task's preset (`assets/configs/<method>.toml`,
    /// applied between the preset and the user's file), with its name.
    pub fn overlay(self) -> Option<(&'static str, &'static str)> {
        self.row().overlay
    }

    /// The method's colour (sRGB) in every figure and the playground's curves.
    pub fn colour(self) -> [u8; 3] {
        self.row().colour
    }

    /// The methods with a config table of their own (`[medal]`, `[vaprl]`, `[r3l]`): those
    /// with an overlay.
    pub fn with_own_table() -> impl Iterator<Item = Method> {
        METHODS
            .iter()
            .filter(|r| r.overlay.is_some())
            .map(|r| r.method)
    }
}

impl std::str::FromStr for Method {
    type Err = String;

    /// The config name (`risc_no_switching`) or its CLI spelling (`risc-no-switching`).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let snake = s.replace('-', "_");
        let all = Self::all();
        all.iter()
            .copied()
            .find(|m| m.as_str() == snake)
            .ok_or_else(|| {
                let names: Vec<&str> = all.iter().map(|m| m.as_str()).collect();
                format!("unknown method `{s}`: expected one of {}", names.join(", "))
            })
    }
}

/// How the Q target treats truncations (switches, phase limits, env horizons).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bootstrap {
    /// Timeout-nonterminal: bootstrap through every truncation (RISC).
    Nonterminal,
    /// Timeout-terminal: truncations are terminal in the Q target (the ablation; the
    /// success critic still bootstraps through them).
    Terminal,
}

/// When the ζ gate (`trajectory_proportion`) is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZetaGate {
    /// One draw per phase decides whether that phase may switch at all (the paper's
    /// intent: a proportion ζ of phases may switch).
    PerPhase,
    /// A fresh draw at every eligible step (what the original code does, `goal_generators.py`).
    PerStep,
}

/// Switcher settings (`goal_switcher` kwargs and `phase_step_limit` in the YAML).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SwitcherConfig {
    /// Maximum phase length `M` (default 100 for 4rooms).
    pub phase_step_limit: u32,
    /// Conservative factor β of the hazard `p·(1 − βᵗ)` (default 0.95).
    pub conservative_factor: f64,
    /// Minimum phase length `m` before switching is allowed (default 0).
    pub minimum_steps: u32,
    /// Proportion ζ of phases allowed to switch (default 1.0).
    pub trajectory_proportion: f64,
    /// ζ-gate semantics (default `per_phase`; `per_step` reproduces the original code).
    pub zeta_gate: ZetaGate,
    /// Whether forward phases may switch early (default true).
    pub switch_on_forward: bool,
    /// Whether backward phases may switch early (default true).
    pub switch_on_backward: bool,
    /// Reverse curriculum: switch back to forward when the forward agent's success
    /// probability is below this (default 0.2).
    pub success_threshold: f32,
}

impl Default for SwitcherConfig {
    fn default() -> Self {
        Self {
            phase_step_limit: 100,
            conservative_factor: 0.95,
            minimum_steps: 0,
            trajectory_proportion: 1.0,
            zeta_gate: ZetaGate::PerPhase,
            switch_on_forward: true,
            switch_on_backward: true,
            success_threshold: 0.2,
        }
    }
}

/// Everything a run needs. Defaults are the paper's 4rooms RISC settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentConfig {
    /// The task (default `four-rooms`).
    pub env: EnvName,
    /// The method (default `risc`).
    pub method: Method,
    /// Master seed; every component's stream derives from it (default 0).
    pub seed: u64,
    /// Training env steps (default 100 000, `risc_4r.yaml`; Figure 3 covers 50 000).
    pub train_steps: u64,
    /// Evaluate every this many train steps (default 1 000).
    pub test_frequency: u64,
    /// Evaluation episodes (default 10).
    pub test_episodes: usize,
    /// Steps of every evaluation episode; episodes are never cut at success (default 100).
    pub test_max_steps: usize,
    /// Also evaluate one episode from every free cell (`four_rooms_rf_every`; default false).
    pub eval_every_state: bool,
    /// Figure 3 maps every this many train steps (`local_visitation_vis_frequency`,
    /// default 2 000).
    pub vis_frequency: u64,
    /// Forward-phase transitions kept for the local visitation map and the optimal-Q gap
    /// (default 2 000).
    pub visitation_window: usize,
    /// Checkpoint every this many train steps; 0 = only on Ctrl-C (default 10 000).
    pub checkpoint_frequency: u64,
    /// Policy snapshots for the viewer (`snapshots/step-<step>.bin`: the actors or Q-nets
    /// and the success critics in half precision) every this many train steps, at step 0
    /// and at the end; 0 = none (default 50 000).
    pub snapshot_frequency: u64,
    /// Write TensorBoard event files to `tb/` of the run directory: every row of the CSVs,
    /// the Figure 3 maps as images, and a periodic summary (default true).
    pub tensorboard: bool,
    /// The periodic TensorBoard summary (switch rate, counts, the agents' losses and α,
    /// the baselines' diagnostics) every this many train steps (default 1 000).
    pub tensorboard_frequency: u64,
    /// Separate forward and backward agents, each with its own replay (default true for
    /// 4rooms, `separate_agents` in `risc_4r.yaml`).
    pub separate_agents: bool,
    /// The goal-conditioned DQN of both controllers.
    pub agent: DqnConfig,
    /// The switcher.
    pub switcher: SwitcherConfig,
    /// The goal-conditioned SAC of the continuous tasks (one agent shared by both
    /// directions; ignored by 4rooms).
    pub sac: SacConfig,
    /// Steps between interventions (the train env is reset to its initial state and the
    /// next phase is forward): EARL's `train_horizon`, 200 000 for tabletop; 0 = never
    /// (default 0; continuous tasks only).
    pub train_horizon: u64,
    /// Load the task's forward and backward demonstrations into the replay at the start
    /// (default true, `use_demo`; continuous tasks only).
    pub use_demo: bool,
    /// Reward of the tabletops, the door and the peg, `sparse` (default, as RISC runs
    /// them) or `dense`; the walker's reward is always dense.
    pub reward_type: RewardType,
    /// The walker's options (overheat protection, reset randomizer, backward-goal quirk).
    pub minitaur: MinitaurOptions,
    /// The peg's options (slot, assisted grasp).
    pub peg: PegOptions,
    /// MEDAL's discriminator (`--method medal` only; written to `config.toml` only then).
    pub medal: MedalConfig,
    /// VaPRL's curriculum and relabelling (`--method vaprl` only).
    pub vaprl: VaprlConfig,
    /// R3L's novelty model (`--method r3l` only).
    pub r3l: R3lConfig,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        Self {
            env: EnvName::FourRooms,
            method: Method::Risc,
            seed: 0,
            train_steps: 100_000,
            test_frequency: 1_000,
            test_episodes: 10,
            test_max_steps: 100,
            eval_every_state: false,
            vis_frequency: 2_000,
            visitation_window: 2_000,
            checkpoint_frequency: 10_000,
            snapshot_frequency: 50_000,
            tensorboard: true,
            tensorboard_frequency: 1_000,
            separate_agents: true,
            agent: DqnConfig::default(),
            switcher: SwitcherConfig::default(),
            sac: SacConfig::default(),
            train_horizon: 0,
            use_demo: true,
            reward_type: RewardType::Sparse,
            minitaur: MinitaurOptions::default(),
            peg: PegOptions::default(),
            medal: MedalConfig::default(),
            vaprl: VaprlConfig::default(),
            r3l: R3lConfig::default(),
        }
    }
}

/// A named preset shipped in `assets/configs` (embedded, so the browser build has them).
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Task.
    pub env: EnvName,
    /// Preset name (`paper`, `tuned`).
    pub name: &'static str,
    /// What it is for.
    pub description: &'static str,
    /// TOML text (a partial config applied over the defaults, or over `over`).
    pub toml: &'static str,
    /// The preset of the same task this one is written over (`None`: the defaults).
    pub over: Option<&'static str>,
}

impl Preset {
    /// The preset's table: its TOML merged over the one it is written over, if any.
    ///
    /// # Errors
    /// A preset file that does not parse, or an `over` that names no preset of the task.
    pub fn table(&self) -> Result<toml::Table> {
        let own = parse_table(
            self.toml,
            &format!("preset {}/{}", self.env.as_str(), self.name),
        )?;
        let Some(base) = self.over else {
            return Ok(own);
        };
        let mut table = preset(self.env, base)?.table()?;
        merge(&mut table, own);
        Ok(table)
    }
}

/// Every shipped preset.
pub const PRESETS: &[Preset] = &[
    Preset {
        env: EnvName::FourRooms,
        name: "paper",
        description: "the paper's / risc_4r.yaml settings (default)",
        toml: include_str!("../../assets/configs/four-rooms.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::FourRooms,
        name: "tuned",
        description: "the paper preset with MLP [64] and Adam 3e-4 (RISC: eval success 1.00 at 50k in 3 of 3 seeds; four-rooms.tuned.toml says why)",
        toml: include_str!("../../assets/configs/four-rooms.tuned.toml"),
        over: None,
    },
    Preset {
        env: EnvName::FourRooms,
        name: "interactive",
        description: "a small exact network for live training in the playground (its default)",
        toml: include_str!("../../assets/configs/four-rooms.interactive.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Tabletop,
        name: "paper",
        description: "the paper's / risc_tm.yaml settings with timeout-aware bootstrapping (default)",
        toml: include_str!("../../assets/configs/tabletop.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Tabletop,
        name: "interactive",
        description: "the paper preset with [64, 64] heads, batch 64 and every learning rate 1e-3, to learn live in a browser tab (tabletop.interactive.toml says what it reaches)",
        toml: include_str!("../../assets/configs/tabletop.interactive.toml"),
        over: Some("paper"),
    },
    Preset {
        env: EnvName::TabletopPhysics,
        name: "paper",
        description: "the tabletop paper settings on the rapier2d variant, scripted demos",
        toml: include_str!("../../assets/configs/tabletop-physics.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::TabletopPhysics,
        name: "interactive",
        description: "the paper preset with [128, 128] heads, batch 128 and every learning rate 1e-3, for a browser tab; 1 of 3 seeds reaches 0.9 within 200k (tabletop-physics.interactive.toml)",
        toml: include_str!("../../assets/configs/tabletop-physics.interactive.toml"),
        over: Some("paper"),
    },
    Preset {
        env: EnvName::PointMass,
        name: "paper",
        description: "sanity task (no paper counterpart): small SAC, short phases, learns in seconds",
        toml: include_str!("../../assets/configs/tabletop-point-mass.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Door,
        name: "paper",
        description: "risc_sd.yaml settings on Door2D, scripted demos",
        toml: include_str!("../../assets/configs/door.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Door,
        name: "interactive",
        description: "the paper preset with [64, 64] heads, batch 64, every learning rate 1e-3 and learning from step 2 000, to learn live in a browser tab (door.interactive.toml says what it reaches)",
        toml: include_str!("../../assets/configs/door.interactive.toml"),
        over: Some("paper"),
    },
    Preset {
        env: EnvName::Peg,
        name: "paper",
        description: "risc_sp.yaml settings on Peg2D, scripted demos",
        toml: include_str!("../../assets/configs/peg.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Peg,
        name: "interactive",
        description: "the paper preset with [128, 128] heads, batch 128, every learning rate 1e-3 and learning from step 2 000, for a browser tab (peg.interactive.toml says what it reaches)",
        toml: include_str!("../../assets/configs/peg.interactive.toml"),
        over: Some("paper"),
    },
    Preset {
        env: EnvName::Minitaur,
        name: "paper",
        description: "risc_minitaur.yaml settings on Minitaur2D, dense reward, no demos",
        toml: include_str!("../../assets/configs/minitaur.paper.toml"),
        over: None,
    },
    Preset {
        env: EnvName::Minitaur,
        name: "interactive",
        description: "the paper preset with [64, 64] heads, batch 64, every learning rate 1e-3 and learning from step 2 000, for a browser tab; the walker does not learn at it in 200k steps (minitaur.interactive.toml)",
        toml: include_str!("../../assets/configs/minitaur.interactive.toml"),
        over: Some("paper"),
    },
];

/// Finds a preset.
///
/// # Errors
/// [`Error::Config`] listing the available presets.
pub fn preset(env: EnvName, name: &str) -> Result<&'static Preset> {
    PRESETS
        .iter()
        .find(|p| p.env == env && p.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = PRESETS
                .iter()
                .filter(|p| p.env == env)
                .map(|p| p.name)
                .collect();
            Error::config("preset", name, &format!("one of {}", names.join(", ")))
        })
}

fn parse_table(text: &str, source_name: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| Error::ConfigParse {
        source_name: source_name.to_string(),
        message: e.to_string(),
    })
}

fn deserialize(table: toml::Table, source_name: &str) -> Result<ExperimentConfig> {
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| Error::ConfigParse {
            source_name: source_name.into(),
            message: e.to_string(),
        })
}

fn to_table(cfg: &ExperimentConfig) -> toml::Table {
    toml::Table::try_from(cfg).unwrap_or_default()
}

/// Recursively merges `over` into `base` (tables merge, other values replace).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Applies one `key.path=value` override; the value is read as a TOML value (numbers,
/// booleans, arrays, quoted strings) and otherwise taken as a bare string.
///
/// # Errors
/// [`Error::ConfigParse`] if the text has no `=` or the key path is empty.
pub fn apply_set(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let bad = |m: &str| Error::ConfigParse {
        source_name: format!("--set {assignment}"),
        message: m.to_string(),
    };
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| bad("expected key=value"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(bad("empty key"));
    }
    let raw = raw.trim();
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => return Err(bad(&format!("`{p}` is not a table"))),
        };
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Sets dotted `key` to `value` in `table`, creating the tables on the way (a non-table on
/// the way is replaced).
pub fn apply_set_value(table: &mut toml::Table, key: &str, value: toml::Value) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        let toml::Value::Table(inner) = entry else {
            unreachable!("made a table above")
        };
        t = inner;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
}

/// Where the pieces of a configuration come from, in increasing priority.
#[derive(Clone, Debug, Default)]
pub struct ConfigSources {
    /// Task (CLI `--env`).
    pub env: Option<EnvName>,
    /// Preset name (CLI `--preset`, default `paper`).
    pub preset: Option<String>,
    /// A config file's text and name (CLI `--config`): TOML, or the original's RLHive YAML
    /// when the name ends in `.yaml` / `.yml` ([`rlhive`]).
    pub file: Option<(String, String)>,
    /// `key=value` overrides (CLI `--set`).
    pub sets: Vec<String>,
    /// Method (CLI `--method`).
    pub method: Option<Method>,
    /// Seed (CLI `--seed`).
    pub seed: Option<u64>,
    /// Train steps (CLI `--steps`).
    pub train_steps: Option<u64>,
}

impl ExperimentConfig {
    /// What the method is made of on this task.
    pub fn method_parts(&self) -> MethodParts {
        MethodParts::of(self.method, self.env.task_kind().is_some())
    }

    /// The task options of the `[minitaur]` and `[peg]` tables.
    pub fn task_options(&self) -> crate::env::TaskOptions {
        crate::env::TaskOptions {
            minitaur: self.minitaur,
            peg: self.peg,
        }
    }

    /// Resolves defaults ← preset ← file ← `--set` ← explicit flags, then validates.
    ///
    /// # Errors
    /// Parse errors name the source and the key; validation errors name the key, value and
    /// allowed range.
    pub fn resolve(src: &ConfigSources) -> Result<Self> {
        let file_table = match &src.file {
            Some((text, name)) if rlhive::is_yaml(name) => {
                let converted = rlhive::from_rlhive_yaml(text, name)?;
                for note in &converted.notes {
                    tracing::warn!("{name}: {note}");
                }
                Some(converted.table)
            }
            Some((text, name)) => Some(parse_table(text, name)?),
            None => None,
        };
        let env = match (src.env, file_table.as_ref().and_then(|t| t.get("env"))) {
            (Some(e), _) => e,
            (None, Some(v)) => {
                toml::Value::try_into::<EnvName>(v.clone()).map_err(|e| Error::ConfigParse {
                    source_name: "env".into(),
                    message: e.to_string(),
                })?
            }
            (None, None) => EnvName::FourRooms,
        };
        let name = src.preset.as_deref().unwrap_or("paper");
        let p = preset(env, name)?;
        let mut table = p.table()?;
        let method = Self::chosen_method(src, file_table.as_ref(), &table)?;
        if let Some((overlay_name, text)) = method.and_then(Method::overlay) {
            merge(&mut table, parse_table(text, overlay_name)?);
        }
        let base = table.clone();
        let mut src_written = std::collections::BTreeSet::new();
        if let Some(t) = file_table {
            keys::leaves("", &toml::Value::Table(t.clone()), &mut src_written);
            merge(&mut table, t);
        }
        for s in &src.sets {
            let mut one = toml::Table::new();
            apply_set(&mut one, s)?;
            keys::leaves("", &toml::Value::Table(one), &mut src_written);
            apply_set(&mut table, s)?;
        }
        table.insert("env".into(), toml::Value::String(env.as_str().into()));
        if let Some(m) = src.method {
            table.insert("method".into(), toml::Value::String(m.as_str().into()));
        }
        if let Some(s) = src.seed {
            let v = i64::try_from(s).map_err(|_| Error::config("seed", s, "at most 2^63 − 1"))?;
            table.insert("seed".into(), toml::Value::Integer(v));
        }
        if let Some(n) = src.train_steps {
            let v = i64::try_from(n)
                .map_err(|_| Error::config("train_steps", n, "at most 2^63 − 1"))?;
            table.insert("train_steps".into(), toml::Value::Integer(v));
        }
        let mut cfg = deserialize(table.clone(), "resolved config")?;
        let keys = Self::written_keys(&src_written, &table, &cfg, base)?;
        cfg.settle(&keys)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The method a resolution ends with: the flag, else the last `--set method=…`, else
    /// the file's, else the preset's.
    fn chosen_method(
        src: &ConfigSources,
        file: Option<&toml::Table>,
        preset: &toml::Table,
    ) -> Result<Option<Method>> {
        if src.method.is_some() {
            return Ok(src.method);
        }
        let mut sets = toml::Table::new();
        for s in &src.sets {
            apply_set(&mut sets, s)?;
        }
        let value = [Some(&sets), file, Some(preset)]
            .into_iter()
            .flatten()
            .find_map(|t| t.get("method"));
        Ok(value.and_then(|v| v.as_str()).and_then(|m| m.parse().ok()))
    }

    /// The keys of `written` and which of them change what the preset (and the method's
    /// overlay), `base`, gives for the same task and method.
    fn written_keys(
        written: &std::collections::BTreeSet<String>,
        table: &toml::Table,
        cfg: &ExperimentConfig,
        mut base: toml::Table,
    ) -> Result<WrittenKeys> {
        for k in ["env", "method", "seed", "train_steps"] {
            if let Some(v) = table.get(k) {
                base.insert(k.into(), v.clone());
            }
        }
        let baseline = to_table(&deserialize(base, "preset")?);
        let resolved = to_table(cfg);
        let changed = written
            .iter()
            .filter(|k| keys::lookup(&resolved, k) != keys::lookup(&baseline, k))
            .cloned()
            .collect();
        Ok(WrittenKeys {
            written: written.clone(),
            changed,
        })
    }

    /// Parses a complete config (e.g. a run directory's `config.toml`) and validates it.
    ///
    /// # Errors
    /// As [`ExperimentConfig::resolve`].
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        let mut cfg: ExperimentConfig = toml::from_str(text).map_err(|e| Error::ConfigParse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        cfg.settle(&WrittenKeys::default())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The config of run directory `dir` (its `config.toml`): the one way every reader of
    /// run directories (reports, figures, resume) reads it.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file, or what [`ExperimentConfig::from_toml`] fails with.
    pub fn from_run_dir(dir: &std::path::Path) -> Result<Self> {
        let path = dir.join("config.toml");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// How this run's Q target treats truncations: `agent.bootstrap` on 4rooms,
    /// `sac.trunc_as_terminal` on the SAC tasks (after the method's parts have settled it).
    pub fn bootstrap(&self) -> Bootstrap {
        match (self.env.task_kind(), self.sac.trunc_as_terminal) {
            (None, _) => self.agent.bootstrap,
            (Some(_), true) => Bootstrap::Terminal,
            (Some(_), false) => Bootstrap::Nonterminal,
        }
    }

    /// The config as TOML; the tables of the baselines (`[medal]`, `[vaprl]`, `[r3l]`)
    /// only for the method that reads its own.
    pub fn to_toml(&self) -> String {
        let text = toml::to_string_pretty(self)
            .unwrap_or_else(|e| format!("# could not serialise: {e}\n"));
        let mut out = String::with_capacity(text.len());
        let mut skipping = false;
        for line in text.split_inclusive('\n') {
            if line.starts_with('[') {
                let name = line.trim().trim_matches(['[', ']']);
                let own =
                    |m: Method| name == m.as_str() || name.starts_with(&format!("{}.", m.as_str()));
                skipping = Method::with_own_table().any(|m| m != self.method && own(m));
            }
            if !skipping {
                out.push_str(line);
            }
        }
        while out.ends_with("\n\n") {
            out.pop();
        }
        out
    }

    /// Checks every value against its allowed range.
    ///
    /// # Errors
    /// [`Error::Config`] for the first offending key.
    pub fn validate(&self) -> Result<()> {
        self.validate_switcher()?;
        if self.env == EnvName::Minitaur && self.reward_type != RewardType::Dense {
            return Err(Error::config(
                "reward_type",
                "sparse",
                "\"dense\" for minitaur (its reward is dense only, as EARL's)",
            ));
        }
        if self.env.task_kind().is_some() {
            self.sac.validate()?;
        }
        self.medal.validate()?;
        self.vaprl.validate()?;
        self.r3l.validate()?;
        if let Some(why) = self.method.refusal_on(self.env) {
            return Err(Error::config("method", self.method.as_str(), &why));
        }
        positive("train_steps", self.train_steps)?;
        positive("test_frequency", self.test_frequency)?;
        positive("test_episodes", self.test_episodes as u64)?;
        positive("test_max_steps", self.test_max_steps as u64)?;
        positive("vis_frequency", self.vis_frequency)?;
        positive("visitation_window", self.visitation_window as u64)?;
        positive("tensorboard_frequency", self.tensorboard_frequency)?;
        if !self.tensorboard && self.tensorboard_frequency != Self::default().tensorboard_frequency
        {
            return Err(Error::config(
                "tensorboard_frequency",
                self.tensorboard_frequency,
                "no value with tensorboard = false (nothing would read it)",
            ));
        }
        self.validate_agent()
    }

    /// The `switcher.*` keys.
    fn validate_switcher(&self) -> Result<()> {
        let s = &self.switcher;
        unit("switcher.conservative_factor", s.conservative_factor)?;
        unit("switcher.trajectory_proportion", s.trajectory_proportion)?;
        unit("switcher.success_threshold", f64::from(s.success_threshold))?;
        positive("switcher.phase_step_limit", u64::from(s.phase_step_limit))?;
        if s.minimum_steps > s.phase_step_limit {
            return Err(Error::config(
                "switcher.minimum_steps",
                s.minimum_steps,
                &format!("at most phase_step_limit ({})", s.phase_step_limit),
            ));
        }
        Ok(())
    }

    /// The `agent.*` keys (the grid tasks' DQN).
    fn validate_agent(&self) -> Result<()> {
        let a = &self.agent;
        unit("agent.discount_rate", f64::from(a.discount_rate))?;
        positive("agent.batch_size", a.batch_size as u64)?;
        positive("agent.replay_capacity", a.replay_capacity as u64)?;
        positive("agent.target_net_update_period", a.target_net_update_period)?;
        if !(a.lr.is_finite() && a.lr > 0.0) {
            return Err(Error::config("agent.lr", a.lr, "a positive number"));
        }
        unit("agent.test_epsilon", a.test_epsilon)?;
        unit(
            "agent.epsilon_schedule.init_value",
            a.epsilon_schedule.init_value,
        )?;
        unit(
            "agent.epsilon_schedule.end_value",
            a.epsilon_schedule.end_value,
        )?;
        positive("agent.epsilon_schedule.steps", a.epsilon_schedule.steps)?;
        if !a.success_correction.is_finite() {
            return Err(Error::config(
                "agent.success_correction",
                a.success_correction,
                "a finite number",
            ));
        }
        let rn = &a.representation_net;
        if rn.channels.is_empty() || rn.channels.len() > 8 {
            return Err(Error::config(
                "agent.representation_net.channels",
                format!("{:?}", rn.channels),
                "1 to 8 conv layers (a 19×19 input shrinks by 2 per layer)",
            ));
        }
        if rn
            .channels
            .iter()
            .chain(&rn.mlp_layers)
            .any(|&c| c == 0 || c > 4096)
        {
            return Err(Error::config(
                "agent.representation_net",
                format!("channels {:?}, mlp_layers {:?}", rn.channels, rn.mlp_layers),
                "widths between 1 and 4096",
            ));
        }
        Ok(())
    }
}

/// `v` must lie in `[0, 1]`.
fn unit(key: &str, v: f64) -> Result<()> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(Error::config(key, v, "a number in [0, 1]"))
    }
}

/// `v` must be positive.
fn positive(key: &str, v: u64) -> Result<()> {
    if v > 0 {
        Ok(())
    } else {
        Err(Error::config(key, v, "a positive integer"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_preset_is_the_default() {
        let cfg = ExperimentConfig::resolve(&ConfigSources::default()).expect("resolves");
        assert_eq!(cfg, ExperimentConfig::default());
    }

    #[test]
    fn sets_override_nested_keys() {
        let src = ConfigSources {
            sets: vec![
                "switcher.phase_step_limit=50".into(),
                "agent.representation_net.mlp_layers=[64]".into(),
                "method=fbrl".into(),
            ],
            ..Default::default()
        };
        let cfg = ExperimentConfig::resolve(&src).expect("resolves");
        assert_eq!(cfg.switcher.phase_step_limit, 50);
        assert_eq!(cfg.agent.representation_net.mlp_layers, vec![64]);
        assert_eq!(cfg.method, Method::Fbrl);
    }

    #[test]
    fn bad_values_name_the_key() {
        let src = ConfigSources {
            sets: vec!["switcher.conservative_factor=1.5".into()],
            ..Default::default()
        };
        let e = ExperimentConfig::resolve(&src)
            .expect_err("rejected")
            .to_string();
        assert!(
            e.contains("switcher.conservative_factor") && e.contains("[0, 1]"),
            "{e}"
        );
        let src = ConfigSources {
            sets: vec!["switcher.minimum_steps=200".into()],
            ..Default::default()
        };
        let e = ExperimentConfig::resolve(&src)
            .expect_err("rejected")
            .to_string();
        assert!(
            e.contains("minimum_steps") && e.contains("phase_step_limit"),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let src = ConfigSources {
            sets: vec!["switcher.beta=0.9".into()],
            ..Default::default()
        };
        let e = ExperimentConfig::resolve(&src)
            .expect_err("rejected")
            .to_string();
        assert!(e.contains("beta"), "{e}");
        let src = ConfigSources {
            sets: vec!["method=magic".into()],
            ..Default::default()
        };
        assert!(ExperimentConfig::resolve(&src).is_err());
    }

    #[test]
    fn task_option_tables_reach_the_task() {
        use crate::env::peg::Slot;
        let src = ConfigSources {
            env: Some(EnvName::Peg),
            preset: Some("paper".into()),
            sets: vec!["peg.slot=\"hard\"".into(), "peg.assist_grasp=false".into()],
            ..Default::default()
        };
        let cfg = ExperimentConfig::resolve(&src).expect("resolves");
        assert_eq!((cfg.peg.slot, cfg.peg.assist_grasp), (Slot::Hard, false));
        let task = crate::env::ContinuousTask::with_options(
            crate::env::TaskKind::Peg,
            cfg.reward_type,
            cfg.task_options(),
            &crate::seed::SeedStream::new(0),
        );
        assert_eq!(
            task.sibling().options().peg,
            cfg.peg,
            "evaluation envs keep them"
        );
        let bad = ConfigSources {
            sets: vec!["peg.slot=\"narrow\"".into()],
            ..src.clone()
        };
        let e = ExperimentConfig::resolve(&bad)
            .expect_err("rejected")
            .to_string();
        assert!(e.contains("narrow") && e.contains("hard"), "{e}");
        let bad = ConfigSources {
            sets: vec!["minitaur.overheat=false".into()],
            ..src
        };
        let e = ExperimentConfig::resolve(&bad)
            .expect_err("rejected")
            .to_string();
        assert!(e.contains("overheat"), "{e}");
    }

    /// `Method::refusal_on` is the only rule pairing methods with tasks: a pair resolves
    /// exactly when it is not refused, and the refusal is the error.
    #[test]
    fn methods_run_on_the_tasks_they_are_not_refused_on() {
        let mut refused = 0;
        for env in EnvName::ALL {
            for method in Method::ALL {
                let src = ConfigSources {
                    env: Some(env),
                    method: Some(method),
                    ..Default::default()
                };
                match (ExperimentConfig::resolve(&src), method.refusal_on(env)) {
                    (Ok(_), None) => {}
                    (Err(e), Some(why)) => {
                        refused += 1;
                        assert!(e.to_string().contains(&why), "{e}");
                    }
                    (got, why) => panic!("{env:?} {method:?}: {got:?} but refusal {why:?}"),
                }
            }
        }
        assert_eq!(
            refused,
            6 + 2 + 3 + 4,
            "rc on the six SAC tasks, two ablations and the three SAC baselines on 4rooms, \
             MEDAL and VaPRL on the two tasks without demos"
        );
    }

    #[test]
    fn every_preset_parses_and_round_trips() {
        for p in PRESETS {
            let src = ConfigSources {
                env: Some(p.env),
                preset: Some(p.name.to_string()),
                ..Default::default()
            };
            let cfg = ExperimentConfig::resolve(&src).expect("preset resolves");
            let back = ExperimentConfig::from_toml(&cfg.to_toml(), "round trip").expect("parses");
            assert_eq!(cfg, back, "{}", p.name);
        }
    }
}
