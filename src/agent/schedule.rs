//! RLHive's schedules (`hive/utils/schedule.py`), with their exact counting semantics.

use serde::{Deserialize, Serialize};

/// Off for the first `steps` calls of [`SwitchSchedule::update`], on afterwards
/// (RLHive `SwitchSchedule(False, True, steps)`: the DQN learns once more than
/// `min_replay_history` update calls have happened).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwitchSchedule {
    steps: u64,
    calls: u64,
}

impl SwitchSchedule {
    /// Flips after `steps` calls.
    pub fn new(steps: u64) -> Self {
        Self { steps, calls: 0 }
    }

    /// Counts one call and returns whether the schedule is now on.
    pub fn update(&mut self) -> bool {
        self.calls += 1;
        self.is_on()
    }

    /// Whether more than `steps` calls have happened.
    pub fn is_on(&self) -> bool {
        self.calls > self.steps
    }

    /// Calls so far.
    pub fn calls(&self) -> u64 {
        self.calls
    }
}

/// Linear interpolation from `init` to `end` over `steps` advances, then constant.
/// The k-th call of [`LinearSchedule::update`] returns
/// `init + (end − init)·min((k − 1)/steps, 1)` (e.g. ε = max(0.1, 1 − 0.9(k−1)/10000)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearSchedule {
    init: f64,
    end: f64,
    steps: u64,
    calls: u64,
}

impl LinearSchedule {
    /// A schedule from `init` to `end` over `steps` advances.
    pub fn new(init: f64, end: f64, steps: u64) -> Self {
        Self {
            init,
            end,
            steps: steps.max(1),
            calls: 0,
        }
    }

    /// Advances and returns the value.
    pub fn update(&mut self) -> f64 {
        self.calls += 1;
        let frac = ((self.calls - 1) as f64 / self.steps as f64).min(1.0);
        self.init + (self.end - self.init) * frac
    }
}

/// Fires on calls `P, 2P, 3P, …` of [`PeriodicSchedule::update`] (RLHive
/// `PeriodicSchedule(False, True, P)`, counted from the first call).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PeriodicSchedule {
    period: u64,
    calls: u64,
}

impl PeriodicSchedule {
    /// Fires every `period` calls.
    pub fn new(period: u64) -> Self {
        Self {
            period: period.max(1),
            calls: 0,
        }
    }

    /// Counts one call; true on multiples of the period.
    pub fn update(&mut self) -> bool {
        self.calls += 1;
        self.calls.is_multiple_of(self.period)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switch_turns_on_after_more_than_n_calls() {
        let mut s = SwitchSchedule::new(512);
        let on: Vec<bool> = (0..514).map(|_| s.update()).collect();
        assert!(!on[511], "call 512 is still off");
        assert!(on[512], "call 513 is on");
    }

    #[test]
    fn linear_epsilon_matches_the_rlhive_values() {
        let mut e = LinearSchedule::new(1.0, 0.1, 10_000);
        assert_eq!(e.update(), 1.0);
        assert!((e.update() - (1.0 - 0.9 / 10_000.0)).abs() < 1e-12);
        for _ in 0..20_000 {
            e.update();
        }
        assert!((e.update() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn periodic_fires_on_multiples() {
        let mut p = PeriodicSchedule::new(500);
        let fired: Vec<u64> = (1..=1500).filter(|_| p.update()).collect();
        assert_eq!(fired.len(), 3);
        let mut p = PeriodicSchedule::new(500);
        let idx: Vec<usize> = (1..=1500).filter(|_| p.update()).collect();
        assert_eq!(idx, vec![500, 1000, 1500]);
    }
}
