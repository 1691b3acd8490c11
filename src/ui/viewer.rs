//! [`Viewer`]: the playground's "Watch a run" tab. It opens runs — from the gallery served
//! beside the page (`runs/index.json`, the committed runs), from files the user picks or
//! drops (a run directory's `config.toml`, `eval.csv`, `phases.csv`, `fig3.jsonl`,
//! `snapshots/…`), or from the URL hash — and shows one or two of them on one timeline:
//! dragging it to a step deploys the nearest snapshot's policy live beside that step's
//! curves and maps. A file that cannot be read is named in a message, and nothing open is
//! lost.

use super::gallery::{Gallery, GalleryEntry};
use super::viewed_run::{LoadTiming, ViewedRun};
use crate::metrics::{RecordedRun, RunFile};
use crate::platform::{self, Dropped, Instant, ViewerRequest};
use crate::report::paper::{PaperData, Run as PaperRun};
use egui::{Color32, RichText, Ui};
use std::cell::RefCell;
use std::rc::Rc;

/// Runs shown side by side at most.
pub const MAX_RUNS: usize = 2;
/// Seconds the timeline takes to play from 0 to the end.
const PLAY_SECONDS: f64 = 30.0;
/// The longest frame time the deployed policy catches up on (s).
const MAX_FRAME_S: f64 = 0.25;

/// What an asynchronous read delivered.
enum Loaded {
    /// A cancelled file dialog.
    Nothing,
    /// The paper's EARL result CSVs (`risc.csv`, `baselines.csv`).
    Paper(Result<Vec<(String, Vec<u8>)>, String>),
    Gallery(Result<Gallery, String>),
    Files {
        source: String,
        served: Option<String>,
        beside: bool,
        files: Result<Vec<(String, Vec<u8>)>, String>,
        /// Milliseconds the read took.
        read_ms: f64,
    },
}

/// The paper's curves, as far as they are read.
enum PaperState {
    NotAsked,
    Reading,
    Ready(Vec<PaperRun>),
    Failed(String),
}

/// Where the paper's EARL result CSVs are served (beside `runs/`; natively `assets/paper/`).
const PAPER_CSVS: [&str; 2] = ["../paper/risc.csv", "../paper/baselines.csv"];

/// Dropped files as named bytes, a dropped run directory as the files of it the viewer
/// reads (natively).
fn dropped_files(dropped: Vec<Dropped>) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut out = Vec::new();
    for d in dropped {
        match d {
            Dropped::File(name, bytes) => out.push((name, bytes)),
            Dropped::Dir(dir) => {
                let files = RecordedRun::read_dir(&dir).map_err(|e| e.to_string())?;
                out.extend(files.into_iter().map(|f| (f.name, f.bytes)));
            }
        }
    }
    Ok(out)
}

/// The viewer's state.
pub struct Viewer {
    runs: Vec<ViewedRun>,
    /// Gallery paths of the open runs (`None` for files the user gave), in `runs` order.
    served: Vec<Option<String>>,
    step: u64,
    playing: bool,
    /// Deployed-policy env steps per second.
    speed: f64,
    /// Steps owed to the deployed episodes (the fraction of a step carried over frames).
    owed: f64,
    error: Option<String>,
    gallery: Option<Result<Gallery, String>>,
    gallery_asked: bool,
    /// Served runs asked for before the gallery arrived.
    wanted: Vec<(String, bool)>,
    inbox: Rc<RefCell<Vec<Loaded>>>,
    loading: usize,
    /// The paper's learning curves, read once a run of one of its tasks is shown.
    paper: PaperState,
    path: String,
    filter: String,
}

impl Default for Viewer {
    fn default() -> Self {
        Self::new()
    }
}

impl Viewer {
    /// An empty viewer; the gallery is read the first time the tab is drawn.
    pub fn new() -> Self {
        Self {
            runs: Vec::new(),
            served: Vec::new(),
            step: 0,
            playing: false,
            speed: 60.0,
            owed: 0.0,
            error: None,
            gallery: None,
            gallery_asked: false,
            wanted: Vec::new(),
            inbox: Rc::new(RefCell::new(Vec::new())),
            loading: 0,
            paper: PaperState::NotAsked,
            path: String::new(),
            filter: String::new(),
        }
    }

    /// Sets the timeline's step before any run is open (a link's `view_step`).
    pub fn start_at(&mut self, step: u64) {
        self.step = step;
    }

    /// Whether anything moves (the timeline plays, or a run is open: its deployed policy
    /// runs).
    pub fn animating(&self) -> bool {
        self.playing || !self.runs.is_empty()
    }

