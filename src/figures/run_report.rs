//! The report of `risc report` and `risc.report`: the paper's own numbers (`--paper DIR`) and
//! the tables and figures of our runs.

use super::Context;
use super::charts::{read_evals, read_fig3};
use super::group_figures::{self, FigureOptions, GroupRuns, SeedRun};
use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::report::{
    ConfidenceInterval, CurveMetric, PaperReport, mean, percentile_bootstrap_ci, standard_error,
};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Reproduces the paper's table and aggregates from its raw curves in `dir` (the paper's
/// data, `assets/paper`): writes `paper.md` and `paper_numbers.csv` to `out` and returns
/// the markdown.
///
/// # Errors
/// [`crate::Error::Figure`] naming the file that could not be read or written.
pub fn write_paper_report(dir: &Path, out: &Path) -> Result<String> {
    let report =
        PaperReport::from_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let md = report.to_markdown();
    write(&out.join("paper.md"), &md)?;
    write(&out.join("paper_numbers.csv"), &report.to_long_csv())?;
    Ok(md)
}

/// What [`write_runs_report`] wrote.
#[derive(Clone, Debug)]
pub struct RunsReport {
    /// `runs.md`'s text.
    pub markdown: String,
    /// Every file written: `runs.md`, `runs_long.csv`, `iqm_progress.csv` and the figures.
    pub files: Vec<PathBuf>,
}

/// One run directory's data.
struct RunData {
    dir: PathBuf,
    config: ExperimentConfig,
    evals: Vec<(u64, f64, f64)>,
    gaps: Vec<(u64, f64)>,
}

/// `[low, high]` with `digits` decimals.
fn ci_text(c: ConfidenceInterval, digits: usize) -> String {
    format!("[{:.digits$}, {:.digits$}]", c.low, c.high)
}

/// Run directories, with every sweep directory (one holding `sweep_status.json`) replaced
/// by its run directories (the subdirectories with a `config.toml`), in name order.
fn expand_sweeps(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for d in dirs {
        if !d.join("sweep_status.json").is_file() {
            out.push(d.clone());
            continue;
        }
        let mut runs: Vec<PathBuf> = std::fs::read_dir(d)
            .with_context(|| format!("reading sweep directory {}", d.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("config.toml").is_file())
            .collect();
        runs.sort();
        out.extend(runs);
    }
    Ok(out)
}

fn load_run(dir: &Path) -> Result<RunData> {
    let config = ExperimentConfig::from_run_dir(dir)
        .with_context(|| format!("{}: not a run directory", dir.display()))?;
    let evals = read_evals(dir)?
        .iter()
        .map(|e| (e.step, e.success, e.ret))
        .collect();
    let gaps = if dir.join("fig3.jsonl").exists() {
        read_fig3(dir)?
            .iter()
            .filter_map(|r| r.optimal_q_gap_pct.map(|g| (r.step, g)))
            .collect()
    } else {
        Vec::new()
    };
    Ok(RunData {
        dir: dir.to_path_buf(),
        config,
        evals,
        gaps,
    })
}

/// The score an evaluation gives a run's task: its success fraction, or for the dense walker
/// its return (as the paper scores Minitaur).
fn score_of(r: &RunData, e: &(u64, f64, f64)) -> f64 {
    match CurveMetric::for_env(r.config.env) {
        CurveMetric::Success => e.1,
        CurveMetric::Return => e.2,
    }
}

/// The mean score of the run's last 5 evaluations at steps `≤ upto`.
fn last5(r: &RunData, upto: u64) -> Option<f64> {
    let v: Vec<f64> = r
        .evals
        .iter()
        .filter(|e| e.0 <= upto)
        .map(|e| score_of(r, e))
        .collect();
    let tail = &v[v.len().saturating_sub(5)..];
    mean(tail)
}

/// Options of [`write_runs_report`] (the `risc report RUNS…` flags).
#[derive(Clone, Copy, Debug)]
pub struct RunsOptions<'a> {
    /// Step at which the optimal-Q gap of 4rooms runs is read (the window `(gap_step − 10k, gap_step]`).
    pub gap_step: u64,
    /// Only evaluations at steps `≤ upto` count.
    pub upto: u64,
    /// The group that P(base > Y) compares against the others.
    pub base: Option<&'a str>,
    /// Centred rolling window of the learning curves.
    pub window: Option<usize>,
    /// The paper's data directory, drawn and tabulated beside ours.
    pub compare_paper: Option<&'a Path>,
}

