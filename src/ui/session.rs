//! [`Session`]: the playground's run behind a message boundary. It takes [`Command`]s and
//! reports what the views need as [`Update`]s, so the same code trains inside the page's
//! frame loop (natively, and as the web fallback) and in a web worker, where training has
//! a core of its own and the page only draws.
//!
//! A run is the 4rooms [`Trainer`] (grid views and maps) or, for the other tasks, the
//! [`ContinuousTrainer`]: its updates carry the task's [`Scene`] (bodies, the goal as a
//! ghost) and a [`SliceMap`] of the success critic instead of the grid maps.
//!
//! Messages cross the worker boundary as bincode bytes ([`Command::encode`],
//! [`Update::decode`], …): the maps hold NaN on walls, which JSON cannot carry.

use super::controls::Controls;
use super::env_view::EnvView;
use super::grid_maps::GridMaps;
use super::slice_map::SliceMap;
use super::trail::Trail;
use super::train_device::TrainDevice;
use crate::env::Cell;
use crate::env::scene::Scene;
use crate::metrics::PhaseRecord;
use crate::platform::Instant;
use crate::profile::{Profile, Profiler, Zone, zone};
use crate::run::{ContinuousTrainer, Counters, PendingStep, Phase, Run, StepReport, Trainer};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Phase records one update carries at most (the curves keep about this many).
pub const PHASES_PER_UPDATE: usize = 4000;
/// The maps are refreshed at most this often while training (ms).
pub const MAPS_EVERY_MS: f64 = 500.0;
/// The share of the training thread's time the maps may take: after a refresh that took
/// `t` ms the next waits at least `t / MAPS_SHARE` ms. In the browser the door's success
/// slice (1 024 policy and critic evaluations) takes 35–90 ms, so at [`MAPS_EVERY_MS`] alone
/// it took 7–16 % of the worker, the more the busier the machine (`web/e2e.mjs --profile`);
/// natively a refresh takes a few ms and the floor of [`MAPS_EVERY_MS`] decides.
pub const MAPS_SHARE: f64 = 0.05;
/// Steps of a continuous task's trail (a phase is 200–1000 steps).
pub const SCENE_TRAIL_STEPS: usize = 300;
/// Phase ends marked on a continuous task's scene.
pub const SCENE_TRAIL_MARKERS: usize = 40;
/// An update is produced at most this often while training (ms), however short the ticks.
pub const UPDATE_EVERY_MS: f64 = 50.0;
/// How long a worker polls a device that has not answered without pausing (ms), before it
/// polls every millisecond ([`Session::wait_ms`]).
pub const DEVICE_SPIN_MS: f64 = 2.0;
/// The wall-clock length of one "frame" for the speed control when no frames pace the
/// session (a worker): `speed` steps per 1/60 s at most.
pub const TICK_MS: f64 = 1000.0 / 60.0;

/// What the page asks of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Rebuilds the run from these controls; its updates carry `generation`, so the page
    /// can drop updates of a run it has replaced.
    Reset {
        /// Tag of the new run.
        generation: u64,
        /// The controls that define it (speed and play state included).
        controls: Controls,
    },
    /// Starts or pauses training.
    Play(bool),
    /// At most this many train steps per tick (the speed slider; per frame in the page).
    Speed(u32),
    /// Train this many more steps even when paused (step, ×10, ×1000).
    Steps(u64),
    /// Whether the session computes the maps itself (off while the page evaluates them on
    /// a GPU from the run it holds).
    MapsOnCpu(bool),
}

impl Command {
    /// The command as bytes (for a worker message).
    pub fn encode(&self) -> Vec<u8> {
        bincode::serialize(self).unwrap_or_default()
    }

    /// A command from bytes.
    ///
    /// # Errors
    /// Bytes that are not a command.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        bincode::deserialize(bytes).map_err(|e| format!("bad playground command: {e}"))
    }
}

