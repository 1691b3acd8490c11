//! The RISC paper's scoring pipeline on its published raw curves.
//!
//! A re-implementation of `visualization/create_figures.py` and `plot_utils.py` of
//! chandar-lab/RISC (commit `7194290`), on `risc.csv`, `baselines.csv` and
//! `minigrid_optimal_pd.csv` (shipped in `assets/paper/`):
//!
//! 1. **Window.** Keep evaluations with `train_step ≤ limit[env]` ([`Windows::FIG4`]:
//!    Tabletop 3M, Sawyer Door 5M, Sawyer Peg 7M, Minitaur 5M; [`Windows::FIG6`]: 500k, 1M,
//!    7M, 5M).
//! 2. **Synthetic Minitaur baselines.** The baselines have no Minitaur curves. For Episodic,
//!    Naive, R3L and FBRL (in that order, each seeing the rows added before it), candidate
//!    `i ∈ 0..1000` draws five seeds `np.random.default_rng([i]).normal(μ, σ, 5)` (bit-exact,
//!    [`NumpyGenerator`](crate::report::numpy_rng::NumpyGenerator)) as evaluations at the Minitaur limit; the candidate with the highest
//!    normalised aggregate mean of that method (min–max bounds recomputed with the candidate
//!    included) is kept, the first one on ties ([`SyntheticBaseline::MINITAUR`]). (A method
//!    that already has real Minitaur curves gets no synthetic rows; the original would append
//!    them regardless, which never happens with the published CSVs.)
//! 3. **Normalisation.** Min–max per environment over *all* windowed rows: every method, every
//!    evaluation time, the synthetic rows included.
//! 4. **Per-seed score.** The mean of the last `num_to_average = 5` evaluations in the window
//!    (a run that stopped early is scored at its own end).
//! 5. **Aggregates.** rliable's `aggregate_iqm` and `aggregate_mean` over the `tasks × seeds`
//!    matrix of normalised scores, with stratified-bootstrap 95 % percentile CIs
//!    (2000 resamples). MEDAL and VapRL have three tasks.
//! 6. **Per-environment table** (raw units; `assets/results/paper/paper.md`): mean over
//!    seeds of the per-seed scores, 95 % percentile-bootstrap CI over seeds (20 000
//!    resamples), rank by mean with ties.
//! 7. **Figure 6.** The same at the Figure 6 windows, plus rliable's probability of improvement
//!    `P(RISC > Y)` (its CI resamples `Y` only, as the original lambda does).
//! 8. **Figure 3 (bottom).** The 4rooms optimal-Q percentage gap per method, with pandas'
//!    centred rolling mean of 50 and window means (first 5k steps, last 5k steps, 30–35k).
//!
//! The bootstrap CIs use a seeded `ChaCha8Rng`, not the unseeded NumPy streams of the original
//! (rliable draws its resamples from an unseeded generator), so CIs agree with the paper's
//! within bootstrap noise while every point estimate is exact.

mod data;
mod render;
mod score;

