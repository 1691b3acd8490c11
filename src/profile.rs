//! [`Zone`] timing for the per-step cost breakdown of `risc bench train`.
//!
//! The controller, the learners and the evaluators mark where a train step spends its time
//! with [`zone`] guards. Timing is off unless [`Profiler::start`] turned it on for the
//! calling thread, and then a guard is one thread-local flag read; nothing it measures
//! feeds back into a run, so results never depend on it.
//!
//! Zones nest, and a zone's time is its **self time**: while an inner zone runs, the outer
//! one's clock stops. The zones of one thread therefore never overlap and their times add up
//! to the time spent inside any zone; what a step spends outside every zone is the
//! benchmark's "bookkeeping" row. [`crate::nn::gemm::gemm`] keeps its own total beside the
//! zones (it runs inside them), for the ratio of the matrix products to the roofline.
//!
//! The clock is `web_time::Instant`: `std`'s on native, `performance.now()` in the browser,
//! so the same zones work in the playground's worker.

use serde::{Deserialize, Serialize};
use std::cell::{Cell, RefCell};
use web_time::Instant;

/// Where a train step spends its time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Zone {
    /// The acting agent's action for `s ⊕ g` (a policy sample or an ε-greedy Q argmax).
    Act,
    /// The train env's step.
    EnvStep,
    /// The switch rule's decision, chiefly `p(s, g)` from the success critic.
    SwitchRule,
    /// A backward reward model learning from the new state (MEDAL's discriminator,
    /// R3L's predictor) or scoring a batch.
    RewardModel,
    /// Hindsight relabelling (VaPRL): recording the phase and storing relabelled copies.
    Relabel,
    /// What the learner's update does outside the rows below (the transition's conversion,
    /// the schedules).
    Update,
    /// Adding the transition and gathering the batch from the replay.
    Replay,
    /// The Q-critic's step: its target (the actor on `s'` for SAC), loss, backward, Adam.
    Critic,
    /// The success critic's step.
    SuccessCritic,
    /// The actor's step (SAC).
    Actor,
    /// The temperature's step: a fresh policy sample and one Adam step on `log α` (SAC).
    Alpha,
    /// The target networks' Polyak average (SAC) or copy (DQN).
    Target,
    /// An intervention or an episodic reset of the train env.
    Reset,
    /// Building and resetting the evaluation envs.
    EvalSetup,
    /// The deployed policy's actions during an evaluation.
    EvalPolicy,
    /// The evaluation envs' steps.
    EvalEnvStep,
    /// The rest of an evaluation (4rooms: the whole of it).
    Evaluation,
    /// The Figure 3 maps (4rooms).
    Fig3,
}

impl Zone {
    /// Every zone, in the order the benchmark's table lists them.
    pub const ALL: [Zone; 18] = [
        Zone::Act,
        Zone::EnvStep,
        Zone::SwitchRule,
        Zone::RewardModel,
        Zone::Relabel,
        Zone::Update,
        Zone::Replay,
        Zone::Critic,
        Zone::SuccessCritic,
        Zone::Actor,
        Zone::Alpha,
        Zone::Target,
        Zone::Reset,
        Zone::EvalSetup,
        Zone::EvalPolicy,
        Zone::EvalEnvStep,
        Zone::Evaluation,
        Zone::Fig3,
    ];

