//! `monitor export`: one recorded episode, or several as one show of several shapes, as files
//! that drone-show tools load (show-formats.md): a Skybrush compiled show (`show.skyc`, §3) and
//! Skybrush Studio for Blender's animation CSV ZIP (`blender.zip`, §4), with `export.json`
//! saying how it was timed and which real-show limits (§6) hold.
//!
//! A recording is already in show metres, Z up. The export optionally rescales it (metres per
//! model unit), lifts it so that the lowest drone over the whole show is at `min_altitude_m`,
//! and times it (§1): keypoint k is frame k, the frame period is the shortest whole number of
//! milliseconds at which the smooth trajectory played between the keypoints (cubic Hermite,
//! §3.3) keeps the speed and acceleration limits. A take-off from a ground grid and a landing
//! on one can be put before and after the recorded frames, a hold of each formation (its last
//! recorded frames eased to rest on it, then still) after it, and an ORCA-3D transition from
//! each recorded part to the next (or, where asked and the recording has it, the navigator's
//! own recorded flight between them); each of these phases is timed on its own. Distance and
//! altitude do not change with time, so they are checked and reported, never fixed silently.

pub mod blender;
pub mod crazyswarm;
pub mod curve;
pub mod figure;
pub mod lights;
pub mod skyc;

use std::fs::File;
use std::io::BufWriter;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Serialize;

use genswarms_common::config::ShowConfig;
use genswarms_common::nearest::NearestNeighbours;
use genswarms_motion::ground::{self, GroundOptions};

use crate::report::reader::{EpisodeFrames, ReadError, Recording};
use crate::report::{nearest_distances, read_recording_keeping};
use lights::LightDesign;

pub use curve::{
    CurveExtremes, Pace, TimedPhase, Track, curve_extremes, limit_ratio, milli, segment_extremes,
    shortest_period_ms, time_phases,
};
use curve::{norm, par_map, sub};

/// Positions per keypoint and drone (m).
type Frames = Vec<Vec<[f64; 3]>>;

/// Real-show limits (show-formats.md §6, the project's defaults).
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
    Read(#[from] ReadError),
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

/// The measured values over show time, as `export.png` draws them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Profile {
    /// Keypoint times (s).
    pub time_s: Vec<f64>,
    /// Segment durations (ms).
    pub segment_ms: Vec<u64>,
    /// Closest pair per frame (m), the segment's midpoint included.
    pub min_distance_m: Vec<f64>,
    /// Lowest drone per frame (m).
    pub altitude_min_m: Vec<f64>,
    /// Highest drone per frame (m).
    pub altitude_max_m: Vec<f64>,
    /// Largest speeds and acceleration per segment (m/s, m/s²).
    pub segments: Vec<CurveExtremes>,
}

/// A part of the exported show, as `meta.segments` of the `.skyc` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseName {
    /// From the ground grid to the first recorded formation.
    Takeoff,
    /// The recorded frames.
    Show,
    /// The last recorded frames eased to rest on the formation, and the formation held still.
    Hold,
    /// From a part's last formation to the next part's first.
    Transition,
    /// From the last recorded formation to the ground grid.
    Landing,
}

impl PhaseName {
    /// The name in `meta.segments`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Takeoff => "takeoff",
            Self::Show => "show",
            Self::Hold => "hold",
            Self::Transition => "transition",
            Self::Landing => "landing",
        }
    }
}

/// A phase of the exported show: consecutive keypoints, at one period (the recorded show) or
/// each step as short as the limits allow (a take-off or landing).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    /// Which.
    pub name: PhaseName,
    /// The recorded part it shows, holds or leaves (0 for a one-recording show).
    pub part: usize,
    /// Its key in `meta.segments`: the name, numbered by part when the show has several
    /// (`show 2`, `transition 1`).
    pub label: String,
    /// Its first and last keypoint (the last is the next phase's first).
    pub keypoints: [usize; 2],
    /// How its segments are timed.
    pub pace: Pace,
    /// Its shortest and longest segment (ms); the same for an even phase.
    pub segment_ms: [u64; 2],
    /// When it starts (s).
    pub start_s: f64,
    /// How long it lasts (s).
    pub duration_s: f64,
}

impl Phase {
    /// Its segments' indices.
    pub fn segments(&self) -> Range<usize> {
        self.keypoints[0]..self.keypoints[1]
    }
}

/// A take-off put before the recorded show, or a landing after it.
#[derive(Debug, Clone, Serialize)]
pub struct GroundFlight {
    /// Its keypoints, from the ground grid to the formation (take-off) or from the formation to
    /// the ground grid (landing), both ends included.
    pub keypoints: usize,
    /// Recorded frames that are not flown: those before the formation a take-off flies to, or
    /// after the one a landing leaves.
    pub replaced_frames: usize,
    /// Ground grid spacing (m).
    pub spacing_m: f64,
    /// Height of its hover grid (m): `--hover-height`, or higher where ORCA's avoidance came
    /// closer than 1 m to the ground.
    pub hover_m: f64,
    /// Its duration (s).
    pub duration_s: f64,
}

/// The hold of the last recorded formation.
#[derive(Debug, Clone, Serialize)]
pub struct Hold {
    /// Recorded frames that are not flown: those after the formation held.
    pub replaced_frames: usize,
    /// Recorded segments before the formation played as a braking stretch, each as slow as
    /// stopping on the formation needs (the rest of the show keeps its period).
    pub braking_segments: usize,
    /// How long the braking stretch lasts (s).
    pub braking_s: f64,
    /// How long the formation is held still (s).
    pub still_s: f64,
}

/// A recorded episode the show flies.
#[derive(Debug, Clone, Serialize)]
pub struct PartSummary {
    /// Its recording.
    pub recording: PathBuf,
    /// Its episode.
    pub episode: u64,
    /// What it shows: the category, or `target flight`.
    pub subject: String,
    /// The first and last recorded frame flown; the keypoints between them are these frames.
    pub frames: [usize; 2],
    /// The keypoint of its first frame flown.
    pub keypoint: usize,
    /// Which of its drones each physical drone flies (drone i flies drone `order[i]`); absent
    /// for the first part, whose drones are the physical ones.
    pub order: Option<Vec<usize>>,
    /// Its hold, when one was added.
    pub hold: Option<Hold>,
}

/// A flight from one part's formation to the next's.
#[derive(Debug, Clone, Serialize)]
pub struct Transition {
    /// Its keypoints, both formations included.
    pub keypoints: usize,
    /// Its duration (s).
    pub duration_s: f64,
    /// Whether it is the navigator's recorded flight or the export's own.
    pub source: TransitionSource,
    /// Why the export flew it where the recorded one was asked for (`--transitions
    /// recorded`).
    pub flown_because: Option<String>,
}

