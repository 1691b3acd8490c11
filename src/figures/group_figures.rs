//! The figures and figure tables of `risc report RUNS…`: learning curves per task (Figure 5),
//! the area under each curve (Figure 7), the IQM-vs-training-progress curve (Figure 4, right),
//! the 4rooms optimal-Q gap, and with `--compare-paper` the paper's curves and scores beside
//! ours. Every figure is written as SVG and PNG under `<out>/figures/`.

use super::Context;
use super::charts::{Band, ChartText, band_chart, group_colour, paper_gap_series, step_label};
use super::svg_png::write_svg_png;
use crate::config::{EnvName, Method};
use crate::error::Result;
use crate::report::{
    CurveMetric, MeanCurve, PaperData, PaperEnv, ProgressPoint, ProgressTask, curve_area,
    iqm_progress, mean, progress_fractions, standard_error,
};
use crate::seed::SeedStream;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Fractions of training on the IQM-progress curve (the paper's 20).
pub const PROGRESS_POINTS: usize = 20;
/// Stratified-bootstrap resamples per IQM-progress point (fewer than the 2 000 of the
/// aggregate table: 20 points × every method, and the band is a guide, not a headline).
pub const PROGRESS_REPS: usize = 500;
/// Master seed of the report's bootstrap streams (`report/iqm-progress/<method>`, and the
/// score and aggregate tables' `report/score/<task>/<method>`, `report/aggregate/<method>`).
pub const PROGRESS_SEED: u64 = 0;

/// The bootstrap stream `report/<name>` of [`PROGRESS_SEED`] for one group of intervals
/// (`iqm-progress/<method>`, `score/<task>/<method>`, `aggregate/<method>`). Each group draws
/// from its own, so its intervals do not move when another method's runs join the report
/// (as rliable's `get_interval_estimates` with a fixed `random_state`).
pub(super) fn bootstrap_rng(name: &str) -> crate::seed::Rng {
    SeedStream::new(PROGRESS_SEED).rng(&format!("report/{name}"))
}

/// Evaluations averaged for a score (the paper's `num_to_average`).
const LAST_N: usize = 5;
/// The optimal-Q gap windows `(label, low, high)` compared with the paper, steps in
/// `(low, high]`: the first 5k steps, 30–35k (as the paper's Figure 3 summary) and the last 5k
/// of the paper's 50k steps.
const GAP_WINDOWS: [(&str, f64, f64); 3] = [
    ("(0, 5k]", 0.0, 5_000.0),
    ("(30k, 35k]", 30_000.0, 35_000.0),
    ("(45k, 50k]", 45_000.0, 50_000.0),
];

/// One seed of a group.
pub struct SeedRun {
    /// Seed.
    pub seed: u64,
    /// The run directory, as given.
    pub dir: String,
    /// `(step, value)` of the task's [`CurveMetric`], steps `≤ --upto`.
    pub curve: Vec<(f64, f64)>,
    /// `(step, optimal-Q gap %)` (4rooms runs with `fig3.jsonl`), steps `≤ --upto`.
    pub gaps: Vec<(f64, f64)>,
}

/// The runs of one task × group label.
pub struct GroupRuns {
    /// Task (env name).
    pub task: EnvName,
    /// Group label (e.g. `risc-tuned`).
    pub label: String,
    /// The method of the runs (colour and paper matching).
    pub method: String,
    /// The step budget of the group: its largest `train_steps`, or its last evaluation step if
    /// later (the final evaluation is logged at `train_steps + 1`), capped by `--upto`.
    pub limit: f64,
    /// Its seeds.
    pub seeds: Vec<SeedRun>,
}

/// Options of the figure part of the report.
pub struct FigureOptions<'a> {
    /// Centred rolling window for the learning curves.
    pub window: Option<usize>,
    /// The paper's data directory, for `--compare-paper`.
    pub paper: Option<&'a Path>,
}

