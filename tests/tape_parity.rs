//! The SAC update as a training tape (`agent::sac::tape`) equals `SacAgent::update`:
//! bit for bit on the CPU lowering (`compute::CpuTape`, the same `nn` functions), and within
//! stated tolerances on the WGSL lowering (`compute::GpuTape`, lavapipe in CI), for every
//! parameter, every target, every Adam moment, `log α` and the losses, after one update and
//! after many; `K` seeds batched in one tape give the same bits as each seed alone; a whole
//! tabletop run through the device path on the CPU lowering is the CPU run bit for bit; and a
//! live point-mass run on the GPU parts from the CPU's no further than a 1-ulp change does.
//!
//! Needs a GPU adapter for the GPU half, software ones included. Without one the GPU tests
//! print why and pass — unless `RISC_REQUIRE_GPU=1` (the README's test command sets it after
//! installing lavapipe), when they fail.

#![cfg(not(target_arch = "wasm32"))]
#![allow(clippy::unwrap_used)]

#[path = "common/continuous.rs"]
mod continuous;
#[path = "common/point_mass.rs"]
mod episodes;
#[path = "common/gpu.rs"]
mod gpu;

use continuous::{small, transcript};
use episodes::Episodes;
use risc::agent::sac::{SacAgent, SacConfig, SacDims, SacTape, SacTransition, SacUpdateStats};
use risc::compute::{CpuTape, GpuOptions, GpuTape, SharedTape, TapeRunner};
use risc::config::EnvName;
use risc::run::ContinuousTrainer;
use risc::seed::SeedStream;
use std::sync::Arc;
use std::time::Duration;

/// A small deterministic generator (the tests need no statistical quality).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
    fn vec(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.next()).collect()
    }
}

const DIMS: SacDims = SacDims {
    obs: 5,
    goal: 3,
    action: 3,
};

/// Shapes that cross the GEMM kernel's 64-wide tiles (batch 96, widths 80 and 70) with a
/// trunk of 20.
fn config(success: bool) -> SacConfig {
    SacConfig {
        hidden_units: vec![80, 70],
        trunk_dim: 20,
        batch_size: 96,
        min_replay_history: 0,
        replay_capacity: 400,
        compute_success_probability: success,
        ..SacConfig::default()
    }
}

fn transition(rng: &mut Lcg, i: usize) -> SacTransition {
    SacTransition {
        obs: rng.vec(DIMS.obs),
        goal: rng.vec(DIMS.goal),
        action: rng.vec(DIMS.action),
        reward: rng.next().max(0.0),
        next_obs: rng.vec(DIMS.obs),
        terminated: i.is_multiple_of(7),
        truncated: i.is_multiple_of(5),
    }
}

/// An agent with 300 stored transitions (so the batch is drawn from a full-ish replay).
fn agent(success: bool, seed: u64) -> (SacAgent, Lcg) {
    let mut a = SacAgent::new(&config(success), DIMS, &SeedStream::new(seed), "forward").unwrap();
    let mut rng = Lcg(seed + 11);
    for i in 0..300 {
        a.add_demo(transition(&mut rng, i));
    }
    (a, rng)
}

/// Every float an update writes, in a fixed order with names.
fn snapshot(a: &SacAgent) -> Vec<(&'static str, Vec<f32>)> {
    vec![
        ("actor", a.actor_params().to_vec()),
        ("critic", a.critic_params().to_vec()),
        ("q target", a.q_target_params().to_vec()),
        ("success target", a.success_target_params().to_vec()),
        ("alpha", vec![a.alpha()]),
        ("adam moments", a.optimiser_moments()),
        (
            "losses",
            vec![
                a.last_update().critic_loss,
                a.last_update().success_loss,
                a.last_update().actor_loss,
                a.last_update().mean_log_prob,
            ],
        ),
    ]
}