/// What changed since the previous update.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Update {
    /// The run this belongs to ([`Command::Reset`]).
    pub generation: u64,
    /// Train steps done by the run.
    pub steps_done: u64,
    /// Train steps taken since the previous update.
    pub steps_taken: u64,
    /// Gradient steps taken since the previous update.
    pub updates_taken: u64,
    /// Running totals.
    pub counters: Counters,
    /// The current phase.
    pub phase: Phase,
    /// Where the agent is.
    pub agent_cell: Cell,
    /// The recent trail and phase-end markers (the whole, small history).
    pub env_view: EnvView,
    /// Phases that ended since the previous update, oldest first.
    pub phase_ends: Vec<PhaseRecord>,
    /// Evaluations `(step, success, return)` since the previous update.
    pub evals: Vec<(u64, f64, f64)>,
    /// Fresh maps, when they were refreshed (4rooms).
    pub maps: Option<GridMaps>,
    /// The task as it is now, with the phase goal as a ghost (continuous tasks).
    pub scene: Option<Scene>,
    /// Where the object was over the last steps and where phases ended (continuous
    /// tasks; the whole, small history).
    pub scene_trail: Trail<[f32; 2]>,
    /// A fresh success-critic slice, when it was refreshed (continuous tasks with a
    /// success critic).
    pub slice: Option<SliceMap>,
    /// Why there is no run (a config the controls cannot make).
    pub error: Option<String>,
    /// Where the SAC agents train (`trains on: …`, [`TrainDevice::text`]).
    pub trains_on: String,
    /// Where the session's thread spent its time since the run was made, zone by zone
    /// (running totals, the same zones as `risc bench train`).
    pub profile: Profile,
}

impl Update {
    /// The update as bytes (for a worker message).
    pub fn encode(&self) -> Vec<u8> {
        bincode::serialize(self).unwrap_or_default()
    }

    /// An update from bytes.
    ///
    /// # Errors
    /// Bytes that are not an update.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        bincode::deserialize(bytes).map_err(|e| format!("bad playground update: {e}"))
    }
}

/// One train step of a continuous run, recorded on `trail`. Where the device cannot be
/// waited for (`!block`: the browser's GPU) it is taken in two parts, each once the agents' networks
/// are up to date: `None` when it stopped to let the device answer, and the next call goes
/// on from there (`pending`). Either way the run takes the steps [`ContinuousTrainer::step`]
/// takes.
fn continuous_step(
    t: &mut ContinuousTrainer,
    pending: &mut Option<(PendingStep, crate::env::Direction)>,
    trail: &mut Trail<[f32; 2]>,
    block: bool,
) -> Option<StepReport> {
    let report = if block {
        let direction = t.phase().direction;
        (t.step(), direction)
    } else {
        let (begun, direction) = match pending.take() {
            Some(p) => p,
            None => {
                if !t.poll_devices() {
                    return None;
                }
                let direction = t.phase().direction;
                (t.begin_step(), direction)
            }
        };
        if t.finish_reads_networks() && !t.poll_devices() {
            *pending = Some((begun, direction));
            return None;
        }
        (t.finish_step(begun), direction)
    };
    let (report, direction) = report;
    let at = Scene::tracked_point(t.env());
    trail.record_step(at, direction);
    if let Some(p) = &report.phase_end {
        trail.record_phase_end(at, p.end);
    }
    Some(report)
}

/// The phase as the counters show it (a continuous goal is not a cell).
fn grid_phase(run: &Run) -> Phase {
    match run {
        Run::Grid(t) => *t.phase(),
        Run::Continuous(t) => Phase {
            direction: t.phase().direction,
            goal: None,
            steps: t.phase().steps,
        },
    }
}

