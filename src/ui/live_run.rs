//! [`LiveRun`]: one run the playground trains live — in a web worker (the browser's
//! default: the page only draws) or a bounded share of each frame (natively, and in the
//! browser on request), always behind a [`Session`] — and what the page knows of it from
//! its updates: counters, the env view, the value maps (4rooms) or the task's scene and
//! success-critic slice, the phase ends and the evaluations. The page holds one, or two
//! side by side (the paper's contrast: RISC beside FBRL, or beside RC on 4rooms).

use super::controls::{Controls, TrainIn};
use super::env_view::{BACKWARD, EnvView, FORWARD};
use super::grid_maps::{GridMaps, SIDE};
use super::heatmap::{HeatmapPanel, ValueRange};
use super::run_charts::RunCharts;
use super::scene_view::{SceneView, role_colour};
use super::session::{Command, Session, Update};
use super::slice_map::SliceMap;
use crate::compute::{DevicePref, GpuEvaluator, QEvaluator};
use crate::env::scene::Role;
use crate::env::{Cell, Direction, FourRoomsLayout};
use crate::metrics::PhaseRecord;
use crate::platform::{Instant, TrainingWorker, WorkerMessage};
use crate::profile::{Profile, Zone};
use crate::run::{Counters, Phase};
use egui::{Color32, RichText, Ui, vec2};
use std::collections::VecDeque;

/// Phase records kept for the curves.
const PHASES_KEPT: usize = 4000;
/// GPU maps are asked for at most this often while training (ms).
const MAPS_EVERY_MS: f64 = super::session::MAPS_EVERY_MS;
/// The training worker's script, next to the page.
const WORKER_SCRIPT: &str = "./worker.js";

/// Events per wall-clock second over windows of about one second.
#[derive(Clone, Copy, Debug, Default)]
pub struct Rate {
    /// The rate over the last full window.
    pub per_second: f64,
    count: f64,
    since: Option<Instant>,
}

impl Rate {
    /// Counts `events` now.
    pub fn add(&mut self, events: f64) {
        let since = *self.since.get_or_insert_with(Instant::now);
        self.count += events;
        let dt = since.elapsed().as_secs_f64();
        if dt >= 1.0 {
            self.per_second = self.count / dt;
            self.count = 0.0;
            self.since = Some(Instant::now());
        }
    }
}

/// The heatmaps' evaluator, set up asynchronously (WebGPU adapters arrive in a future).
pub enum GpuState {
    /// Maps from the agents' CPU networks.
    Off,
    /// Waiting for the adapter `DevicePref` asked for.
    Requesting(DevicePref),
    /// Maps through this evaluator.
    Ready(DevicePref, Box<GpuEvaluator>),
    /// No GPU for this preference; maps on the CPU, with the reason shown.
    Unavailable(DevicePref, String),
}

/// Where the run lives.
enum Engine {
    /// In the page: it trains a bounded share of each frame.
    Page(Box<Session>),
    /// In a web worker: the page sends commands and draws the updates.
    Worker(TrainingWorker),
}

impl Engine {
    fn send(&mut self, command: Command) {
        match self {
            Engine::Page(s) => s.handle(command),
            Engine::Worker(w) => w.post(&command.encode()),
        }
    }
}

/// What the page knows of the run, from its [`Update`]s.
#[derive(Clone, Debug)]
struct RunView {
    steps_done: u64,
    counters: Counters,
    phase: Phase,
    agent_cell: Cell,
    evals: Vec<(u64, f64, f64)>,
}

impl Default for RunView {
    fn default() -> Self {
        Self {
            steps_done: 0,
            counters: Counters::default(),
            phase: Phase {
                direction: Direction::Forward,
                goal: None,
                steps: 0,
            },
            agent_cell: FourRoomsLayout::paper().start(),
            evals: Vec::new(),
        }
    }
}

