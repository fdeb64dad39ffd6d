//! Stage 7, summarise: `export.json` (every value measured, the phases, the parts, their
//! flights and holds, what the files do not cover) and the one-screen text of `render`.

use std::ops::Range;
use std::path::PathBuf;

use serde::Serialize;

use super::check::{Check, Level, Measured};
use super::lights::LightDesign;
use super::place::Placed;
use super::plan::Flights;
use super::read::{Part, Show};
use super::time::{Timed, phase_of};
use super::write::Written;
use super::{CurveExtremes, ExportError, ExportOptions, Frames, Pace, TransitionSource, milli};

/// The measured values over show time, as `export.png` draws them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timeline {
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
pub struct GroundPhase {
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
pub struct TransitionSummary {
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
    pub transitions: Vec<TransitionSummary>,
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
    pub takeoff: Option<GroundPhase>,
    /// The hold of the last part, when one was added.
    pub hold: Option<Hold>,
    /// The landing, when one was added.
    pub landing: Option<GroundPhase>,
    /// The same over show time.
    #[serde(rename = "profile")]
    pub timeline: Timeline,
    /// The light design (`white`, `height` or a colour `#rrggbb`).
    pub lights: String,
    /// What the files do not cover.
    pub notes: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Whether every error-level check holds.
    pub ok: bool,
}

/// Sums up the export, writes `export.json` and returns it.
pub(super) fn summarise(
    show: &Show,
    placed: &Placed,
    flights: &Flights,
    timed: Timed,
    measured: Measured,
    written: Written,
    options: &ExportOptions,
) -> Result<ExportSummary, ExportError> {
    let parts = &show.parts;
    let Timed { track, phases, .. } = timed;
    let recorded = &placed.recorded;
    let (first, last) = (flights.spans[0].first, flights.spans[parts.len() - 1].last);
    let (scale_m, kappa_m) = (show.scale_m, show.kappa_m);
    let Measured {
        timeline: profile,
        curve,
        top,
        checks,
        ok,
    } = measured;
    let start = start_of(parts, flights);
    let flight = |name, f: &Option<(Frames, f64)>, replaced| {
        f.as_ref().map(|(f, hover_m)| GroundPhase {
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
    let transitions: Vec<TransitionSummary> = phases
        .iter()
        .filter(|p| p.name == PhaseName::Transition)
        .zip(&flights.transitions)
        .map(|(p, f)| TransitionSummary {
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
    let notes = notes(
        show,
        flights,
        (&takeoff, &hold, &landing),
        &transitions,
        &start,
        options.crazyswarm,
        last,
    );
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
        recording: parts[0].path.clone(),
        episode: parts[0].episode,
        parts: part_summaries,
        transitions,
        drones: show.drones,
        keypoints: track.frames.len(),
        scale_m,
        kappa_m,
        altitude_offset_m: placed.offset_m,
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
        timeline: profile,
        lights: match options.lights {
            LightDesign::White => "white".into(),
            LightDesign::Height => "height".into(),
            LightDesign::Solid([r, g, b]) => format!("#{r:02x}{g:02x}{b:02x}"),
        },
        notes,
        files: {
            let mut files = written.files;
            files.push(json_path.clone());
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

/// What the files do not cover, in words: where the show starts and ends, each transition, the
/// hold, and what the checks and the scale mean.
fn notes(
    show: &Show,
    flights: &Flights,
    (takeoff, hold, landing): (&Option<GroundPhase>, &Option<Hold>, &Option<GroundPhase>),
    transitions: &[TransitionSummary],
    start: &str,
    crazyswarm: bool,
    last: usize,
) -> Vec<String> {
    let (parts, scale_m, kappa_m) = (&show.parts, show.scale_m, show.kappa_m);
    let first_note = match takeoff {
        Some(t) => format!(
            "the show starts on a ground grid ({:.1} m spacing) and takes off with ORCA-3D \
             (drones kept κ apart) in {:.1} s to recorded frame {}, the first without pairs \
             closer than κ; the recorded frames before it are not flown",
            t.spacing_m, t.duration_s, t.replaced_frames
        ),
        None => format!(
            "frame 0 is {start}, in the air: a real show needs a take-off phase from the \
             ground to it (docs/formats.md §1); --takeoff adds one"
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
    let last_note = match landing {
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
    [Some(first_note)]
        .into_iter()
        .chain(transition_notes.map(Some))
        .chain([hold_note, Some(last_note)])
        .flatten()
        .chain([
        format!(
            "distances are checked at every keypoint and halfway along every segment; the speeds \
             and the acceleration along the whole {}",
            if crazyswarm {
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
    .collect()
}

/// What frame 0 of the show is, for the distance details and the notes.
pub(super) fn start_of(parts: &[Part], flights: &Flights) -> String {
    match (&flights.takeoff, &parts[0].config.start.path) {
        (Some(_), _) => "the ground grid".to_string(),
        (None, Some(file)) => format!("the start positions of {}", file.display()),
        (None, None) => "X_T, the generator's random initial cloud".to_string(),
    }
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
