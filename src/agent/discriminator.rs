//! [`Discriminator`]: MEDAL's state classifier and the backward reward it gives.
//!
//! MEDAL (Sharma, Ahmad, Finn, "A State-Distribution Matching Approach to Non-Episodic
//! Reinforcement Learning", ICML 2022, §4 and Algorithm 1; code `architsharma97/medal`,
//! `agents.py: MEDALBackwardAgent`, `medal.py: Workspace.train`, `cfgs/medal.yaml`) trains
//! the backward controller to reach states that a classifier `D` cannot tell from the
//! forward demonstrations' states:
//! - `D(s) = Linear(128) → ReLU → Linear(1)` on the state, trained with binary
//!   cross-entropy on `σ(D)`: the forward demos' states are positives (a buffer of at most
//!   `positive_buffer_size`), the states the backward controller visited are negatives,
//!   `batch_size / 2` of each per step (drawn without replacement within a batch), with
//!   mixup (`λ ~ Beta(1, 1)` per sample, mixed with a random permutation of the batch,
//!   inputs and labels alike); Adam at `discriminator_lr`; one step every
//!   `train_interval` env steps once the seed frames are over.
//! - The backward reward of a sampled transition is `−log(1 − σ(D(s′)) + ε)`, computed from
//!   the *current* `D` whenever a batch is drawn (never stored).
//!
//! Where ours differs (README, Deviations): `D` reads the state without the goal (the
//! original reads the whole observation `s ⊕ g`, whose goal half carries no information
//! about the state distribution), and its layers start from PyTorch's default
//! initialisation drawn from our own stream.

use super::sac::mlp::ensure;
use super::sac::{Mlp, MlpCache};
use crate::error::{Error, Result};
use crate::nn::Adam;
use crate::nn::init::pytorch_default;
use crate::replay::CircularReplay;
use crate::seed::Rng;
use rand::Rng as _;
use rand::seq::index;
use serde::{Deserialize, Serialize};

/// MEDAL's settings (the `[medal]` table; defaults from `cfgs/medal.yaml` and
/// `agents.py`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MedalConfig {
    /// Hidden width of `D` (default 128, `discrim_hidden_size`).
    pub discriminator_hidden: usize,
    /// Adam learning rate of `D` (default 3e-4, `discrim_lr`).
    pub discriminator_lr: f32,
    /// States per `D` step, half positives, half negatives (default 800).
    pub batch_size: usize,
    /// Env steps between `D` steps (default 10, `train_interval`).
    pub train_interval: u64,
    /// `D` steps each time (default 1, `train_steps_per_iteration`).
    pub train_steps_per_iteration: usize,
    /// Most positive (forward-demo) states kept (default 100 000).
    pub positive_buffer_size: usize,
    /// Most negative (backward-visited) states kept (default 10 000 000).
    pub negative_buffer_size: usize,
    /// Mixup of `D`'s inputs and labels (default true).
    pub mixup: bool,
    /// `ε` of the reward `−log(1 − σ(D(s′)) + ε)` (default 1e-10, `discrim_eps`).
    pub reward_eps: f32,
}

impl Default for MedalConfig {
    fn default() -> Self {
        Self {
            discriminator_hidden: 128,
            discriminator_lr: 3e-4,
            batch_size: 800,
            train_interval: 10,
            train_steps_per_iteration: 1,
            positive_buffer_size: 100_000,
            negative_buffer_size: 10_000_000,
            mixup: true,
            reward_eps: 1e-10,
        }
    }
}