/// What the figure part adds to the report.
pub struct FigureReport {
    /// Markdown sections (figures linked relative to the output directory).
    pub markdown: String,
    /// Long-CSV rows (`task,method,preset_dir,seed,step,metric,value`): `auc` per seed.
    pub long_rows: String,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Colour variants: the index of each label among the labels of the same method.
fn colours(groups: &[GroupRuns]) -> BTreeMap<String, plotters::style::RGBColor> {
    let mut by_method: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for g in groups {
        let labels = by_method.entry(g.method.as_str()).or_default();
        if !labels.contains(&g.label.as_str()) {
            labels.push(g.label.as_str());
        }
    }
    let mut out = BTreeMap::new();
    for (method, mut labels) in by_method {
        labels.sort_unstable();
        for (i, l) in labels.into_iter().enumerate() {
            out.insert(l.to_string(), group_colour(method, i));
        }
    }
    out
}

/// The paper's name of our method, on the EARL tasks.
fn paper_method(method: &str) -> Option<&'static str> {
    crate::report::paper::methods::of(method.parse::<Method>().ok()?)
}

/// The paper's 4rooms gap-curve name of our method.
fn paper_gap_method(method: &str) -> Option<&'static str> {
    method.parse::<Method>().ok()?.row().gap_name
}

fn last_n_mean(curve: &[(f64, f64)], upto: f64) -> Option<f64> {
    let v: Vec<f64> = curve.iter().filter(|p| p.0 <= upto).map(|p| p.1).collect();
    mean(&v[v.len().saturating_sub(LAST_N)..])
}

fn pm(values: &[f64], digits: usize) -> String {
    match (mean(values), standard_error(values)) {
        (Some(m), Some(se)) => format!("{m:.digits$} ± {se:.digits$}"),
        (Some(m), None) => format!("{m:.digits$}"),
        _ => "—".into(),
    }
}

fn figure_link(md: &mut String, alt: &str, stem: &str) {
    let _ = writeln!(
        md,
        "\n![{alt}](figures/{stem}.png)\n\n([SVG](figures/{stem}.svg))"
    );
}

/// Writes the figures into `out/figures/` and returns their Markdown and CSV rows.
///
/// # Errors
/// If a figure cannot be drawn or written, or the paper data cannot be read.
pub fn write(groups: &[GroupRuns], out: &Path, opts: &FigureOptions<'_>) -> Result<FigureReport> {
    let fig_dir = out.join("figures");
    let colours = colours(groups);
    let paper = match opts.paper {
        Some(dir) => Some((
            dir,
            PaperData::load(dir).with_context(|| format!("reading {}", dir.display()))?,
        )),
        None => None,
    };
    let mut report = FigureReport {
        markdown: String::new(),
        long_rows: String::new(),
        files: Vec::new(),
    };
    let mut tasks: Vec<EnvName> = groups.iter().map(|g| g.task).collect();
    tasks.sort_by_key(|t| t.as_str());
    tasks.dedup();

    learning_curves(
        groups,
        &tasks,
        &colours,
        opts,
        paper.as_ref(),
        &fig_dir,
        &mut report,
    )?;
    auc_table(groups, &mut report)?;
    progress(groups, &tasks, &colours, &fig_dir, out, &mut report)?;
    gap_curves(groups, &tasks, &colours, opts.paper, &fig_dir, &mut report)?;
    if let Some((dir, data)) = &paper {
        compare_paper(groups, &tasks, dir, data, &mut report);
    }
    Ok(report)
}

fn stem_of(task: EnvName, what: &str) -> String {
    format!("{what}-{}", task.as_str())
}

