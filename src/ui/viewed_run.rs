//! [`ViewedRun`]: one run open in the viewer — its recorded files, and at the timeline's
//! step the deployed policy of the nearest snapshot running live in the task's scene (with
//! its success-critic slice), or on 4rooms the grid with the Figure 3 maps of that step.

use super::curves::Series;
use super::env_view::EnvView;
use super::grid_maps::{GridMaps, SIDE};
use super::heatmap::{HeatmapPanel, ValueRange};
use super::run_charts::{PaperSeries, RunCharts};
use super::scene_view::SceneView;
use super::slice_map::SliceMap;
use super::trail::Trail;
use crate::env::scene::Scene;
use crate::env::{Direction, EpisodeEnd, FourRoomsLayout, Truncation};
use crate::metrics::RecordedRun;
use crate::report::curves::{CurveMetric, MeanCurve};
use crate::report::paper::{PaperEnv, Run as PaperRun, methods};
use crate::run::{Deployment, Run};
use egui::{Color32, RichText, Ui, vec2};

/// An ended episode stays on screen for as long as this many policy steps take, then the
/// next one starts.
const HOLD_STEPS: usize = 90;
/// The success-critic slice is recomputed every this many deployed steps.
const SLICE_EVERY: usize = 10;

/// One finished deployed episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeResult {
    /// The snapshot's train step.
    pub snapshot_step: u64,
    /// Which episode of it.
    pub episode: u64,
    /// The step the goal was first reached at.
    pub reached_at: Option<usize>,
}

/// How long opening a run took, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadTiming {
    /// Reading its files (fetching them beside the page).
    pub read_ms: f64,
    /// Parsing them ([`RecordedRun::from_files`]).
    pub parse_ms: f64,
    /// Building the first deployed episode (a run of its config, the snapshot loaded).
    pub deploy_ms: f64,
}

/// A run open in the viewer.
pub struct ViewedRun {
    /// Where it came from (a gallery path, or "dropped files").
    pub source: String,
    /// Its files.
    pub run: RecordedRun,
    /// The step of the snapshot last deployed or tried.
    tried: Option<u64>,
    deployment: Option<Deployment>,
    episode: u64,
    held: usize,
    /// Episodes finished since the snapshot was loaded.
    pub results: Vec<EpisodeResult>,
    scene: SceneView,
    grid: EnvView,
    slice: Option<SliceMap>,
    maps: Option<GridMaps>,
    layout: FourRoomsLayout,
    /// Why the deployed policy cannot run (another build's networks, a bad config).
    pub error: Option<String>,
    /// How long it took to open.
    pub timing: LoadTiming,
    /// The paper's mean curve of the same task and method: `(seeds, (step, value))`.
    paper: Option<(usize, Vec<(f64, f64)>)>,
}

impl ViewedRun {
    /// Opens `run`; nothing is deployed until the first [`ViewedRun::seek`].
    pub fn new(source: String, run: RecordedRun) -> Self {
        Self {
            source,
            run,
            tried: None,
            deployment: None,
            episode: 0,
            held: 0,
            results: Vec::new(),
            scene: SceneView::default(),
            grid: EnvView::new(200, 10),
            slice: None,
            maps: None,
            layout: FourRoomsLayout::paper(),
            error: None,
            timing: LoadTiming::default(),
            paper: None,
        }
    }

    /// The paper's environment and method name of this run, if the paper ran both.
    pub fn paper_key(&self) -> Option<(PaperEnv, &'static str)> {
        let c = &self.run.config;
        Some((PaperEnv::of_task(c.env)?, methods::of(c.method)?))
    }

    /// Takes the paper's mean curve over its seeds for this run's task and method (the
    /// raw evaluations, unsmoothed, as `risc report --compare-paper` draws them).
    pub fn set_paper(&mut self, paper: &[PaperRun]) {
        let Some((env, method)) = self.paper_key() else {
            return;
        };
        let curves: Vec<Vec<(f64, f64)>> = paper
            .iter()
            .filter(|r| r.env == env && r.method == method)
            .map(|r| r.points.iter().map(|p| (p.train_step, p.value)).collect())
            .collect();
        if curves.is_empty() {
            return;
        }
        if let Ok(mean) = MeanCurve::from_seeds(&curves, None) {
            let points = mean
                .steps
                .iter()
                .copied()
                .zip(mean.mean.iter().copied())
                .collect();
            self.paper = Some((curves.len(), points));
        }
    }

