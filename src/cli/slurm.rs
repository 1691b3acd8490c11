//! `risc sweep PLAN --slurm [--dry-run]` and `--status`: what [`risc::sweep::slurm`] does,
//! printed.

use super::sweep;
use anyhow::{Context, Result, bail};
use risc::sweep::Sweep;
use risc::sweep::slurm::{SlurmTarget, pending, queued, script, submit as submit_array, view};
use std::collections::BTreeMap;
use std::path::Path;

/// `risc sweep PLAN --slurm [--dry-run]`: submits every run that is neither done nor in the
/// queue as one job array (with `dry_run`: checks and lists the runs and prints the script).
///
/// # Errors
/// A bad plan, an unreachable Slurm (`sbatch`, `squeue`), I/O errors; with `dry_run`, runs
/// with an invalid config.
pub fn submit(plan_path: &Path, dry_run: bool) -> Result<()> {
    let sweep = Sweep::load(plan_path)?;
    let opts = sweep.plan.slurm.clone().unwrap_or_default();
    let exe = std::env::current_exe().context("locating the risc binary")?;
    let target = SlurmTarget::new(plan_path, &sweep, &opts, &exe)?;
    let queue = match queued(&target.out) {
        Ok(q) => q,
        Err(e) if dry_run => {
            println!("(no queue: {e})");
            BTreeMap::new()
        }
        Err(e) => return Err(e.into()),
    };
    let runs = pending(&sweep, &queue);
    let skipped = sweep.runs.len() - runs.len();
    let text = script(&sweep, &opts, &target, &runs);
    if dry_run {
        let invalid = sweep::list(&sweep);
        println!(
            "would submit {} runs ({skipped} done or queued):",
            runs.len()
        );
        for (i, r) in runs.iter().enumerate() {
            println!("  [{i}] {}", r.name);
        }
        if !runs.is_empty() {
            print!("{text}");
        }
        if invalid > 0 {
            bail!("{invalid} of the plan's runs have an invalid config (above)");
        }
        return Ok(());
    }
    if runs.is_empty() {
        println!(
            "nothing to submit: all {} runs of {} are done, queued or running",
            sweep.runs.len(),
            target.out.display()
        );
        return Ok(());
    }
    let job = submit_array(&target, &runs, &text)?;
    println!(
        "submitted job array {}: {} runs ({skipped} done or queued); script {}",
        job.job,
        runs.len(),
        job.script.display()
    );
    println!(
        "follow it with `risc sweep {} --status`",
        plan_path.display()
    );
    Ok(())
}

/// `risc sweep PLAN --status`: every run's state from its directory, joined to `squeue`'s
/// view when Slurm is reachable; also written to `sweep_status.json`.
///
/// # Errors
/// A bad plan or an unwritable sweep directory.
pub fn status(plan_path: &Path) -> Result<()> {
    let sweep = Sweep::load(plan_path)?;
    let v = view(&sweep)?;
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for (name, label, detail) in &v.runs {
        println!("{}", format!("{label:<8} {name}  {detail}").trim_end());
        *counts.entry(label).or_default() += 1;
    }
    let summary: Vec<String> = ["done", "running", "queued", "failed", "partial", "new"]
        .iter()
        .filter_map(|l| counts.get(l).map(|n| format!("{n} {l}")))
        .collect();
    println!(
        "{} runs in {}: {} ({})",
        sweep.runs.len(),
        sweep.out.display(),
        summary.join(", "),
        v.note
    );
    Ok(())
}