impl MedalConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first offending key (`medal.<field>`).
    pub fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("medal.discriminator_hidden", self.discriminator_hidden),
            (
                "medal.train_steps_per_iteration",
                self.train_steps_per_iteration,
            ),
            ("medal.positive_buffer_size", self.positive_buffer_size),
            ("medal.negative_buffer_size", self.negative_buffer_size),
        ] {
            if v == 0 {
                return Err(Error::config(key, v, "a positive integer"));
            }
        }
        if self.batch_size < 2 || !self.batch_size.is_multiple_of(2) {
            return Err(Error::config(
                "medal.batch_size",
                self.batch_size,
                "an even number of at least 2 (half positives, half negatives)",
            ));
        }
        if self.train_interval == 0 {
            return Err(Error::config(
                "medal.train_interval",
                self.train_interval,
                "a positive number of env steps",
            ));
        }
        if !(self.discriminator_lr > 0.0 && self.discriminator_lr.is_finite()) {
            return Err(Error::config(
                "medal.discriminator_lr",
                self.discriminator_lr,
                "a positive number",
            ));
        }
        if !(self.reward_eps > 0.0 && self.reward_eps < 1.0) {
            return Err(Error::config(
                "medal.reward_eps",
                self.reward_eps,
                "a number in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// PyTorch's default initialisation of every layer of `mlp`.
pub(super) fn init_pytorch(mlp: &Mlp, params: &mut [f32], rng: &mut Rng) {
    for l in &mlp.layers {
        let n = l.out_dim * l.in_dim;
        let (w, b) = params[l.offset..l.offset + l.num_params()].split_at_mut(n);
        pytorch_default(w, b, l.in_dim, rng);
    }
}

/// Scratch of one discriminator pass (never serialised).
#[derive(Clone, Debug, Default)]
struct Scratch {
    x: Vec<f32>,
    labels: Vec<f32>,
    dy: Vec<f32>,
    grads: Vec<f32>,
    cache: MlpCache,
}

/// MEDAL's classifier of demo states against backward-visited states.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Discriminator {
    config: MedalConfig,
    net: Mlp,
    params: Vec<f32>,
    adam: Adam,
    positives: Vec<Vec<f32>>,
    negatives: CircularReplay<Vec<f32>>,
    rng: Rng,
    steps: u64,
    last_accuracy: Option<f64>,
    #[serde(skip)]
    scratch: Scratch,
}

impl Discriminator {
    /// A fresh classifier of states of width `state_dim`, with `positives` (the forward
    /// demos' states; the last `positive_buffer_size` are kept) and its random stream.
    ///
    /// # Errors
    /// [`Error::Config`] if `config` is out of range or there are no positives.
    pub fn new(
        config: &MedalConfig,
        state_dim: usize,
        mut positives: Vec<Vec<f32>>,
        mut rng: Rng,
    ) -> Result<Self> {
        config.validate()?;
        if positives.is_empty() {
            return Err(Error::config(
                "use_demo",
                "no forward demonstration states",
                "forward demos: MEDAL's discriminator needs their states as positives",
            ));
        }
        let excess = positives.len().saturating_sub(config.positive_buffer_size);
        positives.drain(..excess);
        let net = Mlp::new(state_dim, &[config.discriminator_hidden, 1], false, 0);
        let mut params = vec![0.0; net.num_params()];
        init_pytorch(&net, &mut params, &mut rng);
        Ok(Self {
            adam: Adam::new(config.discriminator_lr, params.len()),
            negatives: CircularReplay::new(config.negative_buffer_size),
            config: config.clone(),
            net,
            params,
            positives,
            rng,
            steps: 0,
            last_accuracy: None,
            scratch: Scratch::default(),
        })
    }

    /// Records a state the backward controller visited (a negative).
    pub fn add_negative(&mut self, state: &[f32]) {
        self.negatives.add(state[..self.net.in_dim()].to_vec());
    }

    /// Gradient steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Accuracy of the last step's batch before mixing (`D > 0` on positives, `≤ 0` on
    /// negatives); `None` before the first step.
    pub fn accuracy(&self) -> Option<f64> {
        self.last_accuracy
    }

    /// `D(s)` (the logit) for `batch` states `[batch, state]`.
    pub fn logits(&mut self, states: &[f32], batch: usize) -> Vec<f32> {
        let mut sc = std::mem::take(&mut self.scratch);
        self.net.forward(&self.params, states, batch, &mut sc.cache);
        let out = self.net.output(states, batch, &sc.cache).to_vec();
        self.scratch = sc;
        out
    }

    /// MEDAL's backward reward `−log(1 − σ(D(s)) + ε)` of `batch` states, written into
    /// `out[..batch]`.
    pub fn rewards(&mut self, states: &[f32], batch: usize, out: &mut [f32]) {
        let eps = self.config.reward_eps;
        for (r, z) in out.iter_mut().zip(self.logits(states, batch)) {
            *r = -(1.0 - sigmoid(z) + eps).ln();
        }
    }

    /// One `D` step per `train_steps_per_iteration` at env step `step`, when `step` is a
    /// multiple of `train_interval`, learning has started and a negative exists; whether
    /// it stepped.
    pub fn maybe_train(&mut self, step: u64, learning: bool) -> bool {
        if !learning
            || !step.is_multiple_of(self.config.train_interval)
            || self.negatives.is_empty()
        {
            return false;
        }
        for _ in 0..self.config.train_steps_per_iteration {
            self.train_step();
        }
        true
    }

    /// Fills the scratch batch: positives then negatives, each drawn without replacement
    /// (with replacement when a buffer is smaller than half a batch).
    fn draw_batch(&mut self, sc: &mut Scratch) -> usize {
        let half = self.config.batch_size / 2;
        let d = self.net.in_dim();
        let x = ensure(&mut sc.x, 2 * half * d);
        let pick = |rng: &mut Rng, len: usize| -> Vec<usize> {
            if len >= half {
                index::sample(rng, len, half).into_vec()
            } else {
                (0..half).map(|_| rng.random_range(0..len)).collect()
            }
        };
        for (b, i) in pick(&mut self.rng, self.positives.len())
            .into_iter()
            .enumerate()
        {
            x[b * d..(b + 1) * d].copy_from_slice(&self.positives[i]);
        }
        let items = self.negatives.items();
        for (b, i) in pick(&mut self.rng, items.len()).into_iter().enumerate() {
            x[(half + b) * d..(half + b + 1) * d].copy_from_slice(&items[i]);
        }
        let labels = ensure(&mut sc.labels, 2 * half);
        labels[..half].fill(1.0);
        labels[half..].fill(0.0);
        2 * half
    }

    /// Mixup: `x ← λx + (1 − λ)x_π`, `y ← λy + (1 − λ)y_π`, `λ ~ Beta(1, 1) = U(0, 1)`.
    fn mixup(&mut self, sc: &mut Scratch, n: usize) {
        let d = self.net.in_dim();
        let lambdas: Vec<f32> = (0..n).map(|_| self.rng.random::<f32>()).collect();
        let mut perm: Vec<usize> = (0..n).collect();
        rand::seq::SliceRandom::shuffle(&mut perm[..], &mut self.rng);
        let (x0, y0) = (sc.x[..n * d].to_vec(), sc.labels[..n].to_vec());
        for (b, (&l, &p)) in lambdas.iter().zip(&perm).enumerate() {
            for k in 0..d {
                sc.x[b * d + k] = l * x0[b * d + k] + (1.0 - l) * x0[p * d + k];
            }
            sc.labels[b] = l * y0[b] + (1.0 - l) * y0[p];
        }
    }

    /// One BCE step on a fresh batch.
    fn train_step(&mut self) {
        let mut sc = std::mem::take(&mut self.scratch);
        let n = self.draw_batch(&mut sc);
        let logits = self.logits(&sc.x[..n * self.net.in_dim()], n);
        let half = n / 2;
        let correct = logits[..half].iter().filter(|&&z| z > 0.0).count()
            + logits[half..].iter().filter(|&&z| z <= 0.0).count();
        self.last_accuracy = Some(correct as f64 / n as f64);
        if self.config.mixup {
            self.mixup(&mut sc, n);
        }
        let d = self.net.in_dim();
        self.net
            .forward(&self.params, &sc.x[..n * d], n, &mut sc.cache);
        let z = self.net.output(&sc.x, n, &sc.cache).to_vec();
        // d BCE(σ(z), y) / dz = (σ(z) − y) / n, the mean over the batch.
        let dy = ensure(&mut sc.dy, n);
        for ((g, &zi), &y) in dy.iter_mut().zip(&z).zip(&sc.labels[..n]) {
            *g = (sigmoid(zi) - y) / n as f32;
        }
        let grads = ensure(&mut sc.grads, self.params.len());
        grads.fill(0.0);
        self.net.backward(
            &self.params,
            &sc.x[..n * d],
            dy,
            n,
            &mut sc.cache,
            grads,
            None,
        );
        self.adam.step(&mut self.params, grads);
        self.steps += 1;
        self.scratch = sc;
    }
}

fn sigmoid(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SeedStream;

    fn gaussian_states(rng: &mut Rng, centre: f32, n: usize) -> Vec<Vec<f32>> {
        (0..n)
            .map(|_| vec![centre + 0.1 * (rng.random::<f32>() - 0.5)])
            .collect()
    }

    /// On a 1-D toy problem `D` separates two state distributions, and the reward rises
    /// towards the demo states.
    #[test]
    fn separates_two_state_distributions_and_rewards_the_demo_side() {
        let seeds = SeedStream::new(3);
        let mut data = seeds.rng("data");
        let positives = gaussian_states(&mut data, 0.8, 500);
        let cfg = MedalConfig {
            batch_size: 200,
            discriminator_lr: 3e-3,
            ..MedalConfig::default()
        };
        let mut d = Discriminator::new(&cfg, 1, positives, seeds.rng("d")).expect("valid");
        for s in gaussian_states(&mut data, -0.8, 500) {
            d.add_negative(&s);
        }
        for step in 1..=3000 {
            d.maybe_train(step, true);
        }
        assert_eq!(d.steps(), 300);
        assert!(d.accuracy().expect("trained") > 0.97, "{:?}", d.accuracy());
        let xs: Vec<f32> = (0..9).map(|i| -0.8 + 0.2 * i as f32).collect();
        let mut r = vec![0.0; xs.len()];
        d.rewards(&xs, xs.len(), &mut r);
        assert!(r.windows(2).all(|w| w[1] >= w[0] - 1e-4), "{r:?}");
        assert!(r[8] > 1.0 && r[0] < 0.1, "{r:?}");
    }

    #[test]
    fn bad_settings_name_their_key() {
        let e = MedalConfig {
            batch_size: 3,
            ..MedalConfig::default()
        }
        .validate()
        .expect_err("odd batch");
        assert!(e.to_string().contains("medal.batch_size"), "{e}");
        let r = Discriminator::new(
            &MedalConfig::default(),
            1,
            Vec::new(),
            SeedStream::new(0).rng("d"),
        );
        assert!(r.expect_err("no demos").to_string().contains("use_demo"));
    }
}