    /// The snapshot step of the deployed policy, if one runs.
    pub fn snapshot_step(&self) -> Option<u64> {
        self.deployment.as_ref().map(Deployment::snapshot_step)
    }

    /// Moves to `step`: the Figure 3 maps of that step and, if the nearest snapshot is
    /// another than the one last deployed (or tried: a snapshot that cannot run is not
    /// rebuilt at every step of a playing timeline), a fresh episode of its policy.
    pub fn seek(&mut self, step: u64) {
        self.maps = self
            .run
            .fig3_at(step)
            .map(|r| GridMaps::from_fig3(&self.layout, r));
        let Some(snap) = self.run.snapshot_near(step) else {
            return;
        };
        if self.tried == Some(snap.step) {
            return;
        }
        self.tried = Some(snap.step);
        self.results.clear();
        self.episode = 0;
        match Deployment::new(&self.run.config, snap, self.episode) {
            Ok(d) => {
                self.deployment = Some(d);
                self.error = None;
            }
            Err(e) => {
                self.deployment = None;
                self.error = Some(format!(
                    "cannot run the snapshot of step {}: {e}",
                    snap.step
                ));
            }
        }
        self.episode_started();
    }

    /// Clears the views of the last episode and draws the new one's start.
    fn episode_started(&mut self) {
        self.held = 0;
        self.scene.trail = Trail::new(400, 8);
        self.grid.clear();
        self.slice = None;
        self.refresh_view();
    }

    /// Runs the deployed policy `steps` env steps on; after an episode ends it stays for
    /// as long as 90 steps take, then the next episode of the same snapshot starts.
    pub fn advance(&mut self, steps: usize) {
        let Some(done) = self.deployment.as_ref().map(Deployment::done) else {
            return;
        };
        if done {
            self.held += steps;
            if self.held >= HOLD_STEPS {
                self.episode += 1;
                if let Some(d) = self.deployment.as_mut() {
                    d.restart(self.episode);
                }
                self.episode_started();
            }
            return;
        }
        for _ in 0..steps {
            if !self.step_once() {
                break;
            }
        }
        self.refresh_scene();
    }

    /// One deployed step, recorded; `false` once the episode has ended.
    fn step_once(&mut self) -> bool {
        let Some(d) = self.deployment.as_mut() else {
            return false;
        };
        let before = d.reached_at();
        if !d.step() {
            return false;
        }
        let (t, done, reached, snapshot_step) =
            (d.t(), d.done(), d.reached_at(), d.snapshot_step());
        self.record(before);
        if t % SLICE_EVERY == 0 || done {
            self.refresh_view();
        }
        if done {
            self.results.push(EpisodeResult {
                snapshot_step,
                episode: self.episode,
                reached_at: reached,
            });
        }
        !done
    }

    /// Puts the step just taken into the trail (a marker where the goal was first reached
    /// and where the episode ended).
    fn record(&mut self, reached_before: Option<usize>) {
        let Some(d) = self.deployment.as_ref() else {
            return;
        };
        let newly = reached_before.is_none() && d.reached_at().is_some();
        if let Some((env, _)) = d.continuous() {
            let at = Scene::tracked_point(env);
            self.scene.trail.record_step(at, Direction::Forward);
            if newly {
                self.scene
                    .trail
                    .record_phase_end(at, EpisodeEnd::Terminated);
            } else if d.done() {
                let end = EpisodeEnd::Truncated(Truncation::EnvHorizon);
                self.scene.trail.record_phase_end(at, end);
            }
        }
        if let Some((cell, _)) = d.grid() {
            self.grid.record_step(cell, Direction::Forward);
            if newly {
                self.grid.record_phase_end(cell, EpisodeEnd::Terminated);
            }
        }
    }

    fn refresh_scene(&mut self) {
        self.scene.scene = self
            .deployment
            .as_ref()
            .and_then(Deployment::continuous)
            .map(|(env, goal)| Scene::of(env, Some(goal)));
    }

