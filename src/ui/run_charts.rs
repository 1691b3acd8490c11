//! [`RunCharts`]: a run's four learning charts — eval success, eval return, phase lengths
//! by direction and the switching rate with the switcher's probability at phase ends — for
//! the live playground and for each run of the viewer, where a marker shows the timeline's
//! step and runs side by side share one x range.

use super::curves::{LinePlot, Series, smooth};
use super::env_view::{BACKWARD, FORWARD};
use crate::env::{Direction, EpisodeEnd, Truncation};
use crate::metrics::PhaseRecord;
use egui::{Color32, Ui, Vec2};

/// The paper's curve of the same task and method, drawn on the eval chart.
pub struct PaperSeries {
    /// On the return chart (the walker, scored by return) rather than the success chart.
    pub on_return: bool,
    /// The curve.
    pub series: Series,
}

/// The charts of one run.
pub struct RunCharts<'a> {
    /// `(step, success, return)` per evaluation.
    pub evals: &'a [(u64, f64, f64)],
    /// Phase ends, in step order.
    pub phases: Vec<&'a PhaseRecord>,
    /// The timeline's step, drawn as a vertical line.
    pub marker: Option<u64>,
    /// A common x range `0 … x_max` (runs side by side); `None`: from the data.
    pub x_max: Option<u64>,
    /// The paper's curve, where there is one.
    pub paper: Option<PaperSeries>,
    /// A line under each chart saying what to look for (the live playground).
    pub notes: bool,
}

/// What to look for in each chart, in plain words, in the charts' order.
const NOTES: [&str; 4] = [
    "The deployed forward policy, from the start states: the share of evaluation episodes that reach the goal.",
    "The same evaluation episodes' mean return.",
    "Steps per phase by direction: they shrink as the controllers learn to reach their goals, or to switch early.",
    "Red: the share of phases that ended in a switch; green: the success critic's p when a phase ended. RISC switches more as p grows.",
];

impl RunCharts<'_> {
    fn plot(&self, title: &str, y_label: &str) -> LinePlot {
        let mut p = LinePlot::new(title, "step", y_label).x_from_zero();
        if let Some(x) = self.x_max {
            p = p.x_range(0.0, x as f64);
        }
        if let Some(m) = self.marker {
            p = p.marker(m as f64);
        }
        p
    }

    fn phase_lengths(&self, d: Direction) -> Vec<(f64, f64)> {
        let pts: Vec<(f64, f64)> = self
            .phases
            .iter()
            .filter(|p| p.direction == d)
            .map(|p| (p.step as f64, f64::from(p.length)))
            .collect();
        let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        pts.iter().map(|p| p.0).zip(smooth(&ys, 25)).collect()
    }

    fn switch_rate(&self) -> Vec<(f64, f64)> {
        let flags: Vec<f64> = self
            .phases
            .iter()
            .map(|p| f64::from(u8::from(p.end == EpisodeEnd::Truncated(Truncation::Switch))))
            .collect();
        self.phases
            .iter()
            .map(|p| p.step as f64)
            .zip(smooth(&flags, 50))
            .collect()
    }

    fn switch_probability(&self) -> Vec<(f64, f64)> {
        let pts: Vec<(f64, f64)> = self
            .phases
            .iter()
            .filter_map(|p| p.success_prob.map(|s| (p.step as f64, f64::from(s))))
            .collect();
        let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        pts.iter().map(|p| p.0).zip(smooth(&ys, 50)).collect()
    }

    fn series(label: &str, colour: Color32, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.into(),
            colour,
            points,
        }
    }

    /// The eval charts in one row and the phase charts in the next (`columns = 2`), or
    /// all four stacked (`columns = 1`, a narrow side-by-side column).
    pub fn ui(&self, ui: &mut Ui, size: Vec2, columns: usize) {
        let evals = |f: fn(&(u64, f64, f64)) -> f64| -> Vec<(f64, f64)> {
            self.evals.iter().map(|e| (e.0 as f64, f(e))).collect()
        };
        let mut success = vec![Self::series("success", FORWARD, evals(|e| e.1))];
        let mut ret = vec![Self::series("return", FORWARD, evals(|e| e.2))];
        if let Some(p) = &self.paper {
            let chart = if p.on_return { &mut ret } else { &mut success };
            chart.push(p.series.clone());
        }
        let lengths = [
            Self::series("forward", FORWARD, self.phase_lengths(Direction::Forward)),
            Self::series(
                "backward",
                BACKWARD,
                self.phase_lengths(Direction::Backward),
            ),
        ];
        let switching = [
            Self::series(
                "switched",
                Color32::from_rgb(214, 39, 40),
                self.switch_rate(),
            ),
            Self::series(
                "p at end",
                Color32::from_rgb(44, 160, 44),
                self.switch_probability(),
            ),
        ];
        let charts: [(LinePlot, &[Series]); 4] = [
            (
                self.plot("Eval success", "success").y_range(0.0, 1.05),
                &success,
            ),
            (self.plot("Eval return", "return"), &ret),
            (self.plot("Phase length (smoothed)", "steps"), &lengths),
            (
                self.plot("Switching (smoothed)", "fraction / prob.")
                    .y_range(0.0, 1.05),
                &switching,
            ),
        ];
        let columns = columns.max(1);
        for (r, row) in charts.chunks(columns).enumerate() {
            ui.horizontal(|ui| {
                for (c, (plot, series)) in row.iter().enumerate() {
                    if self.notes {
                        ui.vertical(|ui| {
                            ui.set_max_width(size.x);
                            plot.ui(ui, series, size);
                            ui.small(NOTES[r * columns + c]);
                        });
                    } else {
                        plot.ui(ui, series, size);
                    }
                }
            });
        }
    }
}