/// One live run and what the page has seen of it.
pub struct LiveRun {
    /// The controls the run was last told (speed and play state follow the page's).
    sent: Controls,
    engine: Engine,
    /// Why the run trains in the page although a worker was asked for.
    worker_note: Option<String>,
    run: RunView,
    error: Option<String>,
    /// Evaluate every this many steps (the run's `test_frequency`).
    test_frequency: Option<u64>,
    env_view: EnvView,
    maps: GridMaps,
    /// The continuous task as the last update showed it.
    scene: SceneView,
    slice: Option<SliceMap>,
    maps_at: Option<Instant>,
    maps_on_cpu: Option<bool>,
    phases: VecDeque<PhaseRecord>,
    steps_rate: Rate,
    updates_rate: Rate,
    /// The training thread's zones since the run was made (the last update's).
    profile: Profile,
    layout: FourRoomsLayout,
    /// The run generation a GPU map submission belongs to (`None`: nothing pending).
    maps_pending: Option<u64>,
    generation: u64,
    /// Where the SAC agents train, as the last update said (`trains on: …`).
    trains_on: String,
}

impl LiveRun {
    /// A run built from `controls`.
    pub fn new(controls: &Controls) -> Self {
        let mut run = Self {
            sent: controls.clone(),
            engine: Engine::Page(Box::default()),
            worker_note: None,
            run: RunView::default(),
            error: None,
            test_frequency: None,
            env_view: EnvView::default(),
            maps: GridMaps::empty(),
            scene: SceneView::default(),
            slice: None,
            maps_at: None,
            maps_on_cpu: None,
            phases: VecDeque::new(),
            steps_rate: Rate::default(),
            updates_rate: Rate::default(),
            profile: Profile::default(),
            layout: FourRoomsLayout::paper(),
            maps_pending: None,
            generation: 0,
            trains_on: String::new(),
        };
        run.reset(controls);
        run
    }

    /// Rebuilds the run from `controls`, in a web worker when they ask for one and the
    /// platform has workers (else in the page).
    pub fn reset(&mut self, controls: &Controls) {
        self.generation += 1;
        self.env_view.clear();
        self.phases.clear();
        self.maps = GridMaps::empty();
        self.scene = SceneView::default();
        self.slice = None;
        self.maps_at = None;
        self.maps_on_cpu = None;
        self.run = RunView::default();
        let config = controls.to_config();
        self.test_frequency = config.as_ref().ok().map(|c| c.test_frequency);
        self.error = config.err().map(|e| e.to_string());
        let want_worker = controls.train_in == TrainIn::Worker
            && TrainingWorker::available()
            && self.worker_note.is_none();
        match (&self.engine, want_worker) {
            (Engine::Page(_), true) => match TrainingWorker::spawn(WORKER_SCRIPT) {
                Ok(w) => self.engine = Engine::Worker(w),
                Err(e) => self.worker_note = Some(e),
            },
            (Engine::Worker(_), false) => self.engine = Engine::Page(Box::default()),
            _ => {}
        }
        self.engine.send(Command::Reset {
            generation: self.generation,
            controls: controls.clone(),
        });
        self.sent = controls.clone();
        if let Engine::Page(s) = &mut self.engine
            && let Some(u) = s.take_update(true)
        {
            self.apply(u);
        }
    }

    /// The controls the run was built from.
    pub fn controls(&self) -> &Controls {
        &self.sent
    }

    /// Why there is no run (controls that make no valid config), if there is none.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Why the run trains in the page although a worker was asked for.
    pub fn worker_note(&self) -> Option<&str> {
        self.worker_note.as_deref()
    }

    /// Train steps the run has done, as far as the page knows.
    pub fn steps_done(&self) -> u64 {
        self.run.steps_done
    }

    /// Whether the run trains in a web worker.
    pub fn in_worker(&self) -> bool {
        matches!(self.engine, Engine::Worker(_))
    }

    /// Whether the run has work to do (a page run with steps queued or playing).
    pub fn busy(&self) -> bool {
        match &self.engine {
            Engine::Page(s) => !s.idle(),
            Engine::Worker(_) => self.sent.playing,
        }
    }

    /// Whether the run trains in the page and has work queued: then every frame trains a
    /// share of it (a run in a worker wakes the page when it has news).
    pub fn trains_in_page(&self) -> bool {
        matches!(self.engine, Engine::Page(_)) && self.busy()
    }

    /// Runs `n` more single steps.
    pub fn step(&mut self, n: u64) {
        self.engine.send(Command::Steps(n));
    }

