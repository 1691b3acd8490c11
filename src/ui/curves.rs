//! Line plots drawn with egui's `Painter` (egui_plot has no egui 0.37 release): axes with
//! ticks and labels, several series, a legend. Used for the learning curves (eval success
//! and return vs step, phase length, switching statistics) and the Figure 3 bottom plot.

use egui::{Align2, Color32, FontId, Pos2, Rect, Sense, Stroke, Ui, Vec2, pos2, vec2};

/// One named polyline.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Line colour.
    pub colour: Color32,
    /// `(x, y)` points in x order.
    pub points: Vec<(f64, f64)>,
}

/// "Nice" tick positions (steps of 1, 2 or 5 × 10ᵏ) covering `[lo, hi]` with about
/// `target` ticks, all inside the range.
///
/// ```
/// assert_eq!(risc::ui::curves::nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
/// ```
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || target == 0 {
        return vec![lo];
    }
    let raw = (hi - lo) / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    // Round to the step's decimals so 0.6 is 0.6, not 0.6000000000000001.
    let scale = 10f64.powi((-step.log10().floor()).max(0.0) as i32);
    (first..=last)
        .map(|k| (k as f64 * step * scale).round() / scale)
        .collect()
}

/// Centred moving average over `window` points (shorter at the ends); NaN-free input
/// gives NaN-free output.
pub fn smooth(values: &[f64], window: usize) -> Vec<f64> {
    let half = window / 2;
    (0..values.len())
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(values.len());
            values[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect()
}

/// `[lo, hi]` widened to a positive span: a single value `v` gets ±max(5 % of |v|, 0.5),
/// no data gets `[0, 1]`.
fn span(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        let pad = (0.05 * lo.abs()).max(0.5);
        (lo - pad, hi + pad)
    }
}

fn span_of((lo, hi): (f64, f64)) -> (f64, f64) {
    span(lo, hi)
}