#[allow(clippy::too_many_arguments)]
fn learning_curves(
    groups: &[GroupRuns],
    tasks: &[EnvName],
    colours: &BTreeMap<String, plotters::style::RGBColor>,
    opts: &FigureOptions<'_>,
    paper: Option<&(&Path, PaperData)>,
    fig_dir: &Path,
    report: &mut FigureReport,
) -> Result<()> {
    let md = &mut report.markdown;
    let smoothing = opts.window.map_or_else(
        || "no smoothing".to_string(),
        |w| format!("each seed smoothed with a centred rolling mean of {w} evaluations"),
    );
    let _ = writeln!(
        md,
        "\n## Learning curves\n\nMean ± standard error over seeds at each evaluation step ({smoothing}); \
         a step counts the seeds evaluated there."
    );
    for &task in tasks {
        let metric = CurveMetric::for_env(task);
        let mut bands = Vec::new();
        let mut x_max = 1.0f64;
        let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for g in groups.iter().filter(|g| g.task == task) {
            let curves: Vec<Vec<(f64, f64)>> = g.seeds.iter().map(|s| s.curve.clone()).collect();
            let m = MeanCurve::from_seeds(&curves, opts.window)?;
            x_max = m.steps.iter().copied().fold(x_max, f64::max);
            for p in m.band() {
                y_lo = y_lo.min(p.2);
                y_hi = y_hi.max(p.3);
            }
            bands.push(Band {
                label: format!("{} (n = {})", g.label, g.seeds.len()),
                colour: colours[&g.label],
                points: m.band(),
                faded: false,
            });
        }
        let mut notes = Vec::new();
        if let Some((_, data)) = paper {
            paper_curves(
                groups,
                task,
                data,
                x_max,
                opts.window,
                colours,
                &mut bands,
                &mut notes,
            )?;
        }
        let y_range = match metric {
            CurveMetric::Success => (0.0, 1.02),
            CurveMetric::Return if y_hi > y_lo => {
                let pad = 0.05 * (y_hi - y_lo);
                (y_lo - pad, y_hi + pad)
            }
            CurveMetric::Return => (y_lo - 1.0, y_lo + 1.0),
        };
        let title = format!("{}: {} (Figure 5)", task.as_str(), metric.name());
        let svg = band_chart(
            &ChartText {
                title: &title,
                x_desc: "train step",
                y_desc: metric.name(),
                x_label: step_label,
            },
            (0.0, x_max),
            y_range,
            &bands,
        )?;
        let stem = stem_of(task, "curves");
        report
            .files
            .extend(write_svg_png(&fig_dir.join(&stem), &svg)?);
        let _ = writeln!(md, "\n### {}", task.as_str());
        figure_link(md, &title, &stem);
        for n in notes {
            let _ = writeln!(md, "\n{n}");
        }
    }
    Ok(())
}

/// The paper's mean ± s.e. curves of the methods we ran on `task`, clipped to our step range,
/// as faded bands.
#[allow(clippy::too_many_arguments)]
fn paper_curves(
    groups: &[GroupRuns],
    task: EnvName,
    data: &PaperData,
    x_max: f64,
    window: Option<usize>,
    colours: &BTreeMap<String, plotters::style::RGBColor>,
    bands: &mut Vec<Band>,
    notes: &mut Vec<String>,
) -> Result<()> {
    let Some(env) = PaperEnv::of_task(task) else {
        if task == EnvName::FourRooms {
            notes.push(
                "The paper's data holds no 4rooms success curves (only the optimal-Q gap, \
                 compared below), so no paper curve is drawn here."
                    .into(),
            );
        } else {
            notes.push(format!(
                "`{}` is not one of the paper's tasks; no paper curve is drawn.",
                task.as_str()
            ));
        }
        return Ok(());
    };
    let mut done: Vec<&str> = Vec::new();
    for g in groups.iter().filter(|g| g.task == task) {
        let Some(name) = paper_method(&g.method) else {
            continue;
        };
        if done.contains(&name) {
            continue;
        }
        done.push(name);
        let curves: Vec<Vec<(f64, f64)>> = data
            .runs
            .iter()
            .filter(|r| r.env == env && r.method == name)
            .map(|r| r.points.iter().map(|p| (p.train_step, p.value)).collect())
            .collect();
        if curves.is_empty() {
            notes.push(format!(
                "The paper's data has no {name} curves on {}.",
                env.label()
            ));
            continue;
        }
        let m = MeanCurve::from_seeds(&curves, window)?.clipped(0.0, x_max);
        if m.steps.is_empty() {
            notes.push(format!(
                "The paper evaluated {name} on {} first at step {}, after our last step {x_max}: \
                 no paper curve falls on these axes.",
                env.label(),
                curves
                    .iter()
                    .filter_map(|c| c.first().map(|p| p.0))
                    .fold(f64::INFINITY, f64::min)
            ));
            continue;
        }
        bands.push(Band {
            label: format!("paper: {name} (n = {})", curves.len()),
            colour: colours[&g.label],
            points: m.band(),
            faded: true,
        });
    }
    Ok(())
}

