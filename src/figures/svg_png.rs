//! Writing a figure as SVG **and** PNG.
//!
//! The PNG is rendered from the SVG with `resvg` (pure Rust), with fonts loaded from the bytes
//! of egui's bundled fonts (`epaint_default_fonts`: Ubuntu Light for sans-serif and serif text,
//! Hack for monospace and as the fallback for glyphs Ubuntu lacks), so no system fonts are
//! needed and the PNG looks the same on every machine.

use super::Context;
use crate::error::{Error, Result};
use image::ImageEncoder as _;
use resvg::{tiny_skia, usvg};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// PNG pixels per SVG pixel (a 720 × 420 chart becomes 1080 × 630).
pub const PNG_SCALE: f32 = 1.5;

/// The font database: egui's Ubuntu Light and Hack, registered as the generic families.
fn fonts() -> Arc<usvg::fontdb::Database> {
    static DB: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(epaint_default_fonts::UBUNTU_LIGHT.to_vec());
        let sans = family_of_last(&db);
        db.load_font_data(epaint_default_fonts::HACK_REGULAR.to_vec());
        let mono = family_of_last(&db);
        if let Some(sans) = sans {
            db.set_sans_serif_family(sans.clone());
            db.set_serif_family(sans.clone());
            db.set_cursive_family(sans.clone());
            db.set_fantasy_family(sans);
        }
        if let Some(mono) = mono {
            db.set_monospace_family(mono);
        }
        Arc::new(db)
    })
    .clone()
}

fn family_of_last(db: &usvg::fontdb::Database) -> Option<String> {
    db.faces()
        .last()
        .and_then(|f| f.families.first().map(|(name, _)| name.clone()))
}

/// Renders an SVG document to PNG bytes at [`PNG_SCALE`], on a white background.
///
/// # Errors
/// If the SVG does not parse or the image would be empty.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>> {
    let db = fonts();
    let family = db
        .faces()
        .next()
        .and_then(|f| f.families.first().map(|(n, _)| n.clone()))
        .unwrap_or_else(|| "sans-serif".into());
    let options = usvg::Options {
        fontdb: db,
        font_family: family,
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &options).context("parsing the SVG")?;
    let size = tree.size();
    let (w, h) = (
        (size.width() * PNG_SCALE).ceil() as u32,
        (size.height() * PNG_SCALE).ceil() as u32,
    );
    let mut pixmap = tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| Error::figure("empty figure", format!("{w} × {h} pixels")))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(PNG_SCALE, PNG_SCALE),
        &mut pixmap.as_mut(),
    );
    // The background is opaque white, so the premultiplied RGBA pixels are plain RGB; an RGB
    // PNG at the best compression is a fraction of tiny-skia's RGBA one.
    let rgb: Vec<u8> = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut png,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(&rgb, w, h, image::ExtendedColorType::Rgb8)
    .context("encoding the PNG")?;
    Ok(png)
}

/// Writes `svg` to `<stem>.svg` and its rendering to `<stem>.png`; returns both paths.
///
/// # Errors
/// If a file cannot be written or the SVG cannot be rendered.
pub fn write_svg_png(stem: &Path, svg: &str) -> Result<[PathBuf; 2]> {
    let with_ext = |ext: &str| {
        let mut name = stem.as_os_str().to_owned();
        name.push(ext);
        PathBuf::from(name)
    };
    let (svg_path, png_path) = (with_ext(".svg"), with_ext(".png"));
    if let Some(dir) = stem.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&svg_path, svg).with_context(|| format!("writing {}", svg_path.display()))?;
    let png = svg_to_png(svg).with_context(|| format!("rendering {}", svg_path.display()))?;
    std::fs::write(&png_path, png).with_context(|| format!("writing {}", png_path.display()))?;
    Ok([svg_path, png_path])
}