/// Tick label of `v` on an axis with tick spacing `step`; `thousands` writes every tick
/// of the axis in k (an axis reaching 10 000 with steps of 1 000 or more).
fn label(v: f64, step: f64, thousands: bool) -> String {
    if thousands && v != 0.0 {
        format!("{}k", v / 1000.0)
    } else if step >= 1.0 {
        format!("{v:.0}")
    } else if step >= 0.1 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// A line plot's frame: title, axis labels and optional fixed ranges.
#[derive(Clone, Debug, PartialEq)]
pub struct LinePlot {
    /// Title above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Fixed y range; `None` = from the data.
    pub y_range: Option<(f64, f64)>,
    /// Fixed x range; `None` = from the data.
    pub x_range: Option<(f64, f64)>,
    /// The data's x range starts at 0 (training steps: a run starts at step 0).
    pub x_from_zero: bool,
    /// A vertical marker at this x (the viewer's timeline step).
    pub marker: Option<f64>,
}

impl LinePlot {
    /// A plot with data ranges.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            y_range: None,
            x_range: None,
            x_from_zero: false,
            marker: None,
        }
    }

    /// With a fixed x range (charts of one timeline share it).
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi.max(lo + 1.0)));
        self
    }

    /// With a vertical marker at `x`.
    pub fn marker(mut self, x: f64) -> Self {
        self.marker = Some(x);
        self
    }

    /// With the x range taken from 0 to the data's end (training curves: one evaluation
    /// at step 10 000 spans 0 … 10 000, not 9 999.5 … 10 000.5).
    pub fn x_from_zero(mut self) -> Self {
        self.x_from_zero = true;
        self
    }

    /// With a fixed y range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    fn ranges(&self, series: &[Series]) -> ((f64, f64), (f64, f64)) {
        let pts = || {
            series
                .iter()
                .flat_map(|s| s.points.iter())
                .filter(|p| p.0.is_finite() && p.1.is_finite())
        };
        let fold = |f: fn(&(f64, f64)) -> f64| {
            pts()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        };
        let x = self.x_range.unwrap_or_else(|| {
            let (a, b) = fold(|p| p.0);
            if self.x_from_zero {
                let lo = a.min(0.0);
                span(lo, b.max(lo + 1.0))
            } else {
                span(a, b)
            }
        });
        let y = self.y_range.unwrap_or_else(|| {
            let (a, b) = span_of(fold(|p| p.1));
            let pad = 0.05 * (b - a);
            (a - pad, b + pad)
        });
        (x, y)
    }

    /// Draws the plot into a `size` area.
    pub fn ui(&self, ui: &mut Ui, series: &[Series], size: Vec2) {
        let (rect, _) = ui.allocate_exact_size(size, Sense::hover());
        self.paint(ui, rect, series);
    }

    /// Paints into `rect`: the title, the legend's rows, the axes with their ticks and
    /// labels, the series clipped to the plot, and the marker.
    pub fn paint(&self, ui: &Ui, rect: Rect, series: &[Series]) {
        let painter = ui.painter_at(rect);
        let text = ui.visuals().text_color();
        let small = FontId::proportional(11.0);
        let left = rect.left() + 52.0;
        let right = rect.right() - 26.0;
        let legend = legend_layout(ui, series, &small, text, right - left);
        let legend_h = legend.last().map_or(0.0, |e| e.1.y + LEGEND_ROW);
        let plot = Rect::from_min_max(
            pos2(left, rect.top() + 22.0 + legend_h),
            pos2(right, rect.bottom() - 34.0),
        );
        if plot.width() <= 0.0 || plot.height() <= 0.0 {
            return;
        }
        painter.text(
            pos2(rect.center().x, rect.top() + 2.0),
            Align2::CENTER_TOP,
            &self.title,
            FontId::proportional(13.0),
            text,
        );
        let frame = PlotFrame {
            plot,
            ranges: self.ranges(series),
        };
        let grid = ui.visuals().weak_text_color().gamma_multiply(0.3);
        frame.paint_ticks(&painter, &small, text, grid);
        painter.rect_stroke(plot, 0.0, Stroke::new(1.0, text), egui::StrokeKind::Middle);
        self.paint_axis_labels(&painter, rect, plot, &small, text);
        let clip = painter.with_clip_rect(plot);
        for s in series {
            let pts: Vec<Pos2> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| frame.to_screen(x, y))
                .collect();
            if pts.len() == 1 {
                clip.circle_filled(pts[0], 2.0, s.colour);
            } else if pts.len() > 1 {
                clip.add(egui::Shape::line(pts, Stroke::new(1.8, s.colour)));
            }
        }
        if let Some(m) = self.marker.filter(|m| m.is_finite()) {
            let x = frame.to_screen(m, frame.ranges.1.0).x;
            clip.line_segment(
                [pos2(x, plot.top()), pos2(x, plot.bottom())],
                Stroke::new(1.5, MARKER),
            );
        }
        // The legend sits in its own rows between the title and the plot, never on a line.
        let origin = pos2(left, rect.top() + 20.0);
        for (galley, at, colour) in legend {
            let p = origin + at;
            painter.line_segment(
                [pos2(p.x, p.y + 6.0), pos2(p.x + 16.0, p.y + 6.0)],
                Stroke::new(2.0, colour),
            );
            painter.galley(pos2(p.x + 20.0, p.y), galley, text);
        }
    }

    /// The x label under the plot, and the y label reading upwards along the axis, clear
    /// of the legend above the plot.
    fn paint_axis_labels(
        &self,
        painter: &egui::Painter,
        rect: Rect,
        plot: Rect,
        small: &FontId,
        text: Color32,
    ) {
        painter.text(
            pos2(plot.center().x, rect.bottom() - 2.0),
            Align2::CENTER_BOTTOM,
            &self.x_label,
            small.clone(),
            text,
        );
        let y_label = painter.layout_no_wrap(self.y_label.clone(), small.clone(), text);
        let at = pos2(rect.left() + 1.0, plot.center().y + y_label.size().x / 2.0);
        painter.add(
            egui::epaint::TextShape::new(at, y_label, text)
                .with_angle(-std::f32::consts::FRAC_PI_2),
        );
    }
}

/// A plot's area on screen and the data ranges it shows.
struct PlotFrame {
    plot: Rect,
    /// `((x0, x1), (y0, y1))`.
    ranges: ((f64, f64), (f64, f64)),
}

impl PlotFrame {
    /// Data coordinates to screen coordinates.
    fn to_screen(&self, x: f64, y: f64) -> Pos2 {
        let ((x0, x1), (y0, y1)) = self.ranges;
        pos2(
            self.plot.left() + ((x - x0) / (x1 - x0)) as f32 * self.plot.width(),
            self.plot.bottom() - ((y - y0) / (y1 - y0)) as f32 * self.plot.height(),
        )
    }

