//! Stage 3, plan the flights: a take-off before the first part, a hold of each, a transition
//! from each part to the next (the export's own, or the navigator's recorded one), and a
//! landing after the last; then the show's keypoints assembled in order.

use genswarms_common::nearest::NearestNeighbours;
use genswarms_motion::ground::{self, GroundOptions};

use super::curve::sub;
use super::place::Placed;
use super::read::{Arrival, Show, input};
use super::summary::PhaseName;
use super::time::Curves;
use super::{ExportError, ExportOptions, Frames, Pace, TimedPhase, Track, TransitionSource, milli};
use crate::report::nearest_distances;

/// Where the show flies each recorded part: the frames `first..=last` of its recording, and,
/// with a hold, the braking stretch from frame `hold` on.
#[derive(Debug, Clone)]
pub(super) struct Span {
    pub(super) first: usize,
    pub(super) last: usize,
    pub(super) hold: Option<usize>,
    /// Which of the part's drones each physical drone flies (`None`: drone i flies drone i,
    /// as in the first part).
    pub(super) order: Option<Vec<usize>>,
}

/// The flights put around and between the recorded parts: a take-off before the first, a
/// hold of each, a transition from each to the next, a landing after the last.
pub(super) struct Flights {
    /// From the ground grid to the first part's frame `first`, and its hover height (m).
    pub(super) takeoff: Option<(Frames, f64)>,
    /// Each part's span, in show order.
    pub(super) spans: Vec<Span>,
    /// From part p's frame `last` to part p + 1's frame `first`, in physical drone order.
    pub(super) transitions: Vec<Flight>,
    /// From the last part's frame `last` to the ground grid, and its hover height (m).
    pub(super) landing: Option<(Frames, f64)>,
}

/// A transition between two parts, both formations included.
pub(super) struct Flight {
    /// Its keypoints as played (mm).
    pub(super) played: Frames,
    /// What the `.skyc` must read back as: the recorded positions for a recorded flight, the
    /// keypoints played for a flown one.
    pub(super) expected: Frames,
    /// The navigator's recorded flight, or the export's own.
    pub(super) source: TransitionSource,
    /// Why the export flew it where the recorded one was asked for.
    pub(super) flown_because: Option<String>,
}

impl Flights {
    /// Plans the flights `options` asks for: a take-off to the first part's first frame
    /// without pairs closer than κ; a hold of each part's last such frame, and from it a
    /// transition to the next part's first (its drones paired with the physical drones by the
    /// least total squared distance) or, after the last part, a landing (on the take-off's
    /// grid, when both). Where the next part keeps its recorded flight (`arrivals`, lifted), the
    /// transition plays it instead, from the part's last frame to the next one's first, drone
    /// for drone. Each part after the first is reordered into physical drone order.
    pub(super) fn plan(
        show: &Show,
        placed: &mut Placed,
        options: &ExportOptions,
        bar: &indicatif::ProgressBar,
    ) -> Result<Self, ExportError> {
        let (parts, kappa_m) = (&show.parts, show.kappa_m);
        let Placed {
            recorded,
            lifted,
            arrivals,
            ..
        } = placed;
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
        Curves::of(&mut alone, options, std::slice::from_ref(&whole));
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
        let fly = |way: Leg<'_>, track: &Track, from, centre| {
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
            let (frames, c, hover_m) = fly(Leg::TakeOff, &recorded[0], from, None)?;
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
            let playing = next && matches!(parts[p + 1].arrival, Arrival::Recorded(_));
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
                let (frames, _, _) = fly(Leg::ToNext(&goals), &recorded[p], from, None)?;
                let flown_because = match &parts[p + 1].arrival {
                    Arrival::Flown(why) => why.clone(),
                    Arrival::Recorded(_) => None,
                };
                flights.transitions.push(Flight {
                    expected: frames.clone(),
                    played: frames,
                    source: TransitionSource::Flown,
                    flown_because,
                });
            } else if options.landing {
                bar.set_message("flying the landing");
                let (frames, _, hover_m) = fly(Leg::Land, &recorded[p], from, centre)?;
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
    pub(super) fn assemble(
        &self,
        recorded: &[Track],
        lifted: &[Frames],
    ) -> (Frames, Frames, Vec<PhaseSpan>) {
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

/// A phase as assembled: which, the part it belongs to, and its first and last keypoint.
pub(super) type PhaseSpan = (PhaseName, usize, [usize; 2]);

/// Reorders every frame so that drone i takes the place of drone `order[i]`.
pub(super) fn permute<T: Clone>(frames: &mut [Vec<T>], order: &[usize]) {
    for f in frames {
        *f = order.iter().map(|&j| f[j].clone()).collect();
    }
}

/// The distance of `points`' closest pair (m), reusing `nn` and `d` between calls.
pub(super) fn closest_pair(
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
pub(super) fn clear_frame(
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
pub(super) const BRAKING_SEGMENTS: usize = 5;

/// Share of the acceleration limit the take-off's preferred velocities use; ORCA's
/// corrections take the rest.
const TAKEOFF_ACCEL_SHARE: f64 = 0.5;

/// Which way a flight goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Leg<'a> {
    /// From the ground grid up to the formation.
    TakeOff,
    /// From the formation down to the ground grid.
    Land,
    /// From the formation to the next part's, in the air (these goals, drone by drone).
    ToNext(&'a [[f64; 3]]),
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
    way: Leg<'_>,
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
        Leg::ToNext(goals) => goals,
        Leg::TakeOff | Leg::Land => &[],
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
        threads: genswarms_common::threads::per_core(),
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
        Leg::TakeOff => (ground::take_off(&formation32, &o), "take-off"),
        Leg::Land => (ground::land(&formation32, &velocities, &o), "landing"),
        Leg::ToNext(_) => (
            ground::to_formation(&formation32, &velocities, &goals32, &o),
            "transition",
        ),
    };
    if !flight.arrived {
        let to = match way {
            Leg::TakeOff => "the formation",
            Leg::Land => "the ground",
            Leg::ToNext(_) => "the next formation",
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
        Leg::TakeOff => frames[last] = formation.to_vec(),
        Leg::Land => frames[0] = formation.to_vec(),
        Leg::ToNext(goals) => {
            frames[0] = formation.to_vec();
            frames[last] = goals.to_vec();
        }
    }
    Ok((frames, flight.centre_xy, f64::from(flight.hover_m)))
}
