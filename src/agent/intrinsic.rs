//! [`Intrinsic`]: a backward controller's own reward, in place of the task's (MEDAL's
//! discriminator, R3L's novelty), computed whenever its SAC batch is drawn.

use super::discriminator::Discriminator;
use super::novelty::Novelty;
use serde::{Deserialize, Serialize};

/// What a method's backward reward is made of, and the model behind it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Intrinsic {
    /// MEDAL: `−log(1 − σ(D(s′)) + ε)`.
    Discriminator(Discriminator),
    /// R3L: the normalised RND novelty of `s′`.
    Novelty(Novelty),
}

/// What a run reports of its intrinsic reward model (`summary.json`'s `baseline`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntrinsicDiagnostics {
    /// MEDAL: the discriminator's accuracy on its last batch before mixup.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discriminator_accuracy: Option<f64>,
    /// R3L: the mean novelty of the predictor's last batch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_novelty: Option<f64>,
    /// Gradient steps of the discriminator or the predictor.
    pub model_steps: u64,
}

impl Intrinsic {
    /// Overwrites `rewards[..batch]` with the reward of the next states `next_states`
    /// `[batch, state]`.
    pub fn rewards(&mut self, next_states: &[f32], batch: usize, rewards: &mut [f32]) {
        match self {
            Intrinsic::Discriminator(d) => d.rewards(next_states, batch, rewards),
            Intrinsic::Novelty(n) => n.rewards(next_states, batch, rewards),
        }
    }

    /// After env step `step` reached `state`; `acting` says whether this agent acted.
    /// MEDAL keeps the backward controller's states as negatives and trains `D` every
    /// `train_interval` steps; R3L keeps every state and trains its predictor every step.
    /// Nothing happens until `learning`.
    pub fn after_env_step(&mut self, step: u64, state: &[f32], acting: bool, learning: bool) {
        match self {
            Intrinsic::Discriminator(d) => {
                if acting {
                    d.add_negative(state);
                }
                d.maybe_train(step, learning);
            }
            Intrinsic::Novelty(n) => {
                n.add_state(state);
                n.maybe_train(learning);
            }
        }
    }

    /// The model's diagnostics.
    pub fn diagnostics(&self) -> IntrinsicDiagnostics {
        match self {
            Intrinsic::Discriminator(d) => IntrinsicDiagnostics {
                discriminator_accuracy: d.accuracy(),
                mean_novelty: None,
                model_steps: d.steps(),
            },
            Intrinsic::Novelty(n) => IntrinsicDiagnostics {
                discriminator_accuracy: None,
                mean_novelty: n.mean_novelty(),
                model_steps: n.steps(),
            },
        }
    }
}