/// Tables and figures of our runs: per task × method, the last-5 eval score (success; the
/// walker's return) (mean over
/// seeds with a 95 % bootstrap interval), per-seed scores, the optimal-Q gap near `gap_step`,
/// the aggregates, learning curves, areas under them and the IQM-progress curve (see
/// `group_figures.rs`); plus a long CSV `task,method,preset_dir,seed,step,metric,value`
/// of every per-run number. `dirs` are run directories or sweep directories (one holding
/// `sweep_status.json` stands for its runs).
///
/// # Errors
/// [`crate::Error::Figure`] naming a directory that is not a run directory, or a file
/// that could not be read, drawn or written.
pub fn write_runs_report(
    dirs: &[PathBuf],
    out: &Path,
    opts: &RunsOptions<'_>,
) -> Result<RunsReport> {
    let (gap_step, upto, base) = (opts.gap_step, opts.upto, opts.base);
    let dirs = expand_sweeps(dirs)?;
    let runs: Vec<RunData> = dirs.iter().map(|d| load_run(d)).collect::<Result<_>>()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut long = long_rows(&runs);
    let mut groups: Groups<'_> = BTreeMap::new();
    for r in &runs {
        let key = (r.config.env.as_str().to_string(), label(r));
        groups.entry(key).or_default().push(r);
    }
    let mut md = score_table(&groups, gap_step, upto);
    md.push_str(&aggregate_table(&groups, upto, base));
    let figure_groups = figure_groups(&groups, upto);
    let figures = group_figures::write(
        &figure_groups,
        out,
        &FigureOptions {
            window: opts.window,
            paper: opts.compare_paper,
        },
    )?;
    md.push_str(&figures.markdown);
    long.push_str(&figures.long_rows);
    write(&out.join("runs.md"), &md)?;
    write(&out.join("runs_long.csv"), &long)?;
    let mut files = vec![out.join("runs.md"), out.join("runs_long.csv")];
    files.extend(figures.files);
    Ok(RunsReport {
        markdown: md,
        files,
    })
}

/// The runs grouped by (task, label), each group's runs in the order given.
type Groups<'a> = BTreeMap<(String, String), Vec<&'a RunData>>;

/// The long CSV's header and every run's evaluation and optimal-Q gap rows.
fn long_rows(runs: &[RunData]) -> String {
    let mut long = String::from("task,method,preset_dir,seed,step,metric,value\n");
    for r in runs {
        let tag = r.dir.display();
        let (env, lab, seed) = (r.config.env.as_str(), label(r), r.config.seed);
        for &(s, succ, ret) in &r.evals {
            for (metric, v) in [("eval_success", succ), ("eval_return", ret)] {
                let _ = writeln!(long, "{env},{lab},{tag},{seed},{s},{metric},{v}");
            }
        }
        for &(s, g) in &r.gaps {
            let _ = writeln!(long, "{env},{lab},{tag},{seed},{s},optimal_q_gap_pct,{g}");
        }
    }
    long
}

/// The per task × label table: seeds, rank in task, last-5 score with its bootstrap CI
/// (each group's from its own [`group_figures::bootstrap_rng`] stream), per-seed scores,
/// first step at ≥ 0.9 and the optimal-Q gap over `(gap_step − 10k, gap_step]`.
fn score_table(groups: &Groups<'_>, gap_step: u64, upto: u64) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | method | seeds | rank in task | last-5 eval score: success, return for minitaur (mean [95% CI]) | per seed | first step with success ≥ 0.9 (per seed) | optimal-Q gap % over ({}k, {}k], mean ± s.e. (per seed) |",
        gap_step.saturating_sub(10_000) / 1000,
        gap_step / 1000
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let ranks = task_ranks(groups, upto);
    for ((task, method), rs) in groups {
        let scores: Vec<f64> = rs.iter().filter_map(|r| last5(r, upto)).collect();
        let m = mean(&scores).unwrap_or(f64::NAN);
        let rng = &mut group_figures::bootstrap_rng(&format!("score/{task}/{method}"));
        let ci = percentile_bootstrap_ci(&scores, |v| mean(v).unwrap_or(f64::NAN), 2000, 0.95, rng)
            .map_or_else(|_| String::new(), |c| ci_text(c, 2));
        let per_seed: Vec<String> = rs
            .iter()
            .zip(&scores)
            .map(|(r, s)| format!("s{}: {s:.2}", r.config.seed))
            .collect();
        let first: Vec<String> = rs
            .iter()
            .map(|r| {
                r.evals
                    .iter()
                    .find(|e| e.1 >= 0.9 && e.0 <= upto)
                    .map_or("never".into(), |e| e.0.to_string())
            })
            .collect();
        let rank = ranks
            .get(&(task.clone(), method.clone()))
            .map_or("—".to_string(), |r| r.to_string());
        let _ = writeln!(
            md,
            "| {task} | {method} | {} | {rank} | {m:.2} {ci} | {} | {} | {} |",
            rs.len(),
            per_seed.join(", "),
            first.join(", "),
            gap_cell(rs, gap_step)
        );
    }
    md
}

