//! [`PlaygroundApp`]: the eframe app — a control panel, the live env view, the value and
//! visitation heatmaps (4rooms) or the task's bodies with the goal as a ghost and a
//! success-critic slice (the continuous tasks), the learning curves and the counters — for
//! a run that trains in a
//! web worker (the browser's default: the page only draws) or a bounded share of each
//! frame (natively, and in the browser on request), always behind a [`Session`].

use super::controls::Controls;
use super::controls::{Tab, TrainIn};
use super::env_view::{BACKWARD, EnvView, FORWARD};
use super::grid_maps::{GridMaps, SIDE};
use super::heatmap::{HeatmapPanel, ValueRange};
use super::run_charts::RunCharts;
use super::scene_view::{SceneView, role_colour};
use super::session::{Command, Session, Update};
use super::slice_map::SliceMap;
use super::viewer::Viewer;
use crate::compute::{DevicePref, GpuEvaluator, QEvaluator};
use crate::env::scene::Role;
use crate::env::{Cell, Direction, FourRoomsLayout};
use crate::metrics::PhaseRecord;
use crate::platform::{self, Instant, TrainingWorker, WorkerMessage};
use crate::profile::{Profile, Zone};
use crate::run::{Counters, Phase};
use egui::{Color32, RichText, Ui, vec2};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// Least wall-clock budget for training inside one frame (ms); the rest of the frame draws.
const FRAME_BUDGET_MS: f64 = 25.0;
/// Phase records kept for the curves.
const PHASES_KEPT: usize = 4000;
/// GPU maps are asked for at most this often while training (ms).
const MAPS_EVERY_MS: f64 = super::session::MAPS_EVERY_MS;
/// The training worker's script, next to the page.
const WORKER_SCRIPT: &str = "./worker.js";

/// Events per wall-clock second over windows of about one second.
#[derive(Clone, Copy, Debug)]
struct Rate {
    per_second: f64,
    count: f64,
    since: Option<Instant>,
}

impl Default for Rate {
    fn default() -> Self {
        Self {
            per_second: 0.0,
            count: 0.0,
            since: None,
        }
    }
}

impl Rate {
    fn add(&mut self, events: f64) {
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

/// The playground.
pub struct PlaygroundApp {
    controls: Controls,
    /// The controls the run was last told (speed and play state follow the controls).
    sent: Controls,
    engine: Engine,
    /// Why the run trains in the page although a worker was asked for.
    worker_note: Option<String>,
    run: RunView,
    error: Option<String>,
    env_view: EnvView,
    maps: GridMaps,
    /// The continuous task as the last update showed it (`None` for 4rooms).
    scene: SceneView,
    slice: Option<SliceMap>,
    maps_at: Option<Instant>,
    maps_on_cpu: Option<bool>,
    phases: VecDeque<PhaseRecord>,
    last_frame: Option<Instant>,
    fps: Rate,
    steps_rate: Rate,
    /// The training thread's zones since the run was made (the last update's).
    profile: Profile,
    updates_rate: Rate,
    layout: FourRoomsLayout,
    hash_error: Option<String>,
    last_hash: String,
    webgpu: bool,
    gpu: Rc<RefCell<GpuState>>,
    /// The run generation a GPU map submission belongs to (`None`: nothing pending).
    maps_pending: Option<u64>,
    generation: u64,
    /// The "Watch a run" tab.
    viewer: Viewer,
}

/// The heatmaps' evaluator, set up asynchronously (WebGPU adapters arrive in a future).
enum GpuState {
    /// Maps from the agents' CPU networks.
    Off,
    /// Waiting for the adapter `DevicePref` asked for.
    Requesting(DevicePref),
    /// Maps through this evaluator.
    Ready(DevicePref, Box<GpuEvaluator>),
    /// No GPU for this preference; maps on the CPU, with the reason shown.
    Unavailable(DevicePref, String),
}

impl Default for PlaygroundApp {
    fn default() -> Self {
        Self::new()
    }
}

impl PlaygroundApp {
    /// Reads the controls from the URL hash (parse errors are shown, defaults used) and
    /// builds the run.
    pub fn new() -> Self {
        let hash = platform::url_hash();
        let (controls, hash_error) = match Controls::from_hash(&hash) {
            Ok(c) => (c, None),
            Err(e) => (Controls::default(), Some(e.to_string())),
        };
        let mut app = Self {
            sent: controls.clone(),
            controls,
            engine: Engine::Page(Box::default()),
            worker_note: None,
            run: RunView::default(),
            error: None,
            env_view: EnvView::default(),
            maps: GridMaps::empty(),
            scene: SceneView::default(),
            slice: None,
            maps_at: None,
            maps_on_cpu: None,
            phases: VecDeque::new(),
            last_frame: None,
            fps: Rate::default(),
            steps_rate: Rate::default(),
            profile: Profile::default(),
            updates_rate: Rate::default(),
            layout: FourRoomsLayout::paper(),
            hash_error,
            last_hash: String::new(),
            webgpu: platform::webgpu_exposed(),
            gpu: Rc::new(RefCell::new(GpuState::Off)),
            maps_pending: None,
            generation: 0,
            viewer: Viewer::new(),
        };
        app.viewer.start_at(app.controls.view_step);
        for (i, path) in app.controls.view.clone().iter().enumerate() {
            app.viewer.open_served(path, i > 0);
        }
        app.reset();
        app
    }

    /// The viewer (the "Watch a run" tab).
    pub fn viewer(&self) -> &Viewer {
        &self.viewer
    }

    /// Rebuilds the run from the controls, in a web worker when they ask for one and the
    /// platform has workers (else in the page).
    pub fn reset(&mut self) {
        self.generation += 1;
        self.env_view.clear();
        self.phases.clear();
        self.maps = GridMaps::empty();
        self.scene = SceneView::default();
        self.slice = None;
        self.maps_at = None;
        self.maps_on_cpu = None;
        self.run = RunView::default();
        self.error = self.controls.to_config().err().map(|e| e.to_string());
        let want_worker = self.controls.train_in == TrainIn::Worker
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
            controls: self.controls.clone(),
        });
        self.sent = self.controls.clone();
        if let Engine::Page(s) = &mut self.engine
            && let Some(u) = s.take_update(true)
        {
            self.apply(u);
        }
    }

