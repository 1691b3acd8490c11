//! Scenes to RGB pixels (`tiny-skia`): the continuous tasks' [`Scene`] (the shapes the
//! playground draws, in its colours) and the 4rooms grid.

use risc::env::scene::{Geometry, Role, Scene};
use risc::env::{Cell, FourRooms};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Rect, Transform};

/// The playground's colour of each role (sRGB).
fn colour(role: Role) -> Color {
    let (r, g, b, a) = match role {
        Role::Static => (110, 110, 120, 255),
        Role::Body => (214, 140, 40, 255),
        Role::Effector => (40, 110, 200, 255),
        Role::Goal => (60, 170, 80, 120),
    };
    Color::from_rgba8(r, g, b, a)
}

fn pixmap(width: u32, height: u32) -> Result<Pixmap, String> {
    if !(8..=4096).contains(&width) || !(8..=4096).contains(&height) {
        return Err(format!(
            "width, height: {width} × {height}: expected 8 to 4096 pixels each"
        ));
    }
    let mut p = Pixmap::new(width, height).ok_or("could not allocate the image")?;
    p.fill(Color::from_rgba8(250, 250, 248, 255));
    Ok(p)
}

/// RGBA (premultiplied, opaque background) to RGB bytes, rows top to bottom.
fn rgb(p: &Pixmap) -> Vec<u8> {
    p.data()
        .chunks_exact(4)
        .flat_map(|px| [px[0], px[1], px[2]])
        .collect()
}

/// `scene` at `width × height`, its bounds fitted with equal scales, y up.
///
/// # Errors
/// A size outside 8..=4096 pixels.
pub fn scene(scene: &Scene, width: u32, height: u32) -> Result<Vec<u8>, String> {
    let mut p = pixmap(width, height)?;
    let [x0, y0, x1, y1] = scene.bounds;
    let scale = (width as f32 / (x1 - x0)).min(height as f32 / (y1 - y0));
    let (ox, oy) = (
        0.5 * (width as f32 - scale * (x1 - x0)),
        0.5 * (height as f32 - scale * (y1 - y0)),
    );
    let world = Transform::from_row(scale, 0.0, 0.0, -scale, ox - scale * x0, oy + scale * y1);
    for shape in &scene.shapes {
        let mut paint = Paint::default();
        paint.set_color(colour(shape.role));
        paint.anti_alias = true;
        let path = match shape.geometry {
            Geometry::Circle { center, radius } => {
                PathBuilder::from_circle(center[0], center[1], radius)
            }
            Geometry::Rect {
                center,
                half,
                angle,
            } => Rect::from_xywh(-half[0], -half[1], 2.0 * half[0], 2.0 * half[1]).map(|r| {
                let t =
                    Transform::from_rotate(angle.to_degrees()).post_translate(center[0], center[1]);
                PathBuilder::from_rect(r)
                    .transform(t)
                    .unwrap_or(PathBuilder::from_rect(r))
            }),
        };
        if let Some(path) = path {
            p.fill_path(&path, &paint, FillRule::Winding, world, None);
        }
    }
    Ok(rgb(&p))
}

/// The 4rooms grid: walls dark, free cells light, the goal green, the agent blue.
///
/// # Errors
/// A size outside 8..=4096 pixels.
pub fn grid(
    env: &FourRooms,
    goal: Option<Cell>,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, String> {
    let mut p = pixmap(width, height)?;
    let layout = env.layout();
    let n = risc::env::GRID_SIZE;
    let (cw, ch) = (width as f32 / n as f32, height as f32 / n as f32);
    let fill = |p: &mut Pixmap, c: Cell, rgb: (u8, u8, u8), inset: f32| {
        let i = c.index();
        let (row, col) = ((i / n) as f32, (i % n) as f32);
        if let Some(r) = Rect::from_xywh(
            col * cw + inset * cw,
            row * ch + inset * ch,
            cw * (1.0 - 2.0 * inset),
            ch * (1.0 - 2.0 * inset),
        ) {
            let mut paint = Paint::default();
            paint.set_color(Color::from_rgba8(rgb.0, rgb.1, rgb.2, 255));
            p.fill_rect(r, &paint, Transform::identity(), None);
        }
    };
    for i in 0..layout.cell_count() {
        let c = Cell::from_index(i);
        let shade = if layout.is_wall(c) {
            (60, 60, 70)
        } else {
            (235, 235, 230)
        };
        fill(&mut p, c, shade, 0.0);
    }
    if let Some(g) = goal {
        fill(&mut p, g, (60, 170, 80), 0.1);
    }
    fill(&mut p, env.agent(), (40, 110, 200), 0.2);
    Ok(rgb(&p))
}