/// `updates` update calls on the CPU agent and through `runner`; returns both agents.
fn run_both(
    success: bool,
    updates: usize,
    runner: &mut dyn TapeRunner,
    tape: &SacTape,
) -> (SacAgent, SacAgent) {
    let (mut cpu, mut rng) = agent(success, 3);
    let mut dev = cpu.clone();
    tape.load(&dev, runner, 0).unwrap();
    let mut steps = 0;
    for i in 0..updates {
        let tr = transition(&mut rng, 1000 + i);
        cpu.update(tr.clone());
        tape.update(&mut dev, tr, runner, 0, &mut steps).unwrap();
    }
    tape.store(runner, 0, &mut dev, steps).unwrap();
    (cpu, dev)
}

fn tape_for(success: bool) -> SacTape {
    let (a, _) = agent(success, 3);
    SacTape::new(&a, 400).unwrap()
}

#[test]
fn the_cpu_tape_is_the_cpu_update_bit_for_bit() {
    for success in [true, false] {
        let tape = tape_for(success);
        let mut runner = CpuTape::new(tape.tape.clone(), 1).unwrap();
        let (cpu, dev) = run_both(success, 5, &mut runner, &tape);
        for ((name, want), (_, got)) in snapshot(&cpu).into_iter().zip(snapshot(&dev)) {
            let diff = want
                .iter()
                .zip(&got)
                .position(|(a, b)| a.to_bits() != b.to_bits());
            assert!(
                diff.is_none() && want.len() == got.len(),
                "success critic {success}: {name} differs at {diff:?} ({:?} vs {:?})",
                diff.map(|i| want[i]),
                diff.map(|i| got[i])
            );
        }
    }
}

/// A whole run whose agents train through the device path (`Controller::training_tapes`,
/// `SacAgent::train_on`: the device replay and its row count, deferred steps, read-backs
/// before acting, switching and evaluating) on the CPU lowering writes the plain CPU
/// run's phases and evaluations bit for bit. So a GPU run differs from its CPU twin only
/// by the WGSL lowering's rounding, never by the host's bookkeeping.
#[test]
fn the_device_path_on_the_cpu_tape_is_the_cpu_run_bit_for_bit() {
    // A small tabletop run: the EARL demos in its replay, one agent for both directions,
    // the success critic switching.
    let cfg = small(EnvName::Tabletop, 1_200);
    let cpu = transcript(&mut ContinuousTrainer::new(cfg.clone()).unwrap(), 1_200);
    let mut dev = ContinuousTrainer::new(cfg).unwrap();
    let tapes: Vec<_> = dev
        .training_tapes()
        .unwrap()
        .into_iter()
        .map(|t| {
            let runner = CpuTape::new(t.unwrap().tape, 1).unwrap();
            let shared = SharedTape::new(Box::new(runner), Duration::ZERO).unwrap();
            Some((Arc::new(shared), 0))
        })
        .collect();
    assert_eq!(
        tapes.len(),
        1,
        "RISC's one agent, shared by both directions"
    );
    dev.train_on_tapes(&tapes).unwrap();
    let on_tape = transcript(&mut dev, 1_200);
    assert!(
        cpu.lines().filter(|l| l.contains("forward")).count() > 2,
        "a run of several phases: {cpu}"
    );
    assert_eq!(
        cpu.lines().filter(|l| !l.contains("ward")).count(),
        4,
        "evaluations at 250, 500, 750 and 1 000: {cpu}"
    );
    assert_eq!(cpu, on_tape, "the device path on the CPU tape");
}

/// The largest `|gpu − cpu| / (ABS_FLOOR + |cpu|)` over `want`.
fn max_rel(want: &[f32], got: &[f32]) -> f32 {
    want.iter()
        .zip(got)
        .map(|(a, b)| (a - b).abs() / (1e-3 + a.abs()))
        .fold(0.0, f32::max)
}

