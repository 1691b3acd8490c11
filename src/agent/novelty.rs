//! [`Novelty`]: R3L's state novelty by random network distillation, the reward of its
//! perturbation controller.
//!
//! R3L (Zhu, Yu, Gupta, Shah, Hartikainen, Singh, Kumar, Levine, "The Ingredients of
//! Real-World Robotic Reinforcement Learning", ICLR 2020, §5 "perturbation controller")
//! trains a backward ("perturbation") controller to maximise the novelty of the states it
//! reaches, measured by random network distillation (Burda, Edwards, Storkey, Klimov,
//! "Exploration by Random Network Distillation", ICLR 2019): a fixed random target
//! network `f` and a predictor `f̂` trained to match it on the states visited; the
//! novelty of `s` is `‖f̂(ŝ) − f(ŝ)‖² / k` over the `k` outputs, where `ŝ` is `s`
//! normalised by the running mean and standard deviation of visited states and clipped to
//! `[−5, 5]` (RND's observation normalisation). No public code of R3L exists; EARL's
//! description of its R3L baseline (Sharma et al. 2022, App. "R3L") gives the task reward
//! to the forward controller, so there is no VICE classifier.
//!
//! Our reading, where the papers leave a choice (README, Deviations):
//! - every visited state (either controller's) enters the novelty buffer and the running
//!   statistics; each env step, once learning, the predictor takes one Adam step on
//!   `batch_size` states drawn from that buffer;
//! - the reward is the novelty divided by the running standard deviation of the novelty
//!   of the states trained on (RND's intrinsic-reward normalisation), times
//!   `reward_scale`, computed from the current predictor whenever the perturbation
//!   controller's batch is drawn.

use super::discriminator::init_pytorch;
use super::sac::mlp::ensure;
use super::sac::{Mlp, MlpCache};
use crate::error::{Error, Result};
use crate::nn::Adam;
use crate::replay::CircularReplay;
use crate::seed::Rng;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// R3L's settings (the `[r3l]` table; our defaults, see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct R3lConfig {
    /// Hidden widths of the target and predictor networks (default `[256, 256]`).
    pub hidden_units: Vec<usize>,
    /// Output width `k` of both networks (default 64).
    pub output_dim: usize,
    /// Adam learning rate of the predictor (default 1e-4, RND's).
    pub predictor_lr: f32,
    /// States per predictor step (default 256).
    pub batch_size: usize,
    /// Most visited states kept for the predictor (default 1 000 000).
    pub buffer_size: usize,
    /// Multiplier of the normalised novelty reward (default 1).
    pub reward_scale: f32,
}

impl Default for R3lConfig {
    fn default() -> Self {
        Self {
            hidden_units: vec![256, 256],
            output_dim: 64,
            predictor_lr: 1e-4,
            batch_size: 256,
            buffer_size: 1_000_000,
            reward_scale: 1.0,
        }
    }
}

impl R3lConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first offending key (`r3l.<field>`).
    pub fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("r3l.output_dim", self.output_dim),
            ("r3l.batch_size", self.batch_size),
            ("r3l.buffer_size", self.buffer_size),
        ] {
            if v == 0 {
                return Err(Error::config(key, v, "a positive integer"));
            }
        }
        if self.hidden_units.contains(&0) {
            return Err(Error::config(
                "r3l.hidden_units",
                0,
                "positive layer widths",
            ));
        }
        if !(self.predictor_lr > 0.0 && self.predictor_lr.is_finite()) {
            return Err(Error::config(
                "r3l.predictor_lr",
                self.predictor_lr,
                "a positive number",
            ));
        }
        if !(self.reward_scale > 0.0 && self.reward_scale.is_finite()) {
            return Err(Error::config(
                "r3l.reward_scale",
                self.reward_scale,
                "a positive number",
            ));
        }
        Ok(())
    }
}