/// What an export wrote and measured (`export.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ExportSummary {
    /// The recording (the first part's).
    pub recording: PathBuf,
    /// The episode exported (the first part's).
    pub episode: u64,
    /// The recorded episodes flown, in show order: one, or one per shape of a show of several.
    pub parts: Vec<PartSummary>,
    /// The flights from each part to the next.
    pub transitions: Vec<Transition>,
    /// Drones.
    pub drones: usize,
    /// Keypoints per drone (the recorded frames).
    pub keypoints: usize,
    /// Metres per model unit.
    pub scale_m: f64,
    /// The recording's κ at this scale (m).
    pub kappa_m: f64,
    /// Height added to the recorded positions (m).
    pub altitude_offset_m: f64,
    /// Lowest and highest altitude (m).
    pub altitude_range_m: [f64; 2],
    /// Time between the recorded frames' keypoints (ms): the show phase's period.
    pub period_ms: u64,
    /// Show duration (s), take-off and landing included.
    pub duration_s: f64,
    /// Whether each phase's period is the shortest that keeps the limits (no `--duration`).
    pub auto_timed: bool,
    /// Take-off, show and landing, in order: their keypoints, periods and times.
    pub phases: Vec<Phase>,
    /// Largest speeds (m/s) and acceleration (m/s²) on the played curves.
    pub curve: CurveExtremes,
    /// Smallest distance between two drones at a keypoint or a segment's midpoint (m).
    pub min_distance_m: f64,
    /// The frame of `min_distance_m` (a midpoint counts towards its segment's first frame).
    pub min_distance_frame: usize,
    /// Every limit, measured.
    pub checks: Vec<Check>,
    /// The take-off, when one was added.
    pub takeoff: Option<GroundFlight>,
    /// The hold of the last part, when one was added.
    pub hold: Option<Hold>,
    /// The landing, when one was added.
    pub landing: Option<GroundFlight>,
    /// The same over show time.
    pub profile: Profile,
    /// The light design (`white`, `height` or a colour `#rrggbb`).
    pub lights: String,
    /// What the files do not cover.
    pub notes: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Whether every error-level check holds.
    pub ok: bool,
}

