//! Pins the RISC paper's headline numbers (`assets/results/paper/paper.md`) recomputed from
//! `assets/paper/`.
//!
//! Expected values come from running the original `create_figures.py` pipeline (pandas 3.1,
//! NumPy 2.4, rliable 1.2) on the same CSVs; the point estimates agree to floating-point
//! precision because the synthetic Minitaur draws replicate NumPy bit for bit. Confidence
//! intervals come from a different (seeded) random stream than the paper's unseeded one, so
//! they are only checked against independently bootstrapped reference intervals within
//! bootstrap noise.

#![allow(clippy::unwrap_used)]

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use risc::report::paper::methods::{
    EPISODIC, FBRL, MEDAL, NAIVE, R3L, RISC, RISC_NO_BOOTSTRAP, RISC_NO_SWITCHING, VAPRL,
};
use risc::report::{Cell, PaperData, PaperEnv, PaperReport, ReportConfig, WindowReport};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/paper");

fn report() -> &'static (PaperReport, Duration) {
    static REPORT: OnceLock<(PaperReport, Duration)> = OnceLock::new();
    REPORT.get_or_init(|| {
        let start = Instant::now();
        let data = PaperData::load(DIR).unwrap();
        let report = PaperReport::compute(&data, &ReportConfig::default()).unwrap();
        (report, start.elapsed())
    })
}

fn measured(window: &WindowReport, method: &str, env: PaperEnv) -> (f64, f64, f64, usize) {
    match *window.row(method).unwrap().cell(env) {
        Cell::Measured {
            mean,
            ci_low,
            ci_high,
            rank,
            seeds,
        } => {
            assert_eq!(seeds, 5, "{method} {env:?}");
            (mean, ci_low, ci_high, rank)
        }
        other => panic!("{method} {env:?}: {other:?}"),
    }
}

#[test]
fn loads_the_paper_csvs() {
    let data = PaperData::load(DIR).unwrap();
    // 9 methods × 3 sparse tasks × 5 seeds + 3 RISC variants × Minitaur × 5 seeds.
    assert_eq!(data.runs.len(), 9 * 3 * 5 + 3 * 5);
    assert_eq!(data.four_rooms.len(), 2);
    assert_eq!(data.four_rooms[0].method, "RISC");
    assert_eq!(data.four_rooms[0].steps.len(), 1208);
    assert_eq!(data.four_rooms[1].method, "Reverse Curriculum");
    assert_eq!(data.four_rooms[1].steps.len(), 765);
    // The pipeline, CSV loading included, is fast even unoptimised.
    assert!(report().1 < Duration::from_secs(10), "{:?}", report().1);
}

