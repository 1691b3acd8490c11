//! Sweeps on Slurm (`risc sweep PLAN --slurm`, `--status`): the plan's runs as one job
//! array of `risc train` processes, and every run's state joined to `squeue`'s view.
//!
//! Submission writes `<sweep>/slurm/sweep.sbatch` and submits it with `sbatch`: one array
//! task per run that is neither done nor already queued or running. Task `i` runs the
//! script's `RUNS[i]` through `risc sweep-task`, which is the local workers' per-run step
//! ([`super::Launcher::command`]: done → nothing, partial → resume, new → start). The task's
//! output goes to `<run>/slurm.log` (appended, one `==` line per attempt) and its exit
//! status to `<run>/slurm.exit`; `<sweep>/slurm/<job>.runs` maps the job's array indices to
//! run names, so that `--status` can join `squeue`'s view to the run directories.
//!
//! Preemption and time limits: the script asks for `--requeue` and for `USR1` some seconds
//! before the limit. The shell forwards `TERM` (preemption, `scancel`, `scontrol requeue`)
//! and `USR1` as `TERM` to `risc train`, which writes a checkpoint and exits with 130; after
//! `USR1` the task requeues itself, and the requeued task resumes from the checkpoint.

use super::status::{SweepStatus, error_text};
use super::{RunState, Sweep};
use crate::config::{RunSpec, SlurmOptions, check_sbatch_word};
use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Absolute paths the array tasks use.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlurmTarget {
    /// The `risc` binary every node runs.
    pub binary: PathBuf,
    /// The plan.
    pub plan: PathBuf,
    /// The sweep directory.
    pub out: PathBuf,
    /// The tasks' working directory (this process's).
    pub cwd: PathBuf,
}

impl SlurmTarget {
    /// The paths of `sweep` (read from `plan_path`): the plan's `[slurm] binary`, else
    /// `exe` (the running `risc`).
    ///
    /// # Errors
    /// A binary that is not a file, paths an `#SBATCH` line cannot hold (spaces), I/O.
    pub fn new(plan_path: &Path, sweep: &Sweep, opts: &SlurmOptions, exe: &Path) -> Result<Self> {
        let cwd = std::env::current_dir().map_err(|e| Error::io(".", e))?;
        let plan = std::fs::canonicalize(plan_path).map_err(|e| Error::io(plan_path, e))?;
        let binary = match &opts.binary {
            Some(b) => cwd.join(b),
            None => exe.to_path_buf(),
        };
        if !binary.is_file() {
            return Err(Error::config(
                "slurm.binary",
                binary.display(),
                "an existing file (build risc once and put it where every node sees it)",
            ));
        }
        let t = Self {
            binary,
            plan,
            out: cwd.join(&sweep.out),
            cwd,
        };
        for (what, p) in [("sweep directory", &t.out), ("working directory", &t.cwd)] {
            check_sbatch_word(what, &p.display().to_string())?;
        }
        Ok(t)
    }
}

/// A command that failed (`sbatch`, `squeue`).
fn command_error(what: &str, reason: impl Into<String>) -> Error {
    Error::Command {
        what: what.into(),
        reason: reason.into(),
    }
}

/// A word for bash, single-quoted.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// A run name for a job name: letters, digits, `.`, `-`, `_`.
fn job_name(name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("risc-{clean}")
}

/// The body of every array task (after the `#SBATCH` lines and the variables).
const TASK_BODY: &str = r#"run=${RUNS[$SLURM_ARRAY_TASK_ID]}
dir=$OUT/$run
mkdir -p "$dir"
log=$dir/slurm.log
echo "== $(date '+%F %T') job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} restart ${SLURM_RESTART_COUNT:-0} on $(hostname)" >>"$log"
# The run is this shell's child, so that the shell can pass signals on and record its exit
# status. TERM (preemption, scancel, scontrol requeue) is forwarded; USR1, which Slurm sends
# before the time limit, is forwarded as TERM too, and the task then requeues itself. Either
# way `risc train` writes a checkpoint and exits with 130, and the next attempt resumes.
"$RISC" sweep-task "$PLAN" --run "$run" >>"$log" 2>&1 </dev/null &
child=$!
trapped=0
requeue=0
trap 'trapped=1; kill -TERM "$child" 2>/dev/null' TERM
trap 'trapped=1; requeue=1; kill -TERM "$child" 2>/dev/null' USR1
rc=
while :; do
  trapped=0
  wait "$child"
  s=$?
  # 127: an earlier wait already returned the child's status (a trap ran just after it).
  if [ "$s" -eq 127 ] && [ -n "$rc" ]; then break; fi
  rc=$s
  [ "$trapped" = 1 ] || break