/// The files store millimetres, so a distance within a millimetre of its limit is at it.
const RESOLUTION_M: f64 = 1e-3;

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
    let mut parts = Vec::new();
    for path in paths {
        bar.set_message(format!("reading {}", path.display()));
        parts.extend(Part::read(path, &options.episodes, options.transitions)?);
    }
    let Some(part0) = parts.first() else {
        return Err(ExportError::Option {
            option: "RUN.mcap",
            value: 0.0,
            expected: "at least one recording to export",
        });
    };
    if options.hold_s.len() > 1 && options.hold_s.len() != parts.len() {
        return Err(input(
            &part0.path,
            format!(
                "--hold gives {} holds for a show of {} parts: give one for every part, or one \
                 per part",
                options.hold_s.len(),
                parts.len()
            ),
        ));
    }
    let drones = part0.frames[0].len();
    if let Some(p) = parts.iter().find(|p| p.frames[0].len() != drones) {
        return Err(input(
            &p.path,
            format!(
                "{} drones, where {} has {drones}: the parts of one show fly the same swarm",
                p.frames[0].len(),
                part0.path.display()
            ),
        ));
    }
    // The first part's: the show's parts change below (their recorded flights are checked).
    let (path, config, episode0) = (part0.path.clone(), part0.config.clone(), part0.episode);
    let (path, config) = (path.as_path(), &config);
    let scale_m = options.scale_m.unwrap_or(f64::from(config.metrics.scale_m));
    // The strictest part's κ holds for the whole show.
    let kappa_m = parts
        .iter()
        .map(|p| f64::from(p.config.metrics.kappa) * scale_m)
        .fold(0.0, f64::max);
    if options.transitions == TransitionSource::Recorded {
        bar.set_message("checking the recorded flights");
        check_recorded_flights(&mut parts, scale_m, kappa_m);
    }
    let (mut lifted, mut arrivals, offset) = place(&parts, scale_m, options.min_altitude_m);
    // The tracks hold what the files store: millimetres.
    let mut recorded: Vec<Track> = lifted
        .iter()
        .map(|frames| {
            Track::uniform(
                frames
                    .iter()
                    .map(|f| f.iter().map(|p| p.map(milli)).collect())
                    .collect(),
                1,
            )
        })
        .collect();
    let l = &options.limits;
    let flights = Flights::plan(
        &parts,
        &mut recorded,
        &mut lifted,
        &mut arrivals,
        kappa_m,
        options,
        &bar,
    )?;
    let (first, last) = (flights.spans[0].first, flights.spans[parts.len() - 1].last);
    let (frames, expected, phase_keypoints) = flights.assemble(&recorded, &lifted);
    let mut track = Track::uniform(frames, 1);
    let timed: Vec<TimedPhase> = phase_keypoints
        .iter()
        .map(|&(name, _, k)| TimedPhase {
            segments: k[0]..k[1],
            pace: match name {
                PhaseName::Show => Pace::Even,
                PhaseName::Takeoff | PhaseName::Transition | PhaseName::Landing => Pace::Free,
                PhaseName::Hold => Pace::Hold,
            },
        })
        .collect();
    for &(_, part, [_, end]) in phase_keypoints.iter().filter(|p| p.0 == PhaseName::Hold) {
        // The still segment, the hold's last: its duration is the one asked.
        track.segment_ms[end - 1] = ((options.hold_of(part) * 1000.0).round() as u64).max(1);
    }
    let Timing {
        velocities,
        accelerations,
        segments,
    } = {
        bar.set_message(format!(
            "timing {} keypoints to the limits",
            track.frames.len()
        ));
        Timing::of(&mut track, options, &timed)
    };
    let times_ms = track.times_ms();
    let phases: Vec<Phase> = phase_keypoints
        .iter()
        .zip(&timed)
        .map(|(&(name, part, keypoints), t)| {
            let h = &track.segment_ms[t.segments.clone()];
            Phase {
                name,
                part,
                label: if parts.len() > 1
                    && name != PhaseName::Takeoff
                    && name != PhaseName::Landing
                {
                    format!("{} {}", name.as_str(), part + 1)
                } else {
                    name.as_str().to_string()
                },
                keypoints,
                pace: t.pace,
                segment_ms: [
                    h.iter().copied().min().unwrap_or(0),
                    h.iter().copied().max().unwrap_or(0),
                ],
                start_s: times_ms[keypoints[0]] as f64 / 1000.0,
                duration_s: (times_ms[keypoints[1]] - times_ms[keypoints[0]]) as f64 / 1000.0,
            }
        })
        .collect();
    let flight = |name, f: &Option<(Frames, f64)>, replaced| {
        f.as_ref().map(|(f, hover_m)| GroundFlight {
            keypoints: f.len(),
            replaced_frames: replaced,
            spacing_m: options.ground_spacing_m,
            hover_m: *hover_m,
            duration_s: phases
                .iter()
                .find(|p| p.name == name)
                .map_or(0.0, |p| p.duration_s),
        })
    };
    let takeoff = flight(PhaseName::Takeoff, &flights.takeoff, first);
    let after = |p: usize| recorded[p].frames.len() - 1 - flights.spans[p].last;
    let after_last = after(parts.len() - 1);
    let landing = flight(PhaseName::Landing, &flights.landing, after_last);
    let hold_of = |part: usize| {
        phase_of(&phases, PhaseName::Hold, part).map(|p| {
            let still_ms = track.segment_ms[p.keypoints[1] - 1];
            Hold {
                replaced_frames: after(part),
                braking_segments: p.keypoints[1] - p.keypoints[0] - 1,
                braking_s: p.duration_s - still_ms as f64 / 1000.0,
                still_s: still_ms as f64 / 1000.0,
            }
        })
    };
    let hold = hold_of(parts.len() - 1);
    let part_summaries: Vec<PartSummary> = parts
        .iter()
        .zip(&flights.spans)
        .enumerate()
        .map(|(p, (part, span))| PartSummary {
            recording: part.path.clone(),
            episode: part.episode,
            subject: part.subject().to_string(),
            frames: [span.first, span.last],
            keypoint: phase_of(&phases, PhaseName::Show, p).map_or(0, |ph| ph.keypoints[0]),
            order: span.order.clone(),
            hold: hold_of(p),
        })
        .collect();
    let transitions: Vec<Transition> = phases
        .iter()
        .filter(|p| p.name == PhaseName::Transition)
        .zip(&flights.transitions)
        .map(|(p, f)| Transition {
            keypoints: p.keypoints[1] - p.keypoints[0] + 1,
            duration_s: p.duration_s,
            source: f.source,
            flown_because: f.flown_because.clone(),
        })
        .collect();
    let show_period_ms = phases
        .iter()
        .find(|p| p.name == PhaseName::Show)
        .map_or(0, |p| p.segment_ms[0]);

    let profile = Profile {
        time_s: times_ms.iter().map(|&t| t as f64 / 1000.0).collect(),
        segment_ms: track.segment_ms.clone(),
        min_distance_m: {
            bar.set_message("measuring the closest pairs");
            closest_pairs(&track, &velocities)
        },
        altitude_min_m: track.frames.iter().map(|f| lowest(f)).collect(),
        altitude_max_m: track.frames.iter().map(|f| highest(f)).collect(),
        segments: segments.clone(),
    };
    let curve = CurveExtremes::max_of(&segments);
    let top = profile
        .altitude_max_m
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let start = match (&takeoff, &config.start.path) {
        (Some(_), _) => "the ground grid".to_string(),
        (None, Some(file)) => format!("the start positions of {}", file.display()),
        (None, None) => "X_T, the generator's random initial cloud".to_string(),
    };
    let checks = checks(&profile, &curve, top, kappa_m, l, &start);
    let ok = checks.iter().all(|c| c.ok || c.level == Level::Warning);
    let first_note = match &takeoff {
        Some(t) => format!(
            "the show starts on a ground grid ({:.1} m spacing) and takes off with ORCA-3D \
             (drones kept κ apart) in {:.1} s to recorded frame {}, the first without pairs \
             closer than κ; the recorded frames before it are not flown",
            t.spacing_m, t.duration_s, t.replaced_frames
        ),
        None => format!(
            "frame 0 is {start}, in the air: a real show needs a take-off phase from the \
             ground to it (show-formats.md §1); --takeoff adds one"
        ),
    };
    let hold_note = hold.as_ref().map(|h| {
        format!(
            "the drones come to rest on recorded frame {last}, the last without pairs closer than \
             κ, along their recorded paths, its last {} segments slowed to {:.1} s, and hold it \
             still for {:.1} s{}",
            h.braking_segments,
            h.braking_s,
            h.still_s,
            if landing.is_some() {
                ""
            } else {
                "; the recorded frames after it are not flown"
            }
        )
    });
    let last_note = match &landing {
        Some(t) => format!(
            "the show ends on a ground grid ({:.1} m spacing{}): it lands with ORCA-3D in \
             {:.1} s from recorded frame {last}, the last without pairs closer than κ{}; the \
             recorded frames after it are not flown",
            t.spacing_m,
            if takeoff.is_some() {
                ", the take-off's"
            } else {
                ""
            },
            t.duration_s,
            if hold.is_some() {
                ", after the hold"
            } else {
                ""
            },
        ),
        None if hold.is_some() => {
            "the show ends in the air, at rest on the held formation: --landing lands the \
             swarm on a ground grid"
                .to_string()
        }
        None => "the show ends in the air, on the last recorded frame: a drone landing straight \
                 down from a 3D formation may descend onto one below it; --landing lands the \
                 swarm on a ground grid instead"
            .to_string(),
    };
    let transition_notes = transitions.iter().enumerate().map(|(p, t)| {
        let (from, to) = (&parts[p], &parts[p + 1]);
        match t.source {
            TransitionSource::Recorded => format!(
                "{} → {}: the navigator's recorded flight into episode {} of {} ({} keypoints \
                 from the last frame of episode {} to the first of episode {}, drone for \
                 drone), played in {:.1} s",
                from.subject(),
                to.subject(),
                to.episode,
                to.path.display(),
                t.keypoints,
                from.episode,
                to.episode,
                t.duration_s
            ),
            TransitionSource::Flown => format!(
                "{} → {}: from recorded frame {} of episode {} of {} to frame {} of episode {} \
                 of {}, the first without pairs closer than κ, each drone paired with a drone \
                 of the next shape by the least total squared distance, flown with ORCA-3D by \
                 the export in {:.1} s{}",
                from.subject(),
                to.subject(),
                flights.spans[p].last,
                from.episode,
                from.path.display(),
                flights.spans[p + 1].first,
                to.episode,
                to.path.display(),
                t.duration_s,
                t.flown_because
                    .as_ref()
                    .map_or(String::new(), |why| format!(" ({why})"))
            ),
        }
    });
    let notes = [Some(first_note)]
        .into_iter()
        .chain(transition_notes.map(Some))
        .chain([hold_note, Some(last_note)])
        .flatten()
        .chain([
        format!(
            "distances are checked at every keypoint and halfway along every segment; the speeds \
             and the acceleration along the whole {}",
            if options.crazyswarm {
                "Bézier curves and Crazyswarm pieces"
            } else {
                "curves"
            }
        ),
        format!(
            "the scale is {scale_m:.3} m per model unit, so κ is {kappa_m:.2} m; a smaller \
             --scale lowers the altitude and shrinks κ"
        ),
    ])
    .collect();

    // Write, then read the show back.
    std::fs::create_dir_all(&options.out).map_err(|e| ExportError::Output {
        path: options.out.clone(),
        message: e.to_string(),
    })?;
    let title = match parts.as_slice() {
        [one] => format!(
            "genswarms: {}, episode {} of {}",
            one.subject(),
            one.episode,
            one.path.display()
        ),
        many => format!(
            "genswarms: {}",
            many.iter()
                .map(Part::subject)
                .collect::<Vec<_>>()
                .join(" → ")
        ),
    };
    // Each part's shape: formed at the end of its show phase, held to the end of its hold.
    let shapes: Vec<lights::Shape<'_>> = phases
        .iter()
        .filter(|p| p.name == PhaseName::Show)
        .map(|show| {
            let lit = show.keypoints[1];
            let until =
                phase_of(&phases, PhaseName::Hold, show.part).map_or(lit, |h| h.keypoints[1]);
            lights::Shape {
                start_ms: times_ms[show.keypoints[0]],
                lit_ms: times_ms[lit],
                until_ms: times_ms[until],
                formation: &track.frames[lit],
            }
        })
        .collect();
    let end_ms = *times_ms.last().expect("a track has keypoints");
    let lights = lights::design(options.lights, &shapes, end_ms);
    let final_shape = *shapes.last().expect("every export has a show phase");
    let skyc_path = options.out.join("show.skyc");
    let info = skyc::ShowInfo {
        lights: &lights,
        limits: l,
        title: &title,
        phases: &phases,
    };
    let blender_path = options.out.join("blender.zip");
    let crazyswarm_path = options.out.join("crazyswarm.zip");
    // The archives are independent, and compressing them is most of their cost: one thread
    // each.
    bar.set_message(format!("writing {}", options.out.display()));
    std::thread::scope(|scope| {
        let skyc = scope.spawn(|| {
            write_zip(&skyc_path, |f| {
                skyc::write(f, &track, &velocities, &info).map(drop)
            })
        });
        let blender = scope.spawn(|| {
            write_zip(&blender_path, |f| {
                blender::write(f, &track, &lights).map(drop)
            })
        });
        let crazyswarm = accelerations.as_ref().map(|a| {
            scope.spawn(|| {
                write_zip(&crazyswarm_path, |f| {
                    crazyswarm::write(f, &track, &velocities, a).map(drop)
                })
            })
        });
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<(), ExportError>>| {
            h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
        };
        join(skyc)?;
        join(blender)?;
        crazyswarm.map(join).transpose()
    })?;
    let mut files = vec![skyc_path.clone(), blender_path];
    if accelerations.is_some() {
        files.push(crazyswarm_path);
    }
    bar.set_message("reading show.skyc back");
    round_trip(&skyc_path, &expected, &times_ms)?;
    bar.set_message("drawing export.png");
    let figure_path = options.out.join("export.png");
    figure::draw(
        &figure_path,
        &figure::Figure {
            profile: &profile,
            phases: &phases,
            limits: l,
            kappa_m,
            title: &title,
            formation: final_shape.formation,
            colours: &lights
                .iter()
                .map(|light| light.at(final_shape.lit_ms))
                .collect::<Vec<_>>(),
        },
    )?;

    let (min_distance_frame, min_distance_m) = profile
        .min_distance_m
        .iter()
        .copied()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |b, (k, m)| if m < b.1 { (k, m) } else { b },
        );
    let json_path = options.out.join("export.json");
    let summary = ExportSummary {
        recording: path.to_path_buf(),
        episode: episode0,
        parts: part_summaries,
        transitions,
        drones,
        keypoints: track.frames.len(),
        scale_m,
        kappa_m,
        altitude_offset_m: offset,
        altitude_range_m: [
            profile
                .altitude_min_m
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            top,
        ],
        period_ms: show_period_ms,
        duration_s: milli(track.duration_s()),
        auto_timed: options.duration_s.is_none(),
        phases,
        curve,
        min_distance_m,
        min_distance_frame,
        checks,
        takeoff,
        hold,
        landing,
        profile,
        lights: match options.lights {
            LightDesign::White => "white".into(),
            LightDesign::Height => "height".into(),
            LightDesign::Solid([r, g, b]) => format!("#{r:02x}{g:02x}{b:02x}"),
        },
        notes,
        files: {
            files.extend([figure_path, json_path.clone()]);
            files
        },
        ok,
    };
    let text = serde_json::to_string_pretty(&summary).expect("the summary serialises");
    std::fs::write(&json_path, text).map_err(|e| ExportError::Output {
        path: json_path,
        message: e.to_string(),
    })?;
    Ok(summary)
}

