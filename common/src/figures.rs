//! What every figure of the project shares: the bundled font (DejaVu Sans, so no system font
//! library is needed), the magma colour map for time, and the drawing-error type.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, RGBColor, register_font};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the bundled font as `sans-serif` (once per process).
pub fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            log::warn!("the bundled DejaVu Sans font could not be registered");
        }
    });
}

/// Anchors of matplotlib's magma map (dark purple → yellow), evenly spaced.
const MAGMA: [[u8; 3]; 9] = [
    [0, 0, 4],
    [28, 16, 68],
    [79, 18, 123],
    [129, 37, 129],
    [181, 54, 122],
    [229, 80, 100],
    [251, 135, 97],
    [254, 194, 135],
    [252, 253, 191],
];

/// The colour at `f` ∈ [0, 1] (clamped) along evenly spaced `anchors` (at least two),
/// linearly interpolated between them.
pub fn colour_map(anchors: &[[u8; 3]], f: f64) -> [u8; 3] {
    let x = f.clamp(0.0, 1.0) * (anchors.len() - 1) as f64;
    let i = (x.floor() as usize).min(anchors.len() - 2);
    let u = x - i as f64;
    let (a, b) = (anchors[i], anchors[i + 1]);
    [0, 1, 2].map(|k| (f64::from(a[k]) * (1.0 - u) + f64::from(b[k]) * u).round() as u8)
}

/// Magma at `f` ∈ [0, 1] (clamped).
pub fn magma(f: f64) -> RGBColor {
    let [r, g, b] = colour_map(&MAGMA, f);
    RGBColor(r, g, b)
}

/// A 2-D chart on a bitmap, as every line figure of the project draws.
pub type LineChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the series labels of `chart` in a boxed legend at its upper right.
pub fn legend<'a, 'b: 'a>(chart: &mut LineChart<'a, 'b>) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())
}

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("drawing {}: {message}", path.display())]
pub struct FigureError {
    /// The image file.
    pub path: std::path::PathBuf,
    /// What went wrong.
    pub message: String,
}

impl FigureError {
    /// An error of drawing `path`.
    pub fn new(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magma_runs_from_dark_purple_to_pale_yellow() {
        assert_eq!(magma(0.0), RGBColor(0, 0, 4));
        assert_eq!(magma(1.0), RGBColor(252, 253, 191));
        assert_eq!(magma(-1.0), magma(0.0));
        let mid = magma(0.5);
        assert_eq!(mid, RGBColor(181, 54, 122));
    }
}