/// A playground run that trains on request and reports [`Update`]s.
pub struct Session {
    run: Option<Run>,
    error: Option<String>,
    generation: u64,
    playing: bool,
    speed: u32,
    pending_steps: u64,
    maps_on_cpu: bool,
    env_view: EnvView,
    scene_trail: Trail<[f32; 2]>,
    phase_ends: VecDeque<PhaseRecord>,
    evals_sent: usize,
    steps_taken: u64,
    updates_taken: u64,
    maps: Option<GridMaps>,
    slice: Option<SliceMap>,
    maps_at: Option<Instant>,
    /// How long the last refresh of the maps took (ms).
    maps_ms: f64,
    sent_at: Option<Instant>,
    /// Something changed that the page has not been told.
    dirty: bool,
    /// How long the last worker tick trained, and whether it stopped before its budget.
    last_tick: (f64, bool),
    /// Where the run's SAC agents train.
    device: TrainDevice,
    /// A step begun whose end waits for the device (an evaluation reads its update), with
    /// the direction it was taken in.
    pending: Option<(PendingStep, crate::env::Direction)>,
    /// A slice refresh is due and waits for the device to deliver the networks.
    slice_waits: bool,
    /// Since when the run has waited for the device to answer (the browser's GPU).
    waiting_for_device: Option<Instant>,
}

impl Default for Session {
    fn default() -> Self {
        Self::new()
    }
}

impl Session {
    /// No run until the first [`Command::Reset`].
    pub fn new() -> Self {
        Self {
            run: None,
            error: None,
            generation: 0,
            playing: false,
            speed: 1,
            pending_steps: 0,
            maps_on_cpu: true,
            env_view: EnvView::default(),
            scene_trail: Trail::new(SCENE_TRAIL_STEPS, SCENE_TRAIL_MARKERS),
            phase_ends: VecDeque::new(),
            evals_sent: 0,
            steps_taken: 0,
            updates_taken: 0,
            maps: None,
            slice: None,
            maps_at: None,
            maps_ms: 0.0,
            sent_at: None,
            dirty: false,
            last_tick: (0.0, false),
            device: TrainDevice::Cpu(None),
            pending: None,
            slice_waits: false,
            waiting_for_device: None,
        }
    }

    /// Carries out one command.
    pub fn handle(&mut self, command: Command) {
        match command {
            Command::Reset {
                generation,
                controls,
            } => {
                self.generation = generation;
                self.playing = controls.playing;
                self.speed = controls.speed;
                self.pending_steps = 0;
                self.env_view.clear();
                self.scene_trail.clear();
                self.phase_ends.clear();
                self.evals_sent = 0;
                self.steps_taken = 0;
                self.updates_taken = 0;
                self.maps_at = None;
                self.maps_ms = 0.0;
                self.sent_at = None;
                self.maps = None;
                self.slice = None;
                self.pending = None;
                self.slice_waits = false;
                self.waiting_for_device = None;
                // The new run's zones from its first step (for the page's status).
                Profiler::start();
                let run = controls.to_config().and_then(|cfg| {
                    let mut run = Run::new(cfg)?;
                    match &mut run {
                        Run::Grid(t) => self.maps = Some(GridMaps::from_trainer(t)),
                        Run::Continuous(t) => self.slice = SliceMap::from_trainer(t),
                    }
                    Ok(run)
                });
                match run {
                    Ok(run) => {
                        self.device = TrainDevice::request(controls.train_on, &run);
                        self.run = Some(run);
                        self.error = None;
                    }
                    Err(e) => {
                        self.device = TrainDevice::Cpu(None);
                        self.run = None;
                        self.error = Some(e.to_string());
                    }
                }
                self.dirty = true;
            }
            Command::Play(on) => self.playing = on,
            Command::Speed(s) => self.speed = s,
            Command::Steps(n) => self.pending_steps += n,
            Command::MapsOnCpu(on) => self.maps_on_cpu = on,
        }
    }