    /// The controls.
    pub fn controls(&self) -> &Controls {
        &self.controls
    }

    /// Why the URL hash was ignored, if it was.
    pub fn hash_error(&self) -> Option<&str> {
        self.hash_error.as_deref()
    }

    /// Why there is no run (controls that make no valid config), if there is none.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Train steps the run has done, as far as the page knows.
    pub fn steps_done(&self) -> u64 {
        self.run.steps_done
    }

    /// Whether the run trains in a web worker.
    pub fn in_worker(&self) -> bool {
        matches!(self.engine, Engine::Worker(_))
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
        self.profile = u.profile;
        self.steps_rate.add(u.steps_taken as f64);
        self.updates_rate.add(u.updates_taken as f64);
    }

    /// Tells the run what changed in the controls (play state, speed), and where the maps
    /// come from.
    fn sync_controls(&mut self) {
        if self.controls.playing != self.sent.playing {
            self.engine.send(Command::Play(self.controls.playing));
        }
        if self.controls.speed != self.sent.speed {
            self.engine.send(Command::Speed(self.controls.speed));
        }
        self.sent.playing = self.controls.playing;
        self.sent.speed = self.controls.speed;
        let on_cpu = !matches!(
            (&self.engine, &*self.gpu.borrow()),
            (Engine::Page(_), GpuState::Ready(..))
        );
        if self.maps_on_cpu != Some(on_cpu) {
            self.engine.send(Command::MapsOnCpu(on_cpu));
            self.maps_on_cpu = Some(on_cpu);
        }
    }

    /// Trains (in the page) within `budget_ms`, or takes in what the worker sent.
    fn advance(&mut self, budget_ms: f64) {
        let mut updates = Vec::new();
        let mut failed = None;
        let trained = match &mut self.engine {
            Engine::Page(s) => s.train(budget_ms),
            Engine::Worker(_) => 0,
        };
        if trained > 0 {
            self.submit_gpu_maps();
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
            self.reset();
        }
    }

    /// Asks the GPU for fresh maps of the page's run, if they are due.
    fn submit_gpu_maps(&mut self) {
        let stale = self
            .maps_at
            .is_none_or(|at| at.elapsed().as_secs_f64() * 1000.0 > MAPS_EVERY_MS);
        let Engine::Page(s) = &mut self.engine else {
            return;
        };
        let Some(t) = s.trainer_mut() else {
            return;
        };
        let mut gpu = self.gpu.borrow_mut();
        if let GpuState::Ready(_, evaluator) = &mut *gpu
            && stale
            && self.maps_pending.is_none()
        {
            self.maps_at = Some(Instant::now());
            match t.submit_value_maps(evaluator.as_mut()) {
                Ok(()) => self.maps_pending = Some(self.generation),
                Err(e) => *gpu = GpuState::Unavailable(self.controls.device, e.to_string()),
            }
        }
    }