    /// The timeline's step.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The gallery paths of the open runs that came from the gallery (for the URL hash).
    pub fn served_paths(&self) -> Vec<String> {
        self.served.iter().flatten().cloned().collect()
    }

    /// The last error, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Whether the viewer is reading something.
    pub fn loading(&self) -> bool {
        self.loading > 0 || self.gallery.is_none()
    }

    fn deliver(&self, fut: impl std::future::Future<Output = Loaded> + 'static) {
        let inbox = Rc::clone(&self.inbox);
        platform::spawn(async move {
            let loaded = fut.await;
            inbox.borrow_mut().push(loaded);
        });
    }

    fn ask_gallery(&mut self) {
        if self.gallery_asked {
            return;
        }
        self.gallery_asked = true;
        self.loading += 1;
        self.deliver(async {
            let g = match platform::read_served("index.json".into()).await {
                Ok(bytes) => Gallery::from_json(&bytes),
                Err(e) => {
                    let scanned =
                        Gallery::scan(std::path::Path::new(platform::NATIVE_GALLERY_ROOT));
                    if scanned.runs.is_empty() {
                        Err(e)
                    } else {
                        Ok(scanned)
                    }
                }
            };
            Loaded::Gallery(g)
        });
    }

    /// Opens the gallery's run at `path`, beside the open one or in its place.
    pub fn open_served(&mut self, path: &str, beside: bool) {
        let entry = match &self.gallery {
            Some(Ok(g)) => g.runs.iter().find(|e| e.path == path).cloned(),
            Some(Err(e)) => {
                self.error = Some(format!("cannot open {path}: no gallery ({e})"));
                return;
            }
            None => {
                self.wanted.push((path.to_string(), beside));
                self.ask_gallery();
                return;
            }
        };
        let Some(entry) = entry else {
            self.error = Some(format!(
                "{path}: not in the gallery (runs/index.json lists the runs served beside the page)"
            ));
            return;
        };
        self.fetch(entry, beside);
    }

    /// Reads `paths` (under the gallery root) concurrently — each read waits for the
    /// page's event loop, which a slow renderer holds a frame at a time — and delivers
    /// `done(files, read_ms)` once all are in, each file named by `names`.
    fn read_all(
        &mut self,
        paths: Vec<(String, String)>,
        done: impl FnOnce(Result<Vec<(String, Vec<u8>)>, String>, f64) -> Loaded + 'static,
    ) {
        type Slot = Option<Result<(String, Vec<u8>), String>>;
        self.loading += 1;
        let start = Instant::now();
        let slots: Rc<RefCell<Vec<Slot>>> =
            Rc::new(RefCell::new((0..paths.len()).map(|_| None).collect()));
        let done: Rc<RefCell<Option<_>>> = Rc::new(RefCell::new(Some(done)));
        for (i, (path, name)) in paths.into_iter().enumerate() {
            let (slots, inbox, done) =
                (Rc::clone(&slots), Rc::clone(&self.inbox), Rc::clone(&done));
            platform::spawn(async move {
                let read = platform::read_served(path).await;
                let mut s = slots.borrow_mut();
                s[i] = Some(read.map(|bytes| (name, bytes)));
                if s.iter().all(Option::is_some)
                    && let Some(done) = done.borrow_mut().take()
                {
                    let files = s.drain(..).flatten().collect::<Result<Vec<_>, _>>();
                    let ms = start.elapsed().as_secs_f64() * 1000.0;
                    inbox.borrow_mut().push(done(files, ms));
                }
            });
        }
    }

    fn fetch(&mut self, entry: GalleryEntry, beside: bool) {
        if entry.files.is_empty() {
            self.error = Some(format!("{}: the gallery lists no files of it", entry.path));
            return;
        }
        let paths = entry
            .files
            .iter()
            .map(|f| (format!("{}/{f}", entry.path), f.clone()))
            .collect();
        let path = entry.path.clone();
        self.read_all(paths, move |files, read_ms| Loaded::Files {
            source: path.clone(),
            served: Some(path),
            beside,
            files,
            read_ms,
        });
    }

    /// Reads the paper's curves the first time a run of one of its tasks is shown.
    fn ask_paper(&mut self) {
        let wanted = self.runs.iter().any(|r| r.paper_key().is_some());
        if !wanted || !matches!(self.paper, PaperState::NotAsked) {
            return;
        }
        self.paper = PaperState::Reading;
        let paths = PAPER_CSVS
            .iter()
            .map(|p| ((*p).to_string(), p.trim_start_matches("../").to_string()))
            .collect();
        self.read_all(paths, |files, _| Loaded::Paper(files));
    }

