//! Rendering a [`super::PaperReport`]: the Markdown tables and the long CSV.

use std::fmt::Write as _;

use super::data::*;
use super::score::*;

/// Formats with `decimals` decimals, without a negative zero.
pub(super) fn fixed(value: f64, decimals: usize) -> String {
    let s = format!("{value:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

pub(super) fn write_table(out: &mut String, window: &WindowReport) {
    let _ = writeln!(
        out,
        "| method | Tabletop | Sawyer Door | Sawyer Peg | Minitaur |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for row in &window.table {
        let cells: Vec<String> = PaperEnv::ALL
            .iter()
            .map(|&env| {
                let decimals = if env.is_success_fraction() { 2 } else { 0 };
                match *row.cell(env) {
                    Cell::Measured {
                        mean,
                        ci_low,
                        ci_high,
                        rank,
                        ..
                    } => {
                        if ci_high > ci_low {
                            format!(
                                "{} [{}, {}] #{rank}",
                                fixed(mean, decimals),
                                fixed(ci_low, decimals),
                                fixed(ci_high, decimals)
                            )
                        } else {
                            format!("{} #{rank}", fixed(mean, decimals))
                        }
                    }
                    Cell::Given { mean, std } => format!("({mean}±{std} given)"),
                    Cell::Missing => "—".to_string(),
                }
            })
            .collect();
        let _ = writeln!(out, "| {} | {} |", row.method, cells.join(" | "));
    }
}

pub(super) fn write_aggregates(
    out: &mut String,
    window: &WindowReport,
    improvement: Option<&WindowReport>,
) {
    let rows: Vec<&AggregateRow> = window.aggregates.iter().collect();
    write_aggregate_rows(out, &rows, improvement);
}

pub(super) fn write_aggregate_rows(
    out: &mut String,
    rows: &[&AggregateRow],
    improvement: Option<&WindowReport>,
) {
    let est = |e: &Estimate| {
        format!(
            "{} [{}, {}]",
            fixed(e.value, 3),
            fixed(e.ci_low, 3),
            fixed(e.ci_high, 3)
        )
    };
    if improvement.is_some() {
        let _ = writeln!(
            out,
            "| method | tasks | IQM [95% CI] | Mean [95% CI] | P(RISC > Y) [95% CI] |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
    } else {
        let _ = writeln!(
            out,
            "| rank | method | tasks | IQM [95% CI] | Mean [95% CI] |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
    }
    for row in rows {
        match improvement {
            Some(window) => {
                let p = window
                    .improvement_over(&row.method)
                    .map_or_else(|| "—".to_string(), |r| est(&r.probability));
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {p} |",
                    row.method,
                    row.tasks,
                    est(&row.iqm),
                    est(&row.mean)
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} |",
                    row.rank,
                    row.method,
                    row.tasks,
                    est(&row.iqm),
                    est(&row.mean)
                );
            }
        }
    }
}

/// Quotes a CSV field if needed.
pub(super) fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

pub(super) fn csv_number(value: f64) -> String {
    if value.is_nan() {
        "NaN".to_string()
    } else {
        format!("{value}")
    }
}

/// The key of rows of the long results CSV
/// (`table,task,method,seed,step,metric,value,ci_low,ci_high`): one key, several metrics.
pub(super) struct CsvRow<'a> {
    pub(super) table: &'a str,
    pub(super) task: &'a str,
    pub(super) method: &'a str,
    pub(super) seed: Option<u32>,
    pub(super) step: Option<f64>,
}

impl<'a> CsvRow<'a> {
    /// The key of a table's row for `task` and `method`, with no seed and no step.
    pub(super) fn of(table: &'a str, task: &'a str, method: &'a str) -> Self {
        Self {
            table,
            task,
            method,
            seed: None,
            step: None,
        }
    }

    /// The same key for one seed.
    pub(super) fn seed(self, seed: u32) -> Self {
        Self {
            seed: Some(seed),
            ..self
        }
    }

    /// Appends the row of `metric` (with its newline) to `out`.
    pub(super) fn write(&self, out: &mut String, metric: &str, value: f64, ci: Option<(f64, f64)>) {
        let seed = self.seed.map_or_else(String::new, |s| s.to_string());
        let step = self.step.map_or_else(String::new, csv_number);
        let (low, high) = ci.map_or_else(
            || (String::new(), String::new()),
            |(l, h)| (csv_number(l), csv_number(h)),
        );
        let _ = writeln!(
            out,
            "{},{},{},{seed},{step},{},{},{low},{high}",
            csv_field(self.table),
            csv_field(self.task),
            csv_field(self.method),
            csv_field(metric),
            csv_number(value)
        );
    }
}

/// Appends one window's tables (`<prefix>_per_env`, `_seed_scores`, `_aggregate`,
/// `_improvement`, `_synthetic`, `_bounds`) to the long CSV.
pub(super) fn write_window_csv(out: &mut String, prefix: &str, window: &WindowReport) {
    let t = |name: &str| format!("{prefix}_{name}");
    write_per_env(out, &t("per_env"), window);
    write_seed_scores(out, &t("seed_scores"), window);
    write_aggregate(out, &t("aggregate"), window);
    let table = t("improvement");
    for r in &window.improvement {
        let p = &r.probability;
        CsvRow::of(&table, "all", &r.method).write(
            out,
            "p_risc_gt_y",
            p.value,
            Some((p.ci_low, p.ci_high)),
        );
    }
    write_synthetic(out, &t("synthetic"), window);
    let table = t("bounds");
    for b in &window.bounds {
        let key = CsvRow::of(&table, b.env.csv_name(), "");
        key.write(out, "min", b.min, None);
        key.write(out, "max", b.max, None);
    }
}

/// The per-environment table's cells: `mean` with its CI, `rank` and `seeds`, or the
/// reported `given_mean` and `given_std`.
fn write_per_env(out: &mut String, table: &str, window: &WindowReport) {
    for row in &window.table {
        for env in PaperEnv::ALL {
            let key = CsvRow::of(table, env.csv_name(), &row.method);
            match *row.cell(env) {
                Cell::Measured {
                    mean,
                    ci_low,
                    ci_high,
                    rank,
                    seeds,
                } => {
                    key.write(out, "mean", mean, Some((ci_low, ci_high)));
                    key.write(out, "rank", rank as f64, None);
                    key.write(out, "seeds", seeds as f64, None);
                }
                Cell::Given { mean, std } => {
                    key.write(out, "given_mean", mean, None);
                    key.write(out, "given_std", std, None);
                }
                Cell::Missing => {}
            }
        }
    }
}

/// Every seed's `raw` and `normalised` score and whether it is `synthetic` (0/1).
fn write_seed_scores(out: &mut String, table: &str, window: &WindowReport) {
    for task in &window.scores {
        for s in &task.seeds {
            let key = CsvRow::of(table, task.env.csv_name(), &task.method).seed(s.seed);
            key.write(out, "raw", s.raw, None);
            key.write(out, "normalised", s.normalised, None);
            key.write(out, "synthetic", f64::from(u8::from(s.synthetic)), None);
        }
    }
}

/// Every method's `iqm` and `mean` with their CIs, `tasks` and `rank` (task `all`).
fn write_aggregate(out: &mut String, table: &str, window: &WindowReport) {
    for a in &window.aggregates {
        let key = CsvRow::of(table, "all", &a.method);
        key.write(out, "iqm", a.iqm.value, Some((a.iqm.ci_low, a.iqm.ci_high)));
        key.write(
            out,
            "mean",
            a.mean.value,
            Some((a.mean.ci_low, a.mean.ci_high)),
        );
        key.write(out, "tasks", a.tasks as f64, None);
        key.write(out, "rank", a.rank as f64, None);
    }
}

/// Every synthetic Minitaur draw: `rng_seed`, `selection_score`, the given numbers, and
/// one `draw` row per seed.
fn write_synthetic(out: &mut String, table: &str, window: &WindowReport) {
    let env = PaperEnv::Minitaur.csv_name();
    for d in &window.synthetic {
        let key = CsvRow::of(table, env, d.baseline.method);
        key.write(out, "rng_seed", d.rng_seed as f64, None);
        key.write(out, "selection_score", d.selection_score, None);
        key.write(out, "given_mean", d.baseline.mean, None);
        key.write(out, "given_std", d.baseline.std, None);
        for (seed, &v) in d.values.iter().enumerate() {
            let seed = u32::try_from(seed).unwrap_or(u32::MAX);
            CsvRow::of(table, env, d.baseline.method)
                .seed(seed)
                .write(out, "draw", v, None);
        }
    }
}

impl PaperReport {
    /// A Markdown rendering: the per-environment table, the aggregate ranking, Figure 6, the
    /// synthetic draws and the 4rooms numbers.
    pub fn to_markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# RISC paper numbers (recomputed from the published curves)\n"
        );
        let _ = writeln!(
            out,
            "## Per-environment final scores (raw; windows TM 3M, SD 5M, SP 7M, Minitaur 5M)\n"
        );
        let _ = writeln!(
            out,
            "Mean over seeds of the mean of each seed's last {} evaluations, [95% percentile \
             bootstrap CI over seeds, {} resamples], #rank (ties share). Success fraction for \
             the sparse tasks, return for Minitaur.\n",
            self.config.num_to_average, self.config.table_reps
        );
        write_table(&mut out, &self.main);
        let _ = writeln!(
            out,
            "\n## Aggregate normalised scores (Figure 4, left)\n\nIQM and mean over the tasks × \
             seeds matrix of min–max normalised scores, [95% stratified-bootstrap CI, {} \
             resamples].\n",
            self.config.aggregate_reps
        );
        write_aggregates(&mut out, &self.main, None);
        let ranking: Vec<&str> = self
            .main
            .aggregates
            .iter()
            .map(|a| a.method.as_str())
            .collect();
        let _ = writeln!(out, "\nRanking by IQM: {}.", ranking.join(" > "));
        let _ = writeln!(
            out,
            "\n## Ablations (Figure 6; windows TM 500k, SD 1M, SP 7M, Minitaur 5M)\n"
        );
        let fig6: Vec<&AggregateRow> = methods::FIG6
            .iter()
            .filter_map(|m| self.ablation.aggregate(m))
            .collect();
        write_aggregate_rows(&mut out, &fig6, Some(&self.ablation));
        let _ = writeln!(out, "\nPer-environment scores at the Figure 6 windows:\n");
        write_table(&mut out, &self.ablation);
        self.synthetic_markdown(&mut out);
        self.four_rooms_markdown(&mut out);
        out
    }

    /// The synthetic Minitaur draws of both windows.
    fn synthetic_markdown(&self, out: &mut String) {
        let _ = writeln!(out, "\n## Synthetic Minitaur baselines\n");
        let _ = writeln!(
            out,
            "`np.random.default_rng([i]).normal(mean, std, 5)`, the candidate `i` with the best \
             normalised aggregate mean kept (bit-exact NumPy replica).\n"
        );
        let _ = writeln!(out, "| window | method | given | kept i | draws |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for (label, window) in [("Fig. 4", &self.main), ("Fig. 6", &self.ablation)] {
            for draw in &window.synthetic {
                let values: Vec<String> = draw.values.iter().map(|v| format!("{v:.2}")).collect();
                let _ = writeln!(
                    out,
                    "| {label} | {} | {}±{} | {} | {} |",
                    draw.baseline.method,
                    draw.baseline.mean,
                    draw.baseline.std,
                    draw.rng_seed,
                    values.join(", ")
                );
            }
        }
    }

    /// The 4rooms optimal-Q gap summaries.
    fn four_rooms_markdown(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "\n## 4rooms optimal-Q percentage gap (Figure 3, bottom)\n"
        );
        let _ = writeln!(
            out,
            "| method | first 5k steps | 30k–35k steps | last 5k steps |"
        );
        let _ = writeln!(out, "|---|---|---|---|");
        for s in &self.four_rooms {
            let f = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{v:.1}%"));
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} |",
                s.method,
                f(s.first_5k_mean),
                f(s.steps_30k_35k_mean),
                f(s.last_5k_mean)
            );
        }
    }

    /// A long-format CSV with columns `table,task,method,seed,step,metric,value,ci_low,ci_high`
    /// (empty where not applicable), readable with `pandas.read_csv` without glue.
    ///
    /// Tables (`fig4_*` at the Figure 4 windows, `fig6_*` at the Figure 6 ones):
    /// `*_per_env` (metrics `mean` with CI, `rank`, `seeds`, or `given_mean` / `given_std`),
    /// `*_seed_scores` (per seed: `raw`, `normalised`, `synthetic` 0/1 — rebuild rliable's
    /// score dicts from these), `*_aggregate` (task `all`: `iqm`, `mean` with CIs, `tasks`,
    /// `rank`), `*_improvement` (`p_risc_gt_y` with CI), `*_synthetic` (`rng_seed`,
    /// `selection_score`, per-seed `draw`), `*_bounds` (`min`, `max`), `fig3_four_rooms`
    /// (`first_5k_mean`, `steps_30k_35k_mean`, `last_5k_mean`) and `fig3_four_rooms_curve`
    /// (per step: `optimal_pd`, `optimal_pd_smoothed`).
    pub fn to_long_csv(&self) -> String {
        let mut out = String::from("table,task,method,seed,step,metric,value,ci_low,ci_high\n");
        for (prefix, window) in [("fig4", &self.main), ("fig6", &self.ablation)] {
            write_window_csv(&mut out, prefix, window);
        }
        for s in &self.four_rooms {
            for (metric, value) in [
                ("first_5k_mean", s.first_5k_mean),
                ("steps_30k_35k_mean", s.steps_30k_35k_mean),
                ("last_5k_mean", s.last_5k_mean),
            ] {
                if let Some(v) = value {
                    CsvRow::of("fig3_four_rooms", "4rooms", &s.method)
                        .write(&mut out, metric, v, None);
                }
            }
            for ((step, value), smoothed) in s.steps.iter().zip(&s.values).zip(&s.smoothed) {
                for (metric, v) in [("optimal_pd", *value), ("optimal_pd_smoothed", *smoothed)] {
                    CsvRow {
                        step: Some(*step),
                        ..CsvRow::of("fig3_four_rooms_curve", "4rooms", &s.method)
                    }
                    .write(&mut out, metric, v, None);
                }
            }
        }
        out
    }
}
