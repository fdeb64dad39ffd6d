//! Gallery images: a grid of 3-D scatter views, so a person can judge shapes at a glance.
//!
//! Points are drawn with a fixed oblique camera, shaded by depth (near is dark), each panel
//! titled. Rendering uses plotters' bitmap backend and a bundled TTF font (DejaVu Sans), so no
//! system font library is needed.

use std::path::Path;

pub use genswarms_common::figures::ensure_font;
use plotters::prelude::*;

/// Errors of gallery rendering.
#[derive(Debug, thiserror::Error)]
#[error("drawing {path}: {message}")]
pub struct GalleryError {
    /// The image file.
    pub path: std::path::PathBuf,
    /// What went wrong.
    pub message: String,
}

/// One panel: a title and a cloud in model axes (Y up).
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Caption above the view.
    pub title: String,
    /// Points, model frame.
    pub points: &'a [[f32; 3]],
}

/// Camera: azimuth 50° around Y, elevation 20°, looking at the origin.
fn project(p: [f32; 3]) -> (f64, f64, f64) {
    let (az, el) = (50f64.to_radians(), 20f64.to_radians());
    let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
    let xr = x * az.cos() + z * az.sin();
    let zr = -x * az.sin() + z * az.cos();
    let yr = y * el.cos() - zr * el.sin();
    let depth = y * el.sin() + zr * el.cos();
    (xr, yr, depth)
}

/// Writes a `cols`-wide grid of panels to `path` (PNG), under `heading`.
pub fn render(
    path: &Path,
    heading: &str,
    panels: &[Panel<'_>],
    cols: usize,
) -> Result<(), GalleryError> {
    ensure_font();
    let err = |e: &dyn std::fmt::Display| GalleryError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let cell = 260u32;
    let head = 44u32;
    let root = BitMapBackend::new(path, (cols as u32 * cell, rows as u32 * cell + head))
        .into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    root.draw_text(
        heading,
        &TextStyle::from(("sans-serif", 24).into_font()).color(&BLACK),
        (12, 10),
    )
    .map_err(|e| err(&e))?;
    let body = root.margin(head as i32, 0, 0, 0);
    let areas = body.split_evenly((rows, cols));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        area.draw_text(
            &panel.title,
            &TextStyle::from(("sans-serif", 15).into_font()).color(&RGBColor(60, 60, 60)),
            (8, 6),
        )
        .map_err(|e| err(&e))?;
        let proj: Vec<(f64, f64, f64)> = panel.points.iter().map(|&p| project(p)).collect();
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let (mut d0, mut d1) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y, d) in &proj {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
            d0 = d0.min(d);
            d1 = d1.max(d);
        }
        let (w, h) = area.dim_in_pixel();
        let (w, h) = (w as f64, h as f64 - 24.0);
        let span = (x1 - x0).max(y1 - y0).max(1e-9);
        let s = 0.9 * w.min(h) / span;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        // Far points first, so near ones are drawn on top.
        let mut order: Vec<usize> = (0..proj.len()).collect();
        order.sort_by(|&a, &b| proj[b].2.total_cmp(&proj[a].2));
        for i in order {
            let (x, y, d) = proj[i];
            let px = (w / 2.0 + (x - cx) * s) as i32;
            let py = (24.0 + h / 2.0 - (y - cy) * s) as i32;
            let t = if d1 > d0 { (d - d0) / (d1 - d0) } else { 0.5 };
            let shade = (40.0 + 170.0 * t) as u8;
            let colour = RGBColor(shade / 3, shade / 2 + 20, 120 + shade / 2);
            area.draw(&Circle::new((px, py), 1, colour.filled()))
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