fn auc_table(groups: &[GroupRuns], report: &mut FigureReport) -> Result<()> {
    let md = &mut report.markdown;
    let _ = writeln!(
        md,
        "\n## Area under the learning curve (Figure 7)\n\nTrapezoidal area (`np.trapezoid`) under each \
         seed's raw (unsmoothed) curve over the evaluation steps it covers, in value × steps; \
         mean ± standard error over seeds. \"÷ steps\" divides each seed's area by the steps it \
         covers (the curve's average height).\n\n\
         | task | method | seeds | steps covered | AUC | AUC ÷ steps |\n|---|---|---|---|---|---|"
    );
    for g in groups {
        let mut areas = Vec::new();
        let mut heights = Vec::new();
        let mut ranges: Vec<(f64, f64)> = Vec::new();
        for s in &g.seeds {
            let Some((first, last, area)) = curve_area(&s.curve)? else {
                continue;
            };
            areas.push(area);
            heights.push(area / (last - first));
            ranges.push((first, last));
            let _ = writeln!(
                report.long_rows,
                "{},{},{},{},{last},auc,{area}",
                g.task.as_str(),
                g.label,
                s.dir,
                s.seed
            );
        }
        let covered = match ranges.first() {
            None => "—".to_string(),
            Some(r) if ranges.iter().all(|x| x == r) => format!("{}–{}", r.0, r.1),
            Some(_) => {
                let lo = ranges.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
                let hi = ranges.iter().map(|r| r.1).fold(f64::NEG_INFINITY, f64::max);
                format!("{lo}–{hi} (differs per seed)")
            }
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {covered} | {} | {} |",
            g.task.as_str(),
            g.label,
            areas.len(),
            pm(&areas, 0),
            pm(&heights, 3)
        );
    }
    Ok(())
}

/// Per task: the step limit (largest budget of its groups) and min–max bounds over every
/// evaluation of every run on it.
type TaskScales = (
    BTreeMap<&'static str, f64>,
    BTreeMap<&'static str, (f64, f64)>,
);

fn task_scales(groups: &[GroupRuns]) -> TaskScales {
    let mut limits: BTreeMap<&'static str, f64> = BTreeMap::new();
    let mut bounds: BTreeMap<&'static str, (f64, f64)> = BTreeMap::new();
    for g in groups {
        let l = limits.entry(g.task.as_str()).or_insert(0.0);
        *l = l.max(g.limit);
        let b = bounds
            .entry(g.task.as_str())
            .or_insert((f64::INFINITY, f64::NEG_INFINITY));
        for p in g.seeds.iter().flat_map(|s| s.curve.iter()) {
            *b = (b.0.min(p.1), b.1.max(p.1));
        }
    }
    (limits, bounds)
}

