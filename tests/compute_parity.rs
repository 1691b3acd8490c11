//! The WGSL path matches the CPU reference: every operation kind on random weights and
//! inputs, several batch sizes (1, around the workgroup size of 64, across chunk
//! boundaries), and whole networks (4rooms conv Q and success nets, SAC critic, actor and
//! their chain), within |gpu − cpu| ≤ ABS + REL·|cpu|; Q argmax agrees wherever the top-2
//! margin exceeds that tolerance.
//!
//! Needs a GPU adapter, software ones included (lavapipe in CI). Without one the tests
//! print why and pass — unless `RISC_REQUIRE_GPU=1` (the README's test command sets it
//! after installing lavapipe), when they fail.

#![cfg(not(target_arch = "wasm32"))] // blocks on adapters with pollster; the browser's parity test is web_compute.rs
#![allow(clippy::unwrap_used)]

#[path = "common/gpu.rs"]
mod gpu;

use risc::agent::sac::program::{CriticOutput, policy_value_program};
use risc::agent::sac::{GaussianActor, HeadOutput, TrunkPlacement, TwinCritic};
use risc::agent::{ConvQNet, ConvQNetConfig, GridInput, Head, QOutput};
use risc::compute::program::{Act, InputKind, Op, ProgramBuilder, Slice};
use risc::compute::shaders::NO_CELL;
use risc::compute::{CpuEvaluator, GpuEvaluator, GpuOptions, Input, Job, Program, QEvaluator};
use risc::env::{Cell, FourRoomsLayout};
use risc::nn::{Conv2d, LayerNorm, Linear};
use std::sync::Mutex;

/// Relative tolerance (f32 sums in a different order, GPU `exp`/`tanh`/`cos`).
const REL: f32 = 2e-5;
/// Absolute tolerance.
const ABS: f32 = 2e-5;

static GPU: Mutex<Option<Option<GpuEvaluator>>> = Mutex::new(None);

/// Runs `f` with the shared GPU evaluator (one device for the whole test binary).
fn with_gpu(f: impl FnOnce(&mut GpuEvaluator)) {
    let mut slot = GPU.lock().unwrap_or_else(|e| e.into_inner());
    let gpu = slot.get_or_insert_with(|| {
        match pollster::block_on(GpuEvaluator::new(GpuOptions {
            allow_software: true,
            chunk_limit: Some(50),
        })) {
            Ok(g) => {
                eprintln!("adapter: {:?}", g.adapter_info());
                Some(g)
            }
            Err(e) => {
                gpu::no_adapter("GPU parity", &e);
                None
            }
        }
    });
    if let Some(g) = gpu.as_mut() {
        f(g);
    }
}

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
    fn vec(&mut self, n: usize, scale: f32) -> Vec<f32> {
        (0..n).map(|_| scale * self.next()).collect()
    }
}

fn assert_close(what: &str, gpu: &[f32], cpu: &[f32]) {
    assert_eq!(gpu.len(), cpu.len(), "{what}: lengths");
    let mut worst = 0.0f32;
    for (i, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        let err = (g - c).abs();
        assert!(
            err <= ABS + REL * c.abs(),
            "{what}[{i}]: gpu {g} vs cpu {c} (|Δ| = {err:e})"
        );
        worst = worst.max(err / (ABS + REL * c.abs()));
    }
    eprintln!(
        "{what}: {} values, worst error {worst:.3} of the tolerance",
        cpu.len()
    );
}