    /// Takes in one update of the current run (older runs' updates are dropped).
    fn apply(&mut self, u: Update) {
        if u.generation != self.generation {
            return;
        }
        self.run.steps_done = u.steps_done;
        self.run.counters = u.counters;
        self.run.phase = u.phase;
        self.run.agent_cell = u.agent_cell;
        self.run.evals.extend(u.evals);
        self.env_view = u.env_view;
        for p in u.phase_ends {
            if self.phases.len() == PHASES_KEPT {
                self.phases.pop_front();
            }
            self.phases.push_back(p);
        }
        if let Some(m) = u.maps {
            self.maps = m;
        }
        if u.scene.is_some() {
            self.scene.scene = u.scene;
        }
        self.scene.trail = u.scene_trail;
        if u.slice.is_some() {
            self.slice = u.slice;
        }
        self.error = u.error;
        self.trains_on = u.trains_on;
        self.profile = u.profile;
        self.steps_rate.add(u.steps_taken as f64);
        self.updates_rate.add(u.updates_taken as f64);
    }

    /// Tells the run what changed in `controls` (play state, speed), and where the maps
    /// come from (`gpu_maps`: the page's GPU evaluator is ready).
    pub fn sync(&mut self, controls: &Controls, gpu_maps: bool) {
        if controls.playing != self.sent.playing {
            self.engine.send(Command::Play(controls.playing));
        }
        if controls.speed != self.sent.speed {
            self.engine.send(Command::Speed(controls.speed));
        }
        self.sent.playing = controls.playing;
        self.sent.speed = controls.speed;
        // The page's GPU evaluates 4rooms' maps; a continuous task's slice stays the
        // session's (on its CPU networks).
        let on_cpu = !(gpu_maps && matches!(self.engine, Engine::Page(_)) && !self.continuous());
        if self.maps_on_cpu != Some(on_cpu) {
            self.engine.send(Command::MapsOnCpu(on_cpu));
            self.maps_on_cpu = Some(on_cpu);
        }
    }

    /// Trains (in the page) within `budget_ms`, or takes in what the worker sent; asks
    /// `gpu` for fresh maps when it is ready.
    pub fn advance(&mut self, budget_ms: f64, gpu: &mut GpuState) {
        let mut updates = Vec::new();
        let mut failed = None;
        let trained = match &mut self.engine {
            Engine::Page(s) => s.train(budget_ms),
            Engine::Worker(_) => 0,
        };
        if trained > 0 {
            self.submit_gpu_maps(gpu);
        }
        match &mut self.engine {
            Engine::Page(s) => updates.extend(s.take_update(true)),
            Engine::Worker(w) => {
                for m in w.drain() {
                    match m {
                        WorkerMessage::Bytes(b) => match Update::decode(&b) {
                            Ok(u) => updates.push(u),
                            Err(e) => failed = Some(e),
                        },
                        WorkerMessage::Failed(e) => failed = Some(e),
                    }
                }
            }
        }
        for u in updates {
            self.apply(u);
        }
        self.steps_rate.add(0.0);
        self.updates_rate.add(0.0);
        if let Some(e) = failed {
            // Train in the page from here on; the run starts over.
            self.worker_note = Some(format!("the training worker failed ({e})"));
            let controls = self.sent.clone();
            self.reset(&controls);
        }
    }

    /// Asks the GPU for fresh maps of the page's run, if they are due.
    fn submit_gpu_maps(&mut self, gpu: &mut GpuState) {
        let stale = self
            .maps_at
            .is_none_or(|at| at.elapsed().as_secs_f64() * 1000.0 > MAPS_EVERY_MS);
        let Engine::Page(s) = &mut self.engine else {
            return;
        };
        let Some(t) = s.trainer_mut() else {
            return;
        };
        if let GpuState::Ready(_, evaluator) = gpu
            && stale
            && self.maps_pending.is_none()
        {
            self.maps_at = Some(Instant::now());
            match t.submit_value_maps(evaluator.as_mut()) {
                Ok(()) => self.maps_pending = Some(self.generation),
                Err(e) => *gpu = GpuState::Unavailable(self.sent.device, e.to_string()),
            }
        }
    }

    /// Whether GPU maps of this run are on their way.
    pub fn maps_pending(&self) -> bool {
        self.maps_pending.is_some()
    }

