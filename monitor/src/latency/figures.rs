//! The figures of `monitor latency`, per recording `#k`:
//!
//! - `latency-k-cdf.png`: the CDF of every stage on a log time axis, a panel per process;
//! - `latency-k-time.png`: the p99 of the main stages per second of show time;
//! - `latency-k-period.png`: the histogram of the control period (realtime: wake to wake;
//!   lockstep: state to state).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use genswarms_common::figures::{FigureError, ensure_font};

use super::gather::Gathered;
use super::hist::StageSet;
use super::report::LatencyError;
use super::stages::{STAGES, StageDef, StageId};

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Line colours, one per stage of a panel.
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws the figures of recording `k` into `dir`; returns their paths.
pub(super) fn draw(dir: &Path, k: usize, g: &Gathered) -> Result<Vec<PathBuf>, LatencyError> {
    ensure_font();
    let name = g
        .latency
        .path
        .file_name()
        .map_or("recording".into(), |n| n.to_string_lossy().into_owned());
    let title = format!(
        "#{k} {name} ({}, {} drones)",
        g.latency.mode, g.latency.drones
    );
    let mut out = Vec::new();
    let cdf_path = dir.join(format!("latency-{k}-cdf.png"));
    cdf(&cdf_path, &title, &g.set).map_err(|e| FigureError::new(&cdf_path, e))?;
    out.push(cdf_path);
    if !g.over_time.is_empty() {
        let p = dir.join(format!("latency-{k}-time.png"));
        over_time(&p, &title, g).map_err(|e| FigureError::new(&p, e))?;
        out.push(p);
    }
    if g.set.stage(StageId::Period).count() > 0 {
        let p = dir.join(format!("latency-{k}-period.png"));
        period(&p, &title, &g.set, g.latency.control.period_us)
            .map_err(|e| FigureError::new(&p, e))?;
        out.push(p);
    }
    Ok(out)
}

/// The panels of the CDF figure: a title and the stages whose name starts with a prefix.
const PANELS: [(&str, &[&str]); 5] = [
    ("IPC", &["ipc."]),
    ("generator", &["generator."]),
    (
        "navigator",
        &[
            "navigator.intake",
            "navigator.orca",
            "navigator.integrate",
            "navigator.publish",
            "navigator.step",
            "navigator.field_wait",
        ],
    ),
    ("monitor", &["monitor."]),
    (
        "end to end and the control loop",
        &[
            "sense_to_act",
            "navigator.field_age",
            "navigator.period",
            "navigator.wake_late",
        ],
    ),
];

fn in_panel(d: &StageDef, prefixes: &[&str]) -> bool {
    prefixes.iter().any(|p| d.name.starts_with(p))
}

/// (µs, cumulative share) points of a stage's histogram.
fn cdf_points(set: &StageSet, id: StageId) -> Vec<(f64, f64)> {
    let h = set.stage(id).histogram();
    let total = h.len().max(1) as f64;
    let mut seen = 0u64;
    let mut pts = Vec::new();
    for v in h.iter_recorded() {
        seen += v.count_since_last_iteration();
        pts.push((
            (v.value_iterated_to() as f64 / 1e3).max(0.01),
            seen as f64 / total,
        ));
    }
    pts
}

fn cdf(path: &Path, title: &str, set: &StageSet) -> DrawResult {
    let root = BitMapBackend::new(path, (1500, 950)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("{title}: CDF per stage"), ("sans-serif", 22))?;
    let areas = root.split_evenly((2, 3));
    for (area, (panel, prefixes)) in areas.iter().zip(PANELS) {
        let stages: Vec<&StageDef> = STAGES
            .iter()
            .filter(|d| in_panel(d, prefixes) && set.stage(d.id).count() > 0)
            .collect();
        let series: Vec<(&StageDef, Vec<(f64, f64)>)> =
            stages.iter().map(|d| (*d, cdf_points(set, d.id))).collect();
        let (lo, hi) = series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.0))
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        let (lo, hi) = if lo.is_finite() {
            (lo * 0.8, (hi * 1.25).max(lo * 2.0))
        } else {
            (1.0, 10.0)
        };
        let mut chart = ChartBuilder::on(area)
            .caption(panel, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(38)
            .y_label_area_size(50)
            .build_cartesian_2d((lo..hi).log_scale(), 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("time (µs, log)")
            .y_desc("share of samples ≤ time")
            .label_style(("sans-serif", 12))
            .draw()?;
        for (i, (d, pts)) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                .label(d.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

fn over_time(path: &Path, title: &str, g: &Gathered) -> DrawResult {
    let root = BitMapBackend::new(path, (1400, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_max = g.over_time.last().map_or(1.0, |(t, _)| t + 1.0).max(1.0);
    let values = g
        .over_time
        .iter()
        .flat_map(|(_, v)| v.iter().flatten().copied());
    let (lo, hi) = values.fold((u64::MAX, 0u64), |(a, b), x| (a.min(x), b.max(x)));
    let (lo, hi) = if hi > 0 {
        ((lo.max(10) as f64 / 1e3) * 0.8, (hi as f64 / 1e3) * 1.25)
    } else {
        (1.0, 10.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title}: p99 per second of show"),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, (lo..hi.max(lo * 2.0)).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("show time (s)")
        .y_desc("p99 (µs, log)")
        .label_style(("sans-serif", 13))
        .draw()?;
    for (i, id) in g.main.iter().enumerate() {
        let pts: Vec<(f64, f64)> = g
            .over_time
            .iter()
            .filter_map(|(t, v)| v[i].map(|ns| (*t, (ns as f64 / 1e3).max(lo))))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let c = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
            .label(STAGES[*id as usize].name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Bins of the period histogram.
const PERIOD_BINS: usize = 80;

fn period(path: &Path, title: &str, set: &StageSet, nominal_us: Option<f64>) -> DrawResult {
    let stage = set.stage(StageId::Period);
    let h = stage.histogram();
    let lo = h.min() as f64 / 1e3;
    // The bins span the bulk; the rare long periods fall in the last bin, labelled as such.
    let top = (stage.quantile_ns(0.999) as f64 / 1e3).max(lo + 1.0);
    let width = (top - lo) / PERIOD_BINS as f64;
    let mut counts = vec![0u64; PERIOD_BINS + 1];
    for v in h.iter_recorded() {
        let us = v.value_iterated_to() as f64 / 1e3;
        let bin = (((us - lo) / width).floor().max(0.0) as usize).min(PERIOD_BINS);
        counts[bin] += v.count_at_value();
    }
    let root = BitMapBackend::new(path, (1200, 650)).into_drawing_area();
    root.fill(&WHITE)?;
    let y_max = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 2.0;
    let x_hi = lo + width * (PERIOD_BINS + 1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{title}: period ({} ticks; last bin: > p99.9, max {:.0} µs)",
                stage.count(),
                stage.max_ns() as f64 / 1e3
            ),
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..x_hi, (0.5..y_max).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("period (µs)")
        .y_desc("ticks (log)")
        .label_style(("sans-serif", 13))
        .draw()?;
    chart.draw_series(
        counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(i, c)| {
                let x0 = lo + i as f64 * width;
                Rectangle::new(
                    [(x0, 0.5), (x0 + width, *c as f64)],
                    RGBColor(31, 119, 180).filled(),
                )
            }),
    )?;
    if let Some(n) = nominal_us {
        chart
            .draw_series(LineSeries::new(
                vec![(n, 0.5), (n, y_max)],
                RED.stroke_width(2),
            ))?
            .label(format!("nominal {n:.0} µs"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
