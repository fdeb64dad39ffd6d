//! Stage 5, check: distances at every keypoint and halfway along every segment against κ and
//! the warning distance, the altitude against the ceiling and the ground, and the curves'
//! speeds and acceleration against the limits (docs/formats.md §6). Distance and altitude do
//! not change with time, so they are reported, never fixed silently.

use serde::Serialize;

use genswarms_common::nearest::NearestNeighbours;

use super::place::{highest, lowest};
use super::plan::closest_pair;
use super::summary::Timeline;
use super::time::Timed;
use super::{CurveExtremes, Limits, Track, curve::par_map};

/// What the show measures.
pub(super) struct Measured {
    /// The values over show time.
    pub(super) timeline: Timeline,
    /// The largest speeds and acceleration of the curves.
    pub(super) curve: CurveExtremes,
    /// The highest drone (m).
    pub(super) top: f64,
    /// Every limit, measured.
    pub(super) checks: Vec<Check>,
    /// Whether every error-level check holds.
    pub(super) ok: bool,
}

/// Measures `timed` against `limits` and κ; `start` names frame 0 in the distance details.
pub(super) fn measure(
    timed: &Timed,
    kappa_m: f64,
    limits: &Limits,
    start: &str,
    bar: &indicatif::ProgressBar,
) -> Measured {
    let track = &timed.track;
    let segments = &timed.curves.segments;
    let timeline = Timeline {
        time_s: timed.times_ms.iter().map(|&t| t as f64 / 1000.0).collect(),
        segment_ms: track.segment_ms.clone(),
        min_distance_m: {
            bar.set_message("measuring the closest pairs");
            closest_pairs(track, &timed.curves.velocities)
        },
        altitude_min_m: track.frames.iter().map(|f| lowest(f)).collect(),
        altitude_max_m: track.frames.iter().map(|f| highest(f)).collect(),
        segments: segments.clone(),
    };
    let curve = CurveExtremes::max_of(segments);
    let top = timeline
        .altitude_max_m
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let checks = checks(&timeline, &curve, top, kappa_m, limits, start);
    let ok = checks.iter().all(|c| c.ok || c.level == Level::Warning);
    Measured {
        timeline,
        curve,
        top,
        checks,
        ok,
    }
}

/// How bad a failed check is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// The show is unsafe or will be refused: `monitor export` exits 1.
    Error,
    /// Show tools warn.
    Warning,
}

/// One limit, measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: &'static str,
    /// The measured value.
    pub value: f64,
    /// The limit.
    pub limit: f64,
    /// `max`: value ≤ limit passes; `min`: value ≥ limit passes.
    pub kind: &'static str,
    /// Unit of value and limit.
    pub unit: &'static str,
    /// What a failure means.
    pub level: Level,
    /// Whether it holds.
    pub ok: bool,
    /// Where it fails, when it does.
    pub detail: String,
}

fn at_most(name: &'static str, value: f64, limit: f64, unit: &'static str) -> Check {
    Check {
        name,
        value,
        limit,
        kind: "max",
        unit,
        level: Level::Error,
        // The timing stops within float rounding of a limit.
        ok: value <= limit * (1.0 + 1e-9),
        detail: String::new(),
    }
}

/// The files store millimetres, so a distance within a millimetre of its limit is at it.
pub(super) const RESOLUTION_M: f64 = 1e-3;

/// How many frames have some pair closer than `d`, and which (the first few); `start` names
/// frame 0.
fn frames_below(min_per_frame: &[f64], d: f64, start: &str) -> (usize, String) {
    let bad: Vec<usize> = (0..min_per_frame.len())
        .filter(|&k| min_per_frame[k] < d - RESOLUTION_M)
        .collect();
    let mut list: Vec<String> = bad.iter().take(8).map(usize::to_string).collect();
    if bad.len() > list.len() {
        list.push("…".into());
    }
    let detail = match bad.first() {
        None => String::new(),
        Some(0) => format!(
            "{} frame(s): {}; frame 0 is {start}",
            bad.len(),
            list.join(", ")
        ),
        Some(_) => format!("{} frame(s): {}", bad.len(), list.join(", ")),
    };
    (bad.len(), detail)
}

/// The closest pair per frame, at its keypoint and halfway along the segment that starts there.
fn closest_pairs(track: &Track, velocities: &[Vec<[f64; 3]>]) -> Vec<f64> {
    let keypoints = track.frames.len();
    let init = || (NearestNeighbours::default(), Vec::new());
    par_map(keypoints, 2 * track.drones(), init, |(nn, d), k| {
        let m = closest_pair(nn, d, track.frames[k].iter().copied());
        if k + 1 < keypoints {
            let mid = (0..track.drones()).map(|i| track.midpoint(velocities, k, i));
            m.min(closest_pair(nn, d, mid))
        } else {
            m
        }
    })
}

/// Every limit against what was measured; `start` names frame 0 in the distance details.
fn checks(
    profile: &Timeline,
    curve: &CurveExtremes,
    top: f64,
    kappa_m: f64,
    l: &Limits,
    start: &str,
) -> Vec<Check> {
    let min = profile
        .min_distance_m
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut checks = Vec::new();
    for (name, limit, level) in [
        ("min distance ≥ κ", kappa_m, Level::Error),
        (
            "min distance ≥ warning distance",
            l.warn_distance_m,
            Level::Warning,
        ),
    ] {
        let (n, detail) = frames_below(&profile.min_distance_m, limit, start);
        checks.push(Check {
            name,
            value: min,
            limit,
            kind: "min",
            unit: "m",
            level,
            ok: n == 0,
            detail,
        });
    }
    checks.push(at_most("altitude", top, l.max_altitude_m, "m"));
    let below: Vec<usize> = (0..profile.altitude_min_m.len())
        .filter(|&k| profile.altitude_min_m[k] < -RESOLUTION_M)
        .collect();
    checks.push(Check {
        name: "lowest altitude ≥ ground",
        value: profile
            .altitude_min_m
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
        limit: 0.0,
        kind: "min",
        unit: "m",
        level: Level::Error,
        ok: below.is_empty(),
        detail: match below.first() {
            None => String::new(),
            Some(k) => format!("{} frame(s) from frame {k}", below.len()),
        },
    });
    checks.push(at_most(
        "horizontal speed",
        curve.speed_xy,
        l.max_speed_xy,
        "m/s",
    ));
    checks.push(at_most(
        "climbing speed",
        curve.speed_z_up,
        l.max_speed_z_up,
        "m/s",
    ));
    checks.push(at_most(
        "descending speed",
        curve.speed_z_down,
        l.max_speed_z_down,
        "m/s",
    ));
    checks.push(at_most("acceleration", curve.accel, l.max_accel, "m/s²"));
    checks
}
