//! `monitor export`: one recorded episode as files that drone-show tools load
//! (show-formats.md): a Skybrush compiled show (`show.skyc`, §3) and Skybrush Studio for
//! Blender's animation CSV ZIP (`blender.zip`, §4), with `export.json` saying how it was timed
//! and which real-show limits (§6) hold.
//!
//! A recording is already in show metres, Z up. The export optionally rescales it (metres per
//! model unit), lifts it so that the lowest drone over the whole show is at `min_altitude_m`,
//! and times it (§1): keypoint k is frame k, the frame period is the shortest whole number of
//! milliseconds at which the smooth trajectory played between the keypoints (cubic Hermite,
//! §3.3) keeps the speed and acceleration limits. Distance and altitude do not change with
//! time, so they are checked and reported, never fixed silently.

pub mod blender;
pub mod crazyswarm;
pub mod curve;
pub mod figure;
pub mod skyc;

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use genswarms_common::config::ShowConfig;
use genswarms_common::nearest::NearestNeighbours;
use genswarms_navigator::takeoff::{self, TakeoffOptions};

use crate::report::reader::{EpisodeFrames, ReadError, Recording};
use crate::report::{nearest_distances, read_recording};

pub use curve::{
    CurveExtremes, Track, curve_extremes, milli, segment_extremes, shortest_period_ms,
};
use curve::{norm, sub};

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

/// What to export and how.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The episode (default: the recording's first).
    pub episode: Option<u64>,
    /// Metres per model unit (default: the recording's `metrics.scale_m`).
    pub scale_m: Option<f64>,
    /// Altitude of the lowest drone over the whole show (m).
    pub min_altitude_m: f64,
    /// Show duration (s); default: the shortest that keeps the speed and acceleration limits.
    pub duration_s: Option<f64>,
    /// The limits checked.
    pub limits: Limits,
    /// Also write Crazyswarm2 polynomial trajectories (`crazyswarm.zip`); their pieces then
    /// time and are checked with the Bézier curves.
    pub crazyswarm: bool,
    /// Start on a ground grid of this spacing (m) and take off to the first recorded frame
    /// without pairs closer than κ.
    pub takeoff_spacing_m: Option<f64>,
    /// Output folder.
    pub out: PathBuf,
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
    /// The take-off could not reach the formation.
    #[error("take-off: {0}")]
    Takeoff(String),
    /// The figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] crate::figures::FigureError),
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
        ok: value <= limit,
        detail: String::new(),
    }
}

/// The measured values over show time, as `export.png` draws them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Profile {
    /// Keypoint times (s).
    pub time_s: Vec<f64>,
    /// Closest pair per frame (m), the segment's midpoint included.
    pub min_distance_m: Vec<f64>,
    /// Lowest drone per frame (m).
    pub altitude_min_m: Vec<f64>,
    /// Highest drone per frame (m).
    pub altitude_max_m: Vec<f64>,
    /// Largest speeds and acceleration per segment (m/s, m/s²).
    pub segments: Vec<CurveExtremes>,
}

/// The take-off put before the recorded show.
#[derive(Debug, Clone, Serialize)]
pub struct TakeoffSummary {
    /// Its keypoints, the ground grid first and the formation last (keypoint 0 of the show
    /// files up to this one).
    pub keypoints: usize,
    /// Recorded frames before the formation it flies to, which are not flown.
    pub replaced_frames: usize,
    /// Ground grid spacing (m).
    pub spacing_m: f64,
    /// Its duration (s).
    pub duration_s: f64,
}

