//! SVG figures of run directories: eval curves, the Figure 3 maps (Q values, success
//! probabilities, local visitation) at chosen steps, and the optimal-Q gap.

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use risc::env::FourRoomsLayout;
use risc::metrics::Fig3Record;
use std::path::{Path, PathBuf};

/// Colours per method, the same in every figure.
pub fn method_colour(method: &str) -> RGBColor {
    match method {
        "risc" => RGBColor(31, 119, 180),
        "rc" => RGBColor(214, 39, 40),
        "fbrl" => RGBColor(44, 160, 44),
        "naive" => RGBColor(148, 103, 189),
        "episodic" => RGBColor(127, 127, 127),
        _ => RGBColor(255, 127, 14),
    }
}

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e:?}")
}

/// A labelled series of (step, value).
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour key (method name).
    pub method: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Drawn lighter (reference curves, e.g. the paper's).
    pub faded: bool,
}

/// Line chart of several series.
pub fn line_chart(
    path: &Path,
    title: &str,
    y_desc: &str,
    y_range: (f64, f64),
    series: &[Series],
) -> Result<()> {
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let x_max = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..x_max, y_range.0..y_range.1)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("train step")
        .y_desc(y_desc)
        .draw()
        .map_err(plot_err)?;
    for (i, s) in series.iter().enumerate() {
        let base = method_colour(&s.method);
        // Shade seeds of the same method slightly apart.
        let shade = |c: u8| c.saturating_add((i % 3) as u8 * 25);
        let colour = if s.faded {
            base.mix(0.45)
        } else {
            RGBColor(shade(base.0), shade(base.1), shade(base.2)).mix(1.0)
        };
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// One heatmap row of the sheet: a title and a per-record map.
pub struct MapRow<'a> {
    /// Row title, e.g. "Q-values (RISC)".
    pub title: String,
    /// Records of the run, one per column.
    pub records: Vec<&'a Fig3Record>,
    /// Which map of a record.
    pub pick: fn(&Fig3Record) -> Vec<f64>,
    /// Colour range.
    pub range: (f64, f64),
}

/// A sheet of 19×19 heatmaps (rows × columns), viridis, walls dark grey, with the step of
/// each column and a colour bar per row.
pub fn map_sheet(path: &Path, title: &str, rows: &[MapRow<'_>]) -> Result<()> {
    let layout = FourRoomsLayout::paper();
    let cols = rows
        .iter()
        .map(|r| r.records.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let cell = 9i32;
    let (tile_w, tile_h) = (19 * cell + 16, 19 * cell + 34);
    let (left, top, bar) = (230i32, 40i32, 70i32);
    let w = left + cols as i32 * tile_w + bar;
    let h = top + rows.len() as i32 * tile_h + 10;
    let root = SVGBackend::new(path, (w as u32, h as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let font = ("sans-serif", 14).into_font();
    root.draw(&Text::new(
        title.to_string(),
        (10, 10),
        ("sans-serif", 18).into_font(),
    ))
    .map_err(plot_err)?;
    for (ri, row) in rows.iter().enumerate() {
        let y0 = top + ri as i32 * tile_h;
        root.draw(&Text::new(
            row.title.clone(),
            (8, y0 + tile_h / 2),
            font.clone(),
        ))
        .map_err(plot_err)?;
        for (ci, rec) in row.records.iter().enumerate() {
            let x0 = left + ci as i32 * tile_w;
            root.draw(&Text::new(
                format!("{}k steps", rec.step / 1000),
                (x0 + 40, y0),
                font.clone(),
            ))
            .map_err(plot_err)?;
            let values = (row.pick)(rec);
            let mut grid = vec![None; 19 * 19];
            for (c, v) in layout.free_cells().iter().zip(&values) {
                grid[c.index()] = Some(*v);
            }
            for y in 0..19 {
                for x in 0..19 {
                    let colour = match grid[y * 19 + x] {
                        None => RGBColor(60, 60, 60),
                        Some(v) if !v.is_finite() => RGBColor(255, 0, 255),
                        Some(v) => {
                            let t =
                                ((v - row.range.0) / (row.range.1 - row.range.0)).clamp(0.0, 1.0);
                            ViridisRGB::get_color(t as f32)
                        }
                    };
                    let (px, py) = (x0 + x as i32 * cell, y0 + 16 + y as i32 * cell);
                    root.draw(&Rectangle::new(
                        [(px, py), (px + cell, py + cell)],
                        colour.filled(),
                    ))
                    .map_err(plot_err)?;
                }
            }
        }
        // Colour bar.
        let bx = left + cols as i32 * tile_w + 4;
        let bh = 19 * cell;
        for k in 0..bh {
            let t = 1.0 - k as f32 / bh as f32;
            let c = ViridisRGB::get_color(t);
            let py = y0 + 16 + k;
            root.draw(&Rectangle::new([(bx, py), (bx + 12, py + 1)], c.filled()))
                .map_err(plot_err)?;
        }
        for (frac, v) in [(0.0, row.range.1), (1.0, row.range.0)] {
            let py = y0 + 16 + (frac * f64::from(bh)) as i32 - 6;
            root.draw(&Text::new(
                format!("{v}"),
                (bx + 16, py),
                ("sans-serif", 11).into_font(),
            ))
            .map_err(plot_err)?;
        }
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// Reads a run's `fig3.jsonl`.
pub fn read_fig3(dir: &Path) -> Result<Vec<Fig3Record>> {
    let path = dir.join("fig3.jsonl");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{} line {}", path.display(), i + 1))
        })
        .collect()
}

/// Reads `(step, success)` from a run's `eval.csv`.
pub fn read_eval(dir: &Path) -> Result<Vec<(f64, f64)>> {
    let path = dir.join("eval.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let mut f = line.split(',');
        let mut next = || -> Result<f64> {
            f.next()
                .and_then(|v| v.parse().ok())
                .with_context(|| format!("{} line {}: bad number", path.display(), i + 1))
        };
        out.push((next()?, next()?));
    }
    Ok(out)
}

fn method_of(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("method"))
                .and_then(|l| l.split('"').nth(1).map(str::to_string))
        })
        .unwrap_or_else(|| "run".into())
}

fn name_of(dir: &Path) -> String {
    dir.file_name()
        .map_or("run".into(), |n| n.to_string_lossy().to_string())
}

/// The records closest to each requested step.
pub fn pick_steps<'a>(records: &'a [Fig3Record], steps: &[u64]) -> Vec<&'a Fig3Record> {
    steps
        .iter()
        .filter_map(|&s| records.iter().min_by_key(|r| r.step.abs_diff(s)))
        .collect()
}

