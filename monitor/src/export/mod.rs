//! `monitor export`: one recorded episode, or several as one show of several shapes, as files
//! that drone-show tools load (docs/formats.md): a Skybrush compiled show (`show.skyc`, §3) and
//! Skybrush Studio for Blender's animation CSV ZIP (`blender.zip`, §4), with `export.json`
//! saying how it was timed and which real-show limits (§6) hold.
//!
//! An export is a pipeline of stages, one module each, run in order by [`export`]:
//!
//! | stage     | module      | does                                                           |
//! |-----------|-------------|----------------------------------------------------------------|
//! | read      | `read`      | the chosen episodes of each recording, checked whole and finite |
//! | place     | `place`     | one scale, lifted so the lowest drone is at `--min-altitude`   |
//! | plan      | `plan`      | take-off, holds, transitions and landing around the parts      |
//! | time      | `time`      | whole milliseconds per segment, each phase at its own pace     |
//! | check     | `check`     | distances, altitude, speeds and acceleration against the limits |
//! | write     | `write`     | lights, the archives, the `.skyc` read back, `export.png`      |
//! | summarise | `summary`   | `export.json`, and [`render`]'s one screen                     |
//!
//! Beside them: the curves played through the keypoints ([`curve`]), the formats ([`skyc`],
//! [`blender`], [`crazyswarm`]), the light designs ([`lights`]) and the figure ([`figure`]).
//! Distance and altitude do not change with time, so they are checked and reported, never
//! fixed silently.

pub mod blender;
mod check;
pub mod crazyswarm;
pub mod curve;
pub mod figure;
pub mod lights;
mod place;
mod plan;
mod read;
pub mod skyc;
mod summary;
mod time;
mod write;

use std::path::PathBuf;

use serde::Serialize;

use lights::LightDesign;

pub use check::{Check, Level};
pub use curve::{
    CurveExtremes, Pace, TimedPhase, Track, curve_extremes, limit_ratio, milli, segment_extremes,
    shortest_period_ms, time_phases,
};
pub use summary::{
    ExportSummary, GroundPhase, Hold, PartSummary, Phase, PhaseName, Timeline, TransitionSummary,
    render,
};

/// Positions per keypoint and drone (m).
type Frames = Vec<Vec<[f64; 3]>>;

/// Real-show limits (docs/formats.md §6, the project's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// Highest altitude (m).
    pub max_altitude_m: f64,
    /// Horizontal speed (m/s).
    pub max_speed_xy: f64,
    /// Climbing speed (m/s).
    pub max_speed_z_up: f64,
    /// Descending speed (m/s).
    pub max_speed_z_down: f64,
    /// Acceleration (m/s²).
    pub max_accel: f64,
    /// Distance below which a pair is a warning (m; Skybrush's proximity check). Below the
    /// recording's κ it is an error.
    pub warn_distance_m: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_altitude_m: 150.0,
            max_speed_xy: 10.0,
            max_speed_z_up: 2.0,
            max_speed_z_down: 2.0,
            max_accel: 4.0,
            warn_distance_m: 3.0,
        }
    }
}

impl ExportOptions {
    /// The hold of part `part`, in seconds (`hold_s` has one value for all, or one per part).
    pub fn hold_of(&self, part: usize) -> f64 {
        match self.hold_s.as_slice() {
            [] => 0.0,
            [all] => *all,
            each => each.get(part).copied().unwrap_or(0.0),
        }
    }

    /// Whether any part is held.
    fn holds_any(&self) -> bool {
        self.hold_s.iter().any(|&h| h > 0.0)
    }
}

/// Which recorded episodes the show flies, from each recording.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum Episodes {
    /// Each recording's first.
    #[default]
    First,
    /// These, in this order, from each recording.
    These(Vec<u64>),
    /// Every episode of each recording, in recording order (a show flown in transition
    /// mode, say).
    All,
}

impl std::str::FromStr for Episodes {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim() == "all" {
            return Ok(Self::All);
        }
        let list = s
            .split(',')
            .map(|e| {
                e.trim().parse::<u64>().map_err(|_| {
                    format!("{e:?} is not an episode number: expected N, N,M,… or all")
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::These(list))
    }
}

/// Where the flights between the shapes of a show of several come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TransitionSource {
    /// Every transition flown by the export: from the last recorded frame without pairs closer
    /// than κ to the next shape's first, each drone paired by the least total squared distance,
    /// with ORCA-3D at the speed limits and the export's margins. The default: transition
    /// mode's own flights pair drones with goals by index unless told otherwise, so their paths
    /// cross the swarm and last several times longer.
    #[default]
    Flown,
    /// Between two episodes that follow each other in one recording flown in transition mode,
    /// the navigator's own flight, as recorded (and measured live by the monitor), drone for
    /// drone; every other transition is flown by the export.
    Recorded,
}

impl std::str::FromStr for TransitionSource {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "recorded" => Ok(Self::Recorded),
            "flown" => Ok(Self::Flown),
            other => Err(format!("{other:?}: expected recorded or flown")),
        }
    }
}