/// The per-environment table: mean over seeds of the last-5 scores, rank with ties, and CIs.
#[test]
fn per_environment_table() {
    use PaperEnv::{Minitaur, SawyerDoor as SD, SawyerPeg as SP, Tabletop as TM};
    let main = &report().0.main;
    // (method, env, mean, rank, reference CI)
    type Expected = (&'static str, PaperEnv, f64, usize, (f64, f64));
    #[rustfmt::skip]
    let cells: [Expected; 30] = [
        (RISC, TM, 0.996, 2, (0.99, 1.00)),
        (RISC, SD, 1.000, 1, (1.00, 1.00)),
        (RISC, SP, 0.160, 3, (0.02, 0.32)),
        (RISC, Minitaur, -368.021863, 1, (-401.0, -335.0)),
        (RISC_NO_SWITCHING, TM, 1.000, 1, (1.00, 1.00)),
        (RISC_NO_SWITCHING, SD, 1.000, 1, (1.00, 1.00)),
        (RISC_NO_SWITCHING, SP, 0.128, 4, (0.00, 0.36)),
        (RISC_NO_SWITCHING, Minitaur, -459.326045, 2, (-600.0, -352.0)),
        (RISC_NO_BOOTSTRAP, TM, 0.380, 8, (0.08, 0.70)),
        (RISC_NO_BOOTSTRAP, SD, 0.960, 5, (0.88, 1.00)),
        (RISC_NO_BOOTSTRAP, SP, 0.000, 5, (0.00, 0.00)),
        (RISC_NO_BOOTSTRAP, Minitaur, -878.862285, 3, (-1034.0, -734.0)),
        (EPISODIC, TM, 0.836, 7, (0.71, 0.96)),
        (EPISODIC, SD, 1.000, 1, (1.00, 1.00)),
        (EPISODIC, SP, 1.000, 1, (1.00, 1.00)),
        (MEDAL, TM, 0.980, 4, (0.95, 1.00)),
        (MEDAL, SD, 1.000, 1, (1.00, 1.00)),
        (MEDAL, SP, 0.224, 2, (0.04, 0.43)),
        (VAPRL, TM, 0.996, 2, (0.99, 1.00)),
        (VAPRL, SD, 0.712, 7, (0.50, 0.89)),
        (VAPRL, SP, 0.000, 5, (0.00, 0.00)),
        (FBRL, TM, 0.928, 6, (0.80, 1.00)),
        (FBRL, SD, 0.852, 6, (0.71, 0.99)),
        (FBRL, SP, 0.000, 5, (0.00, 0.00)),
        (R3L, TM, 0.968, 5, (0.90, 1.00)),
        (R3L, SD, 0.548, 8, (0.22, 0.86)),
        (R3L, SP, 0.000, 5, (0.00, 0.00)),
        (NAIVE, TM, 0.356, 9, (0.07, 0.68)),
        (NAIVE, SD, 0.016, 9, (0.00, 0.05)),
        (NAIVE, SP, 0.000, 5, (0.00, 0.00)),
    ];
    for (method, env, want_mean, want_rank, (spec_low, spec_high)) in cells {
        let (mean, low, high, rank) = measured(main, method, env);
        // Some baseline curves were stored in float32, hence 1e-6 rather than 1e-12.
        let (exact, noise) = if env == Minitaur {
            (1e-5, 20.0)
        } else {
            (1e-6, 0.03)
        };
        assert!(
            (mean - want_mean).abs() < exact,
            "{method} {env:?}: mean {mean}"
        );
        assert_eq!(rank, want_rank, "{method} {env:?}: rank");
        assert!(
            low <= mean && mean <= high,
            "{method} {env:?}: [{low}, {high}]"
        );
        assert!(
            (low - spec_low).abs() <= noise && (high - spec_high).abs() <= noise,
            "{method} {env:?}: CI [{low}, {high}] vs spec [{spec_low}, {spec_high}]"
        );
    }
    // The baselines' Minitaur cells are the reported mean ± std; MEDAL/VapRL have none.
    for (method, mean, std) in [
        (EPISODIC, -41.5, 3.4),
        (NAIVE, -1041.10, 44.58),
        (R3L, -186.30, 34.79),
        (FBRL, -986.34, 67.95),
    ] {
        assert_eq!(
            *main.row(method).unwrap().cell(Minitaur),
            Cell::Given { mean, std },
            "{method}"
        );
    }
    for method in [MEDAL, VAPRL] {
        assert_eq!(*main.row(method).unwrap().cell(Minitaur), Cell::Missing);
    }
    // Fig. 6 windows (`create_figures.py`): TM 500k and SD 1M.
    let ablation = &report().0.ablation;
    for (method, tm, sd) in [
        (RISC, 0.988, 0.968),
        (RISC_NO_SWITCHING, 0.944, 0.764),
        (RISC_NO_BOOTSTRAP, 0.044, 0.376),
        (FBRL, 0.052, 0.156),
    ] {
        assert!(
            (measured(ablation, method, TM).0 - tm).abs() < 1e-9,
            "{method}"
        );
        assert!(
            (measured(ablation, method, SD).0 - sd).abs() < 1e-9,
            "{method}"
        );
    }
}

/// The synthetic Minitaur seeds are NumPy's `default_rng([i]).normal(μ, σ, 5)` draws that the
/// original script keeps.
#[test]
fn synthetic_minitaur_draws() {
    for window in [&report().0.main, &report().0.ablation] {
        let kept: Vec<(&str, u64)> = window
            .synthetic
            .iter()
            .map(|d| (d.baseline.method, d.rng_seed))
            .collect();
        assert_eq!(
            kept,
            [(EPISODIC, 775), (NAIVE, 593), (R3L, 593), (FBRL, 593)]
        );
        // default_rng([775]).normal(-41.5, 3.4, 5), bit for bit.
        assert_eq!(
            window.synthetic[0].values,
            [
                -41.12054644866372,
                -41.570299618786386,
                -41.17566571905942,
                -40.9883636444451,
                -41.18000236551875
            ]
        );
        // Episodic's best draw sets the Minitaur maximum; RISC w/o bootstrapping the minimum.
        let minitaur = window
            .bounds
            .iter()
            .find(|b| b.env == PaperEnv::Minitaur)
            .unwrap();
        assert_eq!(minitaur.max, -40.9883636444451);
        assert!((minitaur.min - -1825.082071).abs() < 1e-5);
    }
    assert!((report().0.main.synthetic[0].selection_score - 0.958969366531309).abs() < 1e-12);
}

/// Figure 4 (left): IQM / mean of normalised scores, their CIs, and the ranking.
#[test]
fn aggregate_iqm_and_mean() {
    let main = &report().0.main;
    // Reference: the original pipeline (full precision), rounded values in comments.
    #[rustfmt::skip]
    let expected: [(&str, usize, f64, f64); 9] = [
        (EPISODIC, 4, 0.9999820925953837, 0.9589693665313094), // 1.000 / 0.959
        (RISC, 4, 0.9063474432240829, 0.7431737216120413),     // 0.906 / 0.743
        (RISC_NO_SWITCHING, 4, 0.882759050282542, 0.7233795251412709), // 0.883 / 0.723
        (MEDAL, 3, 0.8711111111773385, 0.7346666669845581),    // 0.871 / 0.735
        (R3L, 4, 0.7322665768263056, 0.6161332884131527),      // 0.732 / 0.616
        (FBRL, 4, 0.6563403304533486, 0.5771701652266743),     // 0.656 / 0.577
        (VAPRL, 3, 0.6155555555555555, 0.5693333333333334),    // 0.616 / 0.569
        (RISC_NO_BOOTSTRAP, 4, 0.4351821990696544, 0.4675910995348271), // 0.435 / 0.468
        (NAIVE, 4, 0.131120015779639, 0.2124618085525727),    // 0.131 / 0.212
    ];
    let ranking: Vec<&str> = main.aggregates.iter().map(|a| a.method.as_str()).collect();
    let want: Vec<&str> = expected.iter().map(|e| e.0).collect();
    assert_eq!(ranking, want, "ranking by IQM");
    for (i, (method, tasks, iqm, mean)) in expected.into_iter().enumerate() {
        let row = main.aggregate(method).unwrap();
        assert_eq!(row.rank, i + 1, "{method}");
        assert_eq!(row.tasks, tasks, "{method}");
        assert!(
            (row.iqm.value - iqm).abs() < 1e-9,
            "{method} IQM {}",
            row.iqm.value
        );
        assert!(
            (row.mean.value - mean).abs() < 1e-9,
            "{method} mean {}",
            row.mean.value
        );
        for e in [&row.iqm, &row.mean] {
            assert!(
                e.ci_low <= e.value + 1e-12 && e.value <= e.ci_high + 1e-12,
                "{method}"
            );
        }
    }
    // Reference intervals: RISC 0.906 [0.897, 0.916] / 0.743 [0.707, 0.784].
    let risc = main.aggregate(RISC).unwrap();
    assert!((risc.iqm.ci_low - 0.897).abs() < 0.01 && (risc.iqm.ci_high - 0.916).abs() < 0.01);
    assert!((risc.mean.ci_low - 0.707).abs() < 0.02 && (risc.mean.ci_high - 0.784).abs() < 0.02);
}

/// Figure 6: IQMs at the early windows and `P(RISC > Y)`.
#[test]
fn figure_6_ablations() {
    let ablation = &report().0.ablation;
    for (method, iqm, mean) in [
        (RISC, 0.8863474432240828, 0.7331737216120413),
        (RISC_NO_SWITCHING, 0.778759050282542, 0.650379525141271),
        (RISC_NO_BOOTSTRAP, 0.1544716958803754, 0.2375910995348272),
        (FBRL, 0.104, 0.1841701652266743),
    ] {
        let row = ablation.aggregate(method).unwrap();
        assert!(
            (row.iqm.value - iqm).abs() < 1e-9,
            "{method} IQM {}",
            row.iqm.value
        );
        assert!(
            (row.mean.value - mean).abs() < 1e-9,
            "{method} mean {}",
            row.mean.value
        );
    }
    for (method, p) in [
        (RISC_NO_SWITCHING, 0.66),
        (RISC_NO_BOOTSTRAP, 0.975),
        (FBRL, 0.975),
    ] {
        let row = ablation.improvement_over(method).unwrap();
        assert!(
            (row.probability.value - p).abs() < 1e-12,
            "P(RISC > {method})"
        );
        assert!(row.probability.ci_low <= p + 1e-12 && p <= row.probability.ci_high + 1e-12);
    }
    assert!(ablation.improvement_over(RISC).is_none());
    // MEDAL and VapRL lack Minitaur, so no P(RISC > Y) is defined for them.
    assert!(ablation.improvement_over(MEDAL).is_none());
}

/// Figure 3 (bottom): the 4rooms optimal-Q gap.
#[test]
fn four_rooms_optimal_q_gap() {
    let rooms = &report().0.four_rooms;
    let risc = rooms.iter().find(|s| s.method == "RISC").unwrap();
    let rc = rooms
        .iter()
        .find(|s| s.method == "Reverse Curriculum")
        .unwrap();
    // `minigrid_optimal_pd.csv`: mean over the last 5k steps, RISC 7.7 % vs RC 17.5 %; both
    // start at ≈ 82–84 %; RC is lower in 30–35k (6 % vs 48 %).
    assert!((risc.last_5k_mean.unwrap() - 7.7).abs() < 0.05);
    assert!((rc.last_5k_mean.unwrap() - 17.5).abs() < 0.05);
    assert!((risc.first_5k_mean.unwrap() - 81.6).abs() < 0.05);
    assert!((rc.first_5k_mean.unwrap() - 84.5).abs() < 0.05);
    assert!((risc.steps_30k_35k_mean.unwrap() - 48.4).abs() < 0.05);
    assert!((rc.steps_30k_35k_mean.unwrap() - 6.2).abs() < 0.05);
    // pandas' rolling(50, center=True, min_periods=1).mean() of the per-step curve.
    for (summary, (first, mid, last)) in [
        (
            risc,
            (78.99733429385498, 71.87320287301998, 8.145211096185507),
        ),
        (rc, (78.3550916123096, 18.46143427261827, 22.07669907589264)),
    ] {
        let s = &summary.smoothed;
        assert_eq!(s.len(), summary.steps.len());
        assert!((s[0] - first).abs() < 1e-9);
        assert!((s[600] - mid).abs() < 1e-9);
        assert!((s[s.len() - 1] - last).abs() < 1e-9);
    }
}

#[test]
fn long_csv_and_markdown() {
    let report = &report().0;
    let text = report.to_long_csv();
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let headers: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        headers,
        [
            "table", "task", "method", "seed", "step", "metric", "value", "ci_low", "ci_high"
        ]
    );
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let find = |table: &str, method: &str, metric: &str| {
        rows.iter()
            .find(|r| &r[0] == table && &r[2] == method && &r[5] == metric)
            .unwrap_or_else(|| panic!("{table} {method} {metric}"))
    };
    let risc_iqm = find("fig4_aggregate", RISC, "iqm");
    assert_eq!(&risc_iqm[1], "all");
    assert!((risc_iqm[6].parse::<f64>().unwrap() - 0.906347443224083).abs() < 1e-9);
    assert!(risc_iqm[7].parse::<f64>().unwrap() < risc_iqm[8].parse::<f64>().unwrap());
    let p = find("fig6_improvement", FBRL, "p_risc_gt_y");
    assert!((p[6].parse::<f64>().unwrap() - 0.975).abs() < 1e-12);
    // Per-seed normalised scores: 9 methods × 3 tasks + 7 with Minitaur, 5 seeds each.
    let seeds = rows
        .iter()
        .filter(|r| &r[0] == "fig4_seed_scores" && &r[5] == "normalised")
        .count();
    assert_eq!(seeds, (9 * 3 + 7) * 5);
    assert!(
        rows.iter()
            .any(|r| &r[0] == "fig3_four_rooms_curve" && !r[4].is_empty())
    );

    let md = report.to_markdown();
    assert!(md.contains("| RISC (ours) | 1.00 [0.99, 1.00] #2 | 1.00 #1 | 0.16 [0.02, 0.32] #3 |"));
    assert!(md.contains("| 2 | RISC (ours) | 4 | 0.906 ["));
    assert!(md.contains("Ranking by IQM: Episodic > RISC (ours) > RISC w/o switching > MEDAL"));
    assert!(md.contains("| RISC | 81.6% | 48.4% | 7.7% |"));

    let json = serde_json::to_string(report).unwrap();
    assert!(json.contains("\"rng_seed\":775"));
}

/// The bootstrap seed changes only the intervals, never a point estimate.
#[test]
fn seed_changes_only_intervals() {
    let data = PaperData::load(DIR).unwrap();
    let config = ReportConfig {
        seed: 7,
        table_reps: 2000,
        ..ReportConfig::default()
    };
    let other = PaperReport::compute(&data, &config).unwrap();
    let base = &report().0;
    for (a, b) in base.main.aggregates.iter().zip(&other.main.aggregates) {
        assert_eq!(a.method, b.method);
        assert_eq!(a.iqm.value, b.iqm.value);
        assert_eq!(a.mean.value, b.mean.value);
    }
    assert_ne!(
        base.main.aggregate(RISC).unwrap().mean.ci_low,
        other.main.aggregate(RISC).unwrap().mean.ci_low
    );
}
