//! `SuccessProbabilityGoalSwitcher` (`risc/agents/goal_generators.py`): switch with hazard
//! `h_t = p(s_{t−1}, g)·(1 − βᵗ)` for `t ≥ m`, in a proportion ζ of phases (or, in the
//! original code's per-step semantics, with the hazard thinned by ζ at every step).

use crate::config::{SwitcherConfig, ZetaGate};
use crate::env::Direction;
use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// The RISC switcher with its own random stream and per-phase gate.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RiscSwitcher {
    beta: f64,
    minimum_steps: u32,
    zeta: f64,
    gate_mode: ZetaGate,
    switch_on_forward: bool,
    switch_on_backward: bool,
    gate: Option<bool>,
    rng: Rng,
}

impl RiscSwitcher {
    /// A switcher from the config and its stream.
    pub fn new(cfg: &SwitcherConfig, rng: Rng) -> Self {
        Self {
            beta: cfg.conservative_factor,
            minimum_steps: cfg.minimum_steps,
            zeta: cfg.trajectory_proportion,
            gate_mode: cfg.zeta_gate,
            switch_on_forward: cfg.switch_on_forward,
            switch_on_backward: cfg.switch_on_backward,
            gate: None,
            rng,
        }
    }

    /// Forgets the phase's gate (call when a phase ends).
    pub fn new_phase(&mut self) {
        self.gate = None;
    }

    /// The hazard `p·(1 − βᵗ)` at phase step `t` (before the ζ gate).
    pub fn hazard(&self, t: u32, p: f32) -> f64 {
        f64::from(p) * (1.0 - self.beta.powi(t as i32))
    }

    /// Decides a switch at phase step `t` (already incremented by the act) given the
    /// success probability `p` of the acting agent on the **pre-action** state.
    ///
    /// Random draws: nothing when switching is not allowed (direction off or `t < m`);
    /// otherwise the gate `u₁ < ζ` (once per phase, or every step for `per_step`), then
    /// `u₂ < h_t` only if the gate is open.
    pub fn should_switch(&mut self, direction: Direction, t: u32, p: f32) -> bool {
        let allowed = match direction {
            Direction::Forward => self.switch_on_forward,
            Direction::Backward => self.switch_on_backward,
        };
        if !allowed || t < self.minimum_steps {
            return false;
        }
        let gate = match (self.gate_mode, self.gate) {
            (ZetaGate::PerPhase, Some(g)) => g,
            _ => {
                let g = self.rng.random::<f64>() < self.zeta;
                if self.gate_mode == ZetaGate::PerPhase {
                    self.gate = Some(g);
                }
                g
            }
        };
        if !gate {
            return false;
        }
        self.rng.random::<f64>() < self.hazard(t, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SeedStream;

    fn switcher(f: impl FnOnce(&mut SwitcherConfig)) -> RiscSwitcher {
        let mut cfg = SwitcherConfig::default();
        f(&mut cfg);
        RiscSwitcher::new(&cfg, SeedStream::new(0).rng("switcher"))
    }

    #[test]
    fn decision_table() {
        // p = 1 and β = 0: the hazard is 1, so the switch happens iff it is allowed.
        let mut s = switcher(|c| {
            c.conservative_factor = 0.0;
            c.minimum_steps = 5;
        });
        assert!(!s.should_switch(Direction::Forward, 4, 1.0), "t < m");
        assert!(s.should_switch(Direction::Forward, 5, 1.0), "t = m");
        assert!(!s.should_switch(Direction::Forward, 10, 0.0), "p = 0");
        let mut s = switcher(|c| {
            c.conservative_factor = 0.0;
            c.switch_on_backward = false;
        });
        assert!(
            !s.should_switch(Direction::Backward, 50, 1.0),
            "backward off"
        );
        assert!(s.should_switch(Direction::Forward, 50, 1.0));
        // ζ = 0 never switches, in either gate mode.
        for gate in [ZetaGate::PerPhase, ZetaGate::PerStep] {
            let mut s = switcher(|c| {
                c.conservative_factor = 0.0;
                c.trajectory_proportion = 0.0;
                c.zeta_gate = gate;
            });
            assert!((1..100).all(|t| !s.should_switch(Direction::Forward, t, 1.0)));
        }
    }

    #[test]
    fn hazard_follows_the_conservative_factor() {
        let s = switcher(|_| {});
        assert!((s.hazard(1, 1.0) - 0.05).abs() < 1e-12);
        assert!((s.hazard(10, 1.0) - (1.0 - 0.95f64.powi(10))).abs() < 1e-12);
        assert!((s.hazard(50, 0.5) - 0.5 * (1.0 - 0.95f64.powi(50))).abs() < 1e-12);
    }

    #[test]
    fn per_phase_gate_keeps_a_proportion_zeta_of_phases() {
        // With hazard 1 and ζ = 0.3, a gated-open phase switches at its first step and a
        // closed one never does; per step, every phase switches within a few steps.
        let (mut open, mut closed) = (0, 0);
        let mut s = switcher(|c| {
            c.conservative_factor = 0.0;
            c.trajectory_proportion = 0.3;
        });
        for _ in 0..4000 {
            if s.should_switch(Direction::Forward, 1, 1.0) {
                open += 1;
            } else {
                assert!((2..20).all(|t| !s.should_switch(Direction::Forward, t, 1.0)));
                closed += 1;
            }
            s.new_phase();
        }
        let frac = f64::from(open) / f64::from(open + closed);
        assert!((frac - 0.3).abs() < 0.03, "{frac}");
        let mut s = switcher(|c| {
            c.conservative_factor = 0.0;
            c.trajectory_proportion = 0.3;
            c.zeta_gate = ZetaGate::PerStep;
        });
        let never = (0..2000)
            .filter(|_| {
                let sw = (1..50).any(|t| s.should_switch(Direction::Forward, t, 1.0));
                s.new_phase();
                !sw
            })
            .count();
        assert!(
            never < 5,
            "per-step gating lets (almost) every phase switch: {never}"
        );
    }
}