    /// Carries out one encoded command (a worker message).
    ///
    /// # Errors
    /// Bytes that are not a command (nothing changes).
    pub fn handle_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.handle(Command::decode(bytes)?);
        Ok(())
    }

    /// The 4rooms run, if the controls made one.
    pub fn trainer(&self) -> Option<&Trainer> {
        self.run.as_ref().and_then(Run::grid)
    }

    /// The 4rooms run, mutably (the page's GPU maps read its networks).
    pub fn trainer_mut(&mut self) -> Option<&mut Trainer> {
        self.run.as_mut().and_then(Run::grid_mut)
    }

    /// The continuous run, if the controls made one.
    pub fn continuous(&self) -> Option<&ContinuousTrainer> {
        self.run.as_ref().and_then(Run::continuous)
    }

    /// The tag of the current run.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Whether there is nothing to do until the next command.
    pub fn idle(&self) -> bool {
        self.run.is_none() || (!self.playing && self.pending_steps == 0)
    }

    /// Where the run's SAC agents train.
    pub fn device(&self) -> &TrainDevice {
        &self.device
    }

    /// Trains within `budget_ms` of wall time: up to `speed` steps while playing, then the
    /// pending single steps. Returns the steps taken. Nothing trains while the adapter the
    /// `train_on` control asked for has not answered.
    pub fn train(&mut self, budget_ms: f64) -> u64 {
        let start = Instant::now();
        if !self.settle_device() {
            return 0;
        }
        self.refresh_waiting_slice();
        let mut done = 0;
        if self.playing {
            done += self.train_steps(u64::from(self.speed.max(1)), budget_ms, start);
        }
        if self.pending_steps > 0 {
            let n = self.train_steps(self.pending_steps, budget_ms, start);
            self.pending_steps -= n.min(self.pending_steps);
            done += n;
        }
        done
    }

    /// Moves the run onto the device once its adapter answered; whether the run may train.
    fn settle_device(&mut self) -> bool {
        if let Some(Run::Continuous(t)) = self.run.as_mut() {
            let was = self.device.requesting();
            if let Err(e) = self.device.settle(t) {
                self.error = Some(e);
                self.playing = false;
                self.pending_steps = 0;
            }
            self.dirty |= was && !self.device.requesting();
        }
        self.device.ready()
    }

    fn train_steps(&mut self, max: u64, budget_ms: f64, start: Instant) -> u64 {
        let Some(run) = self.run.as_mut() else {
            return 0;
        };
        let updates0 = run.counters().updates;
        // A SAC step takes milliseconds: look at the clock after every one.
        let check_every = match run {
            Run::Grid(_) => 4,
            Run::Continuous(_) => 1,
        };
        let mut done = 0;
        while done < max {
            let report: StepReport = match run {
                Run::Grid(t) => {
                    let direction = t.phase().direction;
                    let report = t.step();
                    let cell = t.agent_cell();
                    self.env_view.record_step(cell, direction);
                    if let Some(p) = &report.phase_end {
                        self.env_view.record_phase_end(cell, p.end);
                    }
                    report
                }
                Run::Continuous(t) => {
                    let block = crate::platform::GPU_READS_BLOCK;
                    match continuous_step(t, &mut self.pending, &mut self.scene_trail, block) {
                        Some(report) => {
                            self.waiting_for_device = None;
                            report
                        }
                        None => {
                            self.waiting_for_device.get_or_insert_with(Instant::now);
                            break;
                        }
                    }
                }
            };
            if let Some(p) = report.phase_end {
                if self.phase_ends.len() == PHASES_PER_UPDATE {
                    self.phase_ends.pop_front();
                }
                self.phase_ends.push_back(p);
            }
            done += 1;
            if let Some(d) = report.diverged {
                self.error = Some(d.to_string());
                self.playing = false;
                self.pending_steps = 0;
                break;
            }
            if done % check_every == 0 && start.elapsed().as_secs_f64() * 1000.0 > budget_ms {
                break;
            }
        }
        self.steps_taken += done;
        self.updates_taken += run.counters().updates - updates0;
        let wait = MAPS_EVERY_MS.max(self.maps_ms / MAPS_SHARE);
        let stale = self
            .maps_at
            .is_none_or(|at| at.elapsed().as_secs_f64() * 1000.0 > wait);
        if done > 0 && self.maps_on_cpu && stale {
            match run {
                Run::Grid(_) => self.refresh_maps(),
                // The slice reads the networks: where the device cannot be waited for, at the
                // start of a later tick, once it delivered them (`refresh_waiting_slice`).
                Run::Continuous(_) if crate::platform::GPU_READS_BLOCK => self.refresh_maps(),
                Run::Continuous(_) => self.slice_waits = true,
            }
        }
        self.dirty |= done > 0;
        done
    }

    /// Recomputes the grid maps or the success-critic slice from the run's networks.
    fn refresh_maps(&mut self) {
        let at = Instant::now();
        let _maps = zone(Zone::Fig3);
        match self.run.as_mut() {
            Some(Run::Grid(t)) => self.maps = Some(GridMaps::from_trainer(t)),
            Some(Run::Continuous(t)) => self.slice = SliceMap::from_trainer(t),
            None => return,
        }
        self.maps_at = Some(at);
        self.maps_ms = at.elapsed().as_secs_f64() * 1000.0;
        self.dirty = true;
    }

    /// The slice that waited for the device, once the agents' networks are up to date (the
    /// first thing a tick does, before a step submits the next update).
    fn refresh_waiting_slice(&mut self) {
        if !self.slice_waits {
            return;
        }
        if let Some(Run::Continuous(t)) = self.run.as_mut()
            && !t.poll_devices()
        {
            return;
        }
        self.slice_waits = false;
        self.refresh_maps();
    }

    /// What changed since the previous update; `None` when nothing did, or when the
    /// previous one is younger than [`UPDATE_EVERY_MS`] (unless `now` is set).
    pub fn take_update(&mut self, now: bool) -> Option<Update> {
        let recent = self
            .sent_at
            .is_some_and(|at| at.elapsed().as_secs_f64() * 1000.0 < UPDATE_EVERY_MS);
        if !self.dirty || (recent && !now) {
            return None;
        }
        self.dirty = false;
        self.sent_at = Some(Instant::now());
        let (steps_done, counters, phase, agent_cell, evals) = match &self.run {
            Some(t) => {
                let evals = t.evals()[self.evals_sent.min(t.evals().len())..].to_vec();
                self.evals_sent = t.evals().len();
                let cell = match t {
                    Run::Grid(g) => g.agent_cell(),
                    Run::Continuous(_) => Cell::new(0, 0),
                };
                (t.steps_done(), t.counters(), grid_phase(t), cell, evals)
            }
            None => (
                0,
                Counters::default(),
                Phase {
                    direction: crate::env::Direction::Forward,
                    goal: None,
                    steps: 0,
                },
                Cell::new(0, 0),
                Vec::new(),
            ),
        };
        Some(Update {
            generation: self.generation,
            steps_done,
            steps_taken: std::mem::take(&mut self.steps_taken),
            updates_taken: std::mem::take(&mut self.updates_taken),
            counters,
            phase,
            agent_cell,
            env_view: self.env_view.clone(),
            scene_trail: self.scene_trail.clone(),
            phase_ends: self.phase_ends.drain(..).collect(),
            evals,
            maps: self.maps.take(),
            scene: self
                .continuous()
                .map(|t| Scene::of(t.env(), t.phase().goal.as_deref())),
            slice: self.slice.take(),
            error: self.error.clone(),
            trains_on: self.device.text(),
            profile: Profiler::snapshot(),
        })
    }

    /// One worker tick: train within `budget_ms`, then the encoded update, if one is due.
    pub fn tick_bytes(&mut self, budget_ms: f64) -> Option<Vec<u8>> {
        let start = Instant::now();
        self.train(budget_ms);
        let spent = start.elapsed().as_secs_f64() * 1000.0;
        self.last_tick = (spent, spent < budget_ms);
        self.take_update(false).map(|u| u.encode())
    }

    /// While the device has not answered: poll again at once for the first
    /// [`DEVICE_SPIN_MS`], then every millisecond, leaving the core to the browser's GPU
    /// process (a software adapter runs on the same cores).
    fn device_wait_ms(&self) -> f64 {
        let waited = self
            .waiting_for_device
            .map_or(0.0, |at| at.elapsed().as_secs_f64() * 1000.0);
        if waited < DEVICE_SPIN_MS { 0.0 } else { 1.0 }
    }

    /// How long a worker should wait before its next tick (ms): nothing to do, 20 ms (the
    /// commands arrive in between); waiting for the device, none at first, then 1 ms
    /// ([`DEVICE_SPIN_MS`]); a tick the speed control cut short, the rest of its
    /// [`TICK_MS`]; otherwise none.
    pub fn wait_ms(&self) -> f64 {
        match self.last_tick {
            _ if self.idle() => 20.0,
            _ if self.waiting_for_device.is_some() => self.device_wait_ms(),
            (spent, true) if self.playing => (TICK_MS - spent).max(0.0),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compute::DevicePref;

    fn reset(generation: u64) -> Command {
        Command::Reset {
            generation,
            controls: Controls {
                speed: 50,
                ..Controls::default()
            },
        }
    }

    #[test]
    fn a_session_trains_on_request_and_reports_each_step_once() {
        let mut s = Session::new();
        assert!(s.take_update(true).is_none(), "nothing before a run");
        s.handle(reset(3));
        let u0 = s.take_update(true).expect("the reset is reported");
        assert_eq!((u0.generation, u0.steps_done), (3, 0));
        assert!(u0.maps.is_some(), "the first maps come with the reset");
        assert!(s.idle(), "paused");
        assert_eq!(s.train(1e9), 0);
        s.handle(Command::Steps(7));
        assert!(!s.idle());
        assert_eq!(s.train(1e9), 7, "pending steps run while paused");
        s.handle(Command::Play(true));
        assert_eq!(s.train(1e9), 50, "speed caps a tick");
        let u = s.take_update(true).expect("steps were taken");
        assert_eq!((u.steps_done, u.steps_taken), (57, 57));
        assert_eq!(u.env_view.trail().count(), 57);
        let u2 = s.take_update(true);
        assert!(u2.is_none(), "nothing new: {u2:?}");
        // Phases and evals are reported once each.
        let mut phases = u.phase_ends.len() as u64;
        let mut evals = u.evals.clone();
        for _ in 0..40 {
            s.train(1e9);
            let u = s.take_update(true).expect("steps were taken");
            phases += u.phase_ends.len() as u64;
            evals.extend(u.evals);
        }
        let t = s.trainer().expect("a run");
        assert_eq!(t.steps_done(), 57 + 40 * 50);
        assert_eq!(phases, t.counters().phases);
        assert_eq!(evals, t.evals());
    }

    #[test]
    fn messages_round_trip_as_bytes_with_nan_maps() {
        let c = reset(1);
        assert_eq!(Command::decode(&c.encode()), Ok(c));
        let mut s = Session::new();
        s.handle(reset(1));
        s.handle_bytes(&Command::Steps(3).encode())
            .expect("a command");
        let bytes = s.tick_bytes(1e9).expect("an update");
        let u = Update::decode(&bytes).expect("an update");
        assert_eq!(u.steps_done, 3);
        let maps = u.maps.expect("maps");
        assert!(maps.q_forward.iter().any(|v| v.is_nan()), "walls stay NaN");
        assert!(maps.q_forward.iter().any(|v| v.is_finite()));
        assert!(s.handle_bytes(&[0xff; 3]).is_err());
        assert!(Update::decode(&[1, 2]).is_err());
    }

    #[test]
    fn a_continuous_task_trains_and_reports_its_scene_and_slice() {
        use crate::config::EnvName;
        use crate::env::scene::Role;
        for env in [EnvName::Door, EnvName::Minitaur] {
            let mut s = Session::new();
            s.handle(Command::Reset {
                generation: 1,
                controls: Controls {
                    speed: 30,
                    ..Controls::default().with_env(env)
                },
            });
            let u0 = s.take_update(true).expect("the reset is reported");
            assert!(u0.error.is_none(), "{env:?}: {:?}", u0.error);
            assert!(u0.maps.is_none(), "no grid maps for {env:?}");
            let slice = u0.slice.expect("RISC has a success critic");
            assert_eq!(slice.values.len(), 32 * 32);
            assert!(slice.values.iter().all(|v| v.is_finite()));
            s.handle(Command::Steps(30));
            assert_eq!(s.train(1e9), 30);
            let u = s.take_update(true).expect("steps were taken");
            assert_eq!(u.steps_done, 30);
            let scene = u.scene.expect("a scene");
            assert!(
                scene.shapes.iter().any(|s| s.role == Role::Goal),
                "{env:?}: the goal ghost"
            );
            assert!(s.trainer().is_none() && s.continuous().is_some());
            assert_eq!(s.continuous().map(|t| t.steps_done()), Some(30));
            // One trail point per step, the last where the object is now.
            assert_eq!(u.scene_trail.steps().len(), 30, "{env:?}");
            let last = u.scene_trail.steps().last().map(|&(p, _)| p);
            let now = s.continuous().map(|t| Scene::tracked_point(t.env()));
            assert_eq!(last, now, "{env:?}");
            // The update carries the thread's zones since the reset: 30 env steps and the
            // slice refreshed after them.
            assert_eq!(u.profile.calls(Zone::EnvStep), 30, "{env:?}");
            assert_eq!(u.profile.calls(Zone::Fig3), 1, "{env:?}");
            assert!(u.profile.seconds(Zone::EnvStep) > 0.0, "{env:?}");
        }
        // The trail keeps its last SCENE_TRAIL_STEPS steps, and marks a phase end where
        // it happened: the door's first phase ends at its limit (M = 300) at the latest.
        let mut s = Session::new();
        s.handle(Command::Reset {
            generation: 1,
            controls: Controls::default().with_env(EnvName::Door),
        });
        s.handle(Command::Steps(320));
        assert_eq!(s.train(1e9), 320);
        let u = s.take_update(true).expect("steps were taken");
        assert_eq!(u.scene_trail.steps().len(), SCENE_TRAIL_STEPS);
        let ends = u.phase_ends.len();
        assert!(ends >= 1 && u.scene_trail.markers().len() == ends, "{ends}");
        // Without a success critic there is no slice, and the scene still comes.
        let mut s = Session::new();
        s.handle(Command::Reset {
            generation: 1,
            controls: Controls {
                method: crate::config::Method::Fbrl,
                ..Controls::default().with_env(EnvName::Peg)
            },
        });
        let u = s.take_update(true).expect("the reset is reported");
        assert!(u.slice.is_none() && u.scene.is_some());
    }

    /// A small point-mass RISC run of 250 steps that learns from step 50 and evaluates
    /// every 100.
    fn small_point_mass() -> ContinuousTrainer {
        use crate::config::{ConfigSources, EnvName, ExperimentConfig, Method};
        let sets = [
            "sac.hidden_units=[32, 32]",
            "sac.trunk_dim=8",
            "sac.batch_size=32",
            "sac.min_replay_history=50",
            "test_frequency=100",
            "checkpoint_frequency=0",
            "snapshot_frequency=0",
        ];
        let cfg = ExperimentConfig::resolve(&ConfigSources {
            env: Some(EnvName::PointMass),
            method: Some(Method::Risc),
            seed: Some(2),
            train_steps: Some(250),
            sets: sets.iter().map(|s| s.to_string()).collect(),
            ..ConfigSources::default()
        })
        .expect("a config");
        match Run::new(cfg).expect("a run") {
            Run::Continuous(t) => *t,
            Run::Grid(_) => panic!("the point mass is continuous"),
        }
    }

    /// The browser's way through a GPU-trained step — each part once the device delivered
    /// the networks, polling between — takes the run where the blocking way takes it, to
    /// the bit: the same evaluations, phase ends, counters and networks.
    #[test]
    fn polling_the_gpu_between_parts_of_a_step_gives_the_blocking_run() {
        let on_gpu = |t: &mut ContinuousTrainer| {
            let options = crate::compute::GpuOptions {
                allow_software: true,
                chunk_limit: None,
            };
            match pollster::block_on(t.train_on_gpu(options)) {
                Ok(names) => Some(names),
                Err(e) => {
                    assert!(
                        std::env::var("RISC_REQUIRE_GPU").as_deref() != Ok("1"),
                        "RISC_REQUIRE_GPU=1 but no GPU adapter: {e}"
                    );
                    eprintln!("no GPU adapter, the polled GPU step not checked: {e}");
                    None
                }
            }
        };
        let mut blocking = small_point_mass();
        let Some(names) = on_gpu(&mut blocking) else {
            return;
        };
        eprintln!("trains on {names:?}");
        let mut polled = small_point_mass();
        on_gpu(&mut polled).expect("the adapter of the first run");
        let run = |t: &mut ContinuousTrainer, block: bool| {
            let (mut pending, mut trail) = (None, Trail::new(10, 10));
            let (mut phases, mut waits) = (Vec::new(), 0u64);
            while !t.finished() {
                match continuous_step(t, &mut pending, &mut trail, block) {
                    Some(report) => phases.extend(report.phase_end),
                    None => waits += 1,
                }
            }
            t.before_save().expect("read back");
            (phases, waits)
        };
        let (phases_b, waits_b) = run(&mut blocking, true);
        let (phases_p, waits_p) = run(&mut polled, false);
        eprintln!("polled run: {waits_p} polls of the device over 250 steps");
        assert_eq!(waits_b, 0);
        assert!(waits_p > 0, "the device was never waited for");
        assert_eq!(blocking.evals().len(), 2);
        assert_eq!(blocking.evals(), polled.evals());
        assert_eq!(phases_b, phases_p);
        assert_eq!(blocking.counters(), polled.counters());
        assert_eq!(
            blocking.agent().actor_params(),
            polled.agent().actor_params()
        );
        assert_eq!(
            blocking.agent().critic_params(),
            polled.agent().critic_params()
        );
    }

    /// `train_on = gpu` puts a continuous run's agents on a GPU tape and says so in every
    /// update; the 4rooms DQN stays on the CPU and says why.
    #[test]
    fn the_train_on_control_moves_the_agents_and_says_where() {
        use crate::config::EnvName;
        let mut s = Session::new();
        s.handle(Command::Reset {
            generation: 1,
            controls: Controls {
                train_on: DevicePref::Gpu,
                ..Controls::default().with_env(EnvName::PointMass)
            },
        });
        s.handle(Command::Steps(5));
        let trained = s.train(1e9);
        let u = s.take_update(true).expect("the reset is reported");
        if let Some(e) = &u.error {
            assert!(
                std::env::var("RISC_REQUIRE_GPU").as_deref() != Ok("1"),
                "RISC_REQUIRE_GPU=1 but: {e}"
            );
            assert!(e.starts_with("train on gpu: "), "{e}");
            assert_eq!(
                trained, 0,
                "a run that asked for a GPU in vain does not train"
            );
            s.handle(Command::Play(true));
            assert_eq!(s.train(1e9), 0, "nor later, on the CPU");
            assert!(
                u.trains_on
                    .starts_with("trains on: nothing (train on gpu: ")
            );
            return;
        }
        assert_eq!(trained, 5);
        assert!(
            u.trains_on.starts_with("trains on: gpu: "),
            "{}",
            u.trains_on
        );
        let mut s = Session::new();
        s.handle(Command::Reset {
            generation: 1,
            controls: Controls {
                train_on: DevicePref::Gpu,
                ..Controls::default()
            },
        });
        let u = s.take_update(true).expect("the reset is reported");
        assert_eq!(
            u.trains_on,
            "trains on: cpu (the 4rooms DQN trains on the CPU)"
        );
    }

    #[test]
    fn a_bad_config_is_reported_and_nothing_trains() {
        let mut s = Session::new();
        s.handle(Command::Reset {
            generation: 2,
            controls: Controls {
                preset: "no-such-preset".into(),
                playing: true,
                ..Controls::default()
            },
        });
        let u = s.take_update(true).expect("the reset is reported");
        assert!(u.error.is_some_and(|e| e.contains("no-such-preset")));
        assert!(s.idle());
        assert_eq!(s.train(1e9), 0);
    }
}