    /// The zone's row name in the benchmark's table.
    pub fn label(self) -> &'static str {
        match self {
            Zone::Act => "act",
            Zone::EnvStep => "env step",
            Zone::SwitchRule => "switch rule (p(s, g))",
            Zone::RewardModel => "backward reward model",
            Zone::Relabel => "hindsight relabelling",
            Zone::Update => "update: other",
            Zone::Replay => "update: replay (add + gather)",
            Zone::Critic => "update: critic",
            Zone::SuccessCritic => "update: success critic",
            Zone::Actor => "update: actor",
            Zone::Alpha => "update: α",
            Zone::Target => "update: target networks",
            Zone::Reset => "env resets",
            Zone::EvalSetup => "evaluation: env setup",
            Zone::EvalPolicy => "evaluation: policy",
            Zone::EvalEnvStep => "evaluation: env steps",
            Zone::Evaluation => "evaluation: other",
            Zone::Fig3 => "Figure 3 maps",
        }
    }

    /// Whether the zone is part of the learner's gradient step.
    pub fn is_update(self) -> bool {
        matches!(
            self,
            Zone::Update
                | Zone::Replay
                | Zone::Critic
                | Zone::SuccessCritic
                | Zone::Actor
                | Zone::Alpha
                | Zone::Target
        )
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// What one thread measured between [`Profiler::start`] and [`Profiler::finish`] (or up to
/// a [`Profiler::snapshot`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Self time in seconds, indexed like [`Zone::ALL`].
    seconds: [f64; Zone::ALL.len()],
    /// Times each zone was entered.
    calls: [u64; Zone::ALL.len()],
    /// Seconds inside [`crate::nn::gemm::gemm`] (overlapping the zones).
    pub gemm_seconds: f64,
}

impl Profile {
    /// Self time of `zone` in seconds.
    pub fn seconds(&self, zone: Zone) -> f64 {
        self.seconds[zone.index()]
    }

    /// Times `zone` was entered.
    pub fn calls(&self, zone: Zone) -> u64 {
        self.calls[zone.index()]
    }

    /// Seconds inside any zone.
    pub fn total_seconds(&self) -> f64 {
        self.seconds.iter().sum()
    }
}

#[derive(Default)]
struct State {
    profile: Profile,
    stack: Vec<Zone>,
    mark: Option<Instant>,
}

impl State {
    /// Charges the innermost open zone with the time since the last mark.
    fn charge_top(&mut self, now: Instant) {
        if let (Some(&top), Some(mark)) = (self.stack.last(), self.mark) {
            self.profile.seconds[top.index()] += (now - mark).as_secs_f64();
        }
    }
}

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static STATE: RefCell<State> = RefCell::new(State::default());
}

/// Turns zone timing on and off for the calling thread.
pub struct Profiler;

impl Profiler {
    /// Clears this thread's totals and starts timing its zones.
    pub fn start() {
        STATE.with(|s| *s.borrow_mut() = State::default());
        ON.with(|on| on.set(true));
    }

    /// Stops timing and returns what this thread measured since [`Profiler::start`] (an
    /// empty profile if it never started). Zones still open are charged up to now.
    pub fn finish() -> Profile {
        ON.with(|on| on.set(false));
        STATE.with(|s| {
            let mut s = s.borrow_mut();
            s.charge_top(Instant::now());
            std::mem::take(&mut *s).profile
        })
    }

    /// What this thread measured since [`Profiler::start`], timing going on (zones still
    /// open are charged up to now and keep running).
    pub fn snapshot() -> Profile {
        STATE.with(|s| {
            let mut s = s.borrow_mut();
            let now = Instant::now();
            s.charge_top(now);
            if s.mark.is_some() {
                s.mark = Some(now);
            }
            s.profile.clone()
        })
    }

    /// Whether this thread is timing.
    pub fn is_on() -> bool {
        ON.with(Cell::get)
    }
}

/// An open zone; it closes when dropped.
#[must_use = "a zone closes when its guard is dropped"]
pub struct ZoneGuard {
    open: bool,
}

impl Drop for ZoneGuard {
    fn drop(&mut self) {
        if self.open {
            STATE.with(|s| {
                let mut s = s.borrow_mut();
                let now = Instant::now();
                s.charge_top(now);
                if let Some(top) = s.stack.pop() {
                    s.profile.calls[top.index()] += 1;
                }
                s.mark = Some(now);
            });
        }
    }
}

