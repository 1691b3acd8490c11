//! The viridis colour map, shared by the egui heatmaps and the TensorBoard images.

/// Viridis sampled at ten evenly spaced points (`0, 1/9, …, 1`); linear in between.
const VIRIDIS: [[u8; 3]; 10] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x28, 0x78],
    [0x3e, 0x4a, 0x89],
    [0x31, 0x68, 0x8e],
    [0x26, 0x82, 0x8e],
    [0x1f, 0x9e, 0x89],
    [0x35, 0xb7, 0x79],
    [0x6d, 0xcd, 0x59],
    [0xb4, 0xde, 0x2c],
    [0xfd, 0xe7, 0x25],
];

/// The viridis colour of `t` in `[0, 1]` as RGB (clamped; NaN maps to the low end).
///
/// ```
/// use risc::metrics::viridis_rgb;
/// assert_eq!(viridis_rgb(0.0), [0x44, 0x01, 0x54]);
/// assert_eq!(viridis_rgb(1.0), [0xfd, 0xe7, 0x25]);
/// ```
pub fn viridis_rgb(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |k: usize| (f32::from(a[k]) + (f32::from(b[k]) - f32::from(a[k])) * f).round() as u8;
    [mix(0), mix(1), mix(2)]
}
