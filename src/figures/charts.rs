//! Figures of run directories, each written as SVG and PNG ([`write_svg_png`]): eval curves,
//! the Figure 3 maps (Q values, success probabilities, local visitation) at chosen steps, the
//! optimal-Q gap, and the mean ± s.e. band charts of `risc report`.

use super::Context;
use super::svg_png::write_svg_png;
use crate::config::{ExperimentConfig, Method};
use crate::env::{FourRoomsLayout, GRID_CELLS, GRID_SIZE};
use crate::error::{Error, Result};
use crate::metrics::{EvalRecord, Fig3Record, parse_evals, parse_fig3};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::{Path, PathBuf};

/// Colours per method, the same in every figure; a name that is not one of our methods
/// (a run directory without a readable config) is orange.
pub fn method_colour(method: &str) -> RGBColor {
    match method.parse::<Method>() {
        Ok(m) => {
            let [r, g, b] = m.colour();
            RGBColor(r, g, b)
        }
        Err(_) => RGBColor(255, 127, 14),
    }
}

/// The colour of the `variant`-th group (preset or setting) of one method: the method's
/// colour for variant 0, then darker, lighter and darkest shades of it, so groups of one
/// method stay recognisably that method's.
pub fn group_colour(method: &str, variant: usize) -> RGBColor {
    let RGBColor(r, g, b) = method_colour(method);
    let scale = |c: u8, f: f64| (f64::from(c) * f).round() as u8;
    let lift = |c: u8, f: f64| (f64::from(c) + (255.0 - f64::from(c)) * f).round() as u8;
    match variant % 4 {
        0 => RGBColor(r, g, b),
        1 => RGBColor(scale(r, 0.6), scale(g, 0.6), scale(b, 0.6)),
        2 => RGBColor(lift(r, 0.45), lift(g, 0.45), lift(b, 0.45)),
        _ => RGBColor(scale(r, 0.35), scale(g, 0.35), scale(b, 0.35)),
    }
}

fn plot_err<E: std::fmt::Debug>(e: E) -> Error {
    Error::figure("drawing failed", format!("{e:?}"))
}

/// Chart size in SVG pixels.
const CHART_SIZE: (u32, u32) = (720, 420);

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

/// Line chart of several series, written to `<stem>.svg` and `<stem>.png`.
pub fn line_chart(
    stem: &Path,
    title: &str,
    y_desc: &str,
    y_range: (f64, f64),
    series: &[Series],
) -> Result<[PathBuf; 2]> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, CHART_SIZE).into_drawing_area();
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
            .light_line_style(RGBColor(240, 240, 240))
            .max_light_lines(2)
            .x_label_formatter(&step_label)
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
            let legend = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            };
            if s.points.len() == 1 {
                // A single evaluation has no line: mark it.
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                    .map_err(plot_err)?
                    .label(s.label.clone())
                    .legend(legend);
            } else {
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        colour.stroke_width(2),
                    ))
                    .map_err(plot_err)?
                    .label(s.label.clone())
                    .legend(legend);
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    write_svg_png(stem, &svg)
}

/// One curve of a [`band_chart`]: a line with a shaded band around it.
pub struct Band {
    /// Legend label.
    pub label: String,
    /// Line and band colour.
    pub colour: RGBColor,
    /// `(x, y, band low, band high)`, increasing in `x`.
    pub points: Vec<(f64, f64, f64, f64)>,
    /// A reference curve (the paper's): drawn dashed and lighter, with a fainter band.
    pub faded: bool,
}

/// Axes and labels of a [`band_chart`].
pub struct ChartText<'a> {
    /// Caption.
    pub title: &'a str,
    /// x-axis label.
    pub x_desc: &'a str,
    /// y-axis label.
    pub y_desc: &'a str,
    /// How x tick values are written (e.g. [`step_label`]).
    pub x_label: fn(&f64) -> String,
}

/// Width of the legend column right of a [`band_chart`].
const LEGEND_WIDTH: u32 = 210;