    /// Grid lines, tick marks and tick labels (in thousands, `k`, where the ticks run to
    /// ten thousand and more) on both axes.
    fn paint_ticks(&self, painter: &egui::Painter, small: &FontId, text: Color32, grid: Color32) {
        let ((x0, x1), (y0, y1)) = self.ranges;
        let plot = self.plot;
        let xt = nice_ticks(x0, x1, 5);
        let yt = nice_ticks(y0, y1, 4);
        let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        let in_k =
            |ticks: &[f64], step: f64| step >= 1000.0 && ticks.iter().any(|t| t.abs() >= 10_000.0);
        let (xk, yk) = (in_k(&xt, xstep), in_k(&yt, ystep));
        for &x in &xt {
            let p = self.to_screen(x, y0);
            painter.line_segment(
                [pos2(p.x, plot.top()), pos2(p.x, plot.bottom())],
                Stroke::new(1.0, grid),
            );
            painter.line_segment([p, p + vec2(0.0, 4.0)], Stroke::new(1.0, text));
            painter.text(
                p + vec2(0.0, 5.0),
                Align2::CENTER_TOP,
                label(x, xstep, xk),
                small.clone(),
                text,
            );
        }
        for &y in &yt {
            let p = self.to_screen(x0, y);
            painter.line_segment(
                [pos2(plot.left(), p.y), pos2(plot.right(), p.y)],
                Stroke::new(1.0, grid),
            );
            painter.line_segment([p, p - vec2(4.0, 0.0)], Stroke::new(1.0, text));
            painter.text(
                p - vec2(6.0, 0.0),
                Align2::RIGHT_CENTER,
                label(y, ystep, yk),
                small.clone(),
                text,
            );
        }
    }
}

/// The colour of a plot's marker line.
pub const MARKER: Color32 = Color32::from_rgb(230, 200, 40);

/// Height of one legend row.
const LEGEND_ROW: f32 = 15.0;

/// The legend's entries (label, offset from the legend's top-left, colour), flowed left to
/// right in rows no wider than `width`.
fn legend_layout(
    ui: &Ui,
    series: &[Series],
    font: &FontId,
    text: Color32,
    width: f32,
) -> Vec<(std::sync::Arc<egui::Galley>, Vec2, Color32)> {
    let mut out = Vec::new();
    let mut at = vec2(0.0, 0.0);
    for s in series.iter().filter(|s| !s.label.is_empty()) {
        let galley = ui
            .painter()
            .layout_no_wrap(s.label.clone(), font.clone(), text);
        let w = 20.0 + galley.size().x + 14.0;
        if at.x > 0.0 && at.x + w > width {
            at = vec2(0.0, at.y + LEGEND_ROW);
        }
        out.push((galley, at, s.colour));
        at.x += w;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_inside() {
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(
            nice_ticks(0.0, 50_000.0, 5),
            vec![0.0, 10_000.0, 20_000.0, 30_000.0, 40_000.0, 50_000.0]
        );
        let t = nice_ticks(-0.05, 1.05, 4);
        assert_eq!(t.first().copied(), Some(0.0));
        assert!(t.iter().all(|&v| (-0.05..=1.05).contains(&v)), "{t:?}");
        assert_eq!(nice_ticks(3.0, 3.0, 5), vec![3.0]);
    }

    #[test]
    fn smoothing_is_centred_and_keeps_constants() {
        assert_eq!(smooth(&[1.0, 1.0, 1.0], 5), vec![1.0, 1.0, 1.0]);
        assert_eq!(smooth(&[0.0, 3.0, 0.0], 3), vec![1.5, 1.0, 1.5]);
        assert_eq!(smooth(&[], 3), Vec::<f64>::new());
    }

    #[test]
    fn empty_data_gives_unit_ranges() {
        let p = LinePlot::new("t", "x", "y");
        let ((x0, x1), (y0, y1)) = p.ranges(&[]);
        assert!(x1 > x0 && y1 > y0);
        let p = p.y_range(0.0, 1.0);
        assert_eq!(p.ranges(&[]).1, (0.0, 1.0));
    }

    fn one_point(x: f64, y: f64) -> Vec<Series> {
        vec![Series {
            label: "s".into(),
            colour: Color32::RED,
            points: vec![(x, y)],
        }]
    }

    #[test]
    fn one_evaluation_spans_from_step_zero_with_round_ticks() {
        let p = LinePlot::new("t", "step", "success").x_from_zero();
        let ((x0, x1), (y0, y1)) = p.ranges(&one_point(10_000.0, 0.3));
        assert_eq!((x0, x1), (0.0, 10_000.0));
        assert_eq!(nice_ticks(x0, x1, 5).last().copied(), Some(10_000.0));
        assert!(y0 < 0.3 && y1 > 0.3 && y1 - y0 >= 1.0, "{y0} … {y1}");
        assert_eq!(p.ranges(&one_point(0.0, 0.0)).0, (0.0, 1.0));
        assert_eq!(p.ranges(&[]).0, (0.0, 1.0));
        // Without from-zero a single point gets a margin of 5 % of its value.
        let ((a, b), _) = LinePlot::new("t", "x", "y").ranges(&one_point(10_000.0, 0.3));
        assert_eq!((a, b), (9_500.0, 10_500.0));
    }
}