    /// The scene and the success-critic slice at the deployed episode's state.
    fn refresh_view(&mut self) {
        self.refresh_scene();
        let Some(d) = self.deployment.as_mut() else {
            return;
        };
        let Some((env, goal)) = d.continuous() else {
            return;
        };
        let (kind, state, goal) = (env.kind(), env.state(), goal.to_vec());
        let step = d.snapshot_step();
        if let Run::Continuous(t) = d.run_mut() {
            let agent = t.agent_mut(Direction::Forward);
            self.slice = SliceMap::of(agent, kind, state, &goal, Direction::Forward, step);
        }
    }

    /// The run's status for the test hook.
    pub fn status(&self) -> serde_json::Value {
        let d = self.deployment.as_ref();
        serde_json::json!({
            "source": self.source,
            "env": self.run.config.env.as_str(),
            "method": self.run.config.method.as_str(),
            "last_step": self.run.last_step(),
            "evals": self.run.evals.len(),
            "phases": self.run.phases.len(),
            "fig3": self.run.fig3.len(),
            "snapshots": self.run.snapshots.iter().map(|s| s.step).collect::<Vec<_>>(),
            "snapshot_step": d.map(Deployment::snapshot_step),
            "episode": self.episode,
            "episode_t": d.map(Deployment::t),
            "reached_at": d.and_then(Deployment::reached_at),
            "results": self.results.iter().map(|r| serde_json::json!({
                "snapshot_step": r.snapshot_step,
                "episode": r.episode,
                "success": r.reached_at.is_some(),
            })).collect::<Vec<_>>(),
            "maps_step": self.maps.as_ref().map(|m| m.step),
            "scene_shapes": self.scene.scene.as_ref().map(|s| s.shapes.len()),
            "error": self.error,
            "paper_points": self.paper.as_ref().map(|p| p.1.len()),
            "load_ms": {
                "read": self.timing.read_ms,
                "parse": self.timing.parse_ms,
                "deploy": self.timing.deploy_ms,
            },
        })
    }

    /// The run's heading and its live view at `step`; `narrow` stacks the panels (a
    /// side-by-side column).
    pub fn ui(&self, ui: &mut Ui, step: u64, x_max: u64, narrow: bool) {
        let c = &self.run.config;
        ui.label(
            RichText::new(format!(
                "{} × {} · seed {}",
                c.env.as_str(),
                c.method.as_str(),
                c.seed
            ))
            .strong(),
        );
        ui.small(format!(
            "{} · {} steps recorded",
            self.source,
            self.run.last_step()
        ));
        let eval = self
            .run
            .eval_at(step)
            .map_or("no evaluation yet".to_string(), |e| {
                format!(
                    "eval at {}: success {:.2}, return {:.1}",
                    e.step, e.success, e.ret
                )
            });
        ui.small(eval);
        if let Some(e) = &self.error {
            ui.colored_label(Color32::RED, e);
        }
        if c.env.task_kind().is_some() {
            self.scene_ui(ui, narrow);
        } else {
            self.grid_ui(ui, narrow);
        }
        let evals: Vec<(u64, f64, f64)> = self
            .run
            .evals
            .iter()
            .map(|e| (e.step, e.success, e.ret))
            .collect();
        let size = if narrow {
            vec2(300.0, 150.0)
        } else {
            vec2(330.0, 170.0)
        };
        let paper = self.paper.as_ref().map(|(seeds, points)| PaperSeries {
            on_return: CurveMetric::for_env(c.env) == CurveMetric::Return,
            series: Series {
                label: format!("paper ({seeds}-seed mean)"),
                colour: Color32::from_gray(140),
                points: points
                    .iter()
                    .copied()
                    .filter(|p| p.0 <= x_max as f64)
                    .collect(),
            },
        });
        RunCharts {
            evals: &evals,
            phases: self.run.phases.iter().collect(),
            marker: Some(step),
            x_max: Some(x_max),
            paper,
            notes: false,
        }
        .ui(ui, size, if narrow { 1 } else { 2 });
    }

