//! [`Controls`]: everything the playground's panel edits, as plain serde data. It turns
//! into an [`ExperimentConfig`] through the same resolution as the CLI (preset ← overrides)
//! and round-trips through the URL hash, so a link reproduces a setup.

use crate::compute::DevicePref;
use crate::config::{
    Bootstrap, ConfigSources, EnvName, ExperimentConfig, Method, MethodParts, PRESETS, SwitchRule,
    ZetaGate,
};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The playground's default network preset (small enough to train live in a browser).
pub const DEFAULT_PRESET: &str = "interactive";

/// Every control of the playground.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Controls {
    /// Task (default `four-rooms`).
    pub env: EnvName,
    /// Method (default `risc`).
    pub method: Method,
    /// The method of a second run beside it, with the same task, seed, preset and knobs
    /// (default the paper's contrast for the task, [`Controls::contrast`]: `rc` on 4rooms,
    /// `fbrl` elsewhere); `null` for one run alone.
    pub compare: Option<Method>,
    /// Network / hyperparameter preset (default [`DEFAULT_PRESET`]).
    pub preset: String,
    /// Master seed (default 0).
    pub seed: u64,
    /// β, the conservative factor (default 0.95).
    pub beta: f64,
    /// m, the minimum phase length before a switch (default 0).
    pub min_steps: u32,
    /// M, the phase step limit (default 100).
    pub max_steps: u32,
    /// ζ, the proportion of phases allowed to switch (default 1).
    pub zeta: f64,
    /// When ζ is drawn (default per phase).
    pub zeta_gate: ZetaGate,
    /// Q-target treatment of truncations (default timeout-nonterminal).
    pub bootstrap: Bootstrap,
    /// Where the heatmaps are computed (default `auto`: a hardware GPU if there is one,
    /// else the agents' CPU networks; `gpu` accepts software adapters such as SwiftShader).
    /// Does not change the run.
    pub device: DevicePref,
    /// Where the SAC agents train (default `cpu`; `auto`: a hardware GPU if there is one,
    /// else the CPU with the reason shown; `gpu`: any adapter, software ones too, an error
    /// without one). A GPU's update agrees with the CPU's within float tolerance, so the
    /// run drifts from its CPU twin by rounding: changing it starts a new run. The 4rooms
    /// DQN always trains on the CPU.
    pub train_on: DevicePref,
    /// Train steps per frame while playing (default 1000; the frame budget caps it). In a
    /// worker: per 1/60 s.
    pub speed: u32,
    /// Where the run trains (default `worker` where there are web workers: the browser).
    pub train_in: TrainIn,
    /// Whether training runs (default false).
    pub playing: bool,
    /// The page's tab (default `train`; `watch` when `view` is given).
    pub tab: Tab,
    /// Runs of the gallery open in the viewer, by path (`tabletop/viewer/tabletop-risc-s0`;
    /// two are shown side by side). Default none.
    pub view: Vec<String>,
    /// The viewer's timeline step (default 0).
    pub view_step: u64,
}

/// The playground's tabs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tab {
    /// Train a run live.
    #[default]
    Train,
    /// Watch recorded runs ([`super::viewer::Viewer`]).
    Watch,
}

impl Default for Controls {
    fn default() -> Self {
        Self {
            env: EnvName::FourRooms,
            method: Method::Risc,
            compare: Some(Self::contrast(EnvName::FourRooms)),
            preset: DEFAULT_PRESET.to_string(),
            seed: 0,
            beta: 0.95,
            min_steps: 0,
            max_steps: 100,
            zeta: 1.0,
            zeta_gate: ZetaGate::PerPhase,
            bootstrap: Bootstrap::Nonterminal,
            speed: 1000,
            train_in: TrainIn::Worker,
            train_on: DevicePref::Cpu,
            playing: false,
            device: DevicePref::Auto,
            tab: Tab::Train,
            view: Vec::new(),
            view_step: 0,
        }
    }
}

