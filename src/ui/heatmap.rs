//! Per-cell heatmaps of the 4rooms grid: a pure `values → ColorImage` function, the
//! viridis colour map, and a panel (title, map, colour bar) that paints them.
//!
//! Orientation: value `i` of a `size × size` row-major map belongs to column `i % size`
//! and row `i / size`, row 0 at the top (MiniGrid's convention, as [`crate::env::Cell`]).
//! Walls are painted [`HeatmapStyle::wall`]; a free cell whose value is NaN (not computed,
//! or no data) is painted [`HeatmapStyle::nan`].

use egui::{Color32, ColorImage, Pos2, Rect, Sense, Stroke, Ui, Vec2, pos2, vec2};

/// The viridis colour of `t` in `[0, 1]` (clamped; NaN maps to the low end):
/// [`crate::metrics::viridis_rgb`] as an egui colour.
///
/// ```
/// use risc::ui::heatmap::viridis;
/// assert_eq!(viridis(0.0), egui::Color32::from_rgb(0x44, 0x01, 0x54));
/// assert_eq!(viridis(1.0), egui::Color32::from_rgb(0xfd, 0xe7, 0x25));
/// ```
pub fn viridis(t: f32) -> Color32 {
    let [r, g, b] = crate::metrics::viridis_rgb(t);
    Color32::from_rgb(r, g, b)
}

/// The colour range of a map.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ValueRange {
    /// A fixed `[low, high]` (the paper: Q in 0..1, visitation 0..25).
    Fixed(f32, f32),
    /// The finite minimum and maximum over the free cells.
    Auto,
}