done
echo "== $(date '+%F %T') exit $rc" >>"$log"
# 75: another live process holds the run directory; its exit status is the one to keep.
[ "$rc" -eq 75 ] || echo "$rc" >"$dir/slurm.exit"
if [ "$requeue" = 1 ] && [ "$rc" -eq 130 ]; then
  echo "== requeued before the time limit" >>"$log"
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
case $rc in 0|75) exit 0 ;; *) exit "$rc" ;; esac
"#;

/// The `#SBATCH` lines of an array of `count` tasks.
fn sbatch_lines(sweep: &Sweep, opts: &SlurmOptions, t: &SlurmTarget, count: usize) -> Vec<String> {
    let mut array = format!("0-{}", count.saturating_sub(1));
    if let Some(n) = opts.max_parallel {
        array.push_str(&format!("%{n}"));
    }
    let mut lines = vec![
        format!("--job-name={}", job_name(&sweep.plan.name)),
        format!("--array={array}"),
        format!("--chdir={}", t.cwd.display()),
        format!("--output={}/slurm/%A_%a.out", t.out.display()),
        "--open-mode=append".into(),
        "--requeue".into(),
        format!("--signal=B:USR1@{}", opts.signal_seconds.unwrap_or(120)),
        "--ntasks=1".into(),
        format!("--cpus-per-task={}", opts.cpus_per_run.unwrap_or(1)),
    ];
    for (flag, _, value) in opts.word_options() {
        if let Some(v) = value {
            lines.push(format!("--{flag}={v}"));
        }
    }
    lines.extend(opts.extra_sbatch.iter().cloned());
    lines
}

/// The sbatch script that runs `runs` as one job array.
pub fn script(sweep: &Sweep, opts: &SlurmOptions, t: &SlurmTarget, runs: &[&RunSpec]) -> String {
    let mut s = format!(
        "#!/bin/bash\n# Written by `risc sweep {} --slurm` ({}): task i of the array runs RUNS[i].\n",
        t.plan.display(),
        crate::run::BUILD
    );
    for line in sbatch_lines(sweep, opts, t, runs.len()) {
        s.push_str(&format!("#SBATCH {line}\n"));
    }
    s.push_str("set -u\n");
    for (var, path) in [("RISC", &t.binary), ("PLAN", &t.plan), ("OUT", &t.out)] {
        s.push_str(&format!("{var}={}\n", quote(&path.display().to_string())));
    }
    s.push_str("RUNS=(\n");
    for r in runs {
        s.push_str(&format!("  {}\n", quote(&r.name)));
    }
    s.push_str(")\n");
    s.push_str(TASK_BODY);
    s
}

/// One task of a job array as `squeue` lists it.
#[derive(Clone, Debug)]
pub struct QueuedTask {
    /// `JOB_INDEX`.
    pub id: String,
    /// `PENDING`, `RUNNING`, ….
    pub state: String,
    /// Why it waits (`Resources`, `BeginTime`, …; `None` when running).
    pub reason: String,
}

impl QueuedTask {
    /// Whether it is running now (rather than waiting).
    pub fn running(&self) -> bool {
        matches!(
            self.state.as_str(),
            "RUNNING" | "COMPLETING" | "CONFIGURING"
        )
    }
}

/// This user's array tasks in the queue: (array job id, index) → task.
///
/// # Errors
/// If `squeue` is missing or fails (Slurm not reachable).
fn squeue() -> Result<BTreeMap<(String, usize), QueuedTask>> {
    let out = Command::new("squeue")
        .args(["--noheader", "--array", "--me", "--format=%F|%K|%T|%r"])
        .output()
        .map_err(|e| command_error("running squeue (is this a Slurm node?)", e.to_string()))?;
    if !out.status.success() {
        return Err(command_error("squeue failed", last_line(&out.stderr)));
    }
    let mut tasks = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        let [job, index, state, reason] = f[..] else {
            continue;
        };
        let Ok(index) = index.parse::<usize>() else {
            continue;
        };
        let task = QueuedTask {
            id: format!("{job}_{index}"),
            state: state.into(),
            reason: reason.into(),
        };
        tasks.insert((job.to_string(), index), task);
    }
    Ok(tasks)
}

