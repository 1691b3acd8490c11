//! Contract of `risc report RUNS… --out DIR [--compare-paper assets/paper]` on small synthetic
//! run directories, through the library function the command calls
//! ([`risc::figures::write_runs_report`]): the learning-curve and IQM-progress figures exist as SVG and PNG, the PNGs
//! decode and show the curves, the area under each curve and the IQM-progress numbers equal
//! hand computations, and the paper's 4rooms optimal-Q gap is tabulated beside ours.
#![cfg(not(target_arch = "wasm32"))] // `risc::figures` and `image` are native
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

const CONFIG: &str = "assets/results/four-rooms/runs/four-rooms-risc-tuned-s0/config.toml";

/// A run directory `four-rooms-<method>-s<seed>` with a 4000-step budget, evaluations at 1000,
/// 2000, 3000, 4000 with the given success fractions, and optimal-Q gaps if any.
fn run_dir(
    root: &Path,
    method: &str,
    seed: u64,
    success: [f64; 4],
    gaps: &[(u64, f64)],
) -> PathBuf {
    let dir = root.join(format!("four-rooms-{method}-s{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CONFIG)).unwrap();
    let config: String = base
        .lines()
        .map(|l| {
            if l.starts_with("method = ") {
                format!("method = \"{method}\"")
            } else if l.starts_with("seed = ") {
                format!("seed = {seed}")
            } else if l.starts_with("train_steps = ") {
                "train_steps = 4000".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("config.toml"), config + "\n").unwrap();
    let mut eval = String::from("step,success,return,success_all_states\n");
    for (i, s) in success.iter().enumerate() {
        eval.push_str(&format!("{},{s},{s},\n", 1000 * (i + 1)));
    }
    std::fs::write(dir.join("eval.csv"), eval).unwrap();
    if !gaps.is_empty() {
        let lines: Vec<String> = gaps
            .iter()
            .map(|(step, g)| {
                format!(
                    "{{\"step\":{step},\"q_forward\":[],\"success_forward\":[],\"q_backward\":[],\
                     \"visitation_local\":[],\"visitation_global\":[],\"optimal_q_gap_pct\":{g}}}"
                )
            })
            .collect();
        std::fs::write(dir.join("fig3.jsonl"), lines.join("\n") + "\n").unwrap();
    }
    dir
}

/// The report of `risc report DIRS --out OUT [--compare-paper PAPER]`, through the library
/// function the command calls.
fn report(dirs: &[PathBuf], out: &Path, compare_paper: Option<&Path>) {
    let opts = risc::figures::RunsOptions {
        gap_step: 50_000,
        upto: u64::MAX,
        base: None,
        window: None,
        compare_paper,
    };
    risc::figures::write_runs_report(dirs, out, &opts).unwrap();
}

/// Pixels that are not (nearly) white, and pixels close to `rgb`.
fn pixel_counts(path: &Path, rgb: [u8; 3]) -> (usize, usize) {
    let img = image::open(path).unwrap().to_rgb8();
    assert!(
        img.width() > 500 && img.height() > 300,
        "{}",
        path.display()
    );
    let mut ink = 0;
    let mut colour = 0;
    for p in img.pixels() {
        if p.0.iter().any(|&c| c < 235) {
            ink += 1;
        }
        if p.0.iter().zip(rgb).all(|(&a, b)| a.abs_diff(b) <= 12) {
            colour += 1;
        }
    }
    (ink, colour)
}

#[test]
fn report_writes_figures_auc_and_iqm_progress() {
    let root = std::env::temp_dir().join(format!("risc-report-figures-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let runs = root.join("runs");
    let dirs = [
        run_dir(
            &runs,
            "risc",
            0,
            [0.0, 0.5, 1.0, 1.0],
            &[(2000, 40.0), (4000, 20.0)],
        ),
        run_dir(
            &runs,
            "risc",
            1,
            [0.0, 0.0, 0.5, 1.0],
            &[(2000, 60.0), (4000, 30.0)],
        ),
        run_dir(&runs, "rc", 0, [0.0, 0.0, 0.0, 0.2], &[]),
        run_dir(&runs, "rc", 1, [0.0, 0.1, 0.1, 0.1], &[]),
    ];
    let out = root.join("report");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/paper");
    report(&dirs, &out, Some(&paper));

    // Figures: SVG and PNG, PNGs decode, show ink and the methods' colours.
    for stem in ["curves-four-rooms", "iqm-progress", "gap-four-rooms"] {
        let svg = std::fs::read_to_string(out.join(format!("figures/{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg"),
            "{stem}: {}",
            &svg[..40.min(svg.len())]
        );
        let png = out.join(format!("figures/{stem}.png"));
        let (ink, risc_blue) = pixel_counts(&png, [31, 119, 180]);
        assert!(ink > 5_000, "{stem}: only {ink} non-white pixels");
        assert!(
            risc_blue > 200,
            "{stem}: RISC's curve missing ({risc_blue} px)"
        );
    }
    let (_, rc_red) = pixel_counts(&out.join("figures/curves-four-rooms.png"), [214, 39, 40]);
    assert!(rc_red > 200, "RC's curve missing ({rc_red} px)");

    // The report links every figure.
    let md = std::fs::read_to_string(out.join("runs.md")).unwrap();
    for stem in ["curves-four-rooms", "iqm-progress", "gap-four-rooms"] {
        assert!(
            md.contains(&format!("(figures/{stem}.png)")),
            "{stem} not linked:\n{md}"
        );
    }

    // AUC: risc s0 = 1000·(0 + 0.5)/2 + 1000·(0.5 + 1)/2 + 1000·(1 + 1)/2 = 2000;
    // risc s1 = 1000·(0 + 0 + 0.25 + 0.75) = 1000 → 1500 ± 500; per step 0.5 ± 0.167.
    let long = std::fs::read_to_string(out.join("runs_long.csv")).unwrap();
    let s0 = dirs[0].display();
    assert!(
        long.contains(&format!("four-rooms,risc,{s0},0,4000,auc,2000\n")),
        "{long}"
    );
    assert!(
        md.contains("| four-rooms | risc | 2 | 1000–4000 | 1500 ± 500 | 0.500 ± 0.167 |"),
        "{md}"
    );

    // IQM progress (limit 4000, bounds 0..1 over every evaluation): at 50 % (step 2000)
    // risc has {0.5, 0} → IQM 0.25 (two values, nothing trimmed); at 100 %: {1, 1} → 1, rc
    // {0.2, 0.1} → 0.15; at 20 % (step 800) no run has been evaluated yet → no point.
    let csv = std::fs::read_to_string(out.join("iqm_progress.csv")).unwrap();
    assert!(csv.contains("\nrisc,0.5,0.25,"), "{csv}");
    assert!(csv.contains("\nrisc,1,1,1,1,2\n"), "{csv}");
    assert!(csv.contains("\nrc,1,0.15"), "{csv}");
    assert!(!csv.contains("\nrisc,0.2,"), "{csv}");
    assert!(
        md.contains("| 100 | 0.150 [0.100, 0.200] | 1.000 [1.000, 1.000] |"),
        "{md}"
    );
    assert!(md.contains("| 20 | — | — |"), "{md}");

    // --compare-paper: 4rooms has only the paper's gap curves; ours over (0, 5k] is
    // per seed (40+20)/2 = 30 and (60+30)/2 = 45 → 37.5 ± 7.5.
    // Rank within the task by mean last-5 score (RISC 0.50, RC 0.0625).
    assert!(md.contains("| risc | 2 | 1 | 0.50 "), "{md}");
    assert!(md.contains("| rc | 2 | 2 | 0.06 "), "{md}");
    assert!(md.contains("## Compared with the paper"), "{md}");
    assert!(md.contains("no 4rooms success curves"), "{md}");
    assert!(
        md.contains("| risc | RISC | (0, 5k] | 37.5 ± 7.5 (n = 2) |"),
        "{md}"
    );
    assert!(
        !md.contains("| rc | Reverse Curriculum |"),
        "rc has no gaps here:\n{md}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// The walker is scored by its eval return, as the paper scores Minitaur: the per-task table,
/// the ranks and the curves read the `return` column, not the success fraction.
/// The lines of `text` that belong to `method` (its score and aggregate rows in `runs.md`,
/// its IQM-progress rows in `iqm_progress.csv`).
fn rows_of(text: &str, method: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.contains(&format!("| {method} |")) || l.starts_with(&format!("{method},")))
        .map(str::to_string)
        .collect()
}

#[test]
fn a_methods_intervals_do_not_move_when_another_methods_runs_join() {
    let root = std::env::temp_dir().join(format!("risc-report-streams-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let runs = root.join("runs");
    let mut dirs = vec![
        run_dir(&runs, "risc", 0, [0.0, 0.5, 1.0, 1.0], &[]),
        run_dir(&runs, "risc", 1, [0.0, 0.2, 0.6, 0.9], &[]),
        run_dir(&runs, "risc", 2, [0.1, 0.3, 0.4, 0.8], &[]),
        run_dir(&runs, "rc", 0, [0.0, 0.0, 0.0, 0.2], &[]),
        run_dir(&runs, "rc", 1, [0.0, 0.1, 0.1, 0.1], &[]),
    ];
    let read = |out: &Path| {
        let md = std::fs::read_to_string(out.join("runs.md")).unwrap();
        let csv = std::fs::read_to_string(out.join("iqm_progress.csv")).unwrap();
        (md, csv)
    };
    report(&dirs, &root.join("before"), None);
    dirs.push(run_dir(&runs, "rc", 2, [0.0, 0.3, 0.2, 0.4], &[]));
    report(&dirs, &root.join("after"), None);
    let ((md0, csv0), (md1, csv1)) = (read(&root.join("before")), read(&root.join("after")));
    let risc = |md: &str, csv: &str| [rows_of(md, "risc"), rows_of(csv, "risc")].concat();
    let before = risc(&md0, &csv0);
    // The score, aggregate and area rows, and a progress row per fraction with evaluations.
    assert!(before.len() >= 18, "{md0}\n{csv0}");
    assert!(before[0].contains('['), "{}", before[0]);
    assert_eq!(before, risc(&md1, &csv1));
    // The joining method's own rows did change (the report did read the new run).
    assert_ne!(rows_of(&md0, "rc"), rows_of(&md1, "rc"));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn the_walker_is_scored_by_its_return() {
    let root = std::env::temp_dir().join(format!("risc-report-walker-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let config = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/results/continuous-smoke/runs/minitaur-risc-paper-s0/config.toml");
    let mut dirs = Vec::new();
    for (method, returns) in [
        ("risc", [-700.0, -500.0, -300.0]),
        ("fbrl", [-900.0, -900.0, -800.0]),
    ] {
        let dir = root.join(format!("minitaur-{method}-s0"));
        std::fs::create_dir_all(&dir).unwrap();
        let text = std::fs::read_to_string(&config)
            .unwrap()
            .replace("method = \"risc\"", &format!("method = \"{method}\""));
        std::fs::write(dir.join("config.toml"), text).unwrap();
        let mut eval = String::from("step,success,return,success_all_states\n");
        for (i, r) in returns.iter().enumerate() {
            // success is the same for both: only the return can rank them
            eval.push_str(&format!("{},0.5,{r},\n", 1000 * (i + 1)));
        }
        std::fs::write(dir.join("eval.csv"), eval).unwrap();
        dirs.push(dir);
    }
    let out = root.join("report");
    report(&dirs, &out, None);
    let md = std::fs::read_to_string(out.join("runs.md")).unwrap();
    let row = |m: &str| {
        md.lines()
            .find(|l| l.starts_with(&format!("| minitaur | {m} |")))
            .unwrap_or_else(|| panic!("no {m} row in\n{md}"))
            .to_string()
    };
    assert!(row("risc").contains("| 1 | -500.00"), "{}", row("risc"));
    assert!(row("fbrl").contains("| 2 | -866.67"), "{}", row("fbrl"));
    assert!(out.join("figures/curves-minitaur.svg").exists());
    let _ = std::fs::remove_dir_all(&root);
}

/// MEDAL, VaPRL and R3L runs are reported in their own colours and compared with the paper's
/// rows of the same names.
#[test]
fn the_baselines_are_compared_with_the_papers_rows_of_their_names() {
    let root = std::env::temp_dir().join(format!("risc-report-baselines-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/results/tabletop/runs/tabletop-risc-s0/config.toml"),
    )
    .unwrap();
    let mut dirs = Vec::new();
    for (k, (method, colour)) in [
        ("medal", [255, 127, 14]),
        ("vaprl", [140, 86, 75]),
        ("r3l", [227, 119, 194]),
    ]
    .into_iter()
    .enumerate()
    {
        let dir = root.join(format!("runs/tabletop-{method}-s0"));
        std::fs::create_dir_all(&dir).unwrap();
        let config: Vec<String> = base
            .lines()
            .map(|l| {
                if l.starts_with("method = ") {
                    format!("method = \"{method}\"")
                } else {
                    l.to_string()
                }
            })
            .collect();
        std::fs::write(dir.join("config.toml"), config.join("\n") + "\n").unwrap();
        let mut eval = String::from("step,success,return,success_all_states\n");
        for i in 1..=25 {
            let s = f64::from(i) / 25.0 * (k + 1) as f64 / 3.0;
            eval.push_str(&format!("{},{s},{s},\n", 10_000 * i));
        }
        std::fs::write(dir.join("eval.csv"), eval).unwrap();
        dirs.push((dir, colour));
    }
    let out = root.join("report");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/paper");
    let paths: Vec<PathBuf> = dirs.iter().map(|d| d.0.clone()).collect();
    report(&paths, &out, Some(&paper));
    let md = std::fs::read_to_string(out.join("runs.md")).unwrap();
    for (ours, theirs) in [("medal", "MEDAL"), ("vaprl", "VapRL"), ("r3l", "R3L")] {
        assert!(
            md.contains(&format!("| {ours} | {theirs} |")),
            "{ours}:\n{md}"
        );
    }
    for (_, colour) in &dirs {
        let (_, px) = pixel_counts(&out.join("figures/curves-tabletop.png"), *colour);
        assert!(px > 200, "{colour:?}: {px} px");
    }
    let _ = std::fs::remove_dir_all(&root);
}