fn compare(gpu: &mut GpuEvaluator, what: &str, jobs: &[Job<'_>]) -> Vec<Vec<f32>> {
    let want = CpuEvaluator::new().evaluate(jobs).unwrap();
    let got = gpu.evaluate(jobs).unwrap();
    for (j, (g, c)) in got.iter().zip(&want).enumerate() {
        assert_close(&format!("{what} job {j}"), g, c);
    }
    want
}

const BATCHES: [usize; 5] = [1, 63, 64, 65, 130];

/// A one-op program on dense input `dim` wide: load, `op` from region 0 to region 1, store.
fn single(
    name: &str,
    dim: usize,
    out: usize,
    op: impl Fn(usize, usize) -> Op,
    parts: usize,
) -> Program {
    let mut b = ProgramBuilder::new(name, InputKind::Dense { dim });
    b.part(parts);
    let x = b.region(dim);
    b.push(Op::LoadDense { dst: x });
    let y = b.region(out);
    b.push(op(x, y));
    b.push(Op::Store {
        src: Slice::all(y),
        width: out,
        out_col: 0,
    });
    b.finish(out).unwrap()
}

#[test]
fn linear_with_every_activation() {
    with_gpu(|gpu| {
        let mut rng = Lcg(1);
        // 70 inputs: more than one 64-wide tile; 67 outputs: a partial workgroup.
        let layer = Linear {
            in_dim: 70,
            out_dim: 67,
            offset: 0,
        };
        let w = rng.vec(layer.num_params(), 0.3);
        for act in [
            Act::None,
            Act::Relu,
            Act::Tanh,
            Act::ShiftedSigmoid(2.0),
            Act::HalfCosine,
        ] {
            let p = single(
                "linear",
                70,
                67,
                |x, y| Op::Linear {
                    src: Slice::all(x),
                    dst: Slice::all(y),
                    layer: layer.clone(),
                    act,
                },
                layer.num_params(),
            );
            for n in BATCHES {
                let x = rng.vec(n * 70, 1.0);
                compare(
                    gpu,
                    &format!("linear {act:?} n={n}"),
                    &[Job {
                        program: &p,
                        weights: &[&w],
                        input: Input::Dense(&x),
                    }],
                );
            }
        }
    });
}

#[test]
fn conv2d_and_grid_encoding() {
    with_gpu(|gpu| {
        let mut rng = Lcg(2);
        let side = 7;
        let walls: Vec<f32> = (0..side * side)
            .map(|i| f32::from(u8::from(i % 5 == 0)))
            .collect();
        let conv = Conv2d {
            in_channels: 3,
            out_channels: 5,
            kernel: 3,
            in_h: side,
            in_w: side,
            offset: 0,
        };
        let w = rng.vec(conv.num_params(), 0.5);
        let mut b = ProgramBuilder::new("conv", InputKind::Grid { side });
        b.part(conv.num_params());
        let walls_off = b.constants(&walls);
        let x = b.region(3 * side * side);
        b.push(Op::EncodeGrid {
            dst: x,
            walls: walls_off,
        });
        let y = b.region(conv.out_len());
        b.push(Op::Conv2d {
            src: x,
            dst: y,
            layer: conv.clone(),
            act: Act::Relu,
        });
        b.push(Op::Store {
            src: Slice::all(x),
            width: 3 * side * side,
            out_col: 0,
        });
        b.push(Op::Store {
            src: Slice::all(y),
            width: conv.out_len(),
            out_col: 3 * side * side,
        });
        let p = b.finish(3 * side * side + conv.out_len()).unwrap();
        for n in BATCHES {
            let cells: Vec<[u32; 2]> = (0..n)
                .map(|i| {
                    let agent = if i % 9 == 4 {
                        NO_CELL
                    } else {
                        (i * 7 % (side * side)) as u32
                    };
                    [agent, (i * 3 % (side * side)) as u32]
                })
                .collect();
            compare(
                gpu,
                &format!("conv n={n}"),
                &[Job {
                    program: &p,
                    weights: &[&w],
                    input: Input::Grid(&cells),
                }],
            );
        }
    });
}

/// Convolutions wider than one staged block of weights: 17 input channels × 3×3 = 153 taps
/// (the kernel stages 144 at a time, so a block ends inside a channel), 2×2 and 4×4 kernels,
/// and 11 output channels (one full and one partial block of 8).
#[test]
fn conv2d_across_weight_stages_and_channel_blocks() {
    with_gpu(|gpu| {
        let mut rng = Lcg(4);
        for (in_c, k, side) in [(17, 3, 6), (10, 4, 7), (5, 2, 9)] {
            let conv = Conv2d {
                in_channels: in_c,
                out_channels: 11,
                kernel: k,
                in_h: side,
                in_w: side + 1,
                offset: 0,
            };
            let w = rng.vec(conv.num_params(), 0.3);
            let p = single(
                "conv stages",
                conv.in_len(),
                conv.out_len(),
                |x, y| Op::Conv2d {
                    src: x,
                    dst: y,
                    layer: conv.clone(),
                    act: Act::Tanh,
                },
                conv.num_params(),
            );
            for n in [1, 3, 70] {
                let x = rng.vec(n * conv.in_len(), 1.0);
                compare(
                    gpu,
                    &format!("conv {in_c}ch k={k} n={n}"),
                    &[Job {
                        program: &p,
                        weights: &[&w],
                        input: Input::Dense(&x),
                    }],
                );
            }
        }
    });
}

#[test]
fn layer_norm_map_heads() {
    with_gpu(|gpu| {
        let mut rng = Lcg(3);
        let norm = LayerNorm::new(50, 0);
        let mut w = rng.vec(norm.num_params(), 0.5);
        for g in &mut w[..50] {
            *g += 1.0;
        }
        let p = single(
            "ln",
            50,
            50,
            |x, y| Op::LayerNorm {
                src: x,
                dst: Slice::all(y),
                layer: norm.clone(),
                act: Act::Tanh,
            },
            100,
        );
        let map = single(
            "map",
            9,
            5,
            |x, y| Op::Map {
                src: Slice { region: x, col: 3 },
                dst: Slice::all(y),
                width: 5,
                act: Act::HalfCosine,
            },
            1,
        );
        let rmax = single(
            "rowmax",
            9,
            1,
            |x, y| Op::RowMax {
                src: x,
                dst: Slice::all(y),
            },
            1,
        );
        let tmin = single(
            "twinmin",
            9,
            3,
            |x, y| Op::TwinMin {
                src: Slice { region: x, col: 1 },
                second: 4,
                dst: Slice::all(y),
                width: 3,
            },
            1,
        );
        for n in BATCHES {
            let x = rng.vec(n * 50, 3.0);
            let x9 = rng.vec(n * 9, 2.0);
            compare(
                gpu,
                &format!("ln/map/rowmax/twinmin n={n}"),
                &[
                    Job {
                        program: &p,
                        weights: &[&w],
                        input: Input::Dense(&x),
                    },
                    Job {
                        program: &map,
                        weights: &[&[0.0]],
                        input: Input::Dense(&x9),
                    },
                    Job {
                        program: &rmax,
                        weights: &[&[0.0]],
                        input: Input::Dense(&x9),
                    },
                    Job {
                        program: &tmin,
                        weights: &[&[0.0]],
                        input: Input::Dense(&x9),
                    },
                ],
            );
        }
    });
}

fn four_rooms_net(head: Head, seed: u64) -> (ConvQNet, Vec<f32>) {
    let layout = FourRoomsLayout::paper();
    let walls = layout.walls();
    let net = ConvQNet::new(&ConvQNetConfig::default(), 19, walls, 4, head);
    let mut rng = risc::seed::SeedStream::new(seed).rng("net");
    let params = net.init_params(&mut rng);
    (net, params)
}

#[test]
fn four_rooms_maps_all_cells_both_agents_in_one_submission() {
    with_gpu(|gpu| {
        let layout = FourRoomsLayout::paper();
        let (q_net, q_fwd) = four_rooms_net(Head::Linear, 1);
        let (_, q_bwd) = four_rooms_net(Head::Linear, 2);
        let (s_net, s_fwd) = four_rooms_net(Head::ShiftedSigmoid(2.0), 3);
        let (_, s_bwd) = four_rooms_net(Head::ShiftedSigmoid(2.0), 4);
        let q_prog = q_net.program("q", QOutput::AllAndMax).unwrap();
        let s_prog = s_net.program("success", QOutput::All).unwrap();
        let cells = |goal: Cell| -> Vec<[u32; 2]> {
            layout
                .free_cells()
                .iter()
                .map(|&c| GridInput { agent: c, goal }.cells())
                .collect()
        };
        let (fwd, bwd) = (cells(layout.goal()), cells(layout.start()));
        let jobs = [
            Job {
                program: &q_prog,
                weights: &[&q_fwd],
                input: Input::Grid(&fwd),
            },
            Job {
                program: &s_prog,
                weights: &[&s_fwd],
                input: Input::Grid(&fwd),
            },
            Job {
                program: &q_prog,
                weights: &[&q_bwd],
                input: Input::Grid(&bwd),
            },
            Job {
                program: &s_prog,
                weights: &[&s_bwd],
                input: Input::Grid(&bwd),
            },
        ];
        let cpu = compare(gpu, "4rooms maps", &jobs);
        let gpu_out = gpu.evaluate(&jobs).unwrap();
        // Argmax agreement where the top-2 margin is above the tolerance.
        let mut checked = 0;
        for job in [0, 2] {
            for (c, g) in cpu[job].chunks_exact(5).zip(gpu_out[job].chunks_exact(5)) {
                let mut sorted = c[..4].to_vec();
                sorted.sort_by(|a, b| b.total_cmp(a));
                if sorted[0] - sorted[1] > 2.0 * (ABS + REL * sorted[0].abs()) {
                    assert_eq!(
                        risc::agent::dqn_argmax(&c[..4]),
                        risc::agent::dqn_argmax(&g[..4])
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 400, "only {checked} clear argmaxes");
    });
}

#[test]
fn sac_networks() {
    with_gpu(|gpu| {
        let mut rng = risc::seed::SeedStream::new(5).rng("sac");
        let (obs_goal, act) = (12, 3);
        let q = TwinCritic::new(
            obs_goal,
            act,
            50,
            &[256, 256],
            2,
            HeadOutput::Linear,
            TrunkPlacement::First,
        );
        let s = TwinCritic::new(
            obs_goal,
            act,
            50,
            &[256, 256],
            2,
            HeadOutput::HalfCosine,
            TrunkPlacement::First,
        );
        let actor = GaussianActor::new(obs_goal, act, 50, &[256, 256]);
        let mut qp = vec![0.0; q.num_params()];
        q.init_trunk(&mut qp, &mut rng);
        q.init_heads(&mut qp, &mut rng);
        let mut sp = vec![0.0; s.num_params()];
        s.init_trunk(&mut sp, &mut rng);
        s.init_heads(&mut sp, &mut rng);
        let mut ap = vec![0.0; actor.num_params()];
        actor.init(&mut ap, &mut rng);
        let qh = q.program("q heads", CriticOutput::Heads).unwrap();
        let sm = s.program("success min", CriticOutput::Min).unwrap();
        let pi = actor.program("pi").unwrap();
        let chain = policy_value_program("success at pi", &actor, &s, CriticOutput::Min).unwrap();
        let mut l = Lcg(9);
        for n in [1, 65, 130] {
            let xa = l.vec(n * (obs_goal + act), 2.0);
            let x = l.vec(n * obs_goal, 2.0);
            compare(
                gpu,
                &format!("sac n={n}"),
                &[
                    Job {
                        program: &qh,
                        weights: &[&qp],
                        input: Input::Dense(&xa),
                    },
                    Job {
                        program: &sm,
                        weights: &[&sp],
                        input: Input::Dense(&xa),
                    },
                    Job {
                        program: &pi,
                        weights: &[&ap],
                        input: Input::Dense(&x),
                    },
                    Job {
                        program: &chain,
                        weights: &[&ap, &sp],
                        input: Input::Dense(&x),
                    },
                ],
            );
        }
    });
}

#[test]
fn weights_are_reuploaded_when_they_change() {
    with_gpu(|gpu| {
        let layer = Linear {
            in_dim: 4,
            out_dim: 2,
            offset: 0,
        };
        let p = single(
            "lin",
            4,
            2,
            |x, y| Op::Linear {
                src: Slice::all(x),
                dst: Slice::all(y),
                layer: layer.clone(),
                act: Act::None,
            },
            10,
        );
        let x = [1.0, 2.0, 3.0, 4.0];
        let mut w = vec![0.0; 10];
        let a = gpu
            .evaluate(&[Job {
                program: &p,
                weights: &[&w],
                input: Input::Dense(&x),
            }])
            .unwrap();
        assert_eq!(a[0], vec![0.0, 0.0]);
        w[8] = 1.5; // bias of output 0
        let b = gpu
            .evaluate(&[Job {
                program: &p,
                weights: &[&w],
                input: Input::Dense(&x),
            }])
            .unwrap();
        assert_eq!(b[0], vec![1.5, 0.0]);
        // An empty batch is fine and returns nothing.
        let e = gpu
            .evaluate(&[Job {
                program: &p,
                weights: &[&w],
                input: Input::Dense(&[]),
            }])
            .unwrap();
        assert!(e[0].is_empty());
    });
}

#[test]
fn success_critic_map_over_a_state_slice() {
    with_gpu(|gpu| {
        let mut rng = risc::seed::SeedStream::new(6).rng("slice");
        let (og, act) = (12, 3);
        let critic = TwinCritic::new(
            og,
            act,
            50,
            &[32, 32],
            2,
            HeadOutput::HalfCosine,
            TrunkPlacement::First,
        );
        let actor = GaussianActor::new(og, act, 50, &[32, 32]);
        let mut cp = vec![0.0; critic.num_params()];
        critic.init_trunk(&mut cp, &mut rng);
        critic.init_heads(&mut cp, &mut rng);
        let mut ap = vec![0.0; actor.num_params()];
        actor.init(&mut ap, &mut rng);
        let chain =
            policy_value_program("success map", &actor, &critic, CriticOutput::Min).unwrap();
        // Tabletop-like: the mug's (x, y) at obs[2], obs[3] over the ±2.8 table, 128 × 128.
        let slice = risc::compute::StateSlice {
            base: vec![
                0.0, 0.0, 2.5, 0.0, -1.0, -1.0, 0.0, 0.0, -2.5, 1.0, -1.0, -1.0,
            ],
            axes: [2, 3],
            ranges: [(-2.8, 2.8), (-2.8, 2.8)],
            resolution: [128, 128],
        };
        let x = slice.inputs();
        let out = compare(
            gpu,
            "success slice 128×128",
            &[Job {
                program: &chain,
                weights: &[&ap, &cp],
                input: Input::Dense(&x),
            }],
        );
        assert_eq!(out[0].len(), 128 * 128);
        assert!(out[0].iter().all(|p| (0.0..=1.0).contains(p)));
    });
}

#[test]
fn trainer_maps_through_the_gpu_match_its_cpu_networks() {
    with_gpu(|gpu| {
        let config = risc::config::ExperimentConfig::default();
        let mut trainer = risc::run::Trainer::new(config).expect("builds");
        for _ in 0..700 {
            trainer.step(); // past the first update (call 513), so the nets have moved
        }
        let (qf, sf, qb) = trainer.value_maps();
        // Asynchronous path (what the browser playground does), then the blocking one.
        trainer.submit_value_maps(gpu).unwrap();
        let (gqf, gsf, gqb) = loop {
            if let Some(r) = trainer.collect_value_maps(gpu) {
                break r.unwrap();
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        assert_close("trainer q forward", &gqf, &qf);
        assert_close("trainer success forward", &gsf, &sf);
        assert_close("trainer q backward", &gqb, &qb);
        assert_eq!(qf.len(), 260);
    });
}

/// `risc train --device gpu` on tabletop trains its SAC agent and runs the evaluation
/// episodes' policy on the GPU; over 800 steps it follows its CPU twin: the same phases
/// (steps, directions, lengths, ends), the switcher's success probabilities within 1e-5
/// relative, evaluation success the same and returns within 1 % (the two policies differ by
/// 500 updates' rounding: 8.7e-4 seen on lavapipe).
#[test]
fn a_sac_run_trains_and_evaluates_on_the_gpu_like_on_the_cpu() {
    let run = |device: &str| {
        let dir =
            std::env::temp_dir().join(format!("risc-gpu-eval-{}-{device}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_risc"));
        c.args([
            "train", "--env", "tabletop", "--seed", "1", "--steps", "800",
        ])
        .args(["--device", device, "--out"])
        .arg(&dir)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir());
        for s in [
            "sac.min_replay_history=300",
            "sac.hidden_units=[64, 64]",
            "sac.batch_size=64",
            "test_frequency=400",
            "test_episodes=4",
            "reward_type=\"dense\"",
        ] {
            c.args(["--set", s]);
        }
        (c.output().expect("runs"), dir)
    };
    let (cpu, cpu_dir) = run("cpu");
    assert!(
        cpu.status.success(),
        "{}",
        String::from_utf8_lossy(&cpu.stderr)
    );
    let (gpu, gpu_dir) = run("gpu");
    let err = String::from_utf8_lossy(&gpu.stderr);
    if !gpu.status.success() && err.contains("no usable GPU adapter") {
        gpu::no_adapter("GPU evaluation", &err);
        return;
    }
    assert!(gpu.status.success(), "{err}");
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).expect("read");
    let (p, q) = (read(&cpu_dir, "phases.csv"), read(&gpu_dir, "phases.csv"));
    assert_eq!(p.lines().count(), q.lines().count(), "{p}\n{q}");
    for (x, y) in p.lines().zip(q.lines()).skip(1) {
        let (x, y): (Vec<&str>, Vec<&str>) = (x.split(',').collect(), y.split(',').collect());
        assert_eq!(
            x[..4],
            y[..4],
            "the phase's step, direction, length and end"
        );
        let (a, b): (f64, f64) = (x[4].parse().expect("p"), y[4].parse().expect("p"));
        assert!(
            (a - b).abs() <= 1e-5 * a.abs().max(1e-3),
            "success_prob {a} vs {b}"
        );
    }
    let rows = |d: &std::path::Path| -> Vec<(u64, f64, f64)> {
        read(d, "eval.csv")
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (
                    f[0].parse().expect("step"),
                    f[1].parse().expect("success"),
                    f[2].parse().expect("return"),
                )
            })
            .collect()
    };
    let (a, b) = (rows(&cpu_dir), rows(&gpu_dir));
    assert_eq!(a.len(), 3, "two evaluations and the final one");
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.0, x.1), (y.0, y.1), "step and success");
        assert!(
            (x.2 - y.2).abs() <= 1e-2 * x.2.abs().max(1.0),
            "return {} on the CPU, {} on the GPU",
            x.2,
            y.2
        );
    }
    for d in [cpu_dir, gpu_dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}