fn snake<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Percent-encodes everything but `A-Z a-z 0-9 - _ . ~`.
fn encode(text: &str) -> String {
    let mut out = String::with_capacity(text.len() * 2);
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
            out.push(char::from(b));
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

fn decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = text.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

impl Controls {
    /// The training config these controls select (runs without an end).
    ///
    /// # Errors
    /// Unknown preset or out-of-range knobs, naming the key.
    pub fn to_config(&self) -> Result<ExperimentConfig> {
        // The continuous tasks' SAC says "truncations terminal" with its own key.
        let bootstrap = if self.env.task_kind().is_some() {
            format!(
                "sac.trunc_as_terminal={}",
                self.bootstrap == Bootstrap::Terminal
            )
        } else {
            format!("agent.bootstrap=\"{}\"", snake(&self.bootstrap))
        };
        // Only the knobs the method reads: a key a run would ignore is an error.
        let parts = MethodParts::of(self.method, self.env.task_kind().is_some());
        let mut sets = vec![
            format!("switcher.phase_step_limit={}", self.max_steps),
            "checkpoint_frequency=0".to_string(),
            "snapshot_frequency=0".to_string(),
        ];
        if parts.switch == SwitchRule::Risc {
            sets.extend([
                format!("switcher.conservative_factor={}", self.beta),
                format!("switcher.minimum_steps={}", self.min_steps),
                format!("switcher.trajectory_proportion={}", self.zeta),
                format!("switcher.zeta_gate=\"{}\"", snake(&self.zeta_gate)),
            ]);
        }
        if parts.bootstrap.is_none() {
            sets.push(bootstrap);
        }
        ExperimentConfig::resolve(&ConfigSources {
            env: Some(self.env),
            preset: Some(self.preset.clone()),
            file: None,
            sets,
            method: Some(self.method),
            seed: Some(self.seed),
            train_steps: Some(u64::from(u32::MAX)),
        })
    }

    /// The method the paper sets beside RISC on `env`: the reverse curriculum on 4rooms
    /// (its Figure 3), FBRL on the continuous tasks (its Figure 4).
    pub fn contrast(env: EnvName) -> Method {
        if env.task_kind().is_some() {
            Method::Fbrl
        } else {
            Method::Rc
        }
    }

    /// The controls of the run beside this one (`compare` in place of the method), if
    /// there is one that runs on this task.
    pub fn compare_controls(&self) -> Option<Controls> {
        let method = self.compare.filter(|m| m.refusal_on(self.env).is_none())?;
        Some(Controls {
            method,
            ..self.clone()
        })
    }

    /// These controls moved to task `env`: its [`DEFAULT_PRESET`] where it has one (the
    /// small network that learns live), else its first, with that preset's switcher values
    /// (β, m, M, ζ, gate) and bootstrap; method, seed, speed, play state and devices stay.
    pub fn with_env(&self, env: EnvName) -> Self {
        let of_env = || PRESETS.iter().filter(|p| p.env == env);
        let preset = of_env()
            .find(|p| p.name == DEFAULT_PRESET)
            .or_else(|| of_env().next())
            .map_or("paper", |p| p.name);
        let mut c = Controls {
            env,
            preset: preset.to_string(),
            ..self.clone()
        };
        if let Ok(cfg) = ExperimentConfig::resolve(&ConfigSources {
            env: Some(env),
            preset: Some(c.preset.clone()),
            ..ConfigSources::default()
        }) {
            let s = &cfg.switcher;
            c.beta = s.conservative_factor;
            c.min_steps = s.minimum_steps;
            c.max_steps = s.phase_step_limit;
            c.zeta = s.trajectory_proportion;
            c.zeta_gate = s.zeta_gate;
            c.bootstrap = cfg.bootstrap();
        }
        if c.method.refusal_on(env).is_some() {
            c.method = Method::Risc;
        }
        if c.compare.is_some() {
            c.compare = Some(Self::contrast(env));
        }
        c
    }

    /// The URL-hash form (percent-encoded JSON).
    pub fn to_hash(&self) -> String {
        encode(&serde_json::to_string(self).unwrap_or_default())
    }

    /// Parses a URL hash; an empty hash gives the defaults. Keys the hash leaves out take
    /// the defaults of its task ([`Controls::with_env`]): `{"env":"door"}` is the door with
    /// its preset's switcher, not the door with 4rooms' knobs.
    ///
    /// # Errors
    /// [`Error::ConfigParse`] naming what is wrong (bad encoding, unknown key, bad value).
    pub fn from_hash(hash: &str) -> Result<Self> {
        let hash = hash.strip_prefix('#').unwrap_or(hash);
        if hash.is_empty() {
            return Ok(Self::default());
        }
        let bad = |message: String| Error::ConfigParse {
            source_name: "URL hash".into(),
            message,
        };
        let json = decode(hash).ok_or_else(|| bad("bad percent-encoding".into()))?;
        let given: serde_json::Value =
            serde_json::from_str(&json).map_err(|e| bad(e.to_string()))?;
        let serde_json::Value::Object(given) = given else {
            return Err(bad("expected a JSON object".into()));
        };
        let env = match given.get("env") {
            Some(e) => serde_json::from_value(e.clone()).map_err(|e| bad(format!("env: {e}")))?,
            None => EnvName::FourRooms,
        };
        let mut merged = match serde_json::to_value(Controls::default().with_env(env)) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        };
        if given.contains_key("view") && !given.contains_key("tab") {
            merged.insert("tab".into(), serde_json::Value::from("watch"));
        }
        merged.extend(given);
        serde_json::from_value(serde_json::Value::Object(merged)).map_err(|e| bad(e.to_string()))
    }

    /// The presets of the selected task, as `(name, description)`.
    pub fn presets(&self) -> Vec<(&'static str, &'static str)> {
        PRESETS
            .iter()
            .filter(|p| p.env == self.env)
            .map(|p| (p.name, p.description))
            .collect()
    }

    /// Whether the fields that define the run (everything but speed and play state) differ.
    pub fn same_run(&self, other: &Controls) -> bool {
        let strip = |c: &Controls| Controls {
            speed: 0,
            playing: false,
            device: DevicePref::Auto,
            tab: Tab::Train,
            view: Vec::new(),
            view_step: 0,
            ..c.clone()
        };
        strip(self) == strip(other)
    }
}