/// The paper's 4rooms optimal-Q gap curves (RISC, Reverse Curriculum), smoothed with the
/// paper's centred rolling window of 50, as faded reference series.
pub fn paper_gap_series(paper_dir: &Path) -> Result<Vec<Series>> {
    let path = paper_dir.join("minigrid_optimal_pd.csv");
    let curves = risc::report::PaperData::load_four_rooms_csv(&path)
        .with_context(|| format!("reading {}", path.display()))?;
    curves
        .into_iter()
        .map(|c| {
            let smooth = risc::report::rolling_mean_centred(&c.values, 50)?;
            let method = if c.method == "RISC" { "risc" } else { "rc" };
            Ok(Series {
                label: format!("paper: {}", c.method),
                method: method.into(),
                points: c.steps.into_iter().zip(smooth).collect(),
                faded: true,
            })
        })
        .collect()
}

/// Writes `eval_success.svg`, `fig3_maps.svg` and `optimal_q_gap.svg` for `dirs` into `out`;
/// with `paper`, the paper's gap curves are drawn beside ours.
pub fn write_all(
    dirs: &[PathBuf],
    out: &Path,
    steps: &[u64],
    paper: Option<&Path>,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    let mut evals = Vec::new();
    let mut gaps = Vec::new();
    let mut fig3s = Vec::new();
    for d in dirs {
        let method = method_of(d);
        evals.push(Series {
            label: name_of(d),
            method: method.clone(),
            points: read_eval(d)?,
            faded: false,
        });
        let recs = read_fig3(d).unwrap_or_default();
        gaps.push(Series {
            label: name_of(d),
            method: method.clone(),
            points: recs
                .iter()
                .filter_map(|r| r.optimal_q_gap_pct.map(|g| (r.step as f64, g)))
                .collect(),
            faded: false,
        });
        fig3s.push((name_of(d), recs));
    }
    if let Some(dir) = paper {
        gaps.extend(paper_gap_series(dir)?);
    }
    let p = out.join("eval_success.svg");
    line_chart(
        &p,
        "Deployed-policy eval success (10 episodes × 100 steps)",
        "success",
        (0.0, 1.02),
        &evals,
    )?;
    written.push(p);
    let gmax = gaps
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(10.0f64, f64::max);
    let p = out.join("optimal_q_gap.svg");
    line_chart(
        &p,
        "Optimal-Q gap |max Q − γ^d| / γ^d on recent forward transitions",
        "gap %",
        (0.0, gmax * 1.05),
        &gaps,
    )?;
    written.push(p);
    let mut rows = Vec::new();
    for (name, recs) in &fig3s {
        if recs.is_empty() {
            continue;
        }
        let picked = pick_steps(recs, steps);
        rows.push(MapRow {
            title: format!("Q-values ({name})"),
            records: picked.clone(),
            pick: |r| r.q_forward.iter().map(|&v| f64::from(v)).collect(),
            range: (0.0, 1.0),
        });
        rows.push(MapRow {
            title: format!("Success p ({name})"),
            records: picked.clone(),
            pick: |r| r.success_forward.iter().map(|&v| f64::from(v)).collect(),
            range: (0.0, 1.0),
        });
        rows.push(MapRow {
            title: format!("Local visit. ({name})"),
            records: picked,
            pick: |r| r.visitation_local.iter().map(|&v| f64::from(v)).collect(),
            range: (0.0, 25.0),
        });
    }
    if !rows.is_empty() {
        let p = out.join("fig3_maps.svg");
        map_sheet(
            &p,
            "Forward agent maps (goal at (17,17); walls dark grey)",
            &rows,
        )?;
        written.push(p);
    }
    Ok(written)
}