    /// Follows the device control: asks for an adapter when it changes (asynchronously),
    /// and collects GPU maps that have arrived.
    fn poll_device(&mut self) {
        let want = self.controls.device;
        let current = match &*self.gpu.borrow() {
            GpuState::Off => Some(DevicePref::Cpu),
            GpuState::Requesting(p) | GpuState::Ready(p, _) | GpuState::Unavailable(p, _) => {
                Some(*p)
            }
        };
        if current != Some(want) && self.maps_pending.is_none() {
            if want == DevicePref::Cpu {
                *self.gpu.borrow_mut() = GpuState::Off;
            } else {
                *self.gpu.borrow_mut() = GpuState::Requesting(want);
                let slot = Rc::clone(&self.gpu);
                platform::spawn(async move {
                    let state = match crate::compute::gpu_for(want).await {
                        Ok(Some(g)) => GpuState::Ready(want, Box::new(g)),
                        Ok(None) => GpuState::Unavailable(want, "no hardware GPU".into()),
                        Err(e) => GpuState::Unavailable(want, e.to_string()),
                    };
                    *slot.borrow_mut() = state;
                });
            }
        }
        let Some(generation) = self.maps_pending else {
            return;
        };
        let mut gpu = self.gpu.borrow_mut();
        let GpuState::Ready(_, evaluator) = &mut *gpu else {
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
                Err(e) => *gpu = GpuState::Unavailable(self.controls.device, e.to_string()),
            }
        }
    }

    /// Where the heatmaps come from, for the counters panel.
    fn device_text(&self) -> String {
        if self.in_worker() {
            return "maps: CPU networks, in the training worker".into();
        }
        match &*self.gpu.borrow() {
            GpuState::Off => "maps: CPU networks".into(),
            GpuState::Requesting(_) => "maps: asking for a GPU adapter…".into(),
            GpuState::Ready(_, g) => format!("maps: {}", QEvaluator::name(g.as_ref())),
            GpuState::Unavailable(_, why) => format!("maps: CPU networks ({why})"),
        }
    }

    fn status_json(&self) -> String {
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
            "step": self.run.steps_done,
            "evals": evals.len(),
            "last_eval_success": last.map(|e| e.1),
            "last_eval_step": last.map(|e| e.0),
            "best_eval_success": evals.iter().map(|e| e.1).fold(0.0, f64::max),
            "q_forward_sum": q_sum,
            "maps_step": self.maps.step,
            "fps": self.fps.per_second,
            "env_steps_per_s": self.steps_rate.per_second,
            "updates_per_s": self.updates_rate.per_second,
            "playing": self.controls.playing,
            "error": self.error,
            "preset": self.controls.preset,
            "train_in": if self.in_worker() { "worker" } else { "page" },
            "maps_source": self.device_text(),
            "task": self.controls.env.as_str(),
            "scene_shapes": self.scene.scene.as_ref().map(|s| s.shapes.len()),
            "scene_trail": self.scene.trail.steps().len(),
            "slice_step": self.slice.as_ref().map(|s| s.step),
            "tab": if self.controls.tab == Tab::Watch { "watch" } else { "train" },
            "viewer": self.viewer.status(),
            "profile": profile_json(&self.profile),
        })
        .to_string()
    }

    fn controls_ui(&mut self, ui: &mut Ui) {
        ui.heading("RISC playground");
        ui.label(
            "Reset-free RL with an intelligently switching controller (Patil et al., ICLR 2024).",
        );
        if !self.webgpu {
            ui.colored_label(
                Color32::from_rgb(200, 120, 0),
                "WebGPU is not available in this browser: drawing uses WebGL and training runs on the CPU path.",
            );
        }
        if let Some(e) = &self.hash_error {
            ui.colored_label(Color32::RED, format!("Ignored the link's settings: {e}"));
        }
        if let Some(note) = &self.worker_note {
            ui.colored_label(
                Color32::from_rgb(200, 120, 0),
                format!("Training in the page: {note}."),
            );
        }
        ui.separator();
        let before = self.controls.clone();
        let r = self.controls.run_buttons(ui);
        ui.separator();
        self.controls.setup_ui(ui);
        if r.reset || !self.controls.same_run(&before) {
            self.reset();
        }
        if r.steps > 0 {
            self.engine.send(Command::Steps(r.steps));
        }
        if let Some(e) = &self.error {
            ui.colored_label(Color32::RED, e);
        }
    }

    fn counters_ui(&self, ui: &mut Ui) {
        let c = self.run.counters;
        let p = self.run.phase;
        let last = self
            .run
            .evals
            .last()
            .map_or("-".to_string(), |e| format!("{:.2} @ {}", e.1, e.0));
        egui::Grid::new("counters")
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
                cell(ui, "fps", format!("{:.0}", self.fps.per_second));
                cell(ui, "last eval", last);
                ui.end_row();
                cell(
                    ui,
                    "phase",
                    format!("{} ({} steps)", p.direction.as_str(), p.steps),
                );
                ui.end_row();
            });
        ui.small(self.device_text());
    }

    /// The continuous task: its bodies with the goal as a ghost, and the success critic
    /// over a slice of its state.
    fn scene_ui(&self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            ui.vertical(|ui| {
                ui.label(RichText::new("Environment").strong());
                self.scene.ui(ui, vec2(360.0, 220.0));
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
            match &self.slice {
                Some(s) => {
                    let n = s.resolution[0] * s.resolution[1];
                    ui.vertical(|ui| {
                        HeatmapPanel::new(
                            format!("Success critic ({})", s.direction.as_str()),
                            ValueRange::Fixed(0.0, 1.0),
                            180.0,
                        )
                        .ui(ui, &s.values, &vec![false; n], s.resolution[0]);
                        ui.small(format!(
                            "over the {}\nhorizontal {:.2} to {:.2}, vertical {:.2} to {:.2};\nthe rest of the state as now, the phase goal; step {}",
                            s.label, s.ranges[0].0, s.ranges[0].1, s.ranges[1].0, s.ranges[1].1, s.step
                        ));
                    });
                }
                None => {
                    ui.label("No success critic for this method (risc and risc_no_bootstrap have one).");
                }
            }
        });
    }

    fn maps_ui(&self, ui: &mut Ui) {
        if self.controls.env.task_kind().is_some() {
            self.scene_ui(ui);
            return;
        }
        let walls = self.layout.walls();
        let side = 150.0;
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
    }

    fn curves_ui(&self, ui: &mut Ui) {
        RunCharts {
            evals: &self.run.evals,
            phases: self.phases.iter().collect(),
            marker: None,
            x_max: None,
            paper: None,
        }
        .ui(ui, vec2(330.0, 180.0), 2);
    }

    /// One frame: train within the budget, then draw everything.
    pub fn frame(&mut self, ui: &mut Ui) {
        self.poll_device();
        let now = Instant::now();
        // Training may take about half of the frame (at least FRAME_BUDGET_MS): on a slow
        // renderer the page keeps drawing while training keeps pace with it.
        let budget = self.last_frame.map_or(FRAME_BUDGET_MS, |prev| {
            (0.5 * now.duration_since(prev).as_secs_f64() * 1000.0).clamp(FRAME_BUDGET_MS, 250.0)
        });
        self.fps.add(1.0);
        self.last_frame = Some(now);
        if platform::take_play_request() {
            self.controls.playing = true;
        }
        self.sync_controls();
        self.advance(budget);
        let requests = platform::take_viewer_requests();
        if !requests.is_empty() || self.viewer.take_dropped(ui) {
            self.controls.tab = Tab::Watch;
        }
        self.viewer.update(ui, requests);
        self.controls.view = self.viewer.served_paths();
        self.controls.view_step = self.viewer.step();
        let watching = self.controls.tab == Tab::Watch;
        egui::Panel::left("controls")
            .resizable(false)
            .default_size(260.0)
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut self.controls.tab, Tab::Train, "Train live");
                    ui.selectable_value(&mut self.controls.tab, Tab::Watch, "Watch a run");
                });
                ui.separator();
                egui::ScrollArea::vertical().show(ui, |ui| {
                    if watching {
                        self.viewer.side_ui(ui);
                    } else {
                        self.controls_ui(ui);
                        ui.separator();
                        self.counters_ui(ui);
                    }
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if watching {
                    self.viewer.main_ui(ui);
                } else {
                    self.maps_ui(ui);
                    ui.separator();
                    self.curves_ui(ui);
                }
            });
        });
        let hash = self.controls.to_hash();
        if hash != self.last_hash {
            platform::set_url_hash(&hash);
            self.last_hash = hash;
        }
        platform::publish_status(self.status_json());
        self.sync_controls();
        let busy = match &self.engine {
            Engine::Page(s) => !s.idle(),
            Engine::Worker(_) => self.controls.playing,
        } || (watching && (self.viewer.animating() || self.viewer.loading()));
        if busy {
            ui.ctx().request_repaint();
        } else {
            // Idle: look at the test hook a few times a second.
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(250));
        }
    }
}

impl eframe::App for PlaygroundApp {
    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        self.frame(ui);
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
