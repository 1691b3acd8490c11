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

fn label(v: f64, step: f64) -> String {
    if v.abs() >= 10_000.0 && step >= 1000.0 {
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
        }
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
        let fix = |(a, b): (f64, f64)| {
            if !a.is_finite() {
                (0.0, 1.0)
            } else if b > a {
                (a, b)
            } else {
                (a - 0.5, a + 0.5)
            }
        };
        let x = self.x_range.unwrap_or_else(|| fix(fold(|p| p.0)));
        let y = self.y_range.unwrap_or_else(|| {
            let (a, b) = fix(fold(|p| p.1));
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

    /// Paints into `rect`.
    pub fn paint(&self, ui: &Ui, rect: Rect, series: &[Series]) {
        let painter = ui.painter_at(rect);
        let text = ui.visuals().text_color();
        let grid = ui.visuals().weak_text_color().gamma_multiply(0.3);
        let small = FontId::proportional(11.0);
        let plot = Rect::from_min_max(rect.min + vec2(52.0, 22.0), rect.max - vec2(26.0, 34.0));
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
        let ((x0, x1), (y0, y1)) = self.ranges(series);
        let to_screen = |x: f64, y: f64| -> Pos2 {
            pos2(
                plot.left() + ((x - x0) / (x1 - x0)) as f32 * plot.width(),
                plot.bottom() - ((y - y0) / (y1 - y0)) as f32 * plot.height(),
            )
        };
        let xt = nice_ticks(x0, x1, 5);
        let yt = nice_ticks(y0, y1, 4);
        let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        for &x in &xt {
            let p = to_screen(x, y0);
            painter.line_segment(
                [pos2(p.x, plot.top()), pos2(p.x, plot.bottom())],
                Stroke::new(1.0, grid),
            );
            painter.line_segment([p, p + vec2(0.0, 4.0)], Stroke::new(1.0, text));
            painter.text(
                p + vec2(0.0, 5.0),
                Align2::CENTER_TOP,
                label(x, xstep),
                small.clone(),
                text,
            );
        }
        for &y in &yt {
            let p = to_screen(x0, y);
            painter.line_segment(
                [pos2(plot.left(), p.y), pos2(plot.right(), p.y)],
                Stroke::new(1.0, grid),
            );
            painter.line_segment([p, p - vec2(4.0, 0.0)], Stroke::new(1.0, text));
            painter.text(
                p - vec2(6.0, 0.0),
                Align2::RIGHT_CENTER,
                label(y, ystep),
                small.clone(),
                text,
            );
        }
        painter.rect_stroke(plot, 0.0, Stroke::new(1.0, text), egui::StrokeKind::Middle);
        painter.text(
            pos2(plot.center().x, rect.bottom() - 2.0),
            Align2::CENTER_BOTTOM,
            &self.x_label,
            small.clone(),
            text,
        );
        painter.text(
            pos2(rect.left() + 2.0, plot.top() - 4.0),
            Align2::LEFT_BOTTOM,
            &self.y_label,
            small.clone(),
            text,
        );
        let clip = painter.with_clip_rect(plot);
        for s in series {
            let pts: Vec<Pos2> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| to_screen(x, y))
                .collect();
            if pts.len() == 1 {
                clip.circle_filled(pts[0], 2.0, s.colour);
            } else if pts.len() > 1 {
                clip.add(egui::Shape::line(pts, Stroke::new(1.8, s.colour)));
            }
        }
        let mut y = plot.top() + 4.0;
        for s in series.iter().filter(|s| !s.label.is_empty()) {
            let x = plot.right() - 120.0;
            painter.line_segment(
                [pos2(x, y + 6.0), pos2(x + 16.0, y + 6.0)],
                Stroke::new(2.0, s.colour),
            );
            painter.text(
                pos2(x + 20.0, y),
                Align2::LEFT_TOP,
                &s.label,
                small.clone(),
                text,
            );
            y += 15.0;
        }
    }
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
}