pub use data::*;
pub use score::*;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::data::*;
    use super::render::*;
    use super::score::*;
    use super::*;
    use crate::report::ReportError;
    use std::fmt::Write as _;
    use std::path::{Path, PathBuf};

    #[test]
    fn env_names_round_trip() {
        for env in PaperEnv::ALL {
            assert_eq!(PaperEnv::from_csv_name(env.csv_name()), Some(env));
        }
        assert_eq!(PaperEnv::from_csv_name("Franka Kitchen"), None);
        assert_eq!(Windows::FIG6.limit(PaperEnv::Tabletop), 500_000.0);
    }

    #[test]
    fn ranks_share_ties() {
        assert_eq!(
            competition_ranks(&[1.0, 1.0, 0.5, 1.0, 0.0]),
            vec![1, 1, 4, 1, 5]
        );
        assert_eq!(competition_ranks(&[0.2, 0.2 + 1e-12, 0.3]), vec![2, 2, 1]);
    }

    #[test]
    fn tail_mean_uses_last_k() {
        assert_eq!(tail_mean(&[9.0, 1.0, 2.0, 3.0], 3, |v| v), 2.0);
        assert_eq!(tail_mean(&[4.0], 5, |v| 2.0 * v), 8.0);
    }

    #[test]
    fn fixed_has_no_negative_zero() {
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(-367.6, 0), "-368");
        assert_eq!(fixed(0.155, 3), "0.155");
    }

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    fn scratch_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("risc-report-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn load_errors_name_the_file_line_and_column() {
        let dir = scratch_dir("errors");
        let header = "train_step,returns,method,source,environment,seed\n";
        write(
            &dir,
            "bad_env.csv",
            &format!("{header}10000.0,0.5,RISC (ours),risc,Kitchen,0\n"),
        );
        match PaperData::load_runs_csv(dir.join("bad_env.csv")) {
            Err(ReportError::InvalidField {
                line,
                column,
                value,
                ..
            }) => {
                assert_eq!(
                    (line, column, value.as_str()),
                    (2, "environment", "Kitchen")
                );
            }
            other => panic!("{other:?}"),
        }
        write(
            &dir,
            "bad_num.csv",
            &format!(
                "{header}10000.0,0.5,RISC (ours),risc,Minitaur,0\n2.0,abc,RISC (ours),risc,Minitaur,0\n"
            ),
        );
        match PaperData::load_runs_csv(dir.join("bad_num.csv")) {
            Err(ReportError::InvalidField { line, column, .. }) => {
                assert_eq!((line, column), (3, "returns"))
            }
            other => panic!("{other:?}"),
        }
        write(
            &dir,
            "bad_seed.csv",
            &format!("{header}1.0,0.5,RISC (ours),risc,Minitaur,1.5\n"),
        );
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("bad_seed.csv")),
            Err(ReportError::InvalidField { column: "seed", .. })
        ));
        write(&dir, "no_col.csv", "train_step,returns,method\n1,2,x\n");
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("no_col.csv")),
            Err(ReportError::MissingColumn { column: "seed", .. })
        ));
        write(&dir, "empty.csv", header);
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("empty.csv")),
            Err(ReportError::EmptyFile { .. })
        ));
        write(&dir, "ragged.csv", &format!("{header}1.0,0.5\n"));
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("ragged.csv")),
            Err(ReportError::Csv { .. })
        ));
        assert!(matches!(
            PaperData::load_runs_csv(dir.join("absent.csv")),
            Err(ReportError::Io { .. })
        ));
        assert!(matches!(
            PaperData::load(dir.join("nowhere")),
            Err(ReportError::Io { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A tiny synthetic data set exercises the whole pipeline, including a run that stops
    /// early, the synthetic draws and the CSV/Markdown writers.
    #[test]
    fn tiny_pipeline() {
        let dir = scratch_dir("tiny");
        let mut risc = String::from("train_step,returns,method,source,environment,seed\n");
        let mut baselines = String::from("returns,train_step,method,seed,environment,source\n");
        for env in PaperEnv::ALL {
            for seed in 0..3 {
                for step in 1..=8 {
                    let x = f64::from(step) / 8.0 * (1.0 + f64::from(seed) / 10.0);
                    let v = if env == PaperEnv::Minitaur {
                        -1000.0 + 800.0 * x
                    } else {
                        x.min(1.0)
                    };
                    let _ = writeln!(
                        risc,
                        "{},{v},RISC (ours),risc,{},{seed}",
                        f64::from(step) * 1e5,
                        env.csv_name()
                    );
                    if env != PaperEnv::Minitaur && step <= 6 {
                        let _ = writeln!(
                            baselines,
                            "{},{},FBRL,{seed},{},baseline",
                            v / 2.0,
                            f64::from(step) * 1e5,
                            env.csv_name()
                        );
                    }
                }
            }
        }
        write(&dir, PaperData::RISC_CSV, &risc);
        write(&dir, PaperData::BASELINES_CSV, &baselines);
        write(
            &dir,
            PaperData::FOUR_ROOMS_CSV,
            "train_step,forward_agent/optimal_pd,method,source\n10,80,RISC,risc\n10,60,RISC,risc\n6000,10,RISC,risc\n",
        );
        let data = PaperData::load(&dir).unwrap();
        assert_eq!(data.four_rooms[0].steps, vec![10.0, 6000.0]);
        assert_eq!(data.four_rooms[0].values, vec![70.0, 10.0]);
        let config = ReportConfig {
            table_reps: 200,
            aggregate_reps: 200,
            synthetic_candidates: 20,
            ..ReportConfig::default()
        };
        let report = PaperReport::compute(&data, &config).unwrap();
        // As in the paper, all four baselines get synthetic Minitaur seeds, in order (even
        // Episodic, Naive and R3L, which have no other data here).
        let added: Vec<&str> = report
            .main
            .synthetic
            .iter()
            .map(|d| d.baseline.method)
            .collect();
        assert_eq!(
            added,
            [
                methods::EPISODIC,
                methods::NAIVE,
                methods::R3L,
                methods::FBRL
            ]
        );
        let fbrl = report.main.row(methods::FBRL).unwrap();
        assert!(matches!(fbrl.cell(PaperEnv::Minitaur), Cell::Given { .. }));
        let risc_row = report.main.row(methods::RISC).unwrap();
        assert!(matches!(
            risc_row.cell(PaperEnv::Tabletop),
            Cell::Measured { rank: 1, .. }
        ));
        let rank = |m: &str| report.main.aggregate(m).unwrap().rank;
        assert!(rank(methods::RISC) < rank(methods::FBRL));
        assert_eq!(report.main.aggregate(methods::FBRL).unwrap().tasks, 4);
        assert!(report.main.improvement_over(methods::FBRL).is_some());
        // The Fig. 6 window cuts Tabletop at 500k: 5 evaluations of each run remain.
        let md = report.to_markdown();
        assert!(md.contains("| RISC (ours) |"));
        let csv = report.to_long_csv();
        assert!(csv.starts_with("table,task,method,seed,step,metric,value,ci_low,ci_high\n"));
        let columns = csv
            .lines()
            .map(|l| l.split(',').count())
            .collect::<Vec<_>>();
        assert!(columns.iter().all(|&c| c == 9), "ragged CSV");
        assert!(csv.contains("fig4_aggregate,all,RISC (ours),,,iqm,"));
        assert_eq!(report.four_rooms[0].last_5k_mean, Some(10.0));
        let bad = ReportConfig {
            num_to_average: 0,
            ..config
        };
        assert!(PaperReport::compute(&data, &bad).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
