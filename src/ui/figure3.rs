//! [`Figure3Sheet`]: the paper's Figure 3 layout — rows of heatmaps (Q-values and local
//! visitation of two methods), one column per train step, each row with its title and a
//! colour bar — and the bottom plot (optimal-Q gap vs step).

use super::curves::{LinePlot, Series, smooth};
use super::grid_maps::{GridMaps, SIDE};
use super::heatmap::{HeatmapPanel, HeatmapStyle, ValueRange, colour_bar};
use crate::metrics::Fig3Record;
use egui::{Color32, RichText, Ui, Vec2, vec2};

/// One row of the sheet.
#[derive(Clone, Debug, PartialEq)]
pub struct SheetRow {
    /// Row title, e.g. "Q-values (RISC)".
    pub title: String,
    /// One full-grid map per column.
    pub maps: Vec<Vec<f32>>,
    /// Colour range of the whole row.
    pub range: (f32, f32),
}

/// A grid of heatmaps with column headers (the steps) and per-row colour bars.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure3Sheet {
    /// Sheet title.
    pub title: String,
    /// Column headers.
    pub steps: Vec<u64>,
    /// The rows.
    pub rows: Vec<SheetRow>,
    /// Side of one map in points.
    pub map_side: f32,
}

/// Width of the row-title column in points.
const TITLE_W: f32 = 130.0;
/// Width of the colour bar in points.
const BAR_W: f32 = 48.0;

impl Figure3Sheet {
    /// The paper's four rows from two runs' maps at the chosen steps (the record nearest
    /// each step): Q-values (A), Q-values (B), local visitation (A), local visitation (B);
    /// Q in 0..1, visitation in 0..25 as in the paper.
    pub fn paper_rows(a: (&str, &[GridMaps]), b: (&str, &[GridMaps]), map_side: f32) -> Self {
        let steps: Vec<u64> = a.1.iter().map(|m| m.step).collect();
        let row =
            |title: String, maps: &[GridMaps], pick: fn(&GridMaps) -> &Vec<f32>, range| SheetRow {
                title,
                maps: maps.iter().map(|m| pick(m).clone()).collect(),
                range,
            };
        Self {
            title: format!("Figure 3: {} vs {}", a.0, b.0),
            steps,
            rows: vec![
                row(
                    format!("Q-values ({})", a.0),
                    a.1,
                    |m| &m.q_forward,
                    (0.0, 1.0),
                ),
                row(
                    format!("Q-values ({})", b.0),
                    b.1,
                    |m| &m.q_forward,
                    (0.0, 1.0),
                ),
                row(
                    format!("Local visitation ({})", a.0),
                    a.1,
                    |m| &m.visitation_local,
                    (0.0, 25.0),
                ),
                row(
                    format!("Local visitation ({})", b.0),
                    b.1,
                    |m| &m.visitation_local,
                    (0.0, 25.0),
                ),
            ],
            map_side,
        }
    }

    /// The size the sheet needs in points.
    pub fn size(&self) -> Vec2 {
        let cols = self
            .rows
            .iter()
            .map(|r| r.maps.len())
            .max()
            .unwrap_or(0)
            .max(self.steps.len());
        let row_h = self.map_side + 8.0;
        vec2(
            TITLE_W + cols as f32 * (self.map_side + 8.0) + BAR_W + 24.0,
            36.0 + 20.0 + self.rows.len() as f32 * row_h + 16.0,
        )
    }

    /// Draws the sheet.
    pub fn ui(&self, ui: &mut Ui, walls: &[bool]) {
        ui.spacing_mut().item_spacing = vec2(8.0, 8.0);
        ui.vertical(|ui| {
            ui.label(RichText::new(&self.title).size(16.0).strong());
            ui.horizontal(|ui| {
                ui.add_space(TITLE_W);
                for s in &self.steps {
                    ui.add_sized(
                        vec2(self.map_side, 16.0),
                        egui::Label::new(format!("step {s}")),
                    );
                }
            });
            for row in &self.rows {
                ui.horizontal(|ui| {
                    // Two lines ("Q-values" / "(RISC)") so long titles never wrap oddly.
                    let title = row.title.replacen(" (", "\n(", 1);
                    ui.add_sized(
                        vec2(TITLE_W - 8.0, self.map_side),
                        egui::Label::new(RichText::new(title).strong()).extend(),
                    );
                    for m in &row.maps {
                        let panel = HeatmapPanel {
                            title: String::new(),
                            range: ValueRange::Fixed(row.range.0, row.range.1),
                            side: self.map_side,
                            colour_bar: false,
                            style: HeatmapStyle::default(),
                        };
                        panel.ui(ui, m, walls, SIDE);
                    }
                    colour_bar(ui, row.range, vec2(BAR_W, self.map_side));
                });
            }
        });
    }
}

/// The Figure 3 bottom plot's series: the optimal-Q gap (%) vs step of each run, smoothed
/// with a centred window of `window` records.
pub fn gap_series(runs: &[(&str, Color32, &[Fig3Record])], window: usize) -> Vec<Series> {
    runs.iter()
        .map(|(label, colour, recs)| {
            let pts: Vec<(f64, f64)> = recs
                .iter()
                .filter_map(|r| r.optimal_q_gap_pct.map(|g| (r.step as f64, g)))
                .collect();
            let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
            let sm = smooth(&ys, window);
            Series {
                label: (*label).to_string(),
                colour: *colour,
                points: pts.iter().map(|p| p.0).zip(sm).collect(),
            }
        })
        .collect()
}

/// The bottom plot's frame.
pub fn gap_plot() -> LinePlot {
    LinePlot::new(
        "Optimal-Q gap on the local visitation (lower is better)",
        "train step",
        "|Q − Q*| / Q* (%)",
    )
    .x_from_zero()
}
