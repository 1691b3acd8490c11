//! `risc train --seeds …`: several seeds of one config in one process, each its own
//! ordinary run directory, taking their train steps in turn on one thread. With `--device gpu` on a continuous
//! task, every agent role (forward, backward) of the `K` runs trains on one GPU tape of `K`
//! slots ([`SharedTape`]), so each SAC operation is one dispatch for all seeds; envs step
//! on the CPU. A seed's results do not depend on the others'
//! (`tests/tape_parity.rs`: a slot's bits are its single-seed bits).

use super::train::{Shown, busy_exits, prepare, resumed_device};
use anyhow::{Context, Result};
use indicatif::{MultiProgress, ProgressBar};
use risc::compute::{DevicePref, GpuOptions, GpuTape, SharedTape};
use risc::config::{ConfigSources, ExperimentConfig};
use risc::metrics::{Outcome, RunDir};
use risc::run::Run;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// How long a batched step waits for the other seeds' uploads: not at all, as the runs
/// take their steps in turn on one thread (a seed's step is submitted during its train
/// step and runs with every other seed's when it next acts).
const WAIT: Duration = Duration::ZERO;

/// Opens seed `seed`'s run directory under `out`: resumed from its checkpoint if it has
/// one, else created.
fn open(src: &ConfigSources, seed: u64, out: &Path) -> Result<RunDir> {
    let cfg = ExperimentConfig::resolve(&ConfigSources {
        seed: Some(seed),
        ..src.clone()
    })?;
    let dir = out.join(format!(
        "{}-{}-s{seed}",
        cfg.env.as_str(),
        cfg.method.as_str()
    ));
    if dir.join("checkpoint.bin").exists() {
        eprintln!("{}: resuming from its checkpoint", dir.display());
        return busy_exits(RunDir::open(&dir));
    }
    busy_exits(RunDir::create(cfg, &dir))
}

/// Puts every run's SAC agents on shared GPU tapes of one slot per run.
fn share_gpu(runs: &mut [RunDir]) -> Result<()> {
    let tapes = |r: &RunDir| match r.run() {
        Run::Continuous(c) => c.training_tapes().map(Some),
        Run::Grid(_) => Ok(None),
    };
    let Some(first) = tapes(&runs[0])? else {
        anyhow::bail!("--device gpu with --seeds trains SAC tasks only (4rooms' DQN has no tape)");
    };
    let options = GpuOptions {
        allow_software: true,
        chunk_limit: None,
    };
    let mut shared = Vec::new();
    for tape in &first {
        shared.push(match tape {
            Some(t) => {
                let runner = pollster::block_on(GpuTape::new(t.tape.clone(), runs.len(), options))
                    .context("--device gpu: the seeds' training tape")?;
                Some(Arc::new(SharedTape::new(Box::new(runner), WAIT)?))
            }
            None => None,
        });
    }
    let n = runs.len();
    for (k, r) in runs.iter_mut().enumerate() {
        let same = tapes(r)?.is_some_and(|t| {
            t.iter()
                .map(|x| x.as_ref().map(|x| &x.tape))
                .eq(first.iter().map(|x| x.as_ref().map(|x| &x.tape)))
        });
        anyhow::ensure!(
            same,
            "{}: its training tape differs from the first seed's",
            r.dir().display()
        );
        let Run::Continuous(c) = r.run_mut() else {
            continue;
        };
        let slots: Vec<_> = shared
            .iter()
            .map(|s| s.as_ref().map(|s| (Arc::clone(s), k)))
            .collect();
        let names = c.train_on_tapes(&slots)?;
        if k == 0 {
            for (agent, name) in ["forward", "backward"].iter().zip(&names) {
                tracing::info!("the {agent} agents of the {} seeds train on {name}", n);
            }
        }
    }
    Ok(())
}

