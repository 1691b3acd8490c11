//! The records a run produces.

use crate::env::{Direction, EpisodeEnd};
use serde::{Deserialize, Serialize};

/// One deployed-policy evaluation (`run_testing` in `risc/runners/single_agent_runner.py`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Train step after which it ran (`train_steps + 1` for the final one).
    pub step: u64,
    /// Fraction of episodes that reached the goal at any step.
    pub success: f64,
    /// Mean undiscounted env return.
    pub ret: f64,
    /// Success fraction over one episode from every free cell, with `eval_every_state`
    /// (4rooms only, the original's `eval_every`); `None`, an empty CSV cell, otherwise.
    pub success_all_states: Option<f64>,
}

impl EvalRecord {
    /// CSV header.
    pub const HEADER: &'static str = "step,success,return,success_all_states\n";

    /// One CSV line.
    pub fn csv(&self) -> String {
        let all = self
            .success_all_states
            .map_or(String::new(), |v| v.to_string());
        format!("{},{},{},{}\n", self.step, self.success, self.ret, all)
    }
}

/// The end of one phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseRecord {
    /// Train step (1-based) of the phase's last transition.
    pub step: u64,
    /// Which controller acted.
    pub direction: Direction,
    /// Steps in the phase.
    pub length: u32,
    /// How it ended.
    pub end: EpisodeEnd,
    /// The switcher's success probability at the last step, if it computed one.
    pub success_prob: Option<f32>,
}

impl PhaseRecord {
    /// CSV header.
    pub const HEADER: &'static str = "step,direction,length,end,success_prob\n";

    /// One CSV line.
    pub fn csv(&self) -> String {
        let p = self.success_prob.map_or(String::new(), |v| v.to_string());
        format!(
            "{},{},{},{},{}\n",
            self.step,
            self.direction.as_str(),
            self.length,
            self.end.as_str(),
            p
        )
    }
}

/// The Figure 3 data at one step: per-cell maps over the 260 free cells (row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig3Record {
    /// Train step.
    pub step: u64,
    /// `(x, y)` of each entry of the maps, in order (only in the first record).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub cells: Option<Vec<(u8, u8)>>,
    /// Forward agent's `max_a Q(s_xy ⊕ g_F, a)`.
    pub q_forward: Vec<f32>,
    /// Forward agent's success probability `max_a S(s_xy ⊕ g_F, a)`.
    pub success_forward: Vec<f32>,
    /// Backward agent's `max_a Q(s_xy ⊕ g_B, a)` (empty without a backward agent).
    pub q_backward: Vec<f32>,
    /// Counts of forward-phase next states over the last `visitation_window` forward
    /// transitions.
    pub visitation_local: Vec<u32>,
    /// Counts of all next states since the start of training.
    pub visitation_global: Vec<u64>,
    /// Mean over the same forward transitions of `|max_a Q(s,g) − γ^d| / γ^d` in percent
    /// (`d` the shortest distance from `s` to the goal; the paper's Fig. 3 bottom).
    pub optimal_q_gap_pct: Option<f64>,
}

/// Wall-clock measurements (the only non-deterministic part of a summary).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall seconds of this process's training (resumed runs: since the resume).
    pub wall_seconds: f64,
    /// CPU seconds (user + system) of this process.
    pub cpu_seconds: f64,
    /// Env steps per wall second.
    pub env_steps_per_second: f64,
    /// Gradient steps (Q and success counted once per batch) per wall second.
    pub updates_per_second: f64,
    /// CPU milliseconds per env step.
    pub cpu_ms_per_step: f64,
    /// Peak resident memory in MB (`VmHWM`).
    pub peak_rss_mb: f64,
    /// Wall seconds of this process spent writing `tb/` (part of `wall_seconds`; 0 with
    /// `tensorboard = false`).
    #[serde(default)]
    pub tensorboard_seconds: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Task.
    pub env: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Train steps done.
    pub steps: u64,
    /// Success of the final evaluation.
    pub final_eval_success: f64,
    /// Return of the final evaluation.
    pub final_eval_return: f64,
    /// Mean success of the last 5 evaluations (the paper's per-seed score).
    pub last5_eval_success: f64,
    /// Mean return of the last 5 evaluations.
    pub last5_eval_return: f64,
    /// Area under the eval-success curve divided by the step span (mean success).
    pub eval_success_auc: f64,
    /// Phases that ended.
    pub phases: u64,
    /// Phase ends by switching.
    pub switches: u64,
    /// Forward phases that reached the goal.
    pub forward_successes: u64,
    /// Backward phases that reached the start.
    pub backward_successes: u64,
    /// Env resets during training (episodic oracle; EARL interventions).
    pub resets: u64,
    /// Interventions: env resets at the `train_horizon` (EARL's `num_interventions`;
    /// 0 for 4rooms).
    #[serde(default)]
    pub num_interventions: u64,
    /// Gradient steps taken (summed over agents).
    pub updates: u64,
    /// The walker's falls and motor shutdowns (Minitaur2D only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walker: Option<WalkerDiagnostics>,
    /// The baselines' own diagnostics (MEDAL, VaPRL, R3L only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<BaselineDiagnostics>,
    /// Wall-clock fields; excluded from determinism checks.
    pub timing: Timing,
}

/// What the baselines report of their own machinery at the end of a run: MEDAL's
/// discriminator, R3L's novelty model, VaPRL's curriculum.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BaselineDiagnostics {
    /// MEDAL: the discriminator's accuracy on its last batch (before mixup).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discriminator_accuracy: Option<f64>,
    /// R3L: the mean RND novelty of the predictor's last batch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_novelty: Option<f64>,
    /// MEDAL, R3L: gradient steps of the discriminator or the predictor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_steps: Option<u64>,
    /// VaPRL: the last subgoal's distance to the initial states, in demo timesteps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subgoal_distance: Option<u32>,
    /// VaPRL: the mean subgoal distance over the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_subgoal_distance: Option<f64>,
    /// VaPRL: the share of subgoal picks where some demo state's value reached `ε` (the
    /// others fell back to a demonstration's end, at the goal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qualified_subgoal_share: Option<f64>,
    /// VaPRL: the largest success value `V(s, g*)` among the last pick's candidate demo
    /// states (below `ε` when nothing qualified).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subgoal_max_value: Option<f64>,
    /// VaPRL: the mean of that over every pick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_subgoal_max_value: Option<f64>,
}

/// The walker's diagnostics (Minitaur2D): falls and overheat shutdowns are absorbing until
/// the next intervention, so how much of a run they take is part of its story.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WalkerDiagnostics {
    /// Fraction of train steps that ended fallen by EARL's `is_fallen` (tilted past
    /// cos φ < 0.85 or base y < 0.13; a crouch counts).
    pub fallen_fraction: f64,
    /// Fraction of train steps that ended on its back (cos φ < 0), which it cannot get up
    /// from.
    pub flipped_fraction: f64,
    /// Motors the overheat protection shut down in the train env (each stays off until the
    /// next intervention).
    pub motor_shutdowns: u64,
}