/// Where the show flies each recorded part: the frames `first..=last` of its recording, and,
/// with a hold, the braking stretch from frame `hold` on.
#[derive(Debug, Clone)]
struct Span {
    first: usize,
    last: usize,
    hold: Option<usize>,
    /// Which of the part's drones each physical drone flies (`None`: drone i flies drone i,
    /// as in the first part).
    order: Option<Vec<usize>>,
}

/// The flights put around and between the recorded parts: a take-off before the first, a
/// hold of each, a transition from each to the next, a landing after the last.
struct Flights {
    /// From the ground grid to the first part's frame `first`, and its hover height (m).
    takeoff: Option<(Frames, f64)>,
    /// Each part's span, in show order.
    spans: Vec<Span>,
    /// From part p's frame `last` to part p + 1's frame `first`, in physical drone order.
    transitions: Vec<Flight>,
    /// From the last part's frame `last` to the ground grid, and its hover height (m).
    landing: Option<(Frames, f64)>,
}

/// A transition between two parts, both formations included.
struct Flight {
    /// Its keypoints as played (mm).
    played: Frames,
    /// What the `.skyc` must read back as: the recorded positions for a recorded flight, the
    /// keypoints played for a flown one.
    expected: Frames,
    /// The navigator's recorded flight, or the export's own.
    source: TransitionSource,
    /// Why the export flew it where the recorded one was asked for.
    flown_because: Option<String>,
}