fn gpu(tape: &SacTape, seeds: usize) -> Option<GpuTape> {
    match pollster::block_on(GpuTape::new(
        tape.tape.clone(),
        seeds,
        GpuOptions {
            allow_software: true,
            chunk_limit: None,
        },
    )) {
        Ok(g) => {
            eprintln!("adapter: {}", g.name());
            Some(g)
        }
        Err(e) => {
            gpu::no_adapter("tape parity", &e);
            None
        }
    }
}

/// One update on the GPU: every written float within 1e-4 relative (above a 1e-3 floor) of
/// the CPU update: sums in another order, and GPU `exp`/`log`/`tanh`.
#[test]
fn one_gpu_update_matches_the_cpu_update() {
    let tape = tape_for(true);
    let Some(mut g) = gpu(&tape, 1) else { return };
    let (cpu, dev) = run_both(true, 1, &mut g, &tape);
    for ((name, want), (_, got)) in snapshot(&cpu).into_iter().zip(snapshot(&dev)) {
        let rel = max_rel(&want, &got);
        eprintln!("{name}: max relative difference {rel:.3e}");
        assert!(rel < 1e-4, "{name}: max relative difference {rel}");
    }
}

/// The success critic off (no success step, no success target): the same tolerance.
#[test]
fn one_gpu_update_without_a_success_critic_matches() {
    let tape = tape_for(false);
    let Some(mut g) = gpu(&tape, 1) else { return };
    let (cpu, dev) = run_both(false, 1, &mut g, &tape);
    for ((name, want), (_, got)) in snapshot(&cpu).into_iter().zip(snapshot(&dev)) {
        let rel = max_rel(&want, &got);
        assert!(rel < 1e-4, "{name}: max relative difference {rel}");
    }
}

/// Raises `worst` to the relative differences (critic, success, actor, α) of update `d`
/// from the reference update `u` (relative above a 1e-2 floor), where they are larger.
fn keep_worst(worst: &mut [f32; 4], u: &SacUpdateStats, d: &SacUpdateStats) {
    let rel = |a: f32, b: f32| (a - b).abs() / (1e-2 + a.abs());
    let now = [
        rel(u.critic_loss, d.critic_loss),
        rel(u.success_loss, d.success_loss),
        rel(u.actor_loss, d.actor_loss),
        rel(u.alpha, d.alpha),
    ];
    for (w, n) in worst.iter_mut().zip(now) {
        *w = w.max(n);
    }
}

/// 300 updates (each drawing its batch from the live replay the new transitions join): the
/// GPU run's losses stay within 0.1 % of the CPU run's (their parameters drift apart by
/// rounding, as two CPU builds would) and α within 1e-4 relative (lavapipe: 2.3e-7 at most).
#[test]
fn three_hundred_gpu_updates_track_the_cpu_losses() {
    let tape = tape_for(true);
    let Some(mut g) = gpu(&tape, 1) else { return };
    let (mut cpu, mut rng) = agent(true, 5);
    let mut dev = cpu.clone();
    tape.load(&dev, &mut g, 0).unwrap();
    let mut steps = 0;
    let mut worst = [0.0f32; 4];
    for i in 0..300 {
        let tr = transition(&mut rng, 2000 + i);
        let u = cpu.update(tr.clone());
        tape.update(&mut dev, tr, &mut g, 0, &mut steps).unwrap();
        if i % 50 == 49 {
            tape.store(&mut g, 0, &mut dev, steps).unwrap();
            steps = 0;
            let d = dev.last_update();
            keep_worst(&mut worst, &u, &d);
            eprintln!("update {}: {u:?} vs {d:?}", i + 1);
        }
    }
    eprintln!("worst relative differences (critic, success, actor, α): {worst:?}");
    assert!(worst[..3].iter().all(|&w| w < 1e-3), "{worst:?}");
    assert!(worst[3] < 1e-4, "{worst:?}");
}