/// The optimal-Q gap cell: per seed the mean gap over `(gap_step − 10k, gap_step]`, then
/// mean ± s.e. over seeds with the seeds' values; `—` without gaps.
fn gap_cell(rs: &[&RunData], gap_step: u64) -> String {
    let lo = gap_step.saturating_sub(10_000);
    let gaps: Vec<f64> = rs
        .iter()
        .filter_map(|r| {
            let w: Vec<f64> = r
                .gaps
                .iter()
                .filter(|g| g.0 > lo && g.0 <= gap_step)
                .map(|g| g.1)
                .collect();
            mean(&w)
        })
        .collect();
    let per_seed_gap: Vec<String> = gaps.iter().map(|g| format!("{g:.0}")).collect();
    match (mean(&gaps), standard_error(&gaps)) {
        (Some(g), Some(se)) => format!("{g:.1} ± {se:.1} ({})", per_seed_gap.join(", ")),
        (Some(g), None) => format!("{g:.1}"),
        _ => "—".into(),
    }
}

/// The groups as the figures need them: each run's curve of its task's metric and its gaps,
/// at steps `≤ upto`.
fn figure_groups(groups: &Groups<'_>, upto: u64) -> Vec<GroupRuns> {
    groups
        .iter()
        .filter_map(|((_, label), rs)| {
            let first = rs.first()?;
            let task = first.config.env;
            let seeds = rs
                .iter()
                .map(|r| SeedRun {
                    seed: r.config.seed,
                    dir: r.dir.display().to_string(),
                    curve: r
                        .evals
                        .iter()
                        .filter(|e| e.0 <= upto)
                        .map(|e| (e.0 as f64, score_of(r, e)))
                        .collect(),
                    gaps: r
                        .gaps
                        .iter()
                        .filter(|g| g.0 <= upto)
                        .map(|g| (g.0 as f64, g.1))
                        .collect(),
                })
                .collect();
            // The budget, or the last evaluation if later (the final one is logged at
            // `train_steps + 1`), within `--upto`.
            let limit = rs
                .iter()
                .map(|r| {
                    let last = r.evals.iter().map(|e| e.0).filter(|&s| s <= upto).max();
                    r.config.train_steps.min(upto).max(last.unwrap_or(0))
                })
                .max()
                .unwrap_or(0) as f64;
            Some(GroupRuns {
                task,
                label: label.clone(),
                method: first.config.method.as_str().to_string(),
                limit,
                seeds,
            })
        })
        .collect()
}

/// Each group's rank within its task by mean last-5 score: 1 is the best, and groups with
/// equal means share the best rank among them (competition ranking, "1, 1, 3").
fn task_ranks(groups: &Groups<'_>, upto: u64) -> BTreeMap<(String, String), usize> {
    let means: BTreeMap<&(String, String), f64> = groups
        .iter()
        .filter_map(|(k, rs)| {
            let scores: Vec<f64> = rs.iter().filter_map(|r| last5(r, upto)).collect();
            mean(&scores).map(|m| (k, m))
        })
        .collect();
    means
        .iter()
        .map(|(k, &m)| {
            let better = means.iter().filter(|(o, v)| o.0 == k.0 && **v > m).count();
            ((*k).clone(), better + 1)
        })
        .collect()
}