impl Flights {
    /// Plans the flights `options` asks for: a take-off to the first part's first frame
    /// without pairs closer than κ; a hold of each part's last such frame, and from it a
    /// transition to the next part's first (its drones paired with the physical drones by the
    /// least total squared distance) or, after the last part, a landing (on the take-off's
    /// grid, when both). Where the next part keeps its recorded flight (`arrivals`, lifted), the
    /// transition plays it instead, from the part's last frame to the next one's first, drone
    /// for drone. Each part after the first is reordered into physical drone order.
    fn plan(
        parts: &[Part],
        recorded: &mut [Track],
        lifted: &mut [Frames],
        arrivals: &mut [Frames],
        kappa_m: f64,
        options: &ExportOptions,
        bar: &indicatif::ProgressBar,
    ) -> Result<Self, ExportError> {
        let mut flights = Self {
            takeoff: None,
            spans: recorded
                .iter()
                .map(|t| Span {
                    first: 0,
                    last: t.frames.len() - 1,
                    hold: None,
                    order: None,
                })
                .collect(),
            transitions: Vec::new(),
            landing: None,
        };
        if !(options.takeoff || options.landing || options.holds_any() || parts.len() > 1) {
            return Ok(flights);
        }
        // The flights step at the first recorded show's own period (at least 0.1 s, so that a
        // short --duration does not make them crawl).
        let mut alone = recorded[0].clone();
        let whole = TimedPhase {
            segments: 0..alone.segment_ms.len(),
            pace: Pace::Even,
        };
        Timing::of(&mut alone, options, std::slice::from_ref(&whole));
        let dt = alone.segment_s(0).max(0.1);
        let no_formation = |p: usize, which: &str| {
            input(
                &parts[p].path,
                format!(
                    "no frame of episode {} is free of pairs closer than κ = {kappa_m:.2} m: \
                     there is no formation to {which}",
                    parts[p].episode
                ),
            )
        };
        let fly = |way: Ground<'_>, track: &Track, from, centre| {
            fly_ground(way, track, from, options, kappa_m, dt, centre)
        };
        let mut centre = None;
        if options.takeoff {
            let n = recorded[0].frames.len();
            let (k, closest) = clear_frame(&recorded[0], kappa_m, 0..n)
                .ok_or_else(|| no_formation(0, "take off to"))?;
            let from = Formation {
                k,
                closest,
                arriving: false,
            };
            bar.set_message("flying the take-off");
            let (frames, c, hover_m) = fly(Ground::TakeOff, &recorded[0], from, None)?;
            (flights.spans[0].first, flights.takeoff, centre) =
                (k, Some((frames, hover_m)), Some(c));
        }
        for p in 0..parts.len() {
            let next = p + 1 < parts.len();
            let holding = options.hold_of(p) > 0.0;
            if !(next || options.landing || holding) {
                continue;
            }
            let n = recorded[p].frames.len();
            let leave = if next {
                "fly on from"
            } else if options.landing {
                "land from"
            } else {
                "hold"
            };
            // A recorded flight leaves the last frame (checked clear with it); a flown one the
            // last frame without pairs closer than κ.
            let playing = next && matches!(parts[p + 1].approach, Approach::Recorded(_));
            let (k, closest) = if playing {
                (n - 1, f64::INFINITY)
            } else {
                clear_frame(&recorded[p], kappa_m, (0..n).rev())
                    .ok_or_else(|| no_formation(p, leave))?
            };
            let span = &mut flights.spans[p];
            span.last = k;
            if holding {
                span.hold = Some(k.saturating_sub(BRAKING_SEGMENTS).max(span.first));
            }
            if playing {
                flights.transitions.push(Self::play(
                    p,
                    &flights.spans[p],
                    recorded,
                    lifted,
                    arrivals,
                ));
                flights.spans[p + 1].first = 0;
                flights.spans[p + 1].order = flights.spans[p].order.clone();
                continue;
            }
            // After a hold the drones set off at rest.
            let from = Formation {
                k,
                closest,
                arriving: !holding,
            };
            if next {
                let m = recorded[p + 1].frames.len();
                let (j, closest_next) = clear_frame(&recorded[p + 1], kappa_m, 0..m)
                    .ok_or_else(|| no_formation(p + 1, "fly to"))?;
                // Pair the next part's drones with the physical drones, where they are, and
                // put that part in physical order.
                let here: Vec<[f32; 3]> = recorded[p].frames[k]
                    .iter()
                    .map(|q| q.map(|c| c as f32))
                    .collect();
                let there: Vec<[f32; 3]> = recorded[p + 1].frames[j]
                    .iter()
                    .map(|q| q.map(|c| c as f32))
                    .collect();
                let order =
                    genswarms_common::assign::optimal_assignment(&here, &there).map_err(|e| {
                        ExportError::Flight {
                            phase: "transition",
                            message: format!("pairing the drones with part {}'s: {e}", p + 2),
                        }
                    })?;
                permute(&mut recorded[p + 1].frames, &order);
                permute(lifted[p + 1].as_mut_slice(), &order);
                flights.spans[p + 1].first = j;
                flights.spans[p + 1].order = Some(order);
                let from = Formation {
                    closest: closest.min(closest_next),
                    ..from
                };
                let goals = recorded[p + 1].frames[j].clone();
                bar.set_message(format!("flying transition {}", p + 1));
                let (frames, _, _) = fly(Ground::Between(&goals), &recorded[p], from, None)?;
                let flown_because = match &parts[p + 1].approach {
                    Approach::Flown(why) => why.clone(),
                    Approach::Recorded(_) => None,
                };
                flights.transitions.push(Flight {
                    expected: frames.clone(),
                    played: frames,
                    source: TransitionSource::Flown,
                    flown_because,
                });
            } else if options.landing {
                bar.set_message("flying the landing");
                let (frames, _, hover_m) = fly(Ground::Land, &recorded[p], from, centre)?;
                flights.landing = Some((frames, hover_m));
            }
        }
        Ok(flights)
    }

    /// Part p + 1's recorded flight from part p's last frame (`span`) to its own first, with
    /// the next part and the flight put in part p's physical drone order: the navigator's
    /// drone i flew on as drone i.
    fn play(
        p: usize,
        span: &Span,
        recorded: &mut [Track],
        lifted: &mut [Frames],
        arrivals: &mut [Frames],
    ) -> Flight {
        if let Some(order) = &span.order {
            permute(&mut recorded[p + 1].frames, order);
            permute(lifted[p + 1].as_mut_slice(), order);
            permute(arrivals[p + 1].as_mut_slice(), order);
        }
        let expected: Frames = std::iter::once(&lifted[p][span.last])
            .chain(&arrivals[p + 1])
            .chain(lifted[p + 1].first())
            .cloned()
            .collect();
        let played = expected
            .iter()
            .map(|f| f.iter().map(|q| q.map(milli)).collect())
            .collect();
        Flight {
            played,
            expected,
            source: TransitionSource::Recorded,
            flown_because: None,
        }
    }

    /// The show's keypoints: the take-off up to the first part's frame `first`; each part's
    /// frames to `last` (with a hold, the last few of them its braking stretch, and then `last`
    /// again at the end of the still segment), then the transition to the next part; the
    /// landing after the last; what the `.skyc` must read back as (`lifted` for the recorded
    /// frames); and each phase (with its part) and its first and last keypoint.
    fn assemble(&self, recorded: &[Track], lifted: &[Frames]) -> (Frames, Frames, Vec<PhaseSpan>) {
        let mut frames = Vec::new();
        let mut expected = Vec::new();
        let mut phases = Vec::new();
        if let Some((f, _)) = &self.takeoff {
            phases.push((PhaseName::Takeoff, 0, [0, f.len() - 1]));
            frames.extend(f[..f.len() - 1].iter().cloned());
            expected.extend(f[..f.len() - 1].iter().cloned());
        }
        for (p, span) in self.spans.iter().enumerate() {
            let shown = span.first..=span.last;
            let show_start = frames.len();
            frames.extend(recorded[p].frames[shown.clone()].iter().cloned());
            expected.extend(lifted[p][shown].iter().cloned());
            let show_end = frames.len() - 1 - span.hold.map_or(0, |from| span.last - from);
            phases.push((PhaseName::Show, p, [show_start, show_end]));
            if span.hold.is_some() {
                frames.push(recorded[p].frames[span.last].clone());
                expected.push(lifted[p][span.last].clone());
                phases.push((PhaseName::Hold, p, [show_end, frames.len() - 1]));
            }
            if let Some(t) = self.transitions.get(p) {
                // Its last frame is the next part's first.
                let start = frames.len() - 1;
                let inner = 1..t.played.len() - 1;
                frames.extend(t.played[inner.clone()].iter().cloned());
                expected.extend(t.expected[inner].iter().cloned());
                phases.push((PhaseName::Transition, p, [start, frames.len()]));
            }
        }
        if let Some((f, _)) = &self.landing {
            let start = frames.len() - 1;
            frames.extend(f[1..].iter().cloned());
            expected.extend(f[1..].iter().cloned());
            let part = self.spans.len() - 1;
            phases.push((PhaseName::Landing, part, [start, frames.len() - 1]));
        }
        (frames, expected, phases)
    }
}

/// The phase `name` of recorded part `part`, if the show has one.
fn phase_of(phases: &[Phase], name: PhaseName, part: usize) -> Option<&Phase> {
    phases.iter().find(|p| p.name == name && p.part == part)
}

/// A phase as assembled: which, the part it belongs to, and its first and last keypoint.
type PhaseSpan = (PhaseName, usize, [usize; 2]);

