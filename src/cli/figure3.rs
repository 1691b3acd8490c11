//! `risc figure3`: the paper's Figure 3 from two runs' `fig3.jsonl`, rendered through egui
//! offscreen (egui_kittest on whatever wgpu adapter exists; lavapipe in CI) to PNG: the map
//! sheet (Q-values and local visitation of both runs at the chosen steps) and the bottom
//! plot (optimal-Q gap vs step) as a second image.

use super::figures::{pick_steps, read_fig3};
use anyhow::{Context, Result, bail};
use egui::{Color32, Frame, Margin, Vec2};
use egui_kittest::Harness;
use risc::config::{ExperimentConfig, Method};
use risc::env::FourRoomsLayout;
use risc::metrics::Fig3Record;
use risc::ui::env_view::{BACKWARD, FORWARD};
use risc::ui::figure3::{Figure3Sheet, gap_plot, gap_series};
use risc::ui::grid_maps::GridMaps;
use std::path::{Path, PathBuf};

/// Pixels per point of the written PNGs.
const PIXELS_PER_POINT: f32 = 2.0;

/// Renders `ui` at `size` points on a white background and writes it to `path`.
pub fn render_png(path: &Path, size: Vec2, mut draw: impl FnMut(&mut egui::Ui)) -> Result<()> {
    let mut harness = Harness::builder()
        .with_size(size)
        .with_pixels_per_point(PIXELS_PER_POINT)
        .with_theme(egui::Theme::Light)
        .wgpu()
        .build_ui(move |ui| {
            Frame::new()
                .fill(Color32::WHITE)
                .inner_margin(Margin::same(8))
                .show(ui, |ui| draw(ui));
        });
    harness.run();
    let image = harness
        .render()
        .map_err(|e| anyhow::anyhow!("offscreen rendering failed: {e}"))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    image
        .save(path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The sheet's row label of a run: the paper's names of RISC and RC, else the method.
fn label_of(dir: &Path) -> String {
    match ExperimentConfig::from_run_dir(dir).map(|c| c.method) {
        Ok(Method::Risc) => "RISC".into(),
        Ok(Method::Rc) => "RC".into(),
        Ok(m) => m.as_str().into(),
        Err(_) => "run".into(),
    }
}

/// The maps of `records` nearest to each of `steps`.
pub fn maps_at(records: &[Fig3Record], steps: &[u64]) -> Vec<GridMaps> {
    let layout = FourRoomsLayout::paper();
    pick_steps(records, steps)
        .into_iter()
        .map(|r| GridMaps::from_fig3(&layout, r))
        .collect()
}

/// The second image's path: `fig3.png` → `fig3_gap.png`.
pub fn gap_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or("fig3".into(), |s| s.to_string_lossy().to_string());
    out.with_file_name(format!("{stem}_gap.png"))
}

/// Writes the sheet to `out` and the gap plot (over the steps both runs cover) beside it;
/// returns both paths.
pub fn run(runs: &[PathBuf], steps: &[u64], out: &Path) -> Result<Vec<PathBuf>> {
    let [a, b] = runs else {
        bail!("--runs takes exactly two run directories (RC first, then RISC)");
    };
    if steps.is_empty() {
        bail!("--steps must name at least one step");
    }
    let (ra, rb) = (read_fig3(a)?, read_fig3(b)?);
    if ra.is_empty() || rb.is_empty() {
        bail!("a run has no Figure 3 records (fig3.jsonl is empty)");
    }
    let (la, lb) = (label_of(a), label_of(b));
    let (ma, mb) = (maps_at(&ra, steps), maps_at(&rb, steps));
    let sheet = Figure3Sheet::paper_rows((&la, &ma), (&lb, &mb), 110.0);
    let walls = FourRoomsLayout::paper().walls().to_vec();
    render_png(out, sheet.size() + Vec2::splat(16.0), |ui| {
        sheet.ui(ui, &walls)
    })?;
    // The gap plot covers the steps both runs have (a 100k run beside a 50k one is cut).
    let last = |recs: &[Fig3Record]| recs.iter().map(|r| r.step).max().unwrap_or(0);
    let common = last(&ra).min(last(&rb));
    let upto = |recs: &[Fig3Record]| -> Vec<Fig3Record> {
        recs.iter().filter(|r| r.step <= common).cloned().collect()
    };
    let (ga, gb) = (upto(&ra), upto(&rb));
    let series = gap_series(&[(&la, BACKWARD, &ga), (&lb, FORWARD, &gb)], 5);
    let plot = gap_plot();
    let size = egui::vec2(640.0, 320.0);
    let gap = gap_path(out);
    render_png(&gap, size + Vec2::splat(16.0), |ui| {
        plot.ui(ui, &series, size)
    })?;
    Ok(vec![out.to_path_buf(), gap])
}