/// What an export wrote and measured (`export.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ExportSummary {
    /// The recording.
    pub recording: PathBuf,
    /// The episode exported.
    pub episode: u64,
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
    /// Time between keypoints (ms).
    pub period_ms: u64,
    /// Show duration (s).
    pub duration_s: f64,
    /// Whether the period is the shortest that keeps the limits (no `--duration`).
    pub auto_timed: bool,
    /// Largest speeds (m/s) and acceleration (m/s²) on the played curves.
    pub curve: CurveExtremes,
    /// Smallest distance between two drones at a keypoint or a segment's midpoint (m).
    pub min_distance_m: f64,
    /// The frame of `min_distance_m` (a midpoint counts towards its segment's first frame).
    pub min_distance_frame: usize,
    /// Every limit, measured.
    pub checks: Vec<Check>,
    /// The take-off, when one was added.
    pub takeoff: Option<TakeoffSummary>,
    /// The same over show time.
    pub profile: Profile,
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
    if let Some(s) = o.takeoff_spacing_m {
        positive("--takeoff-spacing", s)?;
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

/// Exports an episode of the recording at `path`: writes `show.skyc`, `blender.zip`,
/// `export.png`, `export.json` (and `crazyswarm.zip`) into `options.out`, reads the `.skyc`
/// back with the format's checker and compares it with the recording (1 mm at every keypoint).
pub fn export(path: &Path, options: &ExportOptions) -> Result<ExportSummary, ExportError> {
    validate(options)?;
    let rec = read_recording(path)?;
    let config = ShowConfig::from_toml(
        rec.metadata.get("config_toml").map_or("", String::as_str),
        path,
    )
    .map_err(|e| input(path, format!("no usable show config in the metadata ({e})")))?;
    let episode = whole_episode(path, &rec, &config, options.episode)?;
    let drones = episode.frames[0].len();

    let recorded_scale = f64::from(config.metrics.scale_m);
    let scale_m = options.scale_m.unwrap_or(recorded_scale);
    let kappa_m = f64::from(config.metrics.kappa) * scale_m;
    let (lifted, offset) = place(
        &episode.frames,
        scale_m / recorded_scale,
        options.min_altitude_m,
    );
    // The track holds what the files store: millimetres.
    let mut track = Track {
        frames: lifted
            .iter()
            .map(|f| f.iter().map(|p| p.map(milli)).collect())
            .collect(),
        period_ms: 1,
    };
    let mut lifted = lifted;
    let l = &options.limits;
    let mut timing = Timing::of(&mut track, options);
    let mut takeoff = None;
    if let Some(spacing_m) = options.takeoff_spacing_m {
        let (first, closest) = first_clear_frame(&track, kappa_m).ok_or_else(|| {
            input(
                path,
                format!(
                    "no frame of episode {} is free of pairs closer than κ = {kappa_m:.2} m: \
                     there is no formation to take off to",
                    episode.episode
                ),
            )
        })?;
        // The flight steps at the show's period (at least 0.1 s, so that a short --duration
        // does not make it crawl).
        let dt = track.period_s().max(0.1);
        let flight = fly_takeoff(&track.frames[first], closest, spacing_m, kappa_m, dt, l)?;
        let keypoints = flight.len();
        // The take-off ends exactly on frame `first`, where the recorded show goes on.
        let show = track.frames.split_off(first);
        track.frames = flight;
        track.frames.extend(show.into_iter().skip(1));
        let show = lifted.split_off(first);
        lifted = track.frames[..keypoints].to_vec();
        lifted.extend(show.into_iter().skip(1));
        timing = Timing::of(&mut track, options);
        takeoff = Some(TakeoffSummary {
            keypoints,
            replaced_frames: first,
            spacing_m,
            duration_s: milli((keypoints - 1) as f64 * track.period_s()),
        });
    }

    let h = track.period_s();
    let Timing {
        velocities,
        accelerations,
        segments,
    } = timing;
    let profile = Profile {
        time_s: (0..track.frames.len()).map(|k| k as f64 * h).collect(),
        min_distance_m: closest_pairs(&track, &velocities),
        altitude_min_m: track.frames.iter().map(|f| lowest(f)).collect(),
        altitude_max_m: track.frames.iter().map(|f| highest(f)).collect(),
        segments: segments.iter().map(|e| e.at_period(h)).collect(),
    };
    let curve = CurveExtremes::max_of(&segments).at_period(h);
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
    let notes = vec![
        first_note,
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
    ];

    // Write, then read the show back.
    std::fs::create_dir_all(&options.out).map_err(|e| ExportError::Output {
        path: options.out.clone(),
        message: e.to_string(),
    })?;
    let title = format!(
        "genswarms: {}, episode {} of {}",
        config.field.category.as_deref().unwrap_or("target flight"),
        episode.episode,
        path.display()
    );
    let skyc_path = options.out.join("show.skyc");
    write_zip(&skyc_path, |f| {
        let takeoff_s = takeoff.as_ref().map(|t| t.duration_s);
        skyc::write(f, &track, &velocities, l, &title, takeoff_s).map(drop)
    })?;
    let blender_path = options.out.join("blender.zip");
    write_zip(&blender_path, |f| blender::write(f, &track).map(drop))?;
    let mut files = vec![skyc_path.clone(), blender_path];
    if let Some(a) = &accelerations {
        let path = options.out.join("crazyswarm.zip");
        write_zip(&path, |f| {
            crazyswarm::write(f, &track, &velocities, a).map(drop)
        })?;
        files.push(path);
    }
    round_trip(&skyc_path, &lifted, h)?;
    let figure_path = options.out.join("export.png");
    figure::draw(&figure_path, &profile, l, kappa_m, &title)?;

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
        episode: episode.episode,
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
        period_ms: track.period_ms,
        duration_s: milli(track.duration_s()),
        auto_timed: options.duration_s.is_none(),
        curve,
        min_distance_m,
        min_distance_frame,
        checks,
        takeoff,
        profile,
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

/// The played curves of a track and its period: Hermite velocities, the Crazyswarm pieces'
/// accelerations (when asked), each segment's extremes per frame; the period is the shortest
/// that keeps the limits, or `--duration`'s.
struct Timing {
    velocities: Vec<Vec<[f64; 3]>>,
    accelerations: Option<Vec<Vec<[f64; 3]>>>,
    segments: Vec<CurveExtremes>,
}

impl Timing {
    fn of(track: &mut Track, options: &ExportOptions) -> Self {
        let velocities = track.frame_velocities();
        let mut segments = segment_extremes(track, &velocities);
        let accelerations = options
            .crazyswarm
            .then(|| crazyswarm::frame_accelerations(track));
        if let Some(a) = &accelerations {
            let pieces = crazyswarm::segment_extremes(track, &velocities, a);
            for (e, p) in segments.iter_mut().zip(&pieces) {
                *e = e.max(p);
            }
        }
        track.period_ms = match options.duration_s {
            Some(d) => ((d * 1000.0 / (track.frames.len() - 1) as f64).round() as u64).max(1),
            None => shortest_period_ms(&CurveExtremes::max_of(&segments), &options.limits),
        };
        Self {
            velocities,
            accelerations,
            segments,
        }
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

/// The first frame whose closest pair (at the keypoint) is at least `kappa_m` apart, and
/// that pair's distance.
fn first_clear_frame(track: &Track, kappa_m: f64) -> Option<(usize, f64)> {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    track.frames.iter().enumerate().find_map(|(k, f)| {
        let closest = closest_pair(&mut nn, &mut d, f.iter().copied());
        (closest >= kappa_m).then_some((k, closest))
    })
}

/// Share of the acceleration limit the take-off's preferred velocities use; ORCA's
/// corrections take the rest.
const TAKEOFF_ACCEL_SHARE: f64 = 0.5;

/// A take-off from a ground grid at altitude 0 to `goals` (whose closest pair is `closest`
/// apart), one step per `dt`, keeping drones κ apart, at the slowest vertical or horizontal
/// speed limit; millimetre keypoints, the goals last.
fn fly_takeoff(
    goals: &[[f64; 3]],
    closest: f64,
    spacing_m: f64,
    kappa_m: f64,
    dt: f64,
    l: &Limits,
) -> Result<Vec<Vec<[f64; 3]>>, ExportError> {
    let max_speed = l.max_speed_xy.min(l.max_speed_z_up).min(l.max_speed_z_down);
    let top = goals.iter().map(|p| p[2]).fold(0.0f64, f64::max);
    // ORCA lets a pair in contact come slightly closer than 2·radius, and its corrections
    // change velocities faster than the preferred velocities do: keep margins on both. The
    // drones are kept 15 % beyond κ, or at the warning distance, but no farther apart than
    // the goals' closest pair (at least κ) or the ground grid allow.
    let o = TakeoffOptions {
        spacing_m: spacing_m as f32,
        ground_z: 0.0,
        radius_m: ((1.15 * kappa_m)
            .max(l.warn_distance_m)
            .min(0.99 * closest)
            .min(0.99 * spacing_m)
            / 2.0) as f32,
        max_speed: max_speed as f32,
        max_accel: (TAKEOFF_ACCEL_SHARE * l.max_accel) as f32,
        dt: dt as f32,
        // Ten times the straight climb, and at least ten minutes.
        max_steps: ((10.0 * top / max_speed).max(600.0) / dt).ceil() as usize,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let goals32: Vec<[f32; 3]> = goals.iter().map(|p| p.map(|c| c as f32)).collect();
    let flight = takeoff::plan(&goals32, &o);
    if !flight.arrived {
        return Err(ExportError::Takeoff(format!(
            "{} of {} drones had not reached the formation after {} steps of {dt:.3} s",
            flight.stragglers,
            goals.len(),
            o.max_steps
        )));
    }
    let mut frames: Vec<Vec<[f64; 3]>> = flight
        .frames
        .iter()
        .map(|f| f.iter().map(|p| p.map(|c| milli(f64::from(c)))).collect())
        .collect();
    *frames.last_mut().expect("a flight has frames") = goals.to_vec();
    Ok(frames)
}

fn input(path: &Path, message: String) -> ExportError {
    ExportError::Input {
        path: path.to_path_buf(),
        message,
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
    for (k, f) in ep.frames.iter().enumerate() {
        if f.len() != drones {
            return Err(input(
                path,
                format!("frame {k} has {} of {drones} drones", f.len()),
            ));
        }
        if let Some(i) = f.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(input(
                path,
                format!("drone {i} is not finite at frame {k}: {:?}", f[i]),
            ));
        }
    }
    Ok(ep)
}

fn lowest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min)
}

fn highest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
}

/// The recorded frames scaled by `factor` and lifted so that the lowest drone of the whole
/// show is at `min_altitude_m`; returns them and the height added.
fn place(frames: &[Vec<[f32; 3]>], factor: f64, min_altitude_m: f64) -> (Vec<Vec<[f64; 3]>>, f64) {
    let mut out: Vec<Vec<[f64; 3]>> = frames
        .iter()
        .map(|f| f.iter().map(|p| p.map(|c| f64::from(c) * factor)).collect())
        .collect();
    let offset = min_altitude_m - out.iter().map(|f| lowest(f)).fold(f64::INFINITY, f64::min);
    for p in out.iter_mut().flatten() {
        p[2] += offset;
    }
    (out, offset)
}

/// The closest pair per frame, at its keypoint and halfway along the segment that starts there.
fn closest_pairs(track: &Track, velocities: &[Vec<[f64; 3]>]) -> Vec<f64> {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    let mut out = Vec::with_capacity(track.frames.len());
    for (k, f) in track.frames.iter().enumerate() {
        let mut m = closest_pair(&mut nn, &mut d, f.iter().copied());
        if k + 1 < track.frames.len() {
            let mid = (0..track.drones()).map(|i| track.midpoint(velocities, k, i));
            m = m.min(closest_pair(&mut nn, &mut d, mid));
        }
        out.push(m);
    }
    out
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

/// Reads the written `.skyc` with the format's checker and compares its keypoints with the
/// recording as scaled and lifted: same drones, times k·period, positions within 1 mm
/// (show-formats.md §3.5, rule 5).
fn round_trip(path: &Path, lifted: &[Vec<[f64; 3]>], period_s: f64) -> Result<(), ExportError> {
    let fail = |message: String| ExportError::Output {
        path: path.to_path_buf(),
        message: format!("does not read back: {message}"),
    };
    let contents = skyc::check_file(path).map_err(fail)?;
    let drones = lifted[0].len();
    if contents.keypoints.len() != drones {
        return Err(fail(format!(
            "{} drones, not {drones}",
            contents.keypoints.len()
        )));
    }
    for (i, points) in contents.keypoints.iter().enumerate() {
        if points.len() != lifted.len() {
            return Err(fail(format!("drone {i} has {} keypoints", points.len())));
        }
        for (k, (t, p)) in points.iter().enumerate() {
            let dt = (t - k as f64 * period_s).abs();
            let dp = norm(sub(*p, lifted[k][i]));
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
    let mut out = format!(
        "monitor export: {} drones, {} keypoints every {} ms ({:.1} s{}), scale {:.3} m/unit, \
         κ {:.2} m — {}\n",
        s.drones,
        s.keypoints,
        s.period_ms,
        s.duration_s,
        if s.auto_timed {
            ", the shortest that keeps the limits"
        } else {
            ", as asked"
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