/// The sweep's runs that are in the queue, by run name, from `squeue` and the
/// `slurm/<job>.runs` files of `out`.
///
/// # Errors
/// If Slurm is not reachable.
pub fn queued(out: &Path) -> Result<BTreeMap<String, QueuedTask>> {
    let tasks = squeue()?;
    let mut runs = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(out.join("slurm")) else {
        return Ok(runs);
    };
    for path in entries.filter_map(|e| e.ok().map(|e| e.path())) {
        let (Some(job), Some("runs")) = (
            path.file_stem().and_then(|s| s.to_str()),
            path.extension().and_then(|s| s.to_str()),
        ) else {
            continue;
        };
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        for (index, name) in text.lines().enumerate() {
            if let Some(task) = tasks.get(&(job.to_string(), index)) {
                runs.insert(name.to_string(), task.clone());
            }
        }
    }
    Ok(runs)
}

/// The last non-empty line of a command's output (Slurm's tools end with the fatal one).
fn last_line(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("no output")
        .trim()
        .to_string()
}

/// `sbatch --parsable SCRIPT`: the job id.
fn sbatch(script: &Path) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| command_error("running sbatch (is this a Slurm node?)", e.to_string()))?;
    if !out.status.success() {
        let what = format!("sbatch {} failed", script.display());
        return Err(command_error(&what, last_line(&out.stderr)));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(command_error(
            "sbatch printed no job id",
            format!("{text:?}"),
        ));
    }
    Ok(id)
}

/// The runs of `sweep` that are neither done nor in `queue`: what a submission submits.
pub fn pending<'a>(sweep: &'a Sweep, queue: &BTreeMap<String, QueuedTask>) -> Vec<&'a RunSpec> {
    sweep
        .runs
        .iter()
        .filter(|r| sweep.state(r) != RunState::Done && !queue.contains_key(&r.name))
        .collect()
}

/// A submitted job array.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Submission {
    /// The array's job id.
    pub job: String,
    /// The script (`<sweep>/slurm/sweep.sbatch`).
    pub script: PathBuf,
}

/// Submits `runs` (non-empty) as one job array: writes the script `text` and
/// `<sweep>/slurm/<job>.runs`, and records each run as queued in `sweep_status.json`.
///
/// # Errors
/// An unreachable Slurm (`sbatch`), I/O errors naming the file.
pub fn submit(target: &SlurmTarget, runs: &[&RunSpec], text: &str) -> Result<Submission> {
    let dir = target.out.join("slurm");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let path = dir.join("sweep.sbatch");
    std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
    let job = sbatch(&path)?;
    let names: String = runs.iter().map(|r| format!("{}\n", r.name)).collect();
    let runs_file = dir.join(format!("{job}.runs"));
    std::fs::write(&runs_file, names).map_err(|e| Error::io(&runs_file, e))?;
    let mut status = SweepStatus::read(&target.out);
    for (i, r) in runs.iter().enumerate() {
        status
            .runs
            .insert(r.name.clone(), format!("queued (job {job}_{i})"));
    }
    status.write(&target.out)?;
    Ok(Submission { job, script: path })
}

/// Where one run stands: a label (`done`, `running`, `queued`, `failed`, `partial`, `new`)
/// and details.
pub fn run_state(
    dir: &Path,
    queue: Option<&QueuedTask>,
    recorded: Option<&String>,
) -> (&'static str, String) {
    if dir.join("summary.json").exists() {
        return ("done", String::new());
    }
    if let Some(t) = queue {
        return if t.running() {
            ("running", format!("job {}", t.id))
        } else {
            let resumes = dir.join(crate::metrics::CHECKPOINT).exists();
            let then = if resumes {
                "; resumes from its checkpoint"
            } else {
                ""
            };
            (
                "queued",
                format!("job {} ({}, {}){then}", t.id, t.state, t.reason),
            )
        };
    }
    if let Some(pid) = live_lock(dir) {
        return ("running", format!("process {pid} holds run.lock"));
    }
    let exit = std::fs::read_to_string(dir.join("slurm.exit"))
        .ok()
        .and_then(|t| t.trim().parse::<i32>().ok());
    match exit {
        Some(code) if code != 0 && code != 130 => {
            return ("failed", format!("exit {code}: {}", last_error(dir)));
        }
        _ => {}
    }
    if let Some(text) = recorded.and_then(|t| t.strip_prefix("failed ")) {
        return ("failed", text.to_string());
    }
    if dir.join(crate::metrics::CHECKPOINT).exists() {
        return ("partial", "interrupted; resumes from its checkpoint".into());
    }
    ("new", String::new())
}

