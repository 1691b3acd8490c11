//! [`PlaygroundApp`]: the eframe app — a control panel, and one [`LiveRun`] trained live,
//! or two side by side (RISC beside the paper's contrast: FBRL, or RC on 4rooms, with the
//! same seed and preset), each with its env view, its value and visitation heatmaps
//! (4rooms) or the task's bodies with the goal as a ghost and a success-critic slice (the
//! continuous tasks), its learning curves and its counters; and the viewer of committed
//! runs in a second tab.

use super::controls::Controls;
use super::controls::Tab;
use super::live_run::{GpuState, LiveRun, Rate};
use super::viewer::Viewer;
use crate::compute::DevicePref;
use crate::platform::{self, Instant};
use egui::{Color32, RichText, Ui};
use std::cell::RefCell;
use std::rc::Rc;

/// Least wall-clock budget for training inside one frame (ms); the rest of the frame draws.
const FRAME_BUDGET_MS: f64 = 25.0;

/// The playground.
pub struct PlaygroundApp {
    controls: Controls,
    /// The run the controls describe.
    run: LiveRun,
    /// The run beside it: the same controls with the method `controls.compare`.
    compare: Option<LiveRun>,
    last_frame: Option<Instant>,
    fps: Rate,
    /// Wall-clock ms of the app's own work per frame (training in the page, layout and the
    /// drawing calls; not the renderer's), a moving average for the status.
    frame_ms: f64,
    hash_error: Option<String>,
    last_hash: String,
    webgpu: bool,
    /// The heatmaps' GPU evaluator (for runs that train in the page).
    gpu: Rc<RefCell<GpuState>>,
    /// The "Watch a run" tab.
    viewer: Viewer,
}

impl Default for PlaygroundApp {
    fn default() -> Self {
        Self::new()
    }
}

impl PlaygroundApp {
    /// Reads the controls from the URL hash (parse errors are shown, defaults used) and
    /// builds the runs.
    pub fn new() -> Self {
        let hash = platform::url_hash();
        let (controls, hash_error) = match Controls::from_hash(&hash) {
            Ok(c) => (c, None),
            Err(e) => (Controls::default(), Some(e.to_string())),
        };
        let mut app = Self {
            run: LiveRun::new(&controls),
            compare: controls.compare_controls().map(|c| LiveRun::new(&c)),
            controls,
            last_frame: None,
            fps: Rate::default(),
            frame_ms: 0.0,
            hash_error,
            last_hash: String::new(),
            webgpu: platform::webgpu_exposed(),
            gpu: Rc::new(RefCell::new(GpuState::Off)),
            viewer: Viewer::new(),
        };
        app.viewer.start_at(app.controls.view_step);
        for (i, path) in app.controls.view.clone().iter().enumerate() {
            app.viewer.open_served(path, i > 0);
        }
        app
    }

    /// The viewer (the "Watch a run" tab).
    pub fn viewer(&self) -> &Viewer {
        &self.viewer
    }