    /// Collects GPU maps that have arrived.
    pub fn collect_gpu_maps(&mut self, gpu: &mut GpuState) {
        let Some(generation) = self.maps_pending else {
            return;
        };
        let GpuState::Ready(_, evaluator) = gpu else {
            self.maps_pending = None;
            return;
        };
        let Engine::Page(session) = &mut self.engine else {
            self.maps_pending = None;
            return;
        };
        let Some(t) = session.trainer_mut() else {
            return;
        };
        if let Some(result) = t.collect_value_maps(evaluator.as_mut()) {
            self.maps_pending = None;
            match result {
                Ok(maps) if generation == self.generation => {
                    self.maps = GridMaps::from_fig3(&self.layout, &t.fig3_record_with(maps));
                }
                Ok(_) => {} // maps of a run that was reset since
                Err(e) => *gpu = GpuState::Unavailable(self.sent.device, e.to_string()),
            }
        }
    }

    /// Where the heatmaps come from, for the counters panel.
    pub fn device_text(&self, gpu: &GpuState) -> String {
        if self.in_worker() {
            return "maps: CPU networks, in the training worker".into();
        }
        if self.continuous() && !matches!(gpu, GpuState::Off) {
            return "maps: CPU networks (the GPU draws 4rooms' maps only)".into();
        }
        match gpu {
            GpuState::Off => "maps: CPU networks".into(),
            GpuState::Requesting(_) => "maps: asking for a GPU adapter…".into(),
            GpuState::Ready(_, g) => format!("maps: {}", QEvaluator::name(g.as_ref())),
            GpuState::Unavailable(_, why) => format!("maps: CPU networks ({why})"),
        }
    }

    /// Whether the run is a continuous task's (a success-critic slice, not grid maps).
    fn continuous(&self) -> bool {
        self.sent.env.task_kind().is_some()
    }

    /// Env steps per second over the last second.
    pub fn steps_per_second(&self) -> f64 {
        self.steps_rate.per_second
    }

    /// `next evaluation at 20 000 (in 41 s)`, or `None` before the rate is known or for
    /// a run without a config.
    pub fn next_eval_text(&self) -> Option<String> {
        let every = self.test_frequency.filter(|&f| f > 0)?;
        let next = (self.run.steps_done / every + 1) * every;
        let rate = self.steps_rate.per_second;
        let left = (next - self.run.steps_done) as f64;
        Some(if rate > 0.0 {
            format!("next evaluation at step {next} (in {:.0} s)", left / rate)
        } else {
            format!("next evaluation at step {next}")
        })
    }

    /// The counters: steps, phases and how they ended, successes, rates.
    pub fn counters_ui(&self, ui: &mut Ui, fps: f64, gpu: &GpuState) {
        let c = self.run.counters;
        let p = self.run.phase;
        let last = self
            .run
            .evals
            .last()
            .map_or("-".to_string(), |e| format!("{:.2} @ {}", e.1, e.0));
        egui::Grid::new(("counters", self.sent.method.as_str()))
            .num_columns(4)
            .striped(true)
            .show(ui, |ui| {
                let cell = |ui: &mut Ui, k: &str, v: String| {
                    ui.label(k);
                    ui.label(RichText::new(v).monospace());
                };
                cell(ui, "env steps", self.run.steps_done.to_string());
                cell(ui, "phases", c.phases.to_string());
                ui.end_row();
                cell(ui, "switches", c.switches.to_string());
                cell(ui, "phase limits", c.phase_limits.to_string());
                ui.end_row();
                cell(ui, "fwd successes", c.forward_successes.to_string());
                cell(ui, "bwd successes", c.backward_successes.to_string());
                ui.end_row();
                cell(ui, "interventions", c.resets.to_string());
                cell(ui, "updates", c.updates.to_string());
                ui.end_row();
                cell(
                    ui,
                    "env steps/s",
                    format!("{:.0}", self.steps_rate.per_second),
                );
                cell(
                    ui,
                    "updates/s",
                    format!("{:.0}", self.updates_rate.per_second),
                );
                ui.end_row();
                cell(ui, "fps", format!("{fps:.0}"));
                cell(ui, "last eval", last);
                ui.end_row();
                cell(
                    ui,
                    "phase",
                    format!("{} ({} steps)", p.direction.as_str(), p.steps),
                );
                ui.end_row();
            });
        if let Some(next) = self.next_eval_text() {
            ui.small(next);
        }
        ui.small(&self.trains_on);
        ui.small(self.device_text(gpu));
    }

