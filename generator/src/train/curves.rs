//! `curves.png` of a run: the validation loss and the MMD of each category against the step,
//! redrawn after every validation so quality-versus-steps can be looked at, not read.

use std::path::Path;

use plotters::prelude::*;

use genswarms_common::figures::{ensure_font, legend, magma};

/// Draws `val.csv` (header `step,val_loss,val_cfm,mmd_<cat>,cov_<cat>,…`) into `png`.
pub fn draw(val_csv: &str, png: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut lines = val_csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .filter_map(|l| l.split(',').map(|v| v.parse().ok()).collect())
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    ensure_font();
    let root = BitMapBackend::new(png, (1300, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(650);
    let x_max = rows.iter().map(|r| r[0]).fold(1.0, f64::max);
    let series = |col: usize| rows.iter().map(move |r| (r[0], r[col]));
    let (lo, hi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(l, h), r| {
        (l.min(r[1]).min(r[2]), h.max(r[1]).max(r[2]))
    });
    let mut c = ChartBuilder::on(&left)
        .caption("validation loss", ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, (lo * 0.95)..(hi * 1.05))?;
    c.configure_mesh()
        .x_desc("training step")
        .y_desc("loss (per coordinate)")
        .label_style(("sans-serif", 13))
        .draw()?;
    for (col, name, colour) in [(1, "total", BLACK), (2, "CFM term", RGBColor(40, 80, 170))] {
        c.draw_series(LineSeries::new(series(col), colour.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    legend(&mut c)?;
    let mmd_cols: Vec<(usize, &str)> = header
        .iter()
        .enumerate()
        .filter_map(|(i, h)| h.strip_prefix("mmd_").map(|c| (i, c)))
        .collect();
    let top = rows
        .iter()
        .flat_map(|r| mmd_cols.iter().map(move |(i, _)| r[*i]))
        .fold(1.0, f64::max);
    let mut m = ChartBuilder::on(&right)
        .caption("MMD of samples vs validation shapes", ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..top * 1.05)?;
    m.configure_mesh()
        .x_desc("training step")
        .y_desc("MMD (CD at shape_bbox ×100, m²)")
        .label_style(("sans-serif", 13))
        .draw()?;
    for (k, (col, name)) in mmd_cols.iter().enumerate() {
        let colour = magma(0.1 + 0.75 * k as f64 / mmd_cols.len().max(1) as f64);
        m.draw_series(LineSeries::new(series(*col), colour.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    legend(&mut m)?;
    root.present()?;
    Ok(())
}