/// Reorders every frame so that drone i takes the place of drone `order[i]`.
fn permute<T: Clone>(frames: &mut [Vec<T>], order: &[usize]) {
    for f in frames {
        *f = order.iter().map(|&j| f[j].clone()).collect();
    }
}

/// The played curves of a track: Hermite velocities, the Crazyswarm pieces' accelerations
/// (when asked) and each segment's extremes (m/s, m/s²), at the durations `of` gives it.
struct Timing {
    velocities: Vec<Vec<[f64; 3]>>,
    accelerations: Option<Vec<Vec<[f64; 3]>>>,
    segments: Vec<CurveExtremes>,
}

impl Timing {
    /// Measures the curves of `track` at its durations.
    fn measure(track: &Track, crazyswarm: bool) -> Self {
        let velocities = track.velocities();
        let mut segments = segment_extremes(track, &velocities);
        let accelerations = crazyswarm.then(|| crazyswarm::frame_accelerations(track));
        if let Some(a) = &accelerations {
            let pieces = crazyswarm::segment_extremes(track, &velocities, a);
            for (e, p) in segments.iter_mut().zip(&pieces) {
                *e = e.max(p);
            }
        }
        Self {
            velocities,
            accelerations,
            segments,
        }
    }

    /// Times `track`: each of `phases` at its shortest pace that keeps the limits
    /// ([`time_phases`]), or the whole track at `--duration`'s one period; and measures it.
    fn of(track: &mut Track, options: &ExportOptions, phases: &[TimedPhase]) -> Self {
        match options.duration_s {
            Some(d) => {
                let ms = (d * 1000.0 / track.segment_ms.len() as f64).round() as u64;
                track.segment_ms.fill(ms.max(1));
            }
            None => {
                time_phases(track, phases, &options.limits, |t| {
                    Self::measure(t, options.crazyswarm).segments
                });
            }
        }
        Self::measure(track, options.crazyswarm)
    }
}

/// The distance of `points`' closest pair (m), reusing `nn` and `d` between calls.
fn closest_pair(
    nn: &mut NearestNeighbours,
    d: &mut Vec<f32>,
    points: impl Iterator<Item = [f64; 3]>,
) -> f64 {
    let points: Vec<[f32; 3]> = points.map(|p| p.map(|c| c as f32)).collect();
    nearest_distances(nn, &points, d);
    f64::from(d.iter().copied().fold(f32::INFINITY, f32::min))
}

/// The first of `frames` (keypoint indices, in the order to try) whose closest pair is at
/// least `kappa_m` apart, and that pair's distance.
fn clear_frame(
    track: &Track,
    kappa_m: f64,
    mut frames: impl Iterator<Item = usize>,
) -> Option<(usize, f64)> {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    frames.find_map(|k| {
        let closest = closest_pair(&mut nn, &mut d, track.frames[k].iter().copied());
        (closest >= kappa_m).then_some((k, closest))
    })
}

/// Recorded segments before a held formation that brake onto it, each as slow as it needs: a
/// drone arriving at speed stops over a few frames rather than within one.
const BRAKING_SEGMENTS: usize = 5;

/// Share of the acceleration limit the take-off's preferred velocities use; ORCA's
/// corrections take the rest.
const TAKEOFF_ACCEL_SHARE: f64 = 0.5;

/// Which way a flight goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ground<'a> {
    /// From the grid up to the formation.
    TakeOff,
    /// From the formation down to the grid.
    Land,
    /// From the formation to the next part's (these goals, drone by drone).
    Between(&'a [[f64; 3]]),
}

/// The recorded formation a flight starts or ends at.
#[derive(Debug, Clone, Copy)]
struct Formation {
    /// Its frame.
    k: usize,
    /// Its closest pair's distance (m).
    closest: f64,
    /// Whether a flight leaving it sets off at the velocities the recording arrives with
    /// (else at rest).
    arriving: bool,
}