    /// One line for a narrow column: steps, rate, last evaluation, next evaluation.
    pub fn summary_ui(&self, ui: &mut Ui) {
        let c = self.run.counters;
        let last = self
            .run
            .evals
            .last()
            .map_or("no evaluation yet".to_string(), |e| {
                format!("eval success {:.2} at {}", e.1, e.0)
            });
        ui.label(format!(
            "{} steps, {:.0} steps/s; {last}",
            self.run.steps_done, self.steps_rate.per_second
        ));
        ui.small(format!(
            "{} phases: {} switches, {} phase limits, {} forward and {} backward successes",
            c.phases, c.switches, c.phase_limits, c.forward_successes, c.backward_successes
        ));
        if let Some(next) = self.next_eval_text() {
            ui.small(next);
        }
    }

    /// The run's visuals: the env view and heatmaps (4rooms) or the task's scene and
    /// success-critic slice, then its learning charts with a line on what to look for
    /// under each. `narrow`: a column beside another run (smaller panels, charts stacked,
    /// x range `0 … x_max` shared with it).
    pub fn ui(&self, ui: &mut Ui, narrow: bool, x_max: Option<u64>) {
        if self.sent.env.task_kind().is_some() {
            self.scene_ui(ui, narrow);
        } else {
            self.maps_ui(ui, narrow);
        }
        ui.separator();
        let (size, columns) = if narrow {
            (vec2(300.0, 150.0), 1)
        } else {
            (vec2(330.0, 180.0), 2)
        };
        RunCharts {
            evals: &self.run.evals,
            phases: self.phases.iter().collect(),
            marker: None,
            x_max,
            paper: None,
            notes: true,
        }
        .ui(ui, size, columns);
    }

    /// The continuous task: its bodies with the goal as a ghost, and the success critic
    /// over a slice of its state.
    fn scene_ui(&self, ui: &mut Ui, narrow: bool) {
        let (scene, heat) = if narrow {
            (vec2(280.0, 170.0), 130.0)
        } else {
            (vec2(360.0, 220.0), 180.0)
        };
        let scene_part = |ui: &mut Ui| {
            ui.vertical(|ui| {
                ui.label(RichText::new("Environment").strong());
                self.scene.ui(ui, scene);
                ui.horizontal(|ui| {
                    for (role, name) in [
                        (Role::Effector, "driven"),
                        (Role::Body, "bodies"),
                        (Role::Static, "static"),
                    ] {
                        ui.colored_label(role_colour(role), name);
                    }
                    ui.colored_label(Color32::from_rgb(60, 200, 90), "goal (ghost)");
                });
                ui.small(
                    "trail of the object: forward blue, backward orange;\ndot: success, cross: switch, square: phase limit",
                );
                let p = self.run.phase;
                ui.small(format!(
                    "{} phase, step {}",
                    p.direction.as_str(),
                    p.steps
                ));
            });
        };
        let slice_part = |ui: &mut Ui| match &self.slice {
            Some(s) => {
                let n = s.resolution[0] * s.resolution[1];
                ui.vertical(|ui| {
                    HeatmapPanel::new(
                        format!("Success critic ({})", s.direction.as_str()),
                        ValueRange::Fixed(0.0, 1.0),
                        heat,
                    )
                    .ui(ui, &s.values, &vec![false; n], s.resolution[0]);
                    ui.small(format!(
                        "over the {}\nhorizontal {:.2} to {:.2}, vertical {:.2} to {:.2};\nthe rest of the state as now, the phase goal; step {}",
                        s.label, s.ranges[0].0, s.ranges[0].1, s.ranges[1].0, s.ranges[1].1, s.step
                    ));
                    ui.small("Look for: the bright region (where the acting controller\nexpects to reach its goal) growing from the goal outwards.");
                });
            }
            None => {
                ui.label(format!(
                    "{} trains no success critic: it never asks how competent it is.",
                    self.sent.method.as_str()
                ));
            }
        };
        if narrow {
            scene_part(ui);
            slice_part(ui);
        } else {
            ui.horizontal(|ui| {
                scene_part(ui);
                slice_part(ui);
            });
        }
    }