    /// Parses the paper's CSVs and gives every open run its curve.
    fn paper_arrived(&mut self, files: Result<Vec<(String, Vec<u8>)>, String>) {
        let runs = files.and_then(|f| PaperData::runs_from_csv_bytes(f).map_err(|e| e.to_string()));
        self.paper = match runs {
            Ok(runs) => PaperState::Ready(runs),
            Err(e) => PaperState::Failed(e),
        };
        self.give_paper_curves();
    }

    fn give_paper_curves(&mut self) {
        if let PaperState::Ready(paper) = &self.paper {
            for r in &mut self.runs {
                r.set_paper(paper);
            }
        }
    }

    /// Opens files the user gave (picked, dropped, or a native directory's).
    pub fn open_files(&mut self, source: &str, files: Vec<(String, Vec<u8>)>, beside: bool) {
        self.add(source.to_string(), None, beside, Ok(files), 0.0);
    }

    /// Parses delivered files into a run and shows it; an error is kept in the message and
    /// the open runs stay.
    fn add(
        &mut self,
        source: String,
        served: Option<String>,
        beside: bool,
        files: Result<Vec<(String, Vec<u8>)>, String>,
        read_ms: f64,
    ) {
        let start = Instant::now();
        let files: Vec<RunFile> = match files {
            Ok(f) => f
                .into_iter()
                .map(|(name, bytes)| RunFile { name, bytes })
                .collect(),
            Err(e) => {
                self.error = Some(format!("could not read {source}: {e}"));
                return;
            }
        };
        let name = served
            .as_deref()
            .and_then(|p| p.rsplit('/').next())
            .unwrap_or(&source)
            .to_string();
        let run = match RecordedRun::from_files(&name, &files) {
            Ok(r) => r,
            Err(e) => {
                self.error = Some(format!("could not open {source}: {e}"));
                return;
            }
        };
        let parse_ms = start.elapsed().as_secs_f64() * 1000.0;
        let timing = LoadTiming {
            read_ms,
            parse_ms,
            deploy_ms: 0.0,
        };
        self.show(ViewedRun::new(source, run), served, beside, timing);
    }

    /// Shows `v` beside the open run or in its place (the older of two goes), `timing`
    /// completed with the time its first deployed episode takes to build.
    fn show(&mut self, mut v: ViewedRun, served: Option<String>, beside: bool, timing: LoadTiming) {
        let start = Instant::now();
        self.error = None;
        if !beside || self.runs.len() >= MAX_RUNS {
            let keep = usize::from(beside);
            self.runs.truncate(keep);
            self.served.truncate(keep);
        }
        v.seek(self.step);
        v.timing = LoadTiming {
            deploy_ms: start.elapsed().as_secs_f64() * 1000.0,
            ..timing
        };
        if let PaperState::Ready(paper) = &self.paper {
            v.set_paper(paper);
        }
        self.runs.push(v);
        self.served.push(served);
        self.ask_paper();
    }

    /// Moves the timeline to `step` (clamped to the longest open run).
    pub fn seek(&mut self, step: u64) {
        self.step = step.min(self.x_max());
        for r in &mut self.runs {
            r.seek(self.step);
        }
    }

    fn x_max(&self) -> u64 {
        self.runs
            .iter()
            .map(|r| r.run.last_step())
            .max()
            .unwrap_or(0)
            .max(1)
    }

    /// Takes what the asynchronous reads delivered (natively they complete at once).
    pub fn receive(&mut self) {
        self.poll(Vec::new());
    }

    /// Takes what the asynchronous reads delivered, and the test hook's requests.
    fn poll(&mut self, requests: Vec<ViewerRequest>) {
        let delivered: Vec<Loaded> = self.inbox.borrow_mut().drain(..).collect();
        for l in delivered {
            self.loading = self.loading.saturating_sub(1);
            match l {
                Loaded::Nothing => {}
                Loaded::Paper(files) => self.paper_arrived(files),
                Loaded::Gallery(g) => {
                    self.gallery = Some(g);
                    for (path, beside) in std::mem::take(&mut self.wanted) {
                        self.open_served(&path, beside);
                    }
                }
                Loaded::Files {
                    source,
                    served,
                    beside,
                    files,
                    read_ms,
                } => self.add(source, served, beside, files, read_ms),
            }
        }
        for r in requests {
            match r {
                ViewerRequest::Open { path, beside } => self.open_served(&path, beside),
                ViewerRequest::Seek(step) => self.seek(step),
            }
        }
    }