impl ValueRange {
    /// The concrete `(low, high)` for `values` (free cells only); `high > low` always.
    pub fn resolve(self, values: &[f32], walls: &[bool]) -> (f32, f32) {
        let (lo, hi) = match self {
            ValueRange::Fixed(lo, hi) => (lo, hi),
            ValueRange::Auto => {
                let mut lo = f32::INFINITY;
                let mut hi = f32::NEG_INFINITY;
                for (i, &v) in values.iter().enumerate() {
                    if v.is_finite() && !walls.get(i).copied().unwrap_or(false) {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
                if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
            }
        };
        if hi > lo { (lo, hi) } else { (lo, lo + 1.0) }
    }
}

/// Colours that are not part of the colour map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeatmapStyle {
    /// Wall cells (default dark grey).
    pub wall: Color32,
    /// Free cells without a finite value (default magenta-grey, distinct from viridis).
    pub nan: Color32,
}

impl Default for HeatmapStyle {
    fn default() -> Self {
        Self {
            wall: Color32::from_gray(40),
            nan: Color32::from_rgb(150, 110, 150),
        }
    }
}

/// One pixel per cell: `values` and `walls` are `size × size`, row-major, row 0 on top.
///
/// # Panics
/// If `values` or `walls` does not hold `size · size` entries.
pub fn heatmap_image(
    values: &[f32],
    walls: &[bool],
    size: usize,
    range: (f32, f32),
    style: &HeatmapStyle,
) -> ColorImage {
    assert_eq!(values.len(), size * size, "values must be size × size");
    assert_eq!(walls.len(), size * size, "walls must be size × size");
    let (lo, hi) = range;
    let span = if hi > lo { hi - lo } else { 1.0 };
    let pixels = values
        .iter()
        .zip(walls)
        .map(|(&v, &wall)| {
            if wall {
                style.wall
            } else if !v.is_finite() {
                style.nan
            } else {
                viridis((v - lo) / span)
            }
        })
        .collect();
    ColorImage::new([size, size], pixels)
}

/// Paints `image` into `rect`, one filled square per pixel (no texture needed, so it is
/// exact and identical in every renderer).
pub fn paint_image(painter: &egui::Painter, rect: Rect, image: &ColorImage) {
    let [w, h] = image.size;
    let cell = vec2(rect.width() / w as f32, rect.height() / h as f32);
    for y in 0..h {
        for x in 0..w {
            let min = rect.min + vec2(x as f32 * cell.x, y as f32 * cell.y);
            painter.rect_filled(Rect::from_min_size(min, cell), 0.0, image.pixels[y * w + x]);
        }
    }
}

/// Tick values for a colour bar over `(lo, hi)`: both ends and the middle.
pub fn colour_bar_ticks(range: (f32, f32)) -> [f32; 3] {
    [range.0, 0.5 * (range.0 + range.1), range.1]
}

fn tick_label(v: f32) -> String {
    if v.abs() >= 100.0 || (v.fract() == 0.0 && v.abs() < 1e6) {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// A vertical colour bar of `size` (the gradient is the left third; labels to its right).
pub fn colour_bar(ui: &mut Ui, range: (f32, f32), size: Vec2) {
    let (rect, _) = ui.allocate_exact_size(size, Sense::hover());
    let painter = ui.painter_at(rect);
    let bar = Rect::from_min_size(rect.min, vec2((size.x / 3.0).min(14.0), size.y));
    let steps = 32;
    let h = bar.height() / steps as f32;
    for i in 0..steps {
        let t = 1.0 - (i as f32 + 0.5) / steps as f32;
        let y = bar.top() + i as f32 * h;
        painter.rect_filled(
            Rect::from_min_max(pos2(bar.left(), y), pos2(bar.right(), y + h + 0.5)),
            0.0,
            viridis(t),
        );
    }
    let text = ui.visuals().text_color();
    painter.rect_stroke(bar, 0.0, Stroke::new(1.0, text), egui::StrokeKind::Inside);
    let font = egui::FontId::proportional(10.0);
    for (k, v) in colour_bar_ticks(range).into_iter().enumerate() {
        let y = bar.bottom() - bar.height() * k as f32 / 2.0;
        painter.line_segment(
            [pos2(bar.right(), y), pos2(bar.right() + 3.0, y)],
            Stroke::new(1.0, text),
        );
        let anchor = match k {
            0 => egui::Align2::LEFT_BOTTOM,
            2 => egui::Align2::LEFT_TOP,
            _ => egui::Align2::LEFT_CENTER,
        };
        painter.text(
            Pos2::new(bar.right() + 5.0, y),
            anchor,
            tick_label(v),
            font.clone(),
            text,
        );
    }
}

/// A titled heatmap with an optional colour bar.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatmapPanel {
    /// Title above the map.
    pub title: String,
    /// The colour range.
    pub range: ValueRange,
    /// Side of the map in points.
    pub side: f32,
    /// Whether to draw the colour bar.
    pub colour_bar: bool,
    /// Non-colour-map colours.
    pub style: HeatmapStyle,
}

impl HeatmapPanel {
    /// A panel with a colour bar, `side` points wide.
    pub fn new(title: impl Into<String>, range: ValueRange, side: f32) -> Self {
        Self {
            title: title.into(),
            range,
            side,
            colour_bar: true,
            style: HeatmapStyle::default(),
        }
    }

    /// Draws the panel for a `size × size` map; returns the map's rect (for overlays).
    pub fn ui(&self, ui: &mut Ui, values: &[f32], walls: &[bool], size: usize) -> Rect {
        let mut map_rect = Rect::NOTHING;
        ui.vertical(|ui| {
            if !self.title.is_empty() {
                ui.label(egui::RichText::new(&self.title).strong());
            }
            ui.horizontal(|ui| {
                let range = self.range.resolve(values, walls);
                let image = heatmap_image(values, walls, size, range, &self.style);
                let (rect, _) = ui.allocate_exact_size(Vec2::splat(self.side), Sense::hover());
                paint_image(ui.painter(), rect, &image);
                map_rect = rect;
                if self.colour_bar {
                    colour_bar(ui, range, vec2(44.0, self.side));
                }
            });
        });
        map_rect
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walls_border(size: usize) -> Vec<bool> {
        (0..size * size)
            .map(|i| {
                let (x, y) = (i % size, i / size);
                x == 0 || y == 0 || x == size - 1 || y == size - 1
            })
            .collect()
    }

    #[test]
    fn colour_map_endpoints_and_clamping() {
        assert_eq!(viridis(0.0), Color32::from_rgb(0x44, 0x01, 0x54));
        assert_eq!(viridis(1.0), Color32::from_rgb(0xfd, 0xe7, 0x25));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f32::NAN), viridis(0.0));
        // Monotone in green, the channel viridis rises in throughout.
        let g: Vec<u8> = (0..=20).map(|k| viridis(k as f32 / 20.0).g()).collect();
        assert!(g.windows(2).all(|w| w[0] <= w[1]), "{g:?}");
    }

    #[test]
    fn orientation_is_row_major_with_row_zero_on_top() {
        let size = 5;
        let walls = vec![false; size * size];
        let mut values = vec![0.0; size * size];
        // Column 3, row 1 is hot.
        values[size + 3] = 1.0;
        let img = heatmap_image(&values, &walls, size, (0.0, 1.0), &HeatmapStyle::default());
        assert_eq!(img.size, [size, size]);
        assert_eq!(img[(3, 1)], viridis(1.0), "(x=3, y=1) is the hot cell");
        assert_eq!(img[(1, 3)], viridis(0.0), "the transpose is cold");
    }

    #[test]
    fn walls_and_nan_get_their_own_colours() {
        let size = 4;
        let style = HeatmapStyle::default();
        let walls = walls_border(size);
        let mut values = vec![0.5; size * size];
        values[size + 1] = f32::NAN;
        values[0] = f32::NAN; // a wall stays a wall even without a value
        let img = heatmap_image(&values, &walls, size, (0.0, 1.0), &style);
        assert_eq!(img[(0, 0)], style.wall);
        assert_eq!(img[(3, 2)], style.wall);
        assert_eq!(img[(1, 1)], style.nan);
        assert_eq!(img[(2, 2)], viridis(0.5));
    }

    #[test]
    fn fixed_range_clamps_and_auto_range_ignores_walls_and_nan() {
        let size = 3;
        let mut walls = vec![false; 9];
        walls[0] = true;
        let values = vec![100.0, 2.0, 4.0, f32::NAN, 3.0, 3.0, 3.0, 3.0, 3.0];
        assert_eq!(ValueRange::Auto.resolve(&values, &walls), (2.0, 4.0));
        assert_eq!(
            ValueRange::Fixed(0.0, 25.0).resolve(&values, &walls),
            (0.0, 25.0)
        );
        let flat = vec![1.0; 9];
        assert_eq!(ValueRange::Auto.resolve(&flat, &walls), (1.0, 2.0));
        let img = heatmap_image(&values, &walls, size, (0.0, 1.0), &HeatmapStyle::default());
        assert_eq!(
            img[(1, 0)],
            viridis(1.0),
            "above the range clamps to the top"
        );
    }
}