/// A flight between a ground grid at altitude 0 (centred at `centre`, or under the formation)
/// and the recorded formation `from`, or from it to the next part's, one step per `dt`,
/// keeping drones κ apart, at the slowest vertical or horizontal speed limit. Returns
/// millimetre keypoints in flight order, the formations exactly at its ends, the grid's
/// centre and the hover height flown.
fn fly_ground(
    way: Ground<'_>,
    recorded: &Track,
    from: Formation,
    options: &ExportOptions,
    kappa_m: f64,
    dt: f64,
    centre: Option<[f64; 2]>,
) -> Result<(Frames, [f64; 2], f64), ExportError> {
    let Formation {
        k,
        closest,
        arriving,
    } = from;
    let (l, spacing_m) = (&options.limits, options.ground_spacing_m);
    let formation = &recorded.frames[k];
    let max_speed = l.max_speed_xy.min(l.max_speed_z_up).min(l.max_speed_z_down);
    let goals = match way {
        Ground::Between(goals) => goals,
        Ground::TakeOff | Ground::Land => &[],
    };
    let top = formation
        .iter()
        .chain(goals)
        .map(|p| p[2])
        .fold(0.0f64, f64::max);
    // ORCA lets a pair in contact come slightly closer than 2·radius, and its corrections
    // change velocities faster than the preferred velocities do: keep margins on both. The
    // drones are kept 15 % beyond κ, or at the warning distance, but no farther apart than
    // the goals' closest pair (at least κ) allows, or 90 % of the grid's spacing: drones
    // settling onto a grid that only just holds them jam, and push one another down.
    let o = GroundOptions {
        spacing_m: spacing_m as f32,
        ground_z: 0.0,
        centre_xy: centre,
        hover_m: options.hover_m as f32,
        radius_m: ((1.15 * kappa_m)
            .max(l.warn_distance_m)
            .min(0.99 * closest)
            .min(0.9 * spacing_m)
            / 2.0) as f32,
        max_speed: max_speed as f32,
        max_accel: (TAKEOFF_ACCEL_SHARE * l.max_accel) as f32,
        dt: dt as f32,
        // Ten times the straight climb, and at least ten minutes.
        max_steps: ((10.0 * top / max_speed).max(600.0) / dt).ceil() as usize,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let formation32: Vec<[f32; 3]> = formation.iter().map(|p| p.map(|c| c as f32)).collect();
    let velocities: Vec<[f32; 3]> = match k.checked_sub(1).filter(|_| arriving) {
        Some(j) => (0..formation.len())
            .map(|i| sub(formation[i], recorded.frames[j][i]).map(|c| (c / dt) as f32))
            .collect(),
        None => Vec::new(),
    };
    let goals32: Vec<[f32; 3]> = goals.iter().map(|p| p.map(|c| c as f32)).collect();
    let (flight, phase) = match way {
        Ground::TakeOff => (ground::take_off(&formation32, &o), "take-off"),
        Ground::Land => (ground::land(&formation32, &velocities, &o), "landing"),
        Ground::Between(_) => (
            ground::between(&formation32, &velocities, &goals32, &o),
            "transition",
        ),
    };
    if !flight.arrived {
        let to = match way {
            Ground::TakeOff => "the formation",
            Ground::Land => "the ground",
            Ground::Between(_) => "the next formation",
        };
        return Err(ExportError::Flight {
            phase,
            message: format!(
                "{} of {} drones had not reached {to} after {} steps of {dt:.3} s",
                flight.stragglers,
                formation.len(),
                o.max_steps
            ),
        });
    }
    let mut frames: Frames = flight
        .frames
        .iter()
        .map(|f| f.iter().map(|p| p.map(|c| milli(f64::from(c)))).collect())
        .collect();
    // The formations exactly, where the recorded shows meet the flight.
    let last = frames.len() - 1;
    match way {
        Ground::TakeOff => frames[last] = formation.to_vec(),
        Ground::Land => frames[0] = formation.to_vec(),
        Ground::Between(goals) => {
            frames[0] = formation.to_vec();
            frames[last] = goals.to_vec();
        }
    }
    Ok((frames, flight.centre_xy, f64::from(flight.hover_m)))
}

fn input(path: &Path, message: String) -> ExportError {
    ExportError::Input {
        path: path.to_path_buf(),
        message,
    }
}

/// One recorded episode of the show, read and checked.
struct Part {
    /// The recording.
    path: PathBuf,
    /// The episode.
    episode: u64,
    /// The config the recording was made with.
    config: ShowConfig,
    /// Its frames (m, Z up), as recorded.
    frames: Vec<Vec<[f32; 3]>>,
    /// How the show reaches it from the part before it.
    approach: Approach,
}

/// How the show reaches a part from the one before it.
#[derive(Debug, Clone)]
enum Approach {
    /// The navigator's recorded flight into the episode (transition mode's frames, m, Z up),
    /// which starts from the last frame of the part before it and ends at this part's first.
    Recorded(Vec<Vec<[f32; 3]>>),
    /// A flight of the export's own, and why not the recorded one (`None`: `--transitions
    /// flown` asked for it).
    Flown(Option<String>),
}

impl Part {
    /// Reads the chosen episodes of the recording at `path`, one part each, in order. A part
    /// keeps the recorded flight into it when `transitions` asks for it and its episode follows
    /// the part before it in the recording.
    fn read(
        path: &Path,
        episodes: &Episodes,
        transitions: TransitionSource,
    ) -> Result<Vec<Self>, ExportError> {
        // Only the chosen episodes keep their frames.
        let mut rec = read_recording_keeping(path, |index, episode| match episodes {
            Episodes::First => index == 0,
            Episodes::These(list) => list.contains(&episode),
            Episodes::All => true,
        })?;
        let config = ShowConfig::from_toml(
            rec.metadata.get("config_toml").map_or("", String::as_str),
            path,
        )
        .map_err(|e| input(path, format!("no usable show config in the metadata ({e})")))?;
        let chosen: Vec<Option<u64>> = match episodes {
            Episodes::First => vec![None],
            Episodes::These(list) => list.iter().copied().map(Some).collect(),
            Episodes::All => rec.episodes.iter().map(|e| Some(e.episode)).collect(),
        };
        let mut at = Vec::with_capacity(chosen.len());
        for e in chosen {
            let episode = whole_episode(path, &rec, &config, e)?.episode;
            let index = rec
                .episodes
                .iter()
                .position(|x| x.episode == episode)
                .expect("whole_episode found it");
            at.push((episode, index));
        }
        // Each episode's frames move out of the recording (which is dropped), on their first
        // use; an episode chosen twice is copied.
        let mut parts: Vec<Self> = Vec::with_capacity(at.len());
        for (n, &(episode, index)) in at.iter().enumerate() {
            let frames = match at[..n].iter().position(|&(_, i)| i == index) {
                Some(earlier) => parts[earlier].frames.clone(),
                None => std::mem::take(&mut rec.episodes[index].frames),
            };
            let approach = match (n.checked_sub(1).map(|m| at[m]), transitions) {
                (_, TransitionSource::Flown) => Approach::Flown(None),
                (None, _) => {
                    Approach::Flown(Some("the episodes are from different recordings".into()))
                }
                (Some((before, i)), _) if i + 1 != index => Approach::Flown(Some(format!(
                    "episode {episode} does not follow episode {before} in the recording"
                ))),
                (Some(_), _) if rec.episodes[index].transition.is_empty() => {
                    Approach::Flown(Some(format!(
                        "the recording holds no flight into episode {episode} (it was not flown \
                         in transition mode)"
                    )))
                }
                // Cloned: an episode chosen twice may follow the same episode twice.
                (Some(_), _) => Approach::Recorded(rec.episodes[index].transition.clone()),
            };
            parts.push(Self {
                path: path.to_path_buf(),
                episode,
                frames,
                config: config.clone(),
                approach,
            });
        }
        Ok(parts)
    }

    /// What it shows: its episode's category, or the target flight.
    fn subject(&self) -> &str {
        self.config
            .field
            .category_of(self.episode)
            .unwrap_or("target flight")
    }
}

/// The episode asked for (default: the first), if it is a whole flight of finite positions
/// that a `.skyc` can hold.
fn whole_episode<'a>(
    path: &Path,
    rec: &'a Recording,
    config: &ShowConfig,
    episode: Option<u64>,
) -> Result<&'a EpisodeFrames, ExportError> {
    let ep = match episode {
        None => &rec.episodes[0],
        Some(e) => rec
            .episodes
            .iter()
            .find(|x| x.episode == e)
            .ok_or_else(|| {
                let have: Vec<String> =
                    rec.episodes.iter().map(|x| x.episode.to_string()).collect();
                input(
                    path,
                    format!("no episode {e} (it holds {})", have.join(", ")),
                )
            })?,
    };
    let expected = config.steps as usize + 1;
    if ep.frames.len() != expected {
        let cut = if rec.truncated {
            " (the recording was cut short)"
        } else {
            ""
        };
        return Err(input(
            path,
            format!(
                "episode {} has {} of its {expected} frames{cut}: only a whole flight is exported",
                ep.episode,
                ep.frames.len()
            ),
        ));
    }
    let drones = ep.frames[0].len();
    if drones > skyc::MAX_DRONES {
        return Err(input(
            path,
            format!(
                "{drones} drones: a .skyc show holds at most {} (the Skybrush loader's limit)",
                skyc::MAX_DRONES
            ),
        ));
    }
    if let Some((k, fault)) = ep
        .frames
        .iter()
        .enumerate()
        .find_map(|(k, f)| frame_fault(f, drones).map(|fault| (k, fault)))
    {
        return Err(input(path, format!("frame {k} {fault}")));
    }
    Ok(ep)
}

/// What keeps a recorded frame out of a show: fewer or more than `drones` drones, or a
/// position that is not finite.
fn frame_fault(f: &[[f32; 3]], drones: usize) -> Option<String> {
    if f.len() != drones {
        return Some(format!("has {} of {drones} drones", f.len()));
    }
    let i = f.iter().position(|p| p.iter().any(|c| !c.is_finite()))?;
    Some(format!("has drone {i} at {:?}, not finite", f[i]))
}

fn lowest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min)
}

fn highest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
}