    /// Reads files dropped on the page (any tab); `true` if there were some.
    pub fn take_dropped(&mut self, ui: &Ui) -> bool {
        let dropped = ui.ctx().input(|i| i.raw.dropped_files.clone());
        if dropped.is_empty() {
            return false;
        }
        self.loading += 1;
        self.deliver(async move {
            Loaded::Files {
                source: "dropped files".into(),
                served: None,
                beside: false,
                files: platform::read_dropped(dropped)
                    .await
                    .and_then(dropped_files),
                read_ms: 0.0,
            }
        });
        true
    }

    /// One frame's work: deliveries, requests, the timeline's play and the deployed
    /// episodes.
    pub fn update(&mut self, ui: &Ui, requests: Vec<ViewerRequest>) {
        self.ask_gallery();
        self.poll(requests);
        let dt = f64::from(ui.input(|i| i.stable_dt)).min(MAX_FRAME_S);
        if self.playing {
            let next = self.step + ((self.x_max() as f64 * dt / PLAY_SECONDS).ceil() as u64).max(1);
            if next >= self.x_max() {
                self.playing = false;
            }
            self.seek(next);
        }
        self.owed += self.speed * dt;
        let steps = self.owed.floor();
        self.owed -= steps;
        self.advance(steps as usize);
    }

    /// Runs every open run's deployed policy `steps` env steps on (one frame's worth).
    pub fn advance(&mut self, steps: usize) {
        for r in &mut self.runs {
            r.advance(steps);
        }
    }