/// Where the playground's run trains.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainIn {
    /// A web worker: training has a core of its own and the page only draws (the page
    /// falls back to [`TrainIn::Page`] where there are no workers: natively).
    #[default]
    Worker,
    /// The page's frame loop, a bounded share of each frame (GPU maps need this: they
    /// read the networks of the run the page holds).
    Page,
}

/// One row of device choices: `label`, then each `(value, name, tooltip)`.
fn device_row(
    ui: &mut egui::Ui,
    label: &str,
    pref: &mut DevicePref,
    options: [(DevicePref, &str, &str); 3],
) {
    ui.horizontal(|ui| {
        ui.label(label);
        for (d, name, tip) in options {
            ui.selectable_value(pref, d, name).on_hover_text(tip);
        }
    });
}

/// What the run buttons asked for in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControlActions {
    /// Rebuild the run from the controls.
    pub reset: bool,
    /// Extra single steps to run (step, ×10, ×1000).
    pub steps: u64,
}

impl Controls {
    /// Play / pause, step, ×10, ×1000, the speed slider and reset.
    pub fn run_buttons(&mut self, ui: &mut egui::Ui) -> ControlActions {
        let mut out = ControlActions::default();
        ui.horizontal(|ui| {
            let label = if self.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                self.playing = !self.playing;
            }
            if ui.button("Step").clicked() {
                out.steps += 1;
            }
            if ui.button("x10").clicked() {
                out.steps += 10;
            }
            if ui.button("x1000").clicked() {
                out.steps += 1000;
            }
            if ui.button("Reset").clicked() {
                out.reset = true;
            }
        });
        ui.add(
            egui::Slider::new(&mut self.speed, 1..=2000)
                .logarithmic(true)
                .text("steps / frame"),
        );
        device_row(
            ui,
            "maps on",
            &mut self.device,
            [
                (
                    DevicePref::Auto,
                    "auto",
                    "a hardware GPU if there is one, else the CPU",
                ),
                (DevicePref::Cpu, "cpu", "the agents' own CPU networks"),
                (
                    DevicePref::Gpu,
                    "gpu",
                    "any GPU adapter (WebGPU; software ones too)",
                ),
            ],
        );
        device_row(
            ui,
            "train on",
            &mut self.train_on,
            [
                (
                    DevicePref::Cpu,
                    "cpu",
                    "the agents' CPU update (the `risc train` default)",
                ),
                (
                    DevicePref::Auto,
                    "auto",
                    "a hardware GPU if there is one (the whole SAC update in WebGPU), else the CPU",
                ),
                (
                    DevicePref::Gpu,
                    "gpu",
                    "any GPU adapter (software ones too: slow, for checking)",
                ),
            ],
        );
        if crate::platform::TrainingWorker::available() {
            ui.horizontal(|ui| {
                ui.label("train in");
                ui.selectable_value(&mut self.train_in, TrainIn::Worker, "web worker")
                    .on_hover_text(
                        "a thread of its own: faster, the page only draws (maps on its CPU)",
                    );
                ui.selectable_value(&mut self.train_in, TrainIn::Page, "page")
                    .on_hover_text("a share of each frame (needed for maps on a GPU)");
            });
        }
        out
    }

    /// Task, method, preset, seed and every RISC knob.
    pub fn setup_ui(&mut self, ui: &mut egui::Ui) {
        egui::Grid::new("setup").num_columns(2).show(ui, |ui| {
            let l = ui.label("task");
            egui::ComboBox::from_id_salt("task")
                .selected_text(self.env.as_str())
                .show_ui(ui, |ui| {
                    for e in EnvName::ALL {
                        let r = ui.add(egui::Button::selectable(self.env == e, e.as_str()));
                        if r.clicked() && self.env != e {
                            *self = self.with_env(e);
                        }
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("method");
            egui::ComboBox::from_id_salt("method")
                .selected_text(self.method.as_str())
                .show_ui(ui, |ui| {
                    let env = self.env;
                    for m in Method::ALL
                        .into_iter()
                        .filter(|m| m.refusal_on(env).is_none())
                    {
                        ui.selectable_value(&mut self.method, m, m.as_str());
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("beside it");
            egui::ComboBox::from_id_salt("compare")
                .selected_text(self.compare.map_or("nothing", Method::as_str))
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.compare, None, "nothing")
                        .on_hover_text("one run alone (all the CPU for it)");
                    let env = self.env;
                    for m in Method::ALL
                        .into_iter()
                        .filter(|m| m.refusal_on(env).is_none())
                    {
                        ui.selectable_value(&mut self.compare, Some(m), m.as_str())
                            .on_hover_text("a second run with this method, same seed and preset, in its own worker");
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("network preset");
            egui::ComboBox::from_id_salt("preset")
                .selected_text(self.preset.clone())
                .show_ui(ui, |ui| {
                    for (name, description) in self.presets() {
                        ui.selectable_value(&mut self.preset, name.to_string(), name)
                            .on_hover_text(description);
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("seed");
            ui.add(egui::DragValue::new(&mut self.seed))
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("β (conservative)");
            ui.add(egui::Slider::new(&mut self.beta, 0.0..=1.0))
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("m (min steps)");
            ui.add(egui::Slider::new(&mut self.min_steps, 0..=self.max_steps))
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("M (phase limit)");
            ui.add(egui::Slider::new(&mut self.max_steps, 1..=1000))
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("ζ (switch share)");
            ui.add(egui::Slider::new(&mut self.zeta, 0.0..=1.0))
                .labelled_by(l.id);
            ui.end_row();
            ui.label("ζ gate");
            ui.horizontal(|ui| {
                ui.selectable_value(&mut self.zeta_gate, ZetaGate::PerPhase, "per phase")
                    .on_hover_text("one draw per phase decides whether it may switch");
                ui.selectable_value(&mut self.zeta_gate, ZetaGate::PerStep, "per step")
                    .on_hover_text("a fresh draw at every step (the original code)");
            });
            ui.end_row();
            ui.label("bootstrap");
            ui.horizontal(|ui| {
                ui.selectable_value(&mut self.bootstrap, Bootstrap::Nonterminal, "nonterminal")
                    .on_hover_text("bootstrap through switches and limits (RISC)");
                ui.selectable_value(&mut self.bootstrap, Bootstrap::Terminal, "terminal")
                    .on_hover_text("truncations terminal in the Q target (ablation)");
            });
            ui.end_row();
        });
        self.min_steps = self.min_steps.min(self.max_steps);
        if self.preset == DEFAULT_PRESET {
            ui.small("The default preset is a small network that learns live; `paper` is the paper's network (slower here).");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_run_beside_is_the_papers_contrast_and_follows_the_task() {
        let c = Controls::default();
        assert_eq!(c.compare, Some(Method::Rc));
        let beside = c.compare_controls().expect("rc beside risc on 4rooms");
        assert_eq!(beside.method, Method::Rc);
        assert_eq!(
            Controls {
                method: Method::Risc,
                ..beside
            },
            c,
            "everything but the method is shared"
        );
        let door = c.with_env(EnvName::Door);
        assert_eq!(door.compare, Some(Method::Fbrl));
        // A method the task refuses is not started beside it; nothing beside stays nothing.
        let refused = Controls {
            compare: Some(Method::Rc),
            ..door.clone()
        };
        assert!(refused.compare_controls().is_none());
        let alone = Controls { compare: None, ..c };
        assert_eq!(alone.with_env(EnvName::Door).compare, None);
        let back = Controls::from_hash(&alone.to_hash()).expect("round trip");
        assert_eq!(back, alone);
    }

    #[test]
    fn hash_round_trips_and_empty_is_default() {
        let c = Controls {
            method: Method::Rc,
            seed: 7,
            beta: 0.5,
            zeta_gate: ZetaGate::PerStep,
            playing: true,
            ..Controls::default()
        };
        let h = c.to_hash();
        assert!(
            h.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-_.~%".contains(&b)),
            "{h}"
        );
        assert_eq!(Controls::from_hash(&h).expect("parses"), c);
        assert_eq!(
            Controls::from_hash("#").expect("parses"),
            Controls::default()
        );
        // A hash that names only the task gets that task's preset and switcher.
        let door = Controls::from_hash(&encode(r#"{"env":"door","seed":3}"#)).expect("parses");
        assert_eq!(
            door,
            Controls {
                seed: 3,
                ..Controls::default().with_env(EnvName::Door)
            }
        );
        assert_eq!(door.max_steps, 300);
    }

    #[test]
    fn a_hash_naming_runs_opens_the_viewer_and_does_not_change_the_run() {
        let h = encode(
            r#"{"view":["tabletop/viewer/tabletop-risc-s0","door/runs/door-risc-s0"],"view_step":150000}"#,
        );
        let c = Controls::from_hash(&h).expect("parses");
        assert_eq!(c.tab, Tab::Watch, "runs to view open the viewer's tab");
        assert_eq!(c.view.len(), 2);
        assert_eq!(c.view_step, 150_000);
        assert!(
            c.same_run(&Controls::default()),
            "viewing does not rebuild the live run"
        );
        assert_eq!(Controls::from_hash(&c.to_hash()).expect("parses"), c);
        let told = Controls::from_hash(&encode(r#"{"view":["a"],"tab":"train"}"#)).expect("parses");
        assert_eq!(told.tab, Tab::Train, "an explicit tab wins");
        assert!(
            Controls::from_hash(&encode(r#"{"view":"a"}"#)).is_err(),
            "view is a list"
        );
    }

    #[test]
    fn bad_hashes_are_errors_not_panics() {
        for h in [
            "%zz",
            "%7B",
            "notjson",
            "%7B%22nope%22%3A1%7D",
            "%5B1%5D",
            "%7B%22env%22%3A%22mars%22%7D",
        ] {
            let e = Controls::from_hash(h).expect_err("rejected");
            assert!(e.to_string().contains("URL hash"), "{e}");
        }
    }

    #[test]
    fn knobs_reach_the_config() {
        let c = Controls {
            preset: "paper".into(),
            beta: 0.8,
            min_steps: 5,
            max_steps: 50,
            zeta: 0.5,
            bootstrap: Bootstrap::Terminal,
            ..Controls::default()
        };
        let cfg = c.to_config().expect("valid");
        assert_eq!(cfg.switcher.conservative_factor, 0.8);
        assert_eq!(cfg.switcher.minimum_steps, 5);
        assert_eq!(cfg.switcher.phase_step_limit, 50);
        assert_eq!(cfg.switcher.trajectory_proportion, 0.5);
        assert_eq!(cfg.agent.bootstrap, Bootstrap::Terminal);
        let bad = Controls { beta: 2.0, ..c };
        assert!(bad.to_config().is_err());
        // Moving to another task takes that task's interactive preset where it has one
        // (else its first) and that preset's switcher values; the bootstrap knob reaches
        // SAC's key there.
        let door = Controls::default().with_env(EnvName::Door);
        assert_eq!(door.preset, "interactive");
        assert_eq!(door.to_config().expect("valid").sac.hidden_units, [64, 64]);
        assert_eq!((door.max_steps, door.min_steps, door.beta), (300, 225, 0.9));
        let cfg = door.to_config().expect("valid");
        assert_eq!(cfg.env, EnvName::Door);
        assert_eq!(cfg.switcher.phase_step_limit, 300);
        assert!(!cfg.sac.trunc_as_terminal);
        let ablation = Controls {
            bootstrap: Bootstrap::Terminal,
            ..door.clone()
        };
        assert!(ablation.to_config().expect("valid").sac.trunc_as_terminal);
        let walker = Controls {
            method: Method::Rc,
            ..Controls::default()
        }
        .with_env(EnvName::Minitaur);
        assert_eq!((walker.max_steps, walker.zeta), (1000, 0.25));
        assert_eq!(walker.preset, "interactive");
        assert_eq!(
            walker.to_config().expect("valid").sac.hidden_units,
            [64, 64]
        );
        assert_eq!(
            walker.method,
            Method::Risc,
            "rc does not run on a continuous task"
        );
        let back = walker.with_env(EnvName::FourRooms);
        assert_eq!(back.preset, DEFAULT_PRESET);
        assert_eq!((back.max_steps, back.min_steps), (100, 0));
        // A preset of another task is an error naming the preset.
        let e = Controls {
            preset: "tuned".into(),
            ..door
        }
        .to_config()
        .expect_err("rejected")
        .to_string();
        assert!(e.contains("tuned"), "{e}");
    }
}