/// Every part's recorded frames scaled to `scale_m` metres per model unit and lifted, all by
/// one height, so that the lowest drone of the whole show is at `min_altitude_m`; returns them
/// and the height added.
fn place(parts: &[Part], scale_m: f64, min_altitude_m: f64) -> (Vec<Frames>, Vec<Frames>, f64) {
    let scaled = |part: &Part, frames: &[Vec<[f32; 3]>]| -> Frames {
        let factor = scale_m / f64::from(part.config.metrics.scale_m);
        frames
            .iter()
            .map(|f| f.iter().map(|p| p.map(|c| f64::from(c) * factor)).collect())
            .collect()
    };
    let mut out: Vec<Frames> = parts.iter().map(|p| scaled(p, &p.frames)).collect();
    // Each part's recorded flight into it (empty where the export flies its own).
    let mut flights: Vec<Frames> = parts
        .iter()
        .map(|p| match &p.approach {
            Approach::Recorded(flight) => scaled(p, flight),
            Approach::Flown(_) => Vec::new(),
        })
        .collect();
    let low = out
        .iter()
        .chain(&flights)
        .flatten()
        .map(|f| lowest(f))
        .fold(f64::INFINITY, f64::min);
    let offset = min_altitude_m - low;
    for p in out.iter_mut().chain(&mut flights).flatten().flatten() {
        p[2] += offset;
    }
    (out, flights, offset)
}

/// Keeps each part's recorded flight where the export can play it: every frame holds every
/// drone at a finite position, and no frame of it, nor either formation it joins, has a pair
/// closer than κ at the show's scale. Elsewhere the export flies its own, and says why.
fn check_recorded_flights(parts: &mut [Part], scale_m: f64, kappa_m: f64) {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    for p in 1..parts.len() {
        let (before, rest) = parts.split_at_mut(p);
        let part = &mut rest[0];
        let Approach::Recorded(flight) = &part.approach else {
            continue;
        };
        let factor = scale_m / f64::from(part.config.metrics.scale_m);
        let from = before[p - 1]
            .frames
            .last()
            .expect("a part is a whole episode");
        let drones = from.len();
        let keypoints = flight.len() + 2;
        let frames = std::iter::once(from)
            .chain(flight)
            .chain(part.frames.first());
        let why = frames.enumerate().find_map(|(j, f)| {
            if let Some(fault) = frame_fault(f, drones) {
                return Some(format!("{fault} at its keypoint {j}"));
            }
            let scaled = f.iter().map(|q| q.map(|c| f64::from(c) * factor));
            let closest = closest_pair(&mut nn, &mut d, scaled);
            (closest < kappa_m).then(|| {
                format!(
                    "brings a pair to {closest:.2} m, closer than κ = {kappa_m:.2} m, at its \
                     keypoint {j} of {keypoints}"
                )
            })
        });
        if let Some(why) = why {
            part.approach = Approach::Flown(Some(format!("the recorded flight {why}")));
        }
    }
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
    profile: &Profile,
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

/// Writes a ZIP through a temporary file renamed into place, so a failed export leaves no
/// half-written archive under the final name.
fn write_zip(
    path: &Path,
    write: impl FnOnce(BufWriter<File>) -> zip::result::ZipResult<()>,
) -> Result<(), ExportError> {
    let output = |message: String| ExportError::Output {
        path: path.to_path_buf(),
        message,
    };
    let tmp = path.with_extension("partial");
    let file = File::create(&tmp).map_err(|e| output(e.to_string()))?;
    write(BufWriter::new(file)).map_err(|e| output(e.to_string()))?;
    std::fs::rename(&tmp, path).map_err(|e| output(e.to_string()))
}

/// Reads the written `.skyc` with the format's checker and compares its keypoints with
/// `expected` (the recording as scaled and lifted, and the flights): same drones, times
/// `times_ms`, positions within 1 mm (show-formats.md §3.5, rule 5).
fn round_trip(
    path: &Path,
    expected: &[Vec<[f64; 3]>],
    times_ms: &[u64],
) -> Result<(), ExportError> {
    let fail = |message: String| ExportError::Output {
        path: path.to_path_buf(),
        message: format!("does not read back: {message}"),
    };
    let contents = skyc::check_file(path).map_err(fail)?;
    let drones = expected[0].len();
    if contents.keypoints.len() != drones {
        return Err(fail(format!(
            "{} drones, not {drones}",
            contents.keypoints.len()
        )));
    }
    for (i, points) in contents.keypoints.iter().enumerate() {
        if points.len() != expected.len() {
            return Err(fail(format!("drone {i} has {} keypoints", points.len())));
        }
        for (k, (t, p)) in points.iter().enumerate() {
            let dt = (t - times_ms[k] as f64 / 1000.0).abs();
            let dp = norm(sub(*p, expected[k][i]));
            if dt > 1e-6 || dp > 1e-3 {
                return Err(fail(format!(
                    "drone {i} keypoint {k} is {dp:.4} m and {dt:.4} s from the recording"
                )));
            }
        }
    }
    Ok(())
}

/// The one-screen text of a summary.
pub fn render(s: &ExportSummary) -> String {
    let phases: Vec<String> = s
        .phases
        .iter()
        .map(|p| match (p.segment_ms, &s.parts[p.part].hold) {
            (_, Some(h)) if p.name == PhaseName::Hold => format!(
                "{} {:.1} s ({:.1} s braking over {} recorded segments, {:.1} s still)",
                p.label, p.duration_s, h.braking_s, h.braking_segments, h.still_s
            ),
            ([a, b], _) if a == b => {
                format!("{} {:.1} s every {a} ms", p.label, p.duration_s)
            }
            ([a, b], _) => format!("{} {:.1} s in steps of {a}–{b} ms", p.label, p.duration_s),
        })
        .collect();
    let mut out = format!(
        "monitor export: {} drones, {} keypoints, {:.1} s ({}{}), scale {:.3} m/unit, κ {:.2} m \
         — {}\n",
        s.drones,
        s.keypoints,
        s.duration_s,
        phases.join(", "),
        if s.auto_timed {
            ": the shortest that keep the limits"
        } else {
            ": as asked"
        },
        s.scale_m,
        s.kappa_m,
        if s.ok { "OK" } else { "FAILED" }
    );
    for c in &s.checks {
        let mark = match (c.ok, c.level) {
            (true, _) => "ok  ",
            (false, Level::Warning) => "warn",
            (false, Level::Error) => "FAIL",
        };
        let rel = if c.kind == "max" { "≤" } else { "≥" };
        out.push_str(&format!(
            "  {mark} {:<32} {:>9.3} {} {rel} {:.3}{}\n",
            c.name,
            c.value,
            c.unit,
            c.limit,
            if c.detail.is_empty() {
                String::new()
            } else {
                format!("  ({})", c.detail)
            }
        ));
    }
    out.push_str(&format!(
        "  altitude {:.1}–{:.1} m (lifted {:+.1} m); closest pair {:.3} m at frame {}\n",
        s.altitude_range_m[0],
        s.altitude_range_m[1],
        s.altitude_offset_m,
        s.min_distance_m,
        s.min_distance_frame
    ));
    for n in &s.notes {
        out.push_str(&format!("  note: {n}\n"));
    }
    for f in &s.files {
        out.push_str(&format!("  wrote {}\n", f.display()));
    }
    out
}

#[cfg(test)]
mod tests;