    /// The side panel: how to open runs, the gallery, and the last error.
    pub fn side_ui(&mut self, ui: &mut Ui) {
        ui.label(RichText::new("Open a run").strong());
        ui.small(
            "Drop a run directory's files on the page (config.toml, eval.csv, phases.csv, \
             fig3.jsonl, snapshots/…), pick them, or choose a committed run below.",
        );
        ui.horizontal(|ui| {
            if platform::can_pick_files() && ui.button("Open files…").clicked() {
                self.pick(false);
            }
            if platform::can_pick_files() && ui.button("…beside").clicked() {
                self.pick(true);
            }
        });
        if platform::has_filesystem() {
            ui.horizontal(|ui| {
                let label = ui.label("directory");
                ui.text_edit_singleline(&mut self.path)
                    .labelled_by(label.id)
                    .on_hover_text("a run directory");
                if ui.button("Open").clicked() {
                    self.open_dir();
                }
            });
        }
        if let Some(e) = &self.error {
            ui.colored_label(Color32::RED, e);
        }
        if self.loading > 0 {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("reading…");
            });
        }
        ui.separator();
        self.gallery_ui(ui);
    }

    fn pick(&mut self, beside: bool) {
        self.loading += 1;
        self.deliver(async move {
            match platform::pick_files().await {
                None => Loaded::Nothing,
                Some(files) => Loaded::Files {
                    source: "picked files".into(),
                    served: None,
                    beside,
                    files: Ok(files),
                    read_ms: 0.0,
                },
            }
        });
    }

    fn open_dir(&mut self) {
        let dir = std::path::PathBuf::from(self.path.trim());
        let start = Instant::now();
        match RecordedRun::from_dir(&dir) {
            Ok(run) => {
                let timing = LoadTiming {
                    parse_ms: start.elapsed().as_secs_f64() * 1000.0,
                    ..LoadTiming::default()
                };
                let v = ViewedRun::new(dir.display().to_string(), run);
                self.show(v, None, false, timing);
            }
            Err(e) => self.error = Some(format!("could not open {}: {e}", dir.display())),
        }
    }

    /// The gallery as an exhibition: the featured pairs, each with what to watch, then
    /// every committed run by task and by method under the paper's names.
    fn gallery_ui(&mut self, ui: &mut Ui) {
        let gallery = match &self.gallery {
            None => {
                ui.small("reading runs/index.json…");
                return;
            }
            Some(Err(e)) => {
                ui.small(format!("no gallery: {e}"));
                return;
            }
            Some(Ok(g)) => g.clone(),
        };
        let mut open: Vec<(String, bool)> = Vec::new();
        let featured = gallery.featured();
        if !featured.is_empty() {
            ui.label(RichText::new("Featured").strong());
            for f in featured {
                ui.horizontal(|ui| {
                    if ui.small_button("watch").clicked() {
                        open = vec![(f.runs[0].into(), false), (f.runs[1].into(), true)];
                    }
                    ui.label(f.title);
                });
                ui.small(f.watch);
            }
            ui.separator();
        }
        ui.label(RichText::new("Every committed run").strong());
        ui.horizontal(|ui| {
            let label = ui.label("filter");
            ui.text_edit_singleline(&mut self.filter)
                .labelled_by(label.id);
        });
        let filter = self.filter.trim().to_string();
        egui::ScrollArea::vertical()
            .max_height(420.0)
            .show(ui, |ui| {
                for (task, methods) in gallery.by_task_and_method(&filter) {
                    let n: usize = methods.iter().map(|(_, runs)| runs.len()).sum();
                    egui::CollapsingHeader::new(format!("{task} ({n} runs)"))
                        .id_salt(("gallery", &task))
                        .open((!filter.is_empty()).then_some(true))
                        .show(ui, |ui| {
                            for (method, runs) in methods {
                                ui.label(RichText::new(method).italics());
                                for e in runs {
                                    gallery_row(ui, e, &mut open);
                                }
                            }
                        });
                }
            });
        for (path, beside) in open {
            self.open_served(&path, beside);
        }
    }

    /// The timeline and the open runs.
    pub fn main_ui(&mut self, ui: &mut Ui) {
        if self.runs.is_empty() {
            ui.heading("Watch a run");
            ui.label(
                "Start with a featured pair on the left, open any committed run, or drop a \
                 run's files here: the timeline then scrubs through its training, and at \
                 every step the nearest policy snapshot runs live.",
            );
            return;
        }
        self.timeline_ui(ui);
        ui.separator();
        let (step, x_max) = (self.step, self.x_max());
        if self.runs.len() == 1 {
            self.runs[0].ui(ui, step, x_max, false);
        } else {
            ui.columns(self.runs.len(), |cols| {
                for (ui, r) in cols.iter_mut().zip(&self.runs) {
                    r.ui(ui, step, x_max, true);
                }
            });
        }
    }

    fn timeline_ui(&mut self, ui: &mut Ui) {
        let x_max = self.x_max();
        let mut step = self.step;
        ui.horizontal(|ui| {
            let label = if self.playing { "pause" } else { "play" };
            if ui.button(label).clicked() {
                self.playing = !self.playing;
                if self.playing && self.step >= x_max {
                    step = 0;
                }
            }
            let label = ui.label("train step");
            let width = (ui.available_width() - 330.0).max(200.0);
            ui.spacing_mut().slider_width = width;
            ui.add(egui::Slider::new(&mut step, 0..=x_max).integer())
                .labelled_by(label.id);
            let label = ui.label("policy steps/s");
            ui.add(egui::DragValue::new(&mut self.speed).range(1.0..=1000.0))
                .labelled_by(label.id);
        });
        let snaps: Vec<String> = self
            .runs
            .iter()
            .map(|r| match r.snapshot_step() {
                Some(s) => format!("{}: snapshot {}k", r.run.name, s / 1000),
                None => format!("{}: no snapshots", r.run.name),
            })
            .collect();
        ui.small(snaps.join(" · "));
        if step != self.step {
            self.seek(step);
        }
    }

    /// The viewer's status for the test hook.
    pub fn status(&self) -> serde_json::Value {
        serde_json::json!({
            "step": self.step,
            "loading": self.loading(),
            "gallery": self.gallery.as_ref().map(|g| g.as_ref().map_or(0, |g| g.runs.len())),
            "error": self.error,
            "paper": match &self.paper {
                PaperState::NotAsked => serde_json::json!("not asked"),
                PaperState::Reading => serde_json::json!("reading"),
                PaperState::Ready(r) => serde_json::json!(format!("{} curves", r.len())),
                PaperState::Failed(e) => serde_json::json!(format!("failed: {e}")),
            },
            "runs": self.runs.iter().map(ViewedRun::status).collect::<Vec<_>>(),
        })
    }
}

/// One run of the gallery: open (in place of the open runs) or beside, and its path.
fn gallery_row(ui: &mut Ui, e: &GalleryEntry, open: &mut Vec<(String, bool)>) {
    ui.horizontal(|ui| {
        if ui.small_button("open").clicked() {
            open.push((e.path.clone(), false));
        }
        if ui.small_button("beside").clicked() {
            open.push((e.path.clone(), true));
        }
        let snaps = match e.snapshots() {
            0 => String::new(),
            n => format!(" · {n} snapshots"),
        };
        ui.small(format!("{}{snaps}", e.path));
    });
}
