//! `risc rollout`: steps a continuous task with recorded actions and writes one CSV row per
//! step (`step`, the observation `s' ⊕ g`, `reward`, `success`).
//!
//! The actions file holds one action per line, numbers separated by spaces; blank lines
//! and lines starting with `#` are skipped. Errors name the file, the line and the field.

use anyhow::{Context, Result, bail};
use risc::config::EnvName;
use risc::env::RewardType;
use risc::env::demos::parse_numbers;
use risc::env::{ContinuousTask, TaskKind};
use std::fmt::Write as _;
use std::path::Path;

/// What to roll out.
pub struct RolloutArgs<'a> {
    /// The task.
    pub task: TaskKind,
    /// Index into the task's goal states (forward goals).
    pub goal_index: usize,
    /// Start state (`None`: the task's initial state), as written on the command line.
    pub start_state: Option<&'a str>,
    /// The actions file.
    pub actions: &'a Path,
    /// The output CSV.
    pub out: &'a Path,
    /// Reward reported in the `reward` column.
    pub reward_type: RewardType,
}

/// `risc rollout`: rolls `actions` out through task `env` and writes `out`.
///
/// # Errors
/// A task that is not continuous, and what [`run`] fails with.
pub fn command(
    env: EnvName,
    goal_index: usize,
    start_state: Option<&str>,
    actions: &Path,
    out: &Path,
    reward_type: RewardType,
) -> Result<()> {
    let Some(task) = env.task_kind() else {
        bail!("--env {}: rollout steps a continuous task", env.as_str());
    };
    let n = run(&RolloutArgs {
        task,
        goal_index,
        start_state,
        actions,
        out,
        reward_type,
    })?;
    eprintln!("wrote {} ({n} steps)", out.display());
    Ok(())
}

/// Parses the actions file: one action of `width` numbers per line.
///
/// # Errors
/// Names the file, the line and the field of the first malformed line.
pub fn read_actions(text: &str, name: &str, width: usize) -> Result<Vec<Vec<f32>>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let a = parse_numbers(t, name, i + 1, "action")?;
        if a.len() != width {
            bail!(
                "{name}:{}: field `action`: expected {width} numbers separated by spaces, found {}",
                i + 1,
                a.len()
            );
        }
        if let Some(bad) = a.iter().find(|v| !v.is_finite()) {
            bail!("{name}:{}: field `action`: {bad} is not finite", i + 1);
        }
        out.push(a);
    }
    Ok(out)
}

/// Runs the rollout and writes the CSV; returns the number of steps.
///
/// # Errors
/// Bad arguments or files, with the file, line and field named.
pub fn run(args: &RolloutArgs<'_>) -> Result<usize> {
    let mut task = ContinuousTask::new(args.task, args.reward_type);
    let dims = task.dims();
    let goals = task.goal_states();
    let goal = goals.get(args.goal_index).cloned().with_context(|| {
        format!(
            "--goal-index {}: the task has {} goal states (0 to {})",
            args.goal_index,
            goals.len(),
            goals.len().saturating_sub(1)
        )
    })?;
    task.reset();
    if let Some(text) = args.start_state {
        let s = parse_numbers(text, "--start-state", 1, "start_state")?;
        if s.len() != dims.obs {
            bail!(
                "--start-state: field `start_state`: expected {} numbers (the state without the goal), found {}",
                dims.obs,
                s.len()
            );
        }
        task.set_state(&s);
    }
    let name = args.actions.display().to_string();
    let text = std::fs::read_to_string(args.actions).with_context(|| format!("reading {name}"))?;
    let actions = read_actions(&text, &name, dims.action)?;
    let mut csv = String::from("step");
    for i in 0..dims.obs + dims.goal {
        let _ = write!(csv, ",obs_{i}");
    }
    csv.push_str(",reward,success\n");
    for (k, a) in actions.iter().enumerate() {
        let s = task.step(a);
        let _ = write!(csv, "{}", k + 1);
        for v in s.iter().chain(&goal) {
            let _ = write!(csv, ",{v}");
        }
        let _ = writeln!(
            csv,
            ",{},{}",
            task.reward(&s, &goal),
            u8::from(task.success(&s, &goal))
        );
    }
    std::fs::write(args.out, csv).with_context(|| format!("writing {}", args.out.display()))?;
    Ok(actions.len())
}