/// A point-mass run on the tape's replay and its transitions: the CPU agent acts and learns,
/// and each transition goes to every `(agent, runner)` pair too. Returns, per pair, the worst
/// relative difference from the CPU's (critic, success, actor, α) over `updates` gradient
/// steps, sampled every 100.
fn point_mass_drift(
    mut cpu: SacAgent,
    tape: &SacTape,
    pairs: &mut [(SacAgent, &mut dyn TapeRunner)],
    updates: usize,
) -> Vec<[f32; 4]> {
    let mut episodes = Episodes::new(&SeedStream::new(9));
    let (mut steps, mut done) = (vec![0; pairs.len()], 0);
    let mut worst = vec![[0.0f32; 4]; pairs.len()];
    while done < updates {
        let tr = episodes.step(|obs, goal| cpu.act(obs, goal));
        let u = cpu.update(tr.clone());
        for ((agent, runner), n) in pairs.iter_mut().zip(&mut steps) {
            tape.update(agent, tr.clone(), &mut **runner, 0, n).unwrap();
        }
        done += usize::from(u.learned);
        if !u.learned || done % 100 != 0 {
            continue;
        }
        for (((agent, runner), n), w) in pairs.iter_mut().zip(&mut steps).zip(&mut worst) {
            tape.store(&mut **runner, 0, agent, *n).unwrap();
            *n = 0;
            keep_worst(w, &u, &agent.last_update());
        }
    }
    worst
}

/// 1 000 updates of a point-mass run (the config of `tests/sac_learns_point_mass.rs`, the
/// replay ring wrapping): the GPU run leaves the CPU run's losses no further than the CPU
/// run itself does when one critic weight moves by 1 ulp. Near-zero early gradients make
/// Adam turn rounding into full-size steps, so two such runs part within a few hundred
/// updates (the critic loss by up to ~10 %): the tolerance is that yardstick, not a fixed
/// number. Seen on lavapipe: the GPU's worst difference at most 1.8× the twin's (critic
/// 8.7 % against 4.9 %, α 5·10⁻⁵ against 1.1·10⁻⁴).
#[test]
fn a_thousand_point_mass_updates_on_the_gpu_part_from_the_cpu_as_a_1_ulp_change_does() {
    let config = SacConfig {
        min_replay_history: 100,
        replay_capacity: 600,
        ..episodes::sac_config()
    };
    let cpu = SacAgent::new(&config, episodes::DIMS, &SeedStream::new(4), "forward").unwrap();
    let tape = SacTape::new(&cpu, config.replay_capacity).unwrap();
    let Some(mut g) = gpu(&tape, 1) else { return };
    tape.load(&cpu, &mut g, 0).unwrap();
    // The twin: the same agent on the CPU lowering (bit for bit the CPU update), one
    // critic weight moved by 1 ulp.
    let mut twin_runner = CpuTape::new(tape.tape.clone(), 1).unwrap();
    tape.load(&cpu, &mut twin_runner, 0).unwrap();
    let (critic, _) = tape.tape.region("critic").unwrap();
    let w = twin_runner.read_state(0, critic + 100, 1).unwrap()[0];
    twin_runner.write_state(0, critic + 100, &[f32::from_bits(w.to_bits() + 1)]);
    let mut pairs: [(SacAgent, &mut dyn TapeRunner); 2] =
        [(cpu.clone(), &mut g), (cpu.clone(), &mut twin_runner)];
    let worst = point_mass_drift(cpu, &tape, &mut pairs, 1_000);
    let (gpu, twin) = (worst[0], worst[1]);
    eprintln!("worst (critic, success, actor, α): GPU {gpu:?}, 1-ulp CPU twin {twin:?}");
    // The yardstick is real: the twin did part from the CPU run.
    assert!(
        twin[0] > 1e-3,
        "the 1-ulp twin stayed on the CPU's trajectory: {twin:?}"
    );
    for (k, name) in ["critic", "success", "actor", "alpha"].iter().enumerate() {
        assert!(
            gpu[k] <= 10.0 * twin[k] + 1e-6,
            "{name}: GPU {} against the 1-ulp twin's {}",
            gpu[k],
            twin[k]
        );
    }
}