/// The PID in `run.lock` when that process is alive on this machine.
fn live_lock(dir: &Path) -> Option<u32> {
    let pid: u32 = std::fs::read_to_string(dir.join("run.lock"))
        .ok()?
        .trim()
        .parse()
        .ok()?;
    Path::new(&format!("/proc/{pid}")).exists().then_some(pid)
}

/// The error of the last attempt in `slurm.log` (which starts at its last `== … restart`
/// line).
fn last_error(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("slurm.log")).unwrap_or_default();
    let start = text
        .match_indices("== ")
        .map(|(i, _)| i)
        .filter(|&i| i == 0 || text.as_bytes()[i - 1] == b'\n')
        .filter(|&i| {
            text[i..]
                .lines()
                .next()
                .is_some_and(|l| l.contains(" restart "))
        })
        .last()
        .unwrap_or(0);
    error_text(&text[start..], 3)
}

/// Every run's state (the run directory joined to `squeue`'s view when Slurm is reachable).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlurmView {
    /// Per run, in the plan's order: name, label ([`run_state`]) and details.
    pub runs: Vec<(String, &'static str, String)>,
    /// `with squeue's view`, or `without squeue (<why>)`.
    pub note: String,
}

/// `risc sweep PLAN --status`: every run's state, also written to `sweep_status.json` when
/// the sweep directory exists.
///
/// # Errors
/// An unwritable sweep directory.
pub fn view(sweep: &Sweep) -> Result<SlurmView> {
    let (queue, note) = match queued(&sweep.out) {
        Ok(q) => (q, "with squeue's view".to_string()),
        Err(e) => (BTreeMap::new(), format!("without squeue ({e})")),
    };
    let recorded = SweepStatus::read(&sweep.out);
    let mut status = SweepStatus::default();
    let mut runs = Vec::new();
    for r in &sweep.runs {
        let (label, detail) = run_state(
            &sweep.dir(r),
            queue.get(&r.name),
            recorded.runs.get(&r.name),
        );
        let entry = if detail.is_empty() {
            label.to_string()
        } else {
            format!("{label}: {detail}")
        };
        status.runs.insert(r.name.clone(), entry);
        runs.push((r.name.clone(), label, detail));
    }
    if sweep.out.is_dir() {
        status.write(&sweep.out)?;
    }
    Ok(SlurmView { runs, note })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_is_one_array_over_the_given_runs() {
        let text = "name = \"x\"\nout = \"/s/out\"\n[slurm]\nqos = \"long\"\nmax_parallel = 3\n\
                    [[group]]\nmethods = [\"risc\", \"rc\"]\nseeds = [0]\nsteps = 10\n";
        let plan = crate::config::SweepPlan::parse(text, "x.toml").expect("plan");
        let runs = plan.expand();
        let opts = plan.slurm.clone().expect("[slurm]");
        let sweep = Sweep {
            plan,
            runs: runs.clone(),
            out: PathBuf::from("/s/out"),
        };
        let t = SlurmTarget {
            binary: PathBuf::from("/bin/it's/risc"),
            plan: PathBuf::from("/s/x.toml"),
            out: PathBuf::from("/s/out"),
            cwd: PathBuf::from("/s"),
        };
        let s = script(&sweep, &opts, &t, &[&runs[1]]);
        for line in [
            "#SBATCH --array=0-0%3",
            "#SBATCH --qos=long",
            "#SBATCH --output=/s/out/slurm/%A_%a.out",
            "RISC='/bin/it'\\''s/risc'",
            "  'four-rooms-rc-paper-s0'\n)",
        ] {
            assert!(s.contains(line), "{line}: {s}");
        }
        assert!(!s.contains("four-rooms-risc-paper-s0"), "{s}");
    }

    #[test]
    fn a_failed_run_reports_the_error_of_its_last_attempt() {
        let dir = std::env::temp_dir().join(format!("risc-slurm-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        std::fs::write(
            dir.join("slurm.log"),
            "== 1 job 4_0 restart 0 on a\nError: first\n== 2 exit 1\n\
             == 3 job 4_0 restart 1 on b\nError: second\n\nStack backtrace:\n  0: x\n== 4 exit 1\n",
        )
        .expect("log");
        std::fs::write(dir.join("slurm.exit"), "1\n").expect("exit");
        let (label, detail) = run_state(&dir, None, None);
        assert_eq!(
            (label, detail.as_str()),
            ("failed", "exit 1: Error: second")
        );
        std::fs::write(dir.join("slurm.exit"), "130\n").expect("exit");
        assert_eq!(run_state(&dir, None, None).0, "new");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