/// What to export and how.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The episodes flown from each recording (default: its first).
    pub episodes: Episodes,
    /// Where the flights between the episodes come from.
    pub transitions: TransitionSource,
    /// Metres per model unit (default: the recording's `metrics.scale_m`).
    pub scale_m: Option<f64>,
    /// Altitude of the lowest drone over the whole show (m).
    pub min_altitude_m: f64,
    /// Show duration (s), take-off and landing included, at one period; default: each phase
    /// at the shortest period that keeps the speed and acceleration limits.
    pub duration_s: Option<f64>,
    /// The limits checked.
    pub limits: Limits,
    /// Also write Crazyswarm2 polynomial trajectories (`crazyswarm.zip`); their pieces then
    /// time and are checked with the Bézier curves.
    pub crazyswarm: bool,
    /// Start on a ground grid and take off to the first recorded frame without pairs closer
    /// than κ.
    pub takeoff: bool,
    /// End on a ground grid, landing from the last recorded frame without pairs closer than κ
    /// (on the take-off's grid, when there is one).
    pub landing: bool,
    /// Seconds to hold each part's last recorded formation without pairs closer than κ, at
    /// rest, after easing onto it along the recorded paths: one value for every part, or one
    /// per part (0: none; the show goes on, or ends, as the recording arrives).
    pub hold_s: Vec<f64>,
    /// Spacing of the ground grid (m).
    pub ground_spacing_m: f64,
    /// Height above the ground at which a take-off or landing lines the drones up on the
    /// grid, climbing or descending straight between it and the ground (m).
    pub hover_m: f64,
    /// How the drones are lit.
    pub lights: LightDesign,
    /// Output folder.
    pub out: PathBuf,
    /// Show on stderr which stage the export is in.
    pub progress: bool,
}

/// Errors of an export.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] crate::report::reader::ReadError),
    /// The recording cannot be exported as asked (bad input).
    #[error("{}: {message}", path.display())]
    Input {
        /// The recording.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An option is out of range.
    #[error("{option} = {value}: {expected}")]
    Option {
        /// The flag.
        option: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        expected: &'static str,
    },
    /// A take-off, transition or landing could not be flown.
    #[error("{phase}: {message}")]
    Flight {
        /// `take-off`, `transition` or `landing`.
        phase: &'static str,
        /// What failed.
        message: String,
    },
    /// The figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] genswarms_common::figures::FigureError),
    /// An output file could not be written, or did not read back.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

fn positive(option: &'static str, v: f64) -> Result<(), ExportError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ExportError::Option {
            option,
            value: v,
            expected: "must be a finite number > 0",
        })
    }
}

/// Checks the options' values.
fn validate(o: &ExportOptions) -> Result<(), ExportError> {
    let l = &o.limits;
    positive("--max-altitude", l.max_altitude_m)?;
    positive("--max-speed-xy", l.max_speed_xy)?;
    positive("--max-speed-z-up", l.max_speed_z_up)?;
    positive("--max-speed-z-down", l.max_speed_z_down)?;
    positive("--max-accel", l.max_accel)?;
    positive("--warn-distance", l.warn_distance_m)?;
    if let Some(s) = o.scale_m {
        positive("--scale", s)?;
    }
    if let Some(d) = o.duration_s {
        positive("--duration", d)?;
    }
    if o.takeoff || o.landing {
        positive("--ground-spacing", o.ground_spacing_m)?;
    }
    if let Some(&bad) = o.hold_s.iter().find(|h| !(h.is_finite() && **h >= 0.0)) {
        return Err(ExportError::Option {
            option: "--hold",
            value: bad,
            expected: "must be a finite number ≥ 0",
        });
    }
    if let Some(&held) = o.hold_s.iter().find(|&&h| h > 0.0)
        && o.duration_s.is_some()
    {
        return Err(ExportError::Option {
            option: "--hold",
            value: held,
            expected: "cannot be combined with --duration, which gives every segment one period",
        });
    }
    if !(o.hover_m.is_finite() && o.hover_m >= 0.0) {
        return Err(ExportError::Option {
            option: "--hover-height",
            value: o.hover_m,
            expected: "must be a finite number ≥ 0",
        });
    }
    if !(o.min_altitude_m.is_finite() && o.min_altitude_m >= 0.0) {
        return Err(ExportError::Option {
            option: "--min-altitude",
            value: o.min_altitude_m,
            expected: "must be a finite number ≥ 0",
        });
    }
    Ok(())
}

/// Exports an episode of each recording in `paths`, one part of the show each, in order:
/// writes `show.skyc`, `blender.zip`, `export.png`, `export.json` (and `crazyswarm.zip`) into
/// `options.out`, reads the `.skyc` back with the format's checker and compares it with the
/// recordings (1 mm at every keypoint).
pub fn export(paths: &[PathBuf], options: &ExportOptions) -> Result<ExportSummary, ExportError> {
    validate(options)?;
    let bar = genswarms_common::progress::stage_line(options.progress, "monitor export");
    let show = read::read_show(paths, options, &bar)?;
    let mut placed = place::place(&show, options.min_altitude_m);
    let flights = plan::Flights::plan(&show, &mut placed, options, &bar)?;
    let timed = time::time_show(&flights, &placed, show.parts.len(), options, &bar);
    let start = summary::start_of(&show.parts, &flights);
    let measured = check::measure(&timed, show.kappa_m, &options.limits, &start, &bar);
    let written = write::write_files(&show, &timed, &measured, options, &bar)?;
    summary::summarise(&show, &placed, &flights, timed, measured, written, options)
}

#[cfg(test)]
use read::{Arrival, Part, check_recorded_flights};

#[cfg(test)]
mod tests;