/// The bits seed `seed`'s agent ends with after updates on transitions 3000..3004 (but
/// `skip`) alone on a GPU tape of one seed.
fn single(tape: &SacTape, seed: u64, skip: Option<usize>) -> SacAgent {
    let (mut a, mut rng) = agent(true, 20 + seed);
    let mut g = gpu(tape, 1).unwrap();
    tape.load(&a, &mut g, 0).unwrap();
    let mut steps = 0;
    for i in 0..4 {
        let tr = transition(&mut rng, 3000 + i);
        if skip != Some(i) {
            tape.update(&mut a, tr, &mut g, 0, &mut steps).unwrap();
        }
    }
    tape.store(&mut g, 0, &mut a, steps).unwrap();
    a
}

fn assert_same_bits(want: &SacAgent, got: &SacAgent, what: &str) {
    for ((name, w), (_, g)) in snapshot(want).into_iter().zip(snapshot(got)) {
        let same = w.len() == g.len() && w.iter().zip(&g).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "{what}: {name} differs from the seed run alone");
    }
}

/// Three seeds in one tape (one dispatch per operation for all three) give each seed the
/// bits it gets alone, also when a seed sits a step out (its active flag 0: no upload).
#[test]
fn batched_seeds_give_the_bits_of_single_seeds() {
    let tape = tape_for(true);
    let Some(mut batched) = gpu(&tape, 3) else {
        return;
    };
    let skip = |s: usize| (s == 1).then_some(2);
    let singles: Vec<SacAgent> = (0..3).map(|s| single(&tape, s as u64, skip(s))).collect();
    let mut agents: Vec<(SacAgent, Lcg)> = (0..3).map(|s| agent(true, 20 + s)).collect();
    for (s, (a, _)) in agents.iter().enumerate() {
        tape.load(a, &mut batched, s).unwrap();
    }
    let mut steps = [0; 3];
    for i in 0..4 {
        // Every seed's upload is written before the one step that runs them all.
        for (s, (a, rng)) in agents.iter_mut().enumerate() {
            let tr = transition(rng, 3000 + i);
            if skip(s) != Some(i) {
                tape.update_deferred(a, tr, &mut batched, s, &mut steps[s])
                    .unwrap();
            }
        }
        batched.step().unwrap();
    }
    for (s, ((a, _), want)) in agents.iter_mut().zip(&singles).enumerate() {
        tape.store(&mut batched, s, a, steps[s]).unwrap();
        assert_same_bits(want, a, &format!("seed {s} batched"));
    }
}

/// Three agents in three threads, each on its slot of one shared GPU tape (what `K` runs
/// trained side by side do), end with the bits each gets alone.
#[test]
fn agents_sharing_a_tape_from_threads_give_the_bits_of_single_seeds() {
    let tape = tape_for(true);
    let Some(runner) = gpu(&tape, 3) else { return };
    let shared = Arc::new(SharedTape::new(Box::new(runner), Duration::from_millis(20)).unwrap());
    let singles: Vec<SacAgent> = (0..3).map(|s| single(&tape, s as u64, None)).collect();
    let agents: Vec<SacAgent> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..3)
            .map(|s| {
                let shared = Arc::clone(&shared);
                scope.spawn(move || {
                    let (mut a, mut rng) = agent(true, 20 + s as u64);
                    a.train_on(shared, s).unwrap();
                    for i in 0..4 {
                        a.refresh();
                        a.update(transition(&mut rng, 3000 + i));
                    }
                    a.sync_device().unwrap();
                    a
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (s, (a, want)) in agents.iter().zip(&singles).enumerate() {
        assert_same_bits(want, a, &format!("seed {s} shared"));
    }
    assert!(
        shared.steps() <= 8,
        "{} steps for 4 rounds of 3 slots",
        shared.steps()
    );
}