/// The legend of a [`band_chart`] in its own column: one row per band, a dashed lighter
/// sample for the paper's curves.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    bands: &[Band],
) -> Result<()> {
    for (i, b) in bands.iter().enumerate() {
        let y = 46 + 20 * i as i32;
        let (colour, dashes) = if b.faded {
            (b.colour.mix(0.55), &[(4, 10), (14, 20)][..])
        } else {
            (b.colour.mix(1.0), &[(4, 24)][..])
        };
        for &(x0, x1) in dashes {
            area.draw(&PathElement::new(
                vec![(x0, y), (x1, y)],
                colour.stroke_width(2),
            ))
            .map_err(plot_err)?;
        }
        area.draw(&Text::new(
            b.label.clone(),
            (30, y - 7),
            ("sans-serif", 13).into_font(),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
}

/// A step as a tick label: `0`, `500`, `25k`, `1.5M`.
pub fn step_label(x: &f64) -> String {
    let x = *x;
    if x.abs() >= 1e6 {
        format!("{}M", x / 1e6)
    } else if x.abs() >= 1e3 {
        format!("{}k", x / 1e3)
    } else {
        format!("{x}")
    }
}

/// Lines with shaded bands (e.g. mean ± standard error over seeds) over `x_range` ×
/// `y_range`, as an SVG document.
pub fn band_chart(
    text: &ChartText<'_>,
    x_range: (f64, f64),
    y_range: (f64, f64),
    bands: &[Band],
) -> Result<String> {
    let mut svg = String::new();
    {
        // The legend has a column of its own right of the plot: on the plot it would
        // cover lines whichever corner it took.
        let legend_width = if bands.is_empty() { 0 } else { LEGEND_WIDTH };
        let size = (CHART_SIZE.0 + legend_width, CHART_SIZE.1);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (plot_area, legend_area) = root.split_horizontally(CHART_SIZE.0);
        let x_hi = if x_range.1 > x_range.0 {
            x_range.1
        } else {
            x_range.0 + 1.0
        };
        let y_hi = if y_range.1 > y_range.0 {
            y_range.1
        } else {
            y_range.0 + 1.0
        };
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(text.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(54)
            .build_cartesian_2d(x_range.0..x_hi, y_range.0..y_hi)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .max_light_lines(2)
            .x_label_formatter(&text.x_label)
            .x_desc(text.x_desc)
            .y_desc(text.y_desc)
            .draw()
            .map_err(plot_err)?;
        // Many overlapping bands stay readable only when each is faint.
        let alpha = if bands.len() > 4 { 0.12 } else { 0.2 };
        for b in bands {
            let (band_alpha, line) = if b.faded {
                (alpha / 2.0, b.colour.mix(0.55).stroke_width(2))
            } else {
                (alpha, b.colour.stroke_width(2))
            };
            if b.points.iter().any(|p| p.3 > p.2) {
                let outline: Vec<(f64, f64)> = b
                    .points
                    .iter()
                    .map(|p| (p.0, p.3))
                    .chain(b.points.iter().rev().map(|p| (p.0, p.2)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        outline,
                        b.colour.mix(band_alpha).filled(),
                    )))
                    .map_err(plot_err)?;
            }
            let pts = b.points.iter().map(|p| (p.0, p.1));
            if b.points.len() == 1 {
                // A single evaluation has no line: mark it.
                chart
                    .draw_series(pts.map(|p| Circle::new(p, 4, line.filled())))
                    .map_err(plot_err)?;
            } else if b.faded {
                chart
                    .draw_series(DashedLineSeries::new(pts, 7, 4, line))
                    .map_err(plot_err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(pts, line))
                    .map_err(plot_err)?;
            }
        }
        draw_legend(&legend_area, bands)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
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
/// each column and a colour bar per row, written to `<stem>.svg` and `<stem>.png`.
pub fn map_sheet(stem: &Path, title: &str, rows: &[MapRow<'_>]) -> Result<[PathBuf; 2]> {
    let cols = rows
        .iter()
        .map(|r| r.records.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let cell = 9i32;
    let side = GRID_SIZE as i32;
    let (tile_w, tile_h) = (side * cell + 16, side * cell + 34);
    let (left, top, bar) = (230i32, 40i32, 70i32);
    let w = left + cols as i32 * tile_w + bar;
    let h = top + rows.len() as i32 * tile_h + 10;
    let mut svg = String::new();
    draw_map_sheet(
        SVGBackend::with_string(&mut svg, (w as u32, h as u32)).into_drawing_area(),
        title,
        rows,
        cols,
    )?;
    write_svg_png(stem, &svg)
}

fn draw_map_sheet(
    root: DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    title: &str,
    rows: &[MapRow<'_>],
    cols: usize,
) -> Result<()> {
    let layout = FourRoomsLayout::paper();
    let cell = 9i32;
    let side = GRID_SIZE as i32;
    let (tile_w, tile_h) = (side * cell + 16, side * cell + 34);
    let (left, top) = (230i32, 40i32);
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
            let mut grid = vec![None; GRID_CELLS];
            for (c, v) in layout.free_cells().iter().zip(&values) {
                grid[c.index()] = Some(*v);
            }
            for y in 0..GRID_SIZE {
                for x in 0..GRID_SIZE {
                    let colour = match grid[y * GRID_SIZE + x] {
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
        let bh = GRID_SIZE as i32 * cell;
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

/// Reads a run's `fig3.jsonl` ([`crate::metrics::parse_fig3`]).
pub fn read_fig3(dir: &Path) -> Result<Vec<Fig3Record>> {
    let path = dir.join("fig3.jsonl");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    parse_fig3(&path.display().to_string(), &text)
}

/// Reads a run's `eval.csv` ([`crate::metrics::parse_evals`]).
pub fn read_evals(dir: &Path) -> Result<Vec<EvalRecord>> {
    let path = dir.join("eval.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    parse_evals(&path.display().to_string(), &text)
}

/// Reads `(step, success)` from a run's `eval.csv`.
pub fn read_eval(dir: &Path) -> Result<Vec<(f64, f64)>> {
    Ok(read_evals(dir)?
        .iter()
        .map(|e| (e.step as f64, e.success))
        .collect())
}

fn method_of(dir: &Path) -> String {
    ExperimentConfig::from_run_dir(dir).map_or_else(|_| "run".into(), |c| c.method.as_str().into())
}

fn name_of(dir: &Path) -> String {
    dir.file_name()
        .map_or("run".into(), |n| n.to_string_lossy().to_string())
}

/// The record closest to each requested step, each record once: a step past the run's
/// end (100 000 on a 50 000-step run) would pick the last record again.
pub fn pick_steps<'a>(records: &'a [Fig3Record], steps: &[u64]) -> Vec<&'a Fig3Record> {
    let mut picked: Vec<&Fig3Record> = Vec::new();
    for &s in steps {
        if let Some(r) = records.iter().min_by_key(|r| r.step.abs_diff(s))
            && !picked.iter().any(|p| p.step == r.step)
        {
            picked.push(r);
        }
    }
    picked
}

/// The paper's 4rooms optimal-Q gap curves (RISC, Reverse Curriculum), smoothed with the
/// paper's centred rolling window of 50, as faded reference series.
pub fn paper_gap_series(paper_dir: &Path) -> Result<Vec<Series>> {
    let path = paper_dir.join("minigrid_optimal_pd.csv");
    let curves = crate::report::PaperData::load_four_rooms_csv(&path)
        .with_context(|| format!("reading {}", path.display()))?;
    curves
        .into_iter()
        .map(|c| {
            let smooth = crate::report::rolling_mean_centred(&c.values, 50)?;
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

/// The title of an eval-success chart: the task and the evaluation protocol (episodes ×
/// steps per episode) read from the runs' configs, when all runs agree on them.
fn eval_title(dirs: &[PathBuf]) -> String {
    let protocols: Vec<(String, usize, usize)> = dirs
        .iter()
        .filter_map(|d| {
            let c = ExperimentConfig::from_run_dir(d).ok()?;
            Some((
                c.env.as_str().to_string(),
                c.test_episodes,
                c.test_max_steps,
            ))
        })
        .collect();
    match protocols.first() {
        Some(first) if protocols.len() == dirs.len() && protocols.iter().all(|p| p == first) => {
            format!(
                "{}: deployed-policy eval success ({} episodes × {} steps each)",
                first.0, first.1, first.2
            )
        }
        _ => "Deployed-policy eval success".into(),
    }
}

/// Writes `eval_success`, `fig3_maps` and `optimal_q_gap` (each `.svg` and `.png`) for `dirs`
/// into `out`; with `paper`, the paper's gap curves are drawn beside ours.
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
    written.extend(line_chart(
        &out.join("eval_success"),
        &eval_title(dirs),
        "success",
        (0.0, 1.02),
        &evals,
    )?);
    // The optimal-Q gap is a 4rooms measure: no chart when no run (or paper curve) has one.
    gaps.retain(|s| !s.points.is_empty());
    if !gaps.is_empty() {
        let gmax = gaps
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .fold(10.0f64, f64::max);
        written.extend(line_chart(
            &out.join("optimal_q_gap"),
            "Optimal-Q gap |max Q − γ^d| / γ^d on recent forward transitions",
            "gap %",
            (0.0, gmax * 1.05),
            &gaps,
        )?);
    }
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
        written.extend(map_sheet(
            &out.join("fig3_maps"),
            "Forward agent maps (goal at (17,17); walls dark grey)",
            &rows,
        )?);
    }
    Ok(written)
}
