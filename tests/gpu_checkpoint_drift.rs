//! A diagnostic on a checkpoint you supply (ignored by `cargo test`): does the GPU's SAC
//! update part from the CPU's faster than rounding explains, at that point of training?
//!
//! ```bash
//! CKPT=runs/…/checkpoint.bin cargo test --locked --test gpu_checkpoint_drift -- --ignored --nocapture
//! ```
//!
//! It loads the checkpoint's forward agent four times: the CPU; the GPU (its update as a
//! training tape, `train_on_gpu`); a CPU twin with one actor weight moved by 1 ulp; and a
//! "noisy" CPU twin with every actor weight moved by ±3·10⁻⁷ and every success-critic
//! weight by ±10⁻⁶ relative, the size of the GPU's gap after one update. All four then take
//! the same updates on old transitions of the replay, in the same order, with no env: no
//! switch or contact to amplify a difference, only the update's own dynamics. After each
//! of `STOPS` updates (default 1,10,30,100,300,1000) it prints, against the CPU, the
//! deterministic actions' largest difference on 256 replay states and the relative L2
//! difference of every tensor (actor, Q critic, success critic, both targets, the
//! optimisers' moments, α). It fails if one update is not at rounding level (every tensor
//! within 10⁻⁶), or if within 100 updates the GPU's actor is more than ten times further
//! from the CPU's than the noisy twin's is. `assets/results/gpu-training/` has its output
//! for the tabletop at 30k and 100k steps.

#![cfg(not(target_arch = "wasm32"))]

use risc::compute::GpuOptions;
use risc::env::Direction;
use risc::run::{ContinuousTrainer, Run, load_checkpoint};

/// Relative L2 distance `‖a − b‖ / ‖a‖`.
fn rel_l2(a: &[f32], b: &[f32]) -> f32 {
    let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let n: f32 = a.iter().map(|x| x * x).sum();
    (d / n.max(1e-30)).sqrt()
}

/// Every weight times `1 ± scale`, the sign from a fixed hash of its index.
fn perturb(v: &mut [f32], scale: f32, salt: usize) {
    for (i, x) in v.iter_mut().enumerate() {
        let down = (i.wrapping_mul(2_654_435_761) + salt) % 7 < 3;
        *x *= 1.0 + if down { -scale } else { scale };
    }
}

/// The forward agent's tensors, read back from the device first.
fn tensors(t: &mut ContinuousTrainer) -> Vec<(&'static str, Vec<f32>)> {
    let a = t.agent_mut(Direction::Forward);
    a.sync_device().expect("the device's state read back");
    vec![
        ("actor", a.actor_params().to_vec()),
        ("q", a.q_critic_params().to_vec()),
        ("success", a.success_critic_params().to_vec()),
        ("q target", a.q_target_params().to_vec()),
        ("success target", a.success_target_params().to_vec()),
        ("moments", a.optimiser_moments()),
        ("alpha", vec![a.alpha()]),
    ]
}

fn load(path: &str) -> ContinuousTrainer {
    let mut run = load_checkpoint(std::path::Path::new(path))
        .expect("CKPT: a risc checkpoint of this build")
        .trainer;
    run.after_load();
    let Run::Continuous(mut t) = run else {
        panic!("CKPT: a continuous task's run (SAC), not 4rooms'")
    };
    t.set_evaluator(None);
    *t
}

/// The four agents: CPU, GPU, 1-ulp twin, noisy twin.
fn four(path: &str) -> [ContinuousTrainer; 4] {
    let cpu = load(path);
    let mut gpu = load(path);
    pollster::block_on(gpu.train_on_gpu(GpuOptions {
        allow_software: true,
        chunk_limit: None,
    }))
    .expect("a GPU adapter (lavapipe will do)");
    let mut ulp = load(path);
    let a = ulp.agent_mut(Direction::Forward);
    let mut p = a.actor_params().to_vec();
    p[100] = f32::from_bits(p[100].to_bits() + 1);
    a.set_actor_params(&p);
    let mut noisy = load(path);
    let a = noisy.agent_mut(Direction::Forward);
    let mut p = a.actor_params().to_vec();
    perturb(&mut p, 3e-7, 1);
    a.set_actor_params(&p);
    let mut p = a.success_critic_params().to_vec();
    perturb(&mut p, 1e-6, 2);
    a.set_success_critic_params(&p);
    [cpu, gpu, ulp, noisy]
}

#[test]
#[ignore = "a diagnostic: needs CKPT=<a continuous run's checkpoint.bin> and a GPU adapter"]
fn the_gpu_update_parts_from_the_cpu_no_faster_than_rounding() {
    let path = std::env::var("CKPT").expect("CKPT=<checkpoint.bin>");
    let stops: Vec<usize> = std::env::var("STOPS")
        .unwrap_or_else(|_| "1,10,30,100,300,1000".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .expect("STOPS: update counts, e.g. 1,10,100")
        })
        .collect();
    let mut runs = four(&path);
    let items = runs[0]
        .agent_mut(Direction::Forward)
        .replay()
        .items()
        .to_vec();
    let probe: Vec<_> = (0..256)
        .map(|i| &items[(i * 104_729) % items.len()])
        .collect();
    let obs: Vec<f32> = probe.iter().flat_map(|t| t.obs.clone()).collect();
    let goals: Vec<f32> = probe.iter().flat_map(|t| t.goal.clone()).collect();
    println!(
        "{path}: step {}, {} transitions",
        runs[0].steps_done(),
        items.len()
    );
    let mut done = 0;
    for n in stops {
        while done < n {
            let tr = &items[(done * 7_919) % items.len()];
            for r in runs.iter_mut() {
                r.agent_mut(Direction::Forward).update(tr.clone());
            }
            done += 1;
        }
        let act = |t: &mut ContinuousTrainer| {
            t.agent_mut(Direction::Forward)
                .act_deterministic_batch(&obs, &goals, probe.len())
        };
        let [cpu, rest @ ..] = &mut runs;
        let (want_act, want) = (act(cpu), tensors(cpu));
        println!("after {n} updates, against the CPU:");
        let mut actor_gap = [0.0; 3];
        for (k, (name, r)) in ["gpu", "1-ulp twin", "noisy twin"]
            .iter()
            .zip(rest)
            .enumerate()
        {
            let got_act = act(r);
            let got = tensors(r);
            let da = want_act
                .iter()
                .zip(&got_act)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max);
            let gaps: Vec<(&str, f32)> = want
                .iter()
                .zip(&got)
                .map(|((t, x), (_, y))| (*t, rel_l2(x, y)))
                .collect();
            actor_gap[k] = gaps[0].1;
            let text: Vec<String> = gaps.iter().map(|(t, g)| format!("{t} {g:.1e}")).collect();
            println!("  {name:10}: actions {da:.1e}; {}", text.join(", "));
            if k == 0 && n == 1 {
                for (t, g) in &gaps {
                    assert!(
                        *g <= 1e-6,
                        "one update: the GPU's {t} is {g:.1e} from the CPU's"
                    );
                }
            }
        }
        if n <= 100 {
            assert!(
                actor_gap[0] <= 10.0 * actor_gap[2] + 1e-6,
                "after {n} updates the GPU's actor is {:.1e} from the CPU's, the noisy twin's {:.1e}",
                actor_gap[0],
                actor_gap[2]
            );
        }
    }
}