/// Figure 4 (right): the IQM of normalised scores over training, as `iqm_progress.csv`,
/// a figure and a markdown table.
fn progress(
    groups: &[GroupRuns],
    tasks: &[EnvName],
    colours: &BTreeMap<String, plotters::style::RGBColor>,
    fig_dir: &Path,
    out: &Path,
    report: &mut FigureReport,
) -> Result<()> {
    let (limits, bounds) = task_scales(groups);
    let fractions = progress_fractions(PROGRESS_POINTS);
    let rows = progress_rows(groups, tasks, &limits, &bounds, &fractions)?;
    let csv_path = out.join("iqm_progress.csv");
    std::fs::write(&csv_path, progress_csv(&rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    report.files.push(csv_path);
    let title = "IQM of normalised scores over training (Figure 4, right)";
    let svg = progress_chart(title, &rows, colours)?;
    report
        .files
        .extend(write_svg_png(&fig_dir.join("iqm-progress"), &svg)?);
    let md = &mut report.markdown;
    let limits_text: Vec<String> = limits.iter().map(|(t, l)| format!("{t} {l}")).collect();
    let _ = writeln!(
        md,
        "\n## IQM over training (Figure 4, right)\n\nAt each of {PROGRESS_POINTS} evenly spaced fractions of \
         every task's step limit ({}), each run's value is its last evaluation at or before that \
         step (runs that stopped earlier keep their last value, as the paper pads them); values are \
         min–max normalised per task over every evaluation on it and aggregated by IQM over tasks × \
         runs. 95 % stratified-bootstrap intervals, {PROGRESS_REPS} resamples (each method from its \
         own seeded stream, `report/iqm-progress/<method>` of master seed {PROGRESS_SEED}). Only methods with runs on every task \
         are shown; every number is in `iqm_progress.csv`.",
        limits_text.join(", ")
    );
    figure_link(md, title, "iqm-progress");
    progress_table(md, &rows, &fractions);
    Ok(())
}

/// Every label with runs on every task, in label order, with its IQM points (one
/// bootstrap stream for all, drawn in that order).
fn progress_rows<'a>(
    groups: &'a [GroupRuns],
    tasks: &[EnvName],
    limits: &BTreeMap<&'static str, f64>,
    bounds: &BTreeMap<&'static str, (f64, f64)>,
    fractions: &[f64],
) -> Result<Vec<(&'a str, Vec<ProgressPoint>)>> {
    let mut labels: Vec<&str> = groups.iter().map(|g| g.label.as_str()).collect();
    labels.sort_unstable();
    labels.dedup();
    let mut rows = Vec::new();
    for &label in &labels {
        let per_task: Option<Vec<ProgressTask<'_>>> = tasks
            .iter()
            .map(|t| {
                let g = groups.iter().find(|g| g.task == *t && g.label == label)?;
                Some(ProgressTask {
                    limit: limits[t.as_str()],
                    bounds: bounds[t.as_str()],
                    runs: g.seeds.iter().map(|s| s.curve.as_slice()).collect(),
                })
            })
            .collect();
        // Only methods with runs on every task are aggregated (as in the IQM table).
        let Some(per_task) = per_task else { continue };
        let mut rng = bootstrap_rng(&format!("iqm-progress/{label}"));
        rows.push((
            label,
            iqm_progress(&per_task, fractions, PROGRESS_REPS, 0.95, &mut rng)?,
        ));
    }
    Ok(rows)
}

/// `iqm_progress.csv`: one row per label × fraction (empty CI cells where there is none).
fn progress_csv(rows: &[(&str, Vec<ProgressPoint>)]) -> String {
    let mut csv = String::from("method,fraction,iqm,ci_low,ci_high,runs\n");
    for (label, pts) in rows {
        for p in pts {
            let (lo, hi) = p.ci.map_or((String::new(), String::new()), |c| {
                (c.low.to_string(), c.high.to_string())
            });
            let _ = writeln!(csv, "{label},{},{},{lo},{hi},{}", p.fraction, p.iqm, p.runs);
        }
    }
    csv
}

/// The IQM bands over % of training, as SVG.
fn progress_chart(
    title: &str,
    rows: &[(&str, Vec<ProgressPoint>)],
    colours: &BTreeMap<String, plotters::style::RGBColor>,
) -> Result<String> {
    let bands: Vec<Band> = rows
        .iter()
        .map(|(label, pts)| Band {
            label: (*label).to_string(),
            colour: colours[*label],
            points: pts
                .iter()
                .map(|p| {
                    let (lo, hi) = p.ci.map_or((p.iqm, p.iqm), |c| (c.low, c.high));
                    (100.0 * p.fraction, p.iqm, lo, hi)
                })
                .collect(),
            faded: false,
        })
        .collect();
    band_chart(
        &ChartText {
            title,
            x_desc: "% of training",
            y_desc: "IQM (normalised)",
            x_label: |x| format!("{x}%"),
        },
        (0.0, 100.0),
        (0.0, 1.05),
        &bands,
    )
}

/// The markdown table: a row per fraction, a column per label.
fn progress_table(md: &mut String, rows: &[(&str, Vec<ProgressPoint>)], fractions: &[f64]) {
    let _ = write!(md, "\n| % of training |");
    for (label, _) in rows {
        let _ = write!(md, " {label} |");
    }
    let _ = write!(md, "\n|---|");
    for _ in rows {
        let _ = write!(md, "---|");
    }
    let _ = writeln!(md);
    for &f in fractions {
        let _ = write!(md, "| {:.0} |", 100.0 * f);
        for (_, pts) in rows {
            let cell = pts.iter().find(|p| p.fraction == f).map_or_else(
                || "—".to_string(),
                |p| match p.ci {
                    Some(c) => format!("{:.3} [{:.3}, {:.3}]", p.iqm, c.low, c.high),
                    None => format!("{:.3}", p.iqm),
                },
            );
            let _ = write!(md, " {cell} |");
        }
        let _ = writeln!(md);
    }
}

fn gap_curves(
    groups: &[GroupRuns],
    tasks: &[EnvName],
    colours: &BTreeMap<String, plotters::style::RGBColor>,
    paper: Option<&Path>,
    fig_dir: &Path,
    report: &mut FigureReport,
) -> Result<()> {
    for &task in tasks {
        let with_gaps: Vec<&GroupRuns> = groups
            .iter()
            .filter(|g| g.task == task && g.seeds.iter().any(|s| !s.gaps.is_empty()))
            .collect();
        if with_gaps.is_empty() {
            continue;
        }
        let mut bands = Vec::new();
        let mut y_max = 10.0f64;
        let mut x_max = 1.0f64;
        for g in &with_gaps {
            let curves: Vec<Vec<(f64, f64)>> = g.seeds.iter().map(|s| s.gaps.clone()).collect();
            let m = MeanCurve::from_seeds(&curves, None)?;
            x_max = m.steps.iter().copied().fold(x_max, f64::max);
            y_max = m.band().iter().map(|p| p.3).fold(y_max, f64::max);
            bands.push(Band {
                label: format!("{} (n = {})", g.label, g.seeds.len()),
                colour: colours[&g.label],
                points: m.band(),
                faded: false,
            });
        }
        if let (Some(dir), EnvName::FourRooms) = (paper, task) {
            for s in paper_gap_series(dir)? {
                let colour = with_gaps
                    .iter()
                    .find(|g| g.method == s.method)
                    .map_or_else(|| group_colour(&s.method, 0), |g| colours[&g.label]);
                y_max = s.points.iter().map(|p| p.1).fold(y_max, f64::max);
                bands.push(Band {
                    label: format!("{} (rolling 50)", s.label),
                    colour,
                    points: s.points.iter().map(|p| (p.0, p.1, p.1, p.1)).collect(),
                    faded: true,
                });
            }
        }
        let title = format!(
            "{}: optimal-Q gap |max Q − γ^d| / γ^d (Figure 3, bottom)",
            task.as_str()
        );
        let svg = band_chart(
            &ChartText {
                title: &title,
                x_desc: "train step",
                y_desc: "gap %",
                x_label: step_label,
            },
            (0.0, x_max),
            (0.0, y_max * 1.05),
            &bands,
        )?;
        let stem = stem_of(task, "gap");
        report
            .files
            .extend(write_svg_png(&fig_dir.join(&stem), &svg)?);
        let md = &mut report.markdown;
        let _ = writeln!(
            md,
            "\n## Optimal-Q gap: {}\n\nMean ± standard error over seeds of the forward agent's \
             optimal-Q percentage gap on its recent transitions (`fig3.jsonl`).",
            task.as_str()
        );
        figure_link(md, &title, &stem);
    }
    Ok(())
}

fn compare_paper(
    groups: &[GroupRuns],
    tasks: &[EnvName],
    dir: &Path,
    data: &PaperData,
    report: &mut FigureReport,
) {
    let md = &mut report.markdown;
    let _ = writeln!(
        md,
        "\n## Compared with the paper (`{}`)\n\nOnly tasks and methods present in both are compared.",
        dir.display()
    );
    let earl = earl_rows(groups, tasks, data);
    if earl.is_empty() {
        let _ = writeln!(
            md,
            "\nNo EARL task of the paper (Tabletop, Sawyer Door) is among these runs, so no \
             success scores are compared."
        );
    } else {
        let _ = writeln!(
            md,
            "\nScore = mean of the last {LAST_N} evaluations at or before the step shown (ours: \
             our last evaluation step; the paper's: its evaluations up to the same step), mean ± \
             s.e. over seeds.\n\n| task | ours | paper method | steps | ours | paper | ours − paper |\n|---|---|---|---|---|---|---|\n{earl}"
        );
    }
    if !tasks.contains(&EnvName::FourRooms) {
        return;
    }
    let rows = gap_rows(groups, data);
    if rows.is_empty() {
        let _ = writeln!(
            md,
            "\nNo 4rooms RISC or RC run here has optimal-Q gaps (`fig3.jsonl`), so the paper's \
             Figure 3 (bottom) is not compared."
        );
    } else {
        let _ = writeln!(
            md,
            "\n4rooms optimal-Q gap % (the paper's Figure 3, bottom; its data has no seed column and \
             ends at 50k steps): ours = per seed the mean of its gaps in the window, then mean ± \
             s.e. over seeds; the paper = the mean of its raw (unsmoothed) per-step values in the \
             window. The paper's 4rooms data holds no success curves, so 4rooms success is not \
             compared.\n\n| ours | paper method | steps | ours | paper | ours − paper |\n|---|---|---|---|---|---|\n{rows}"
        );
    }
}

/// The EARL tasks' comparison rows: each group's last-5 score at its final step against
/// the paper's same-named method's last-5 score over its evaluations up to that step.
fn earl_rows(groups: &[GroupRuns], tasks: &[EnvName], data: &PaperData) -> String {
    let mut earl = String::new();
    for &task in tasks {
        let Some(env) = PaperEnv::of_task(task) else {
            continue;
        };
        for g in groups.iter().filter(|g| g.task == task) {
            if let Some(name) = paper_method(&g.method) {
                earl.push_str(&earl_row(g, env, name, data));
            }
        }
    }
    earl
}

/// One group's row of [`earl_rows`].
fn earl_row(g: &GroupRuns, env: PaperEnv, name: &str, data: &PaperData) -> String {
    let ours: Vec<f64> = g
        .seeds
        .iter()
        .filter_map(|s| last_n_mean(&s.curve, f64::INFINITY))
        .collect();
    let end = g
        .seeds
        .iter()
        .filter_map(|s| s.curve.last().map(|p| p.0))
        .fold(0.0f64, f64::max);
    let theirs: Vec<f64> = data
        .runs
        .iter()
        .filter(|r| r.env == env && r.method == name)
        .filter_map(|r| {
            let c: Vec<(f64, f64)> = r.points.iter().map(|p| (p.train_step, p.value)).collect();
            last_n_mean(&c, end)
        })
        .collect();
    let diff = match (mean(&ours), mean(&theirs)) {
        (Some(a), Some(b)) => format!("{:+.3}", a - b),
        _ => "—".into(),
    };
    let theirs_text = if theirs.is_empty() {
        "no paper evaluation ≤ this step".to_string()
    } else {
        format!("{} (n = {})", pm(&theirs, 3), theirs.len())
    };
    format!(
        "| {} | {} | {name} | ≤ {end} | {} (n = {}) | {theirs_text} | {diff} |\n",
        g.task.as_str(),
        g.label,
        pm(&ours, 3),
        ours.len()
    )
}

/// The 4rooms optimal-Q gap rows: per RISC or RC group and fixed window, our seeds' mean
/// gaps against the mean of the paper's raw values in the window.
fn gap_rows(groups: &[GroupRuns], data: &PaperData) -> String {
    let mut rows = String::new();
    for g in groups.iter().filter(|g| g.task == EnvName::FourRooms) {
        let Some(name) = paper_gap_method(&g.method) else {
            continue;
        };
        let Some(curve) = data.four_rooms.iter().find(|c| c.method == name) else {
            continue;
        };
        for (window, lo, hi) in GAP_WINDOWS {
            let in_window = |s: f64| s > lo && s <= hi;
            let ours: Vec<f64> = g
                .seeds
                .iter()
                .filter_map(|s| {
                    let w: Vec<f64> = s
                        .gaps
                        .iter()
                        .filter(|p| in_window(p.0))
                        .map(|p| p.1)
                        .collect();
                    mean(&w)
                })
                .collect();
            let theirs: Vec<f64> = curve
                .steps
                .iter()
                .zip(&curve.values)
                .filter(|(s, _)| in_window(**s))
                .map(|(_, v)| *v)
                .collect();
            let (Some(a), Some(b)) = (mean(&ours), mean(&theirs)) else {
                continue;
            };
            let _ = writeln!(
                rows,
                "| {} | {name} | {window} | {} (n = {}) | {b:.1} ({} steps) | {:+.1} |",
                g.label,
                pm(&ours, 1),
                ours.len(),
                theirs.len(),
                a - b
            );
        }
    }
    rows
}