/// Welford's running mean and variance, per feature.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Running {
    n: u64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Running {
    fn new(d: usize) -> Self {
        Self {
            n: 0,
            mean: vec![0.0; d],
            m2: vec![0.0; d],
        }
    }

    fn add(&mut self, x: &[f32]) {
        self.n += 1;
        let n = self.n as f64;
        for ((m, m2), &v) in self.mean.iter_mut().zip(&mut self.m2).zip(x) {
            let v = f64::from(v);
            let delta = v - *m;
            *m += delta / n;
            *m2 += delta * (v - *m);
        }
    }

    fn std(&self, k: usize) -> f64 {
        if self.n < 2 {
            return 1.0;
        }
        (self.m2[k] / (self.n - 1) as f64).sqrt().max(1e-4)
    }
}

/// Scratch of one pass (never serialised).
#[derive(Clone, Debug, Default)]
struct Scratch {
    x: Vec<f32>,
    target: Vec<f32>,
    dy: Vec<f32>,
    grads: Vec<f32>,
    cache: MlpCache,
}

/// Random network distillation over states.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Novelty {
    config: R3lConfig,
    net: Mlp,
    target_params: Vec<f32>,
    params: Vec<f32>,
    adam: Adam,
    states: CircularReplay<Vec<f32>>,
    stats: Running,
    novelty_stats: Running,
    rng: Rng,
    steps: u64,
    last_mean: Option<f64>,
    #[serde(skip)]
    scratch: Scratch,
}

impl Novelty {
    /// Fresh target and predictor networks on states of width `state_dim`.
    ///
    /// # Errors
    /// [`Error::Config`] if `config` is out of range.
    pub fn new(config: &R3lConfig, state_dim: usize, mut rng: Rng) -> Result<Self> {
        config.validate()?;
        let mut sizes = config.hidden_units.clone();
        sizes.push(config.output_dim);
        let net = Mlp::new(state_dim, &sizes, false, 0);
        let mut target_params = vec![0.0; net.num_params()];
        init_pytorch(&net, &mut target_params, &mut rng);
        let mut params = vec![0.0; net.num_params()];
        init_pytorch(&net, &mut params, &mut rng);
        Ok(Self {
            adam: Adam::new(config.predictor_lr, params.len()),
            states: CircularReplay::new(config.buffer_size),
            stats: Running::new(state_dim),
            novelty_stats: Running::new(1),
            config: config.clone(),
            net,
            target_params,
            params,
            rng,
            steps: 0,
            last_mean: None,
            scratch: Scratch::default(),
        })
    }

    /// Predictor steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Mean novelty of the last predictor step's batch (before the step); `None` before
    /// the first.
    pub fn mean_novelty(&self) -> Option<f64> {
        self.last_mean
    }

    /// Records a visited state (both controllers').
    pub fn add_state(&mut self, state: &[f32]) {
        let s = &state[..self.net.in_dim()];
        self.stats.add(s);
        self.states.add(s.to_vec());
    }

    /// Writes the normalised, clipped states of `states` `[batch, state]` into `x`.
    fn normalise_into(&self, states: &[f32], batch: usize, x: &mut Vec<f32>) {
        let d = self.net.in_dim();
        let x = ensure(x, batch * d);
        for (i, (v, &s)) in x.iter_mut().zip(&states[..batch * d]).enumerate() {
            let k = i % d;
            let z = (f64::from(s) - self.stats.mean[k]) / self.stats.std(k);
            *v = z.clamp(-5.0, 5.0) as f32;
        }
    }

    /// Per-state novelty of the normalised inputs in the scratch; leaves the predictor's
    /// forward pass in the cache and `target − prediction` gradients unscaled in `dy`.
    fn errors(&self, sc: &mut Scratch, batch: usize) -> Vec<f32> {
        let k = self.config.output_dim;
        let x = &sc.x[..batch * self.net.in_dim()];
        self.net
            .forward(&self.target_params, x, batch, &mut sc.cache);
        let t = ensure(&mut sc.target, batch * k);
        t.copy_from_slice(self.net.output(x, batch, &sc.cache));
        self.net.forward(&self.params, x, batch, &mut sc.cache);
        let p = self.net.output(x, batch, &sc.cache);
        let dy = ensure(&mut sc.dy, batch * k);
        for ((d, &pj), &tj) in dy
            .iter_mut()
            .zip(&p[..batch * k])
            .zip(&sc.target[..batch * k])
        {
            *d = pj - tj;
        }
        dy.chunks_exact(k)
            .map(|row| row.iter().map(|d| d * d).sum::<f32>() / k as f32)
            .collect()
    }

