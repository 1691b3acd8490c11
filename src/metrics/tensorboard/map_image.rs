//! [`MapImage`]: one per-cell map of Figure 3 as an RGB PNG (the 4rooms grid, viridis over
//! the free cells, walls dark grey), for TensorBoard's Images tab.

use crate::metrics::viridis_rgb;
use png::EncodingError;

/// Pixels per grid cell.
pub const CELL_PX: u32 = 10;
/// Wall (and outside) cells.
const WALL: [u8; 3] = [0x30, 0x30, 0x30];
/// Free cells without a finite value.
const NAN: [u8; 3] = [0x80, 0x60, 0x80];

/// A map rendered as PNG.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
}

impl MapImage {
    /// `values[i]` painted at cell `cells[i]` (`(x, y)`, row 0 at the top) of a square grid
    /// one cell wider than the largest coordinate (the border wall); colours span `range`,
    /// or the finite values' minimum and maximum when `None`.
    ///
    /// # Errors
    /// What the PNG encoder fails with (it writes to memory: nothing in practice).
    pub fn render(
        cells: &[(u8, u8)],
        values: &[f32],
        range: Option<(f32, f32)>,
    ) -> Result<Self, EncodingError> {
        let size = cells
            .iter()
            .map(|&(x, y)| u32::from(x.max(y)) + 2)
            .max()
            .unwrap_or(1);
        let (lo, hi) = range.unwrap_or_else(|| finite_range(values));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let mut colours = vec![WALL; (size * size) as usize];
        for (&(x, y), &v) in cells.iter().zip(values) {
            colours[(u32::from(y) * size + u32::from(x)) as usize] = if v.is_finite() {
                viridis_rgb((v - lo) / span)
            } else {
                NAN
            };
        }
        let side = size * CELL_PX;
        let mut rgb = Vec::with_capacity((side * side * 3) as usize);
        for py in 0..side {
            for px in 0..side {
                rgb.extend(colours[((py / CELL_PX) * size + px / CELL_PX) as usize]);
            }
        }
        Ok(Self {
            width: side,
            height: side,
            png: encode_png(side, side, &rgb)?,
        })
    }
}

fn finite_range(values: &[f32]) -> (f32, f32) {
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let lo = finite.clone().fold(f32::INFINITY, f32::min);
    let hi = finite.fold(f32::NEG_INFINITY, f32::max);
    if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
}

fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_map_decodes_to_its_cells_colours() {
        let cells = [(1, 1), (2, 1), (1, 2)];
        let img = MapImage::render(&cells, &[0.0, 1.0, f32::NAN], Some((0.0, 1.0))).unwrap();
        assert_eq!((img.width, img.height), (4 * CELL_PX, 4 * CELL_PX));
        let mut reader = png::Decoder::new(std::io::Cursor::new(&img.png))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut buf).unwrap();
        let at = |cx: u32, cy: u32| {
            let i = (((cy * CELL_PX + 3) * img.width + cx * CELL_PX + 3) * 3) as usize;
            [buf[i], buf[i + 1], buf[i + 2]]
        };
        assert_eq!(at(0, 0), WALL);
        assert_eq!(at(1, 1), viridis_rgb(0.0));
        assert_eq!(at(2, 1), viridis_rgb(1.0));
        assert_eq!(at(1, 2), NAN);
    }
}