/// Per-task min–max normalised last-5 scores aggregated over tasks: IQM and mean with
/// stratified-bootstrap 95 % CIs (2 000 resamples, each method's from its own
/// [`group_figures::bootstrap_rng`] stream), and P(first method > other).
fn aggregate_table(groups: &Groups<'_>, upto: u64, base: Option<&str>) -> String {
    use crate::report::{
        aggregate_iqm, aggregate_mean, probability_of_improvement, stratified_bootstrap_ci,
    };
    let scales = TaskScales::of(groups);
    let mut methods: Vec<String> = groups.keys().map(|k| k.1.clone()).collect();
    methods.sort();
    methods.dedup();
    let matrix = |m: &str| scales.normalised(groups, m, upto);
    let mut md = String::new();
    let _ = writeln!(md, "\n| method | tasks | IQM [95% CI] | mean [95% CI] |");
    let _ = writeln!(md, "|---|---|---|---|");
    let fmt_ci = |c: std::result::Result<ConfidenceInterval, _>| {
        c.map_or_else(|_| String::new(), |c| ci_text(c, 3))
    };
    for m in &methods {
        let Some(x) = matrix(m) else { continue };
        let iqm = aggregate_iqm(&x).unwrap_or(f64::NAN);
        let mean = aggregate_mean(&x).unwrap_or(f64::NAN);
        let iqm_of = |s: &[Vec<f64>]| aggregate_iqm(s).unwrap_or(f64::NAN);
        let mean_of = |s: &[Vec<f64>]| aggregate_mean(s).unwrap_or(f64::NAN);
        let rng = &mut group_figures::bootstrap_rng(&format!("aggregate/{m}"));
        let ci_i = stratified_bootstrap_ci(&x, iqm_of, 2000, 0.95, rng);
        let ci_m = stratified_bootstrap_ci(&x, mean_of, 2000, 0.95, rng);
        let _ = writeln!(
            md,
            "| {m} | {} | {iqm:.3} {} | {mean:.3} {} |",
            x.len(),
            fmt_ci(ci_i),
            fmt_ci(ci_m)
        );
    }
    let base = match base {
        Some(b) => Some(b.to_string()),
        None => methods.iter().find(|m| m.starts_with("risc")).cloned(),
    };
    if let Some((base, x)) = base.and_then(|b| matrix(&b).map(|x| (b, x))) {
        let _ = writeln!(md, "\n| P({base} > Y) | Y |\n|---|---|");
        for m in methods.iter().filter(|m| **m != base) {
            if let Some(p) = matrix(m).and_then(|y| probability_of_improvement(&x, &y).ok()) {
                let _ = writeln!(md, "| {p:.3} | {m} |");
            }
        }
    }
    md
}

/// The tasks of a report and each one's min–max bounds over every evaluation on it.
struct TaskScales {
    tasks: Vec<String>,
    bounds: BTreeMap<String, (f64, f64)>,
}

impl TaskScales {
    fn of(groups: &Groups<'_>) -> Self {
        let mut tasks: Vec<String> = groups.keys().map(|k| k.0.clone()).collect();
        tasks.dedup();
        let bounds = tasks
            .iter()
            .map(|t| {
                let vals = groups
                    .iter()
                    .filter(|(k, _)| &k.0 == t)
                    .flat_map(|(_, rs)| {
                        rs.iter()
                            .flat_map(|r| r.evals.iter().map(|e| score_of(r, e)))
                    });
                let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
                (t.clone(), (lo, hi))
            })
            .collect();
        Self { tasks, bounds }
    }

    /// Label `m`'s normalised last-5 scores, a row per task (seeds in run order); `None`
    /// unless it has runs on every task.
    fn normalised(&self, groups: &Groups<'_>, m: &str, upto: u64) -> Option<Vec<Vec<f64>>> {
        self.tasks
            .iter()
            .map(|t| {
                let rs = groups.get(&(t.clone(), m.to_string()))?;
                let (lo, hi) = self.bounds[t];
                let span = if hi > lo { hi - lo } else { 1.0 };
                Some(
                    rs.iter()
                        .filter_map(|r| last5(r, upto))
                        .map(|v| (v - lo) / span)
                        .collect(),
                )
            })
            .collect()
    }
}

/// The group label of a run: its directory name without the env prefix and the `-s<seed>`
/// suffix (sweep names are `<env>-<method>-<preset>[-<setting>…]-s<seed>`), so presets and
/// settings stay apart; the method name if nothing remains.
fn label(r: &RunData) -> String {
    let name = r
        .dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let env_prefix = format!("{}-", r.config.env.as_str());
    let rest = name.strip_prefix(&env_prefix).unwrap_or(&name);
    let seed_suffix = format!("-s{}", r.config.seed);
    let rest = rest.strip_suffix(&seed_suffix).unwrap_or(rest);
    if rest.is_empty() {
        r.config.method.as_str().to_string()
    } else {
        rest.to_string()
    }
}