/// Opens `zone` until the guard drops (a no-op while this thread is not timing).
pub fn zone(zone: Zone) -> ZoneGuard {
    if !Profiler::is_on() {
        return ZoneGuard { open: false };
    }
    STATE.with(|s| {
        let mut s = s.borrow_mut();
        let now = Instant::now();
        s.charge_top(now);
        s.stack.push(zone);
        s.mark = Some(now);
    });
    ZoneGuard { open: true }
}

/// Runs `f`, adding its duration to the GEMM total while this thread is timing.
pub fn time_gemm<T>(f: impl FnOnce() -> T) -> T {
    if !Profiler::is_on() {
        return f();
    }
    let t = Instant::now();
    let out = f();
    let dt = t.elapsed().as_secs_f64();
    STATE.with(|s| s.borrow_mut().profile.gemm_seconds += dt);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spin(seconds: f64) {
        let t = Instant::now();
        while t.elapsed().as_secs_f64() < seconds {
            std::hint::spin_loop();
        }
    }

    #[test]
    fn nested_zones_charge_self_time_only() {
        Profiler::start();
        let start = Instant::now();
        {
            let _outer = zone(Zone::Update);
            spin(0.004);
            {
                let _inner = zone(Zone::Critic);
                spin(0.012);
            }
            spin(0.004);
        }
        let wall = start.elapsed().as_secs_f64();
        let p = Profiler::finish();
        assert_eq!(p.calls(Zone::Update), 1);
        assert_eq!(p.calls(Zone::Critic), 1);
        // Spinning makes each interval at least as long as asked. The outer zone's self time
        // excludes the inner one's (≥ 12 ms), however long the thread was descheduled
        // meanwhile (bounds against the measured wall time, not against the asked spins).
        assert!(p.seconds(Zone::Critic) >= 0.012, "{p:?}");
        assert!(p.seconds(Zone::Update) >= 0.008, "{p:?}");
        assert!(
            p.seconds(Zone::Update) <= wall - 0.012,
            "{p:?}, wall {wall}"
        );
        assert!(p.total_seconds() <= wall, "{p:?}, wall {wall}");
        assert!(
            (p.total_seconds() - p.seconds(Zone::Update) - p.seconds(Zone::Critic)).abs() < 1e-12
        );
    }

    #[test]
    fn a_snapshot_keeps_timing_and_charges_each_interval_once() {
        Profiler::start();
        let t = Instant::now();
        let outer = zone(Zone::Critic);
        spin(0.004);
        let a = Profiler::snapshot();
        spin(0.004);
        drop(outer);
        let wall = t.elapsed().as_secs_f64();
        let b = Profiler::finish();
        assert!(a.seconds(Zone::Critic) >= 0.004, "{a:?}");
        assert_eq!(a.calls(Zone::Critic), 0, "still open at the snapshot");
        assert!(b.seconds(Zone::Critic) >= 0.008, "{b:?}");
        // Charged twice, the time before the snapshot would push the total past the wall.
        assert!(b.seconds(Zone::Critic) <= wall, "{b:?} over {wall} s");
        assert_eq!(b.calls(Zone::Critic), 1);
    }

    #[test]
    fn zones_are_free_and_empty_when_off() {
        {
            let _z = zone(Zone::Act);
            spin(0.001);
        }
        assert!(!Profiler::is_on());
        let p = Profiler::finish();
        assert_eq!(p, Profile::default());
    }

    #[test]
    fn finish_charges_open_zones_and_gemm_time_overlaps() {
        Profiler::start();
        let z = zone(Zone::Actor);
        time_gemm(|| spin(0.003));
        let p = Profiler::finish();
        drop(z);
        assert!(p.seconds(Zone::Actor) >= 0.003);
        assert!(p.gemm_seconds >= 0.003 && p.gemm_seconds <= p.seconds(Zone::Actor));
        assert_eq!(p.calls(Zone::Actor), 0, "still open when finished");
    }
}