    fn maps_ui(&self, ui: &mut Ui, narrow: bool) {
        let walls = self.layout.walls();
        let side = if narrow { 90.0 } else { 150.0 };
        // Two fixed rows (wrapping would squeeze a panel into a narrow column).
        ui.horizontal(|ui| {
            ui.vertical(|ui| {
                ui.label(RichText::new("Environment").strong());
                let p = self.run.phase;
                self.env_view.ui(
                    ui,
                    &self.layout,
                    self.run.agent_cell,
                    p.goal.map(|g| (g, p.direction)),
                    side,
                );
                ui.horizontal(|ui| {
                    ui.colored_label(FORWARD, "forward");
                    ui.colored_label(BACKWARD, "backward");
                });
                ui.small("dot: success, cross: switch,\nsquare: phase limit");
            });
            let q = ValueRange::Fixed(0.0, 1.0);
            HeatmapPanel::new("Q forward (goal G)", q, side).ui(
                ui,
                &self.maps.q_forward,
                walls,
                SIDE,
            );
            HeatmapPanel::new("Q backward (goal S)", q, side).ui(
                ui,
                &self.maps.q_backward,
                walls,
                SIDE,
            );
        });
        ui.horizontal(|ui| {
            let q = ValueRange::Fixed(0.0, 1.0);
            HeatmapPanel::new("Success critic (forward)", q, side).ui(
                ui,
                &self.maps.success_forward,
                walls,
                SIDE,
            );
            HeatmapPanel::new("Local visitation", ValueRange::Fixed(0.0, 25.0), side).ui(
                ui,
                &self.maps.visitation_local,
                walls,
                SIDE,
            );
            HeatmapPanel::new("Global visitation", ValueRange::Auto, side).ui(
                ui,
                &self.maps.visitation_global,
                walls,
                SIDE,
            );
        });
        ui.small(
            "Look for: the forward Q-map spreading from the goal room over all four rooms, \
             and the local visitation moving from room to room as the run practises.",
        );
    }

    /// The run's part of the test hook's status.
    pub fn status(&self, gpu: &GpuState) -> serde_json::Value {
        let evals = &self.run.evals;
        let last = evals.last().copied();
        let q_sum: f64 = self
            .maps
            .q_forward
            .iter()
            .filter(|v| v.is_finite())
            .map(|&v| f64::from(v))
            .sum();
        serde_json::json!({
            "method": self.sent.method.as_str(),
            "step": self.run.steps_done,
            "evals": evals.len(),
            "last_eval_success": last.map(|e| e.1),
            "last_eval_step": last.map(|e| e.0),
            "last_eval_return": last.map(|e| e.2),
            "best_eval_success": evals.iter().map(|e| e.1).fold(0.0, f64::max),
            "q_forward_sum": q_sum,
            "maps_step": self.maps.step,
            "env_steps_per_s": self.steps_rate.per_second,
            "updates_per_s": self.updates_rate.per_second,
            "updates": self.run.counters.updates,
            "error": self.error,
            "preset": self.sent.preset,
            "train_in": if self.in_worker() { "worker" } else { "page" },
            "maps_source": self.device_text(gpu),
            "trains_on": self.trains_on,
            "task": self.sent.env.as_str(),
            "scene_shapes": self.scene.scene.as_ref().map(|s| s.shapes.len()),
            "scene_trail": self.scene.trail.steps().len(),
            "slice_step": self.slice.as_ref().map(|s| s.step),
            "next_eval": self.next_eval_text(),
            "profile": profile_json(&self.profile),
        })
    }
}

/// The training thread's running zone totals for the status: seconds and entries per zone
/// (the labels of `risc bench train`), and the seconds inside matrix products.
fn profile_json(p: &Profile) -> serde_json::Value {
    let zones: serde_json::Map<String, serde_json::Value> = Zone::ALL
        .iter()
        .map(|&z| {
            let v = serde_json::json!({ "s": p.seconds(z), "calls": p.calls(z) });
            (z.label().to_string(), v)
        })
        .collect();
    serde_json::json!({ "zones": zones, "gemm_s": p.gemm_seconds })
}