/// The device the seeds' runs train on: `asked`, else where the resumed ones were
/// training ([`resumed_device`]; new runs follow them).
///
/// # Errors
/// Resumed runs that were training on different devices, with none asked for.
fn seeds_device(runs: &[RunDir], asked: Option<DevicePref>) -> Result<DevicePref> {
    if let Some(d) = asked {
        return Ok(d);
    }
    let mut found: Option<(DevicePref, &Path)> = None;
    for r in runs.iter().filter(|r| r.run().steps_done() > 0) {
        let d = resumed_device(r.dir(), None)?;
        match found {
            Some((f, other)) if f != d => anyhow::bail!(
                "{} continues on {d} and {} on {f} (each run's devices.toml): pass \
                 `--device gpu` or `--device cpu` to choose for all the seeds",
                r.dir().display(),
                other.display()
            ),
            _ => found = Some((d, r.dir())),
        }
    }
    Ok(found.map_or(DevicePref::Auto, |(d, _)| d))
}

/// `risc train --seeds`: opens every seed's run, shares the GPU when asked, then drives the
/// runs step by step in turn; fails if any run fails (after the others finish).
///
/// # Errors
/// Config, I/O, checkpoint and device errors, naming the run.
pub fn command(
    src: &ConfigSources,
    seeds: &[u64],
    out: Option<PathBuf>,
    stop: Arc<AtomicBool>,
    threads: usize,
    device: Option<DevicePref>,
) -> Result<()> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs"));
    let mut runs = seeds
        .iter()
        .map(|&s| open(src, s, &out))
        .collect::<Result<Vec<_>>>()?;
    let device = seeds_device(&runs, device)?;
    if device == DevicePref::Gpu {
        for r in &mut runs {
            r.run_mut().set_threads(threads);
        }
        share_gpu(&mut runs)?;
    } else {
        for r in &mut runs {
            prepare(r.run_mut(), threads, device)?;
        }
    }
    let bars = MultiProgress::new();
    let mut shown: Vec<Shown> = runs
        .iter()
        .map(|r| Shown::new(r, bars.add(ProgressBar::new(0))))
        .collect();
    let mut driving: Vec<_> = runs.iter().map(RunDir::start_driving).collect();
    let mut outcomes: Vec<Option<Result<Outcome>>> = (0..runs.len()).map(|_| None).collect();
    // One step of every run in turn: each seed's SAC step is submitted during its own step
    // and runs, batched with the others', when that seed next acts.
    while outcomes.iter().any(Option::is_none) {
        for (k, run) in runs.iter_mut().enumerate() {
            if outcomes[k].is_some() {
                continue;
            }
            let s = &mut shown[k];
            match run.drive_step(&mut driving[k], &stop, &mut |r, rep| s.observe(r, rep)) {
                Ok(None) => {}
                Ok(Some(o)) => {
                    s.end(&o, run.dir());
                    outcomes[k] = Some(Ok(o));
                }
                Err(e) => outcomes[k] = Some(Err(e.into())),
            }
        }
    }
    let outcomes: Vec<(PathBuf, Result<Outcome>)> = runs
        .into_iter()
        .zip(outcomes)
        .map(|(r, o)| {
            (
                r.dir().to_path_buf(),
                o.unwrap_or_else(|| Err(anyhow::anyhow!("not run"))),
            )
        })
        .collect();
    let mut failed = Vec::new();
    let mut interrupted = false;
    for (dir, r) in outcomes {
        match r {
            Ok(Outcome::Finished(_)) => {
                let figs = dir.join("figures");
                let steps = [2000, 10000, 18000, 26000, 34000, 50000, 100000];
                risc::figures::write_all(std::slice::from_ref(&dir), &figs, &steps, None)?;
            }
            Ok(Outcome::Interrupted(_)) => interrupted = true,
            Err(e) => failed.push(format!("{}: {e:#}", dir.display())),
        }
    }
    anyhow::ensure!(failed.is_empty(), "{}", failed.join("\n"));
    if interrupted {
        std::process::exit(risc::sweep::EXIT_INTERRUPTED);
    }
    Ok(())
}
