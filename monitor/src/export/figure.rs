//! `export.png`: the exported show against its limits over show time — closest pair, speeds,
//! altitude — so that a failed check shows where and by how much (grey lines part the
//! take-off, the show and the landing), and the final formation as its lights colour it.

use std::path::Path;

use plotters::prelude::*;

use super::{Limits, Phase, Timeline};
use genswarms_common::figures::{FigureError, LineChart, ensure_font, legend};

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// What a figure shows: the timeline, its phases, the limits and κ.
pub struct Figure<'a> {
    /// The measured values over show time.
    pub timeline: &'a Timeline,
    /// Take-off, show and landing.
    pub phases: &'a [Phase],
    /// The limits drawn.
    pub limits: &'a Limits,
    /// κ (m).
    pub kappa_m: f64,
    /// The figure's title.
    pub title: &'a str,
    /// The final recorded formation (m) and each drone's colour there.
    pub formation: &'a [[f64; 3]],
    /// One colour per drone of `formation`.
    pub colours: &'a [[u8; 3]],
}

/// Draws `figure` to `path`.
pub fn draw(path: &Path, figure: &Figure<'_>) -> Result<(), FigureError> {
    ensure_font();
    panels(path, figure).map_err(|e| FigureError::new(path, e))
}

/// A horizontal limit line across the chart, labelled.
fn limit_line(
    c: &mut LineChart<'_, '_>,
    t_end: f64,
    y: f64,
    label: &str,
    color: RGBColor,
) -> DrawResult {
    c.draw_series(DashedLineSeries::new(
        [(0.0, y), (t_end, y)],
        8,
        5,
        color.stroke_width(2),
    ))?
    .label(label)
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

fn series(
    c: &mut LineChart<'_, '_>,
    points: Vec<(f64, f64)>,
    label: &str,
    color: RGBColor,
) -> DrawResult {
    c.draw_series(LineSeries::new(points, color.stroke_width(2)))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

fn panels(path: &Path, f: &Figure<'_>) -> DrawResult {
    let (p, l, kappa_m, title) = (f.timeline, f.limits, f.kappa_m, f.title);
    let root = BitMapBackend::new(path, (1500, 920)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(
        title,
        &TextStyle::from(("sans-serif", 20).into_font()).color(&BLACK),
        (12, 8),
    )?;
    let areas = body.split_evenly((2, 2));
    let t_end = p.time_s.last().copied().unwrap_or(1.0).max(1e-3);
    let (red, orange, blue, green, black) = (
        RGBColor(200, 30, 30),
        RGBColor(230, 140, 20),
        RGBColor(40, 80, 170),
        RGBColor(30, 140, 60),
        RGBColor(0, 0, 0),
    );
    let spans: Vec<String> = f
        .phases
        .iter()
        .map(|ph| {
            let name = ph.label.replace("takeoff", "take-off");
            format!("{name} {:.0}–{:.0}", ph.start_s, ph.start_s + ph.duration_s)
        })
        .collect();
    // The phases fit under the panels up to a take-off, a show, a hold and a landing; a show
    // of several shapes has too many, and export.json lists them.
    let x_desc = if f.phases.len() <= 4 {
        format!("show time (s): {}", spans.join(", "))
    } else {
        "show time (s); grey lines part the phases (export.json lists them)".to_string()
    };
    let grey = RGBColor(150, 150, 150);
    let chart = |area, caption: &str, top: f64, y: &str| {
        // A bound that is not finite (no pair to measure with one drone: an infinite closest
        // distance) made plotters' key points loop for ever.
        let top = if top.is_finite() && top > 0.0 {
            top
        } else {
            1.0
        };
        let mut c = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t_end, 0.0..top)?;
        c.configure_mesh()
            .x_desc(x_desc.as_str())
            .y_desc(y)
            .label_style(("sans-serif", 13))
            .draw()?;
        for ph in f.phases.iter().filter(|ph| ph.start_s > 0.0) {
            c.draw_series(LineSeries::new(
                [(ph.start_s, 0.0), (ph.start_s, top)],
                grey.stroke_width(2),
            ))?;
        }
        Ok::<_, Box<dyn std::error::Error>>(c)
    };
    let fmax =
        |v: &mut dyn Iterator<Item = f64>| v.filter(|x| x.is_finite()).fold(0.0f64, f64::max);

    // Closest pair against κ and the warning distance.
    let top = fmax(&mut p.min_distance_m.iter().copied()).max(l.warn_distance_m) * 1.15;
    let mut c = chart(&areas[0], "closest pair", top, "distance (m)")?;
    let at_frames = |v: &[f64]| -> Vec<(f64, f64)> {
        p.time_s
            .iter()
            .copied()
            .zip(v.iter().copied())
            .filter(|(_, y)| y.is_finite())
            .collect()
    };
    series(&mut c, at_frames(&p.min_distance_m), "closest pair", blue)?;
    limit_line(&mut c, t_end, kappa_m, &format!("κ = {kappa_m:.2} m"), red)?;
    limit_line(
        &mut c,
        t_end,
        l.warn_distance_m,
        &format!("warning {:.1} m", l.warn_distance_m),
        orange,
    )?;
    legend(&mut c).map_err(|e| e.to_string())?;

    // Speeds per segment (drawn at the segment's start) against their limits.
    let seg = |f: fn(&super::CurveExtremes) -> f64| -> Vec<(f64, f64)> {
        p.segments
            .iter()
            .enumerate()
            .map(|(k, e)| (p.time_s[k], f(e)))
            .collect()
    };
    let top = fmax(
        &mut p
            .segments
            .iter()
            .map(|e| e.speed_xy.max(e.speed_z_up).max(e.speed_z_down)),
    )
    .max(l.max_speed_z_up.max(l.max_speed_z_down))
        * 1.15;
    let mut c = chart(&areas[1], "fastest drone per segment", top, "speed (m/s)")?;
    series(&mut c, seg(|e| e.speed_xy), "horizontal", blue)?;
    series(&mut c, seg(|e| e.speed_z_up), "climbing", green)?;
    series(&mut c, seg(|e| e.speed_z_down), "descending", black)?;
    limit_line(
        &mut c,
        t_end,
        l.max_speed_z_up,
        &format!("vertical limit {:.1} m/s", l.max_speed_z_up),
        red,
    )?;
    if l.max_speed_xy <= top {
        limit_line(
            &mut c,
            t_end,
            l.max_speed_xy,
            &format!("horizontal limit {:.1} m/s", l.max_speed_xy),
            orange,
        )?;
    }
    legend(&mut c).map_err(|e| e.to_string())?;

    // Altitude band against the ceiling.
    let top = fmax(&mut p.altitude_max_m.iter().copied()).max(l.max_altitude_m) * 1.1;
    let mut c = chart(
        &areas[2],
        "altitude of the lowest and highest drone",
        top,
        "altitude (m)",
    )?;
    series(&mut c, at_frames(&p.altitude_max_m), "highest", blue)?;
    series(&mut c, at_frames(&p.altitude_min_m), "lowest", green)?;
    limit_line(
        &mut c,
        t_end,
        l.max_altitude_m,
        &format!("ceiling {:.0} m", l.max_altitude_m),
        red,
    )?;
    legend(&mut c).map_err(|e| e.to_string())?;
    formation(&areas[3], f.formation, f.colours)?;
    root.present()?;
    Ok(())
}

/// The final formation seen from the east (north to the right, altitude up, at one scale),
/// each drone a dot in its colour on a night sky, the farther ones drawn first.
fn formation(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    points: &[[f64; 3]],
    colours: &[[u8; 3]],
) -> DrawResult {
    let span = |j: usize| {
        let lo = points.iter().map(|p| p[j]).fold(f64::INFINITY, f64::min);
        let hi = points
            .iter()
            .map(|p| p[j])
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let ((x0, x1), (z0, z1)) = (span(0), span(2));
    // One metre is as long across as up: pad the narrower axis to the panel's shape.
    let (w, h) = area.dim_in_pixel();
    let aspect = f64::from(w.max(1)) / f64::from(h.max(1));
    let (cx, cz) = ((x0 + x1) / 2.0, (z0 + z1) / 2.0);
    let half_z = ((z1 - z0).max((x1 - x0) / aspect) / 2.0).max(1.0) * 1.08;
    let half_x = half_z * aspect;
    let mut c = ChartBuilder::on(area)
        .caption(
            "final formation as lit, seen from the east",
            ("sans-serif", 17),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(cx - half_x..cx + half_x, cz - half_z..cz + half_z)?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc("north (m)")
        .y_desc("altitude (m)")
        .label_style(("sans-serif", 13))
        .draw()?;
    c.plotting_area().fill(&RGBColor(12, 14, 32))?;
    let mut order: Vec<usize> = (0..points.len().min(colours.len())).collect();
    // Seen from the east, the drones farthest west (largest y in NWU) are the farthest away.
    order.sort_by(|&a, &b| points[b][1].total_cmp(&points[a][1]));
    c.draw_series(order.into_iter().map(|i| {
        let [r, g, b] = colours[i];
        Circle::new((points[i][0], points[i][2]), 2, RGBColor(r, g, b).filled())
    }))?;
    Ok(())
}
