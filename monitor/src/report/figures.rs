//! The paper's figures for one recorded episode: the final shape with the drones in collision
//! in red; x, y and z of every drone over time; the 3-D trajectories coloured by time (magma,
//! purple to yellow); the collision share and the speed over time. Every figure has a title,
//! axis labels and units.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use genswarms_common::figures::{FigureError, ensure_font, legend, magma};

use super::{EpisodeFrames, EpisodeMetrics};

/// At most this many drones are drawn as lines (evenly chosen), so lines stay readable.
const MAX_LINES: usize = 256;

fn bounds(frames: &[&[[f32; 3]]]) -> [(f64, f64); 3] {
    let mut b = [(f64::INFINITY, f64::NEG_INFINITY); 3];
    for f in frames {
        for p in f.iter() {
            for k in 0..3 {
                b[k].0 = b[k].0.min(p[k] as f64);
                b[k].1 = b[k].1.max(p[k] as f64);
            }
        }
    }
    // A common cube, so the shape is not distorted.
    let half = (0..3).map(|k| b[k].1 - b[k].0).fold(1e-6, f64::max) * 0.55;
    [0, 1, 2].map(|k| {
        let c = 0.5 * (b[k].0 + b[k].1);
        (c - half, c + half)
    })
}

fn chosen(m: usize) -> Vec<usize> {
    let step = m.div_ceil(MAX_LINES).max(1);
    (0..m).step_by(step).collect()
}

/// Writes the four figures of `ep` into `dir` as `<name>-*.png`; returns their paths.
pub fn run_figures(
    dir: &Path,
    name: &str,
    ep: &EpisodeFrames,
    metrics: &EpisodeMetrics,
    kappa_m: f64,
) -> Result<Vec<PathBuf>, FigureError> {
    ensure_font();
    let paths = [
        dir.join(format!("{name}-final.png")),
        dir.join(format!("{name}-xyz.png")),
        dir.join(format!("{name}-trajectories.png")),
        dir.join(format!("{name}-timeline.png")),
    ];
    final_shape(&paths[0], name, ep, kappa_m).map_err(|e| FigureError::new(&paths[0], e))?;
    xyz(&paths[1], name, ep).map_err(|e| FigureError::new(&paths[1], e))?;
    trajectories(&paths[2], name, ep).map_err(|e| FigureError::new(&paths[2], e))?;
    timeline(&paths[3], name, metrics, kappa_m).map_err(|e| FigureError::new(&paths[3], e))?;
    Ok(paths.to_vec())
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Which drones of `frame` have a neighbour closer than `kappa_m`.
/// Draws transition mode's flight into `ep` (from `from`, the last frame of the episode before,
/// through its transition frames to its X_T) as `<name>-transition.png`, coloured by time like
/// the trajectories; `None` without a flight.
pub fn transition_figure(
    dir: &Path,
    name: &str,
    from: &[[f32; 3]],
    ep: &EpisodeFrames,
) -> Result<Option<PathBuf>, FigureError> {
    let Some(x_t) = ep.frames.first().filter(|_| !ep.transition.is_empty()) else {
        return Ok(None);
    };
    ensure_font();
    let path = dir.join(format!("{name}-transition.png"));
    let mut frames = vec![from.to_vec()];
    frames.extend(ep.transition.iter().cloned());
    frames.push(x_t.clone());
    let flight = EpisodeFrames {
        episode: ep.episode,
        ticks: (0..frames.len() as u64).collect(),
        frames,
        transition: Vec::new(),
        ended: true,
    };
    let title = format!(
        "{name}, transition into episode {} ({} steps)",
        ep.episode,
        flight.frames.len() - 1
    );
    trajectories(&path, &title, &flight).map_err(|e| FigureError::new(&path, e))?;
    Ok(Some(path))
}

fn colliding(frame: &[[f32; 3]], kappa_m: f64) -> Vec<bool> {
    let mut d = Vec::new();
    super::nearest_distances(&mut Default::default(), frame, &mut d);
    d.iter().map(|&x| (x as f64) < kappa_m).collect()
}

/// A 3-D chart of show-frame points (Z up drawn up), in the project's oblique view, axes
/// labelled in metres.
fn show_frame_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: String,
    caption_size: u32,
    b: [(f64, f64); 3],
) -> Result<Chart3d<'a, 'b>, Box<dyn std::error::Error>> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", caption_size))
        .margin(20)
        .build_cartesian_3d(b[0].0..b[0].1, b[2].0..b[2].1, b[1].0..b[1].1)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.8;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .x_formatter(&|v| format!("x {v:.0} m"))
        .y_formatter(&|v| format!("z {v:.0} m"))
        .z_formatter(&|v| format!("y {v:.0} m"))
        .label_style(("sans-serif", 13))
        .draw()?;
    Ok(chart)
}

type Chart3d<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    plotters::coord::cartesian::Cartesian3d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

fn final_shape(path: &Path, name: &str, ep: &EpisodeFrames, kappa_m: f64) -> DrawResult {
    let last = ep.frames.last().ok_or("no frames")?;
    let hit = colliding(last, kappa_m);
    let n_hit = hit.iter().filter(|h| **h).count();
    let root = BitMapBackend::new(path, (900, 820)).into_drawing_area();
    root.fill(&WHITE)?;
    let b = bounds(&[last]);
    let caption = format!(
        "{name}: final shape, tick {} — {n_hit} of {} drones in collision (red, < {kappa_m:.1} m)",
        ep.ticks.last().copied().unwrap_or(0),
        last.len()
    );
    let mut chart = show_frame_chart(&root, caption, 20, b)?;
    let pt = |p: &[f32; 3]| (p[0] as f64, p[2] as f64, p[1] as f64);
    chart.draw_series(
        last.iter()
            .zip(&hit)
            .filter(|(_, h)| !**h)
            .map(|(p, _)| Circle::new(pt(p), 2, RGBColor(40, 80, 170).filled())),
    )?;
    chart.draw_series(
        last.iter()
            .zip(&hit)
            .filter(|(_, h)| **h)
            .map(|(p, _)| Circle::new(pt(p), 4, RED.filled())),
    )?;
    root.present()?;
    Ok(())
}