    /// Rebuilds the runs from the controls.
    pub fn reset(&mut self) {
        self.run.reset(&self.controls);
        match self.controls.compare_controls() {
            Some(c) => match &mut self.compare {
                Some(run) => run.reset(&c),
                None => self.compare = Some(LiveRun::new(&c)),
            },
            None => self.compare = None,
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
        self.run.error()
    }

    /// Train steps the run has done, as far as the page knows.
    pub fn steps_done(&self) -> u64 {
        self.run.steps_done()
    }

    /// Whether the run trains in a web worker.
    pub fn in_worker(&self) -> bool {
        self.run.in_worker()
    }

    /// The live runs: the controls' run, then the one beside it.
    fn runs(&self) -> impl Iterator<Item = &LiveRun> {
        std::iter::once(&self.run).chain(self.compare.as_ref())
    }

    /// The live runs, to change: the controls' run, then the one beside it.
    fn runs_mut(&mut self) -> impl Iterator<Item = &mut LiveRun> {
        std::iter::once(&mut self.run).chain(self.compare.as_mut())
    }

    /// Tells the runs what changed in the controls (play state, speed), and where the
    /// maps come from.
    fn sync_controls(&mut self) {
        let gpu_maps = matches!(&*self.gpu.borrow(), GpuState::Ready(..));
        let controls = self.controls.clone();
        for run in self.runs_mut() {
            run.sync(&controls, gpu_maps);
        }
    }

    /// Trains the runs that live in the page within `budget_ms` (shared between them),
    /// and takes in what the workers sent.
    fn advance(&mut self, budget_ms: f64) {
        let gpu = Rc::clone(&self.gpu);
        let share = budget_ms / if self.compare.is_some() { 2.0 } else { 1.0 };
        for run in self.runs_mut() {
            run.advance(share, &mut gpu.borrow_mut());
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
        let pending =
            self.run.maps_pending() || self.compare.as_ref().is_some_and(LiveRun::maps_pending);
        if current != Some(want) && !pending {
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
        let gpu = Rc::clone(&self.gpu);
        for run in self.runs_mut() {
            run.collect_gpu_maps(&mut gpu.borrow_mut());
        }
    }

    fn status_json(&self) -> String {
        let gpu = self.gpu.borrow();
        let mut status = self.run.status(&gpu);
        if let serde_json::Value::Object(m) = &mut status {
            m.insert("fps".into(), self.fps.per_second.into());
            m.insert("frame_ms".into(), self.frame_ms.into());
            m.insert("playing".into(), self.controls.playing.into());
            m.insert(
                "tab".into(),
                if self.controls.tab == Tab::Watch {
                    "watch"
                } else {
                    "train"
                }
                .into(),
            );
            m.insert("viewer".into(), self.viewer.status());
            m.insert(
                "compare".into(),
                self.compare
                    .as_ref()
                    .map_or(serde_json::Value::Null, |c| c.status(&gpu)),
            );
        }
        status.to_string()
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
        if let Some(note) = self.run.worker_note() {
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
            for run in self.runs_mut() {
                run.step(r.steps);
            }
        }
        if let Some(e) = self.run.error() {
            ui.colored_label(Color32::RED, e);
        }
    }

    /// The live runs: one, or two side by side in columns sharing the x range.
    fn runs_ui(&self, ui: &mut Ui) {
        let Some(other) = &self.compare else {
            self.run.ui(ui, false, None);
            return;
        };
        ui.label(
            "Same task, seed and preset, two methods side by side. Watch whether each one's \
             eval success leaves 0, and how often each controller switches direction.",
        );
        let x_max = Some(self.run.steps_done().max(other.steps_done()).max(1));
        ui.columns(2, |cols| {
            for (ui, run) in cols.iter_mut().zip([&self.run, other]) {
                ui.label(RichText::new(run.controls().method.as_str()).heading());
                run.summary_ui(ui);
                run.ui(ui, true, x_max);
            }
        });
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
        if self.last_frame.is_none() {
            platform::set_waker(ui.ctx());
        }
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
                        self.run
                            .counters_ui(ui, self.fps.per_second, &self.gpu.borrow());
                    }
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if watching {
                    self.viewer.main_ui(ui);
                } else {
                    self.runs_ui(ui);
                }
            });
        });
        let hash = self.controls.to_hash();
        if hash != self.last_hash {
            platform::set_url_hash(&hash);
            self.last_hash = hash;
        }
        let spent = now.elapsed().as_secs_f64() * 1000.0;
        self.frame_ms = if self.frame_ms == 0.0 {
            spent
        } else {
            0.9 * self.frame_ms + 0.1 * spent
        };
        platform::publish_status(self.status_json());
        self.sync_controls();
        // Draw only what changed: a run training in the page, or the viewer's animation,
        // needs every frame; runs in workers wake the page when their news arrives
        // (`platform::set_waker`), so the page does not draw the same data again and leaves
        // the cores to the training.
        let busy_here = self.runs().any(LiveRun::trains_in_page)
            || (watching && (self.viewer.animating() || self.viewer.loading()));
        if busy_here {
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