    fn episode_text(&self) -> String {
        let Some(d) = &self.deployment else {
            return "no policy snapshots in this run (snapshot_frequency = 0, or a build before \
                    snapshots): its curves only"
                .into();
        };
        let outcome = match (d.reached_at(), d.done()) {
            (Some(t), _) => format!("goal reached at step {t}"),
            (None, true) => "goal not reached".into(),
            (None, false) => "running".into(),
        };
        let done = self.results.len();
        let ok = self
            .results
            .iter()
            .filter(|r| r.reached_at.is_some())
            .count();
        format!(
            "deployed policy of the snapshot at step {} · episode {} · t = {}/{} · {outcome}\n{ok} of {done} episodes of this snapshot succeeded",
            d.snapshot_step(),
            self.episode,
            d.t(),
            d.max_steps()
        )
    }

    fn scene_ui(&self, ui: &mut Ui, narrow: bool) {
        let scene_size = if narrow {
            vec2(300.0, 190.0)
        } else {
            vec2(360.0, 220.0)
        };
        let draw_slice = |ui: &mut Ui| match &self.slice {
            Some(s) => {
                let n = s.resolution[0] * s.resolution[1];
                HeatmapPanel::new(
                    "Success critic (forward)",
                    ValueRange::Fixed(0.0, 1.0),
                    150.0,
                )
                .ui(ui, &s.values, &vec![false; n], s.resolution[0]);
                ui.small(format!("over the {}", s.label));
            }
            None => {
                ui.small("no success critic in this snapshot");
            }
        };
        if self.deployment.is_none() {
            ui.small(self.episode_text());
            return;
        }
        let draw_scene = |ui: &mut Ui| {
            self.scene.ui(ui, scene_size);
            ui.small(self.episode_text());
        };
        if narrow {
            draw_scene(ui);
            draw_slice(ui);
        } else {
            ui.horizontal(|ui| {
                ui.vertical(draw_scene);
                ui.vertical(draw_slice);
            });
        }
    }

    fn grid_ui(&self, ui: &mut Ui, narrow: bool) {
        let side = if narrow { 130.0 } else { 150.0 };
        let walls = self.layout.walls();
        let q = ValueRange::Fixed(0.0, 1.0);
        let nan = vec![f32::NAN; SIDE * SIDE];
        let maps = self.maps.as_ref();
        let map = |f: fn(&GridMaps) -> &Vec<f32>| maps.map_or(&nan, f);
        let agent = self.deployment.as_ref().and_then(Deployment::grid);
        let env = |ui: &mut Ui| {
            ui.vertical(|ui| {
                ui.label(RichText::new("Deployed policy").strong());
                let (cell, goal) = agent.unwrap_or((self.layout.start(), self.layout.goal()));
                self.grid.ui(
                    ui,
                    &self.layout,
                    cell,
                    Some((goal, Direction::Forward)),
                    side,
                );
            });
        };
        let q_forward = |ui: &mut Ui| {
            HeatmapPanel::new("Q forward (goal G)", q, side).ui(
                ui,
                map(|m| &m.q_forward),
                walls,
                SIDE,
            );
        };
        let success = |ui: &mut Ui| {
            HeatmapPanel::new("Success critic (forward)", q, side).ui(
                ui,
                map(|m| &m.success_forward),
                walls,
                SIDE,
            );
        };
        let visits = |ui: &mut Ui| {
            HeatmapPanel::new("Local visitation", ValueRange::Fixed(0.0, 25.0), side).ui(
                ui,
                map(|m| &m.visitation_local),
                walls,
                SIDE,
            );
        };
        if narrow {
            ui.horizontal(|ui| {
                env(ui);
                q_forward(ui);
            });
            ui.horizontal(|ui| {
                success(ui);
                visits(ui);
            });
        } else {
            ui.horizontal(|ui| {
                env(ui);
                q_forward(ui);
                success(ui);
                visits(ui);
            });
        }
        ui.small(self.episode_text());
        match maps {
            Some(m) => ui.small(format!("Figure 3 maps of step {} (fig3.jsonl)", m.step)),
            None => ui.small("no fig3.jsonl in this run"),
        };
    }
}