fn xyz(path: &Path, name: &str, ep: &EpisodeFrames) -> DrawResult {
    let root = BitMapBackend::new(path, (1500, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(40);
    title.draw_text(
        &format!(
            "{name}: drone coordinates over time ({} of {} drones)",
            chosen(ep.frames[0].len()).len(),
            ep.frames[0].len()
        ),
        &TextStyle::from(("sans-serif", 22).into_font()).color(&BLACK),
        (12, 8),
    )?;
    let panels = body.split_evenly((1, 3));
    let ticks: Vec<f64> = ep.ticks.iter().map(|&t| t as f64).collect();
    let t_max = ticks.last().copied().unwrap_or(1.0).max(1.0);
    let ids = chosen(ep.frames[0].len());
    for (k, (panel, axis)) in panels.iter().zip(["x", "y", "z"]).enumerate() {
        let (lo, hi) = ep
            .frames
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[k] as f64), h.max(p[k] as f64))
            });
        let pad = (hi - lo).max(1e-6) * 0.05;
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{axis} over time"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("tick (one sampling step)")
            .y_desc(format!("{axis} (m)"))
            .label_style(("sans-serif", 13))
            .draw()?;
        for (n, &i) in ids.iter().enumerate() {
            let colour = magma(0.15 + 0.7 * n as f64 / ids.len().max(1) as f64).mix(0.45);
            chart.draw_series(LineSeries::new(
                ticks
                    .iter()
                    .zip(&ep.frames)
                    .map(|(&t, f)| (t, f[i][k] as f64)),
                colour.stroke_width(1),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}

fn trajectories(path: &Path, name: &str, ep: &EpisodeFrames) -> DrawResult {
    let root = BitMapBackend::new(path, (900, 820)).into_drawing_area();
    root.fill(&WHITE)?;
    let all: Vec<&[[f32; 3]]> = ep.frames.iter().map(|f| f.as_slice()).collect();
    let b = bounds(&all);
    let ids = chosen(ep.frames[0].len());
    let caption = format!(
        "{name}: trajectories of {} drones, coloured by time (purple: start → yellow: end)",
        ids.len()
    );
    let mut chart = show_frame_chart(&root, caption, 18, b)?;
    let last = ep.frames.len().saturating_sub(1).max(1) as f64;
    for w in 0..ep.frames.len().saturating_sub(1) {
        let colour = magma(w as f64 / last);
        let (a, c) = (&ep.frames[w], &ep.frames[w + 1]);
        chart.draw_series(ids.iter().map(|&i| {
            PathElement::new(
                vec![
                    (a[i][0] as f64, a[i][2] as f64, a[i][1] as f64),
                    (c[i][0] as f64, c[i][2] as f64, c[i][1] as f64),
                ],
                colour.stroke_width(1),
            )
        }))?;
    }
    root.present()?;
    Ok(())
}

fn timeline(path: &Path, name: &str, m: &EpisodeMetrics, kappa_m: f64) -> DrawResult {
    let root = BitMapBackend::new(path, (1300, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(40);
    title.draw_text(
        &format!(
            "{name}: collisions and speed over time (episode {})",
            m.episode
        ),
        &TextStyle::from(("sans-serif", 22).into_font()).color(&BLACK),
        (12, 8),
    )?;
    let (left, right) = body.split_horizontally(650);
    let n = m.collision_pct.len().max(2) as f64 - 1.0;
    let top = m.collision_pct.iter().copied().fold(0.0, f64::max).max(0.1) * 1.1;
    let mut c = ChartBuilder::on(&left)
        .caption(
            format!("drones closer than κ = {kappa_m:.1} m"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n, 0.0..top)?;
    c.configure_mesh()
        .x_desc("tick (one sampling step)")
        .y_desc("collision share (%)")
        .label_style(("sans-serif", 13))
        .draw()?;
    c.draw_series(LineSeries::new(
        m.collision_pct
            .iter()
            .enumerate()
            .map(|(k, &v)| (k as f64, v)),
        RED.stroke_width(2),
    ))?;
    let vmax = m.speed_max.iter().copied().fold(0.0, f64::max).max(1e-6) * 1.1;
    let mut s = ChartBuilder::on(&right)
        .caption("speed (displacement per tick)", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n, 0.0..vmax)?;
    s.configure_mesh()
        .x_desc("tick (one sampling step)")
        .y_desc("speed (m per tick)")
        .label_style(("sans-serif", 13))
        .draw()?;
    let blue = RGBColor(40, 80, 170);
    s.draw_series(LineSeries::new(
        m.speed_mean.iter().enumerate().map(|(k, &v)| (k as f64, v)),
        blue.stroke_width(2),
    ))?
    .label("mean over drones")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
    s.draw_series(LineSeries::new(
        m.speed_max.iter().enumerate().map(|(k, &v)| (k as f64, v)),
        BLACK.stroke_width(1),
    ))?
    .label("max over drones")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    legend(&mut s)?;
    root.present()?;
    Ok(())
}
