//! Stage 4, time: every keypoint of the show timed in whole milliseconds, each phase at its
//! own pace (the recorded show at one period, the flights step by step, a hold braking onto its
//! formation), the shortest that keeps the speed and acceleration limits (or `--duration`'s one
//! period); and the curves played through the keypoints, measured.

use super::place::Placed;
use super::plan::Flights;
use super::summary::{Phase, PhaseName};
use super::{
    CurveExtremes, ExportOptions, Frames, Pace, TimedPhase, Track, crazyswarm, segment_extremes,
    time_phases,
};

/// The show as timed.
pub(super) struct Timed {
    /// Every keypoint (mm) and segment duration.
    pub(super) track: Track,
    /// What the `.skyc` must read back as.
    pub(super) expected: Frames,
    /// Its phases, in order.
    pub(super) phases: Vec<Phase>,
    /// The curves played through the keypoints.
    pub(super) curves: Curves,
    /// Each keypoint's time (ms).
    pub(super) times_ms: Vec<u64>,
}

/// Assembles the keypoints of `flights` around the placed parts and times them.
pub(super) fn time_show(
    flights: &Flights,
    placed: &Placed,
    parts: usize,
    options: &ExportOptions,
    bar: &indicatif::ProgressBar,
) -> Timed {
    let (frames, expected, phase_keypoints) = flights.assemble(&placed.recorded, &placed.lifted);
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
    bar.set_message(format!(
        "timing {} keypoints to the limits",
        track.frames.len()
    ));
    let curves = Curves::of(&mut track, options, &timed);
    let times_ms = track.times_ms();
    let phases: Vec<Phase> = phase_keypoints
        .iter()
        .zip(&timed)
        .map(|(&(name, part, keypoints), t)| {
            let h = &track.segment_ms[t.segments.clone()];
            Phase {
                name,
                part,
                label: if parts > 1 && name != PhaseName::Takeoff && name != PhaseName::Landing {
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
    Timed {
        track,
        expected,
        phases,
        curves,
        times_ms,
    }
}

/// The phase `name` of recorded part `part`, if the show has one.
pub(super) fn phase_of(phases: &[Phase], name: PhaseName, part: usize) -> Option<&Phase> {
    phases.iter().find(|p| p.name == name && p.part == part)
}

/// The played curves of a track: Hermite velocities, the Crazyswarm pieces' accelerations
/// (when asked) and each segment's extremes (m/s, m/s²), at the durations `of` gives it.
pub(super) struct Curves {
    /// Hermite velocities per keypoint and drone (m/s).
    pub(super) velocities: Vec<Vec<[f64; 3]>>,
    /// The Crazyswarm pieces' accelerations, when asked (m/s²).
    pub(super) accelerations: Option<Vec<Vec<[f64; 3]>>>,
    /// Each segment's extremes.
    pub(super) segments: Vec<CurveExtremes>,
}

impl Curves {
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
    pub(super) fn of(track: &mut Track, options: &ExportOptions, phases: &[TimedPhase]) -> Self {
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