    /// The novelty `‖f̂(ŝ) − f(ŝ)‖² / k` of `batch` states.
    pub fn novelty(&mut self, states: &[f32], batch: usize) -> Vec<f32> {
        let mut sc = std::mem::take(&mut self.scratch);
        self.normalise_into(states, batch, &mut sc.x);
        let out = self.errors(&mut sc, batch);
        self.scratch = sc;
        out
    }

    /// The perturbation reward of `batch` states into `out[..batch]`: novelty over its
    /// running standard deviation, times `reward_scale`.
    pub fn rewards(&mut self, states: &[f32], batch: usize, out: &mut [f32]) {
        let scale = f64::from(self.config.reward_scale) / self.novelty_stats.std(0);
        for (r, n) in out.iter_mut().zip(self.novelty(states, batch)) {
            *r = (f64::from(n) * scale) as f32;
        }
    }

    /// One predictor step on `batch_size` visited states, once learning; whether it
    /// stepped.
    pub fn maybe_train(&mut self, learning: bool) -> bool {
        if !learning || self.states.is_empty() {
            return false;
        }
        let (n, d) = (self.config.batch_size, self.net.in_dim());
        let mut raw = Vec::with_capacity(n * d);
        let items = self.states.items();
        for _ in 0..n {
            raw.extend_from_slice(&items[self.rng.random_range(0..items.len())]);
        }
        let mut sc = std::mem::take(&mut self.scratch);
        self.normalise_into(&raw, n, &mut sc.x);
        let errors = self.errors(&mut sc, n);
        for &e in &errors {
            self.novelty_stats.add(&[e]);
        }
        self.last_mean = Some(errors.iter().map(|&e| f64::from(e)).sum::<f64>() / n as f64);
        // d mean_b(‖p − t‖² / k) / dp = 2 (p − t) / (n k).
        let k = self.config.output_dim;
        let c = 2.0 / (n * k) as f32;
        let dy = ensure(&mut sc.dy, n * k);
        dy.iter_mut().for_each(|g| *g *= c);
        let grads = ensure(&mut sc.grads, self.params.len());
        grads.fill(0.0);
        let x = &sc.x[..n * d];
        self.net.backward(
            &self.params,
            x,
            &sc.dy[..n * k],
            n,
            &mut sc.cache,
            grads,
            None,
        );
        self.adam.step(&mut self.params, grads);
        self.steps += 1;
        self.scratch = sc;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SeedStream;

    /// The novelty of a state falls as it is revisited and stays high for states never
    /// visited.
    #[test]
    fn novelty_falls_on_revisits_and_stays_high_elsewhere() {
        let seeds = SeedStream::new(1);
        let cfg = R3lConfig {
            hidden_units: vec![64, 64],
            output_dim: 16,
            predictor_lr: 1e-3,
            batch_size: 64,
            ..R3lConfig::default()
        };
        let mut nov = Novelty::new(&cfg, 2, seeds.rng("rnd")).expect("valid");
        let mut data = seeds.rng("data");
        // Visited: a small blob around (−0.5, −0.5) inside the box [−1, 1]².
        for _ in 0..2000 {
            let s = [
                -0.5 + 0.1 * data.random::<f32>(),
                -0.5 + 0.1 * data.random::<f32>(),
            ];
            nov.add_state(&s);
        }
        // A spread-out reference population fixes the normalisation, so both probes are
        // inside the clip range.
        for i in 0..200 {
            let v = -1.0 + 2.0 * (i as f32 / 199.0);
            nov.add_state(&[v, -v]);
        }
        let visited = [-0.45f32, -0.45];
        let unvisited = [0.8f32, 0.8];
        let before = nov.novelty(&visited, 1)[0];
        for _ in 0..1500 {
            nov.maybe_train(true);
        }
        let after = nov.novelty(&visited, 1)[0];
        let far = nov.novelty(&unvisited, 1)[0];
        assert!(after < 0.2 * before, "visited: {before} -> {after}");
        assert!(far > 5.0 * after, "unvisited {far} vs visited {after}");
    }
}
