//! The trajectory a show tool plays: one keypoint per recorded frame and cubic Bézier segments
//! between them from Hermite data (docs/formats.md §3.3), their largest speeds and
//! accelerations, and the shortest segment durations that keep the limits.

use std::ops::Range;

use serde::Serialize;

use super::Limits;

/// A flight in show coordinates: keypoints and the duration of each segment between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Positions per keypoint and drone (m, Z up).
    pub frames: Vec<Vec<[f64; 3]>>,
    /// Duration of segment k, from keypoint k to k + 1 (ms): one fewer than the keypoints.
    pub segment_ms: Vec<u64>,
}

impl Track {
    /// Keypoints `frames` every `period_ms`.
    pub fn uniform(frames: Vec<Vec<[f64; 3]>>, period_ms: u64) -> Self {
        let segment_ms = vec![period_ms; frames.len().saturating_sub(1)];
        Self { frames, segment_ms }
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.frames.first().map_or(0, Vec::len)
    }

    /// Duration of segment `k` (s).
    pub fn segment_s(&self, k: usize) -> f64 {
        self.segment_ms[k] as f64 / 1000.0
    }

    /// Time of every keypoint from the first (ms).
    pub fn times_ms(&self) -> Vec<u64> {
        std::iter::once(0)
            .chain(self.segment_ms.iter().scan(0, |t, &h| {
                *t += h;
                Some(*t)
            }))
            .collect()
    }

    /// Time from the first keypoint to the last (s).
    pub fn duration_s(&self) -> f64 {
        self.segment_ms.iter().sum::<u64>() as f64 / 1000.0
    }

    /// Whether the whole swarm stays put over segment `k` (a hold, or a tick the navigator
    /// held).
    pub fn still(&self, k: usize) -> bool {
        self.frames[k] == self.frames[k + 1]
    }

    /// Which keypoints the swarm is at rest at: those beside a [still](Self::still) segment. A
    /// curve that arrived there moving would overshoot and come back within that segment. (A
    /// drone waiting for others, as in a take-off, keeps its three-point velocity: pinned to
    /// zero, it would have to start the next phase from rest.)
    pub fn at_rest(&self) -> Vec<bool> {
        let n = self.frames.len();
        let still: Vec<bool> = (0..n.saturating_sub(1)).map(|k| self.still(k)).collect();
        (0..n)
            .map(|k| (k > 0 && still[k - 1]) || still.get(k).copied().unwrap_or(false))
            .collect()
    }

    /// Hermite velocities (m/s) per keypoint and drone: the three-point derivative, each
    /// neighbouring segment's chord velocity weighted by the other's duration,
    /// (h_k·s_{k−1} + h_{k−1}·s_k) / (h_{k−1} + h_k), exact for a quadratic flight and the
    /// central difference where the durations are equal; the chord's at the ends; zero where
    /// the swarm is [at rest](Self::at_rest).
    pub fn velocities(&self) -> Vec<Vec<[f64; 3]>> {
        let n = self.frames.len();
        let rest = self.at_rest();
        let chord = |s: usize, i: usize| {
            let h = self.segment_s(s);
            sub(self.frames[s + 1][i], self.frames[s][i]).map(|c| c / h)
        };
        (0..n)
            .map(|k| {
                (0..self.drones())
                    .map(|i| match (k > 0, k + 1 < n) {
                        _ if rest[k] => [0.0; 3],
                        (true, true) => {
                            let (h0, h1) = (self.segment_s(k - 1), self.segment_s(k));
                            let (s0, s1) = (chord(k - 1, i), chord(k, i));
                            [0, 1, 2].map(|j| (h1 * s0[j] + h0 * s1[j]) / (h0 + h1))
                        }
                        (false, true) => chord(k, i),
                        (true, false) => chord(k - 1, i),
                        (false, false) => [0.0; 3],
                    })
                    .collect()
            })
            .collect()
    }

    /// The cubic Bézier control points (m) of drone `i`'s segment from keypoint `k` to `k + 1`
    /// of duration h: c₁ = P_k + h·V_k/3 and c₂ = P_{k+1} − h·V_{k+1}/3 (docs/formats.md §3.3),
    /// rounded to the millimetre as the files store them, so that the limits are checked on
    /// the very curves a show tool plays.
    pub fn controls(&self, v: &[Vec<[f64; 3]>], k: usize, i: usize) -> ([f64; 3], [f64; 3]) {
        let third = self.segment_s(k) / 3.0;
        let c1 = add(self.frames[k][i], v[k][i].map(|c| c * third));
        let c2 = sub(self.frames[k + 1][i], v[k + 1][i].map(|c| c * third));
        (c1.map(milli), c2.map(milli))
    }

    /// Drone `i`'s position halfway along its curve from keypoint `k` to `k + 1`:
    /// B(½) = (P_k + 3c₁ + 3c₂ + P_{k+1}) / 8.
    pub fn midpoint(&self, v: &[Vec<[f64; 3]>], k: usize, i: usize) -> [f64; 3] {
        let (c1, c2) = self.controls(v, k, i);
        let (p0, p3) = (self.frames[k][i], self.frames[k + 1][i]);
        [0, 1, 2].map(|j| (p0[j] + 3.0 * c1[j] + 3.0 * c2[j] + p3[j]) / 8.0)
    }
}

/// Rounds to whole millimetres (or milliseconds): what the files store.
pub fn milli(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Largest speeds and acceleration on the played curves (m/s, m/s²; or, measured in a
/// segment's own parameter, metres per segment: they scale with its duration h as 1/h and
/// 1/h²).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CurveExtremes {
    /// Horizontal speed.
    pub speed_xy: f64,
    /// Climbing speed.
    pub speed_z_up: f64,
    /// Descending speed.
    pub speed_z_down: f64,
    /// Acceleration.
    pub accel: f64,
}

/// Points per segment at which the horizontal speed is sampled (the vertical speed's extremes
/// and the acceleration's, linear in the curve parameter, are found exactly).
const SPEED_SAMPLES: usize = 16;

/// The extremes of every drone's Hermite curves (m/s, m/s²), segment by segment.
pub fn segment_extremes(track: &Track, v: &[Vec<[f64; 3]>]) -> Vec<CurveExtremes> {
    per_segment(track, |k| {
        let mut e = CurveExtremes::default();
        // The largest squared horizontal speed: one square root per segment, not per sample.
        let mut xy2 = 0.0f64;
        for i in 0..track.drones() {
            let p0 = track.frames[k][i];
            let p3 = track.frames[k + 1][i];
            let (c1, c2) = track.controls(v, k, i);
            // B'(u) = 3[(1−u)² d0 + 2u(1−u) d1 + u² d2]
            let (d0, d1, d2) = (sub(c1, p0), sub(c2, c1), sub(p3, c2));
            let velocity = |u: f64| -> [f64; 3] {
                let (a, b, c) = ((1.0 - u) * (1.0 - u), 2.0 * u * (1.0 - u), u * u);
                [0, 1, 2].map(|j| 3.0 * (a * d0[j] + b * d1[j] + c * d2[j]))
            };
            // z'(u) is quadratic: its vertex, where its derivative 2[(d1−d0)(1−u) + (d2−d1)u]
            // vanishes, may lie inside the segment.
            let (p, q) = (d1[2] - d0[2], d2[2] - d1[2]);
            let vertex = ((p - q).abs() > 1e-15)
                .then(|| p / (p - q))
                .filter(|u| (0.0..=1.0).contains(u));
            for z in [velocity(0.0)[2], velocity(1.0)[2]]
                .into_iter()
                .chain(vertex.map(|u| velocity(u)[2]))
            {
                e.speed_z_up = e.speed_z_up.max(z);
                e.speed_z_down = e.speed_z_down.max(-z);
            }
            for s in 0..=SPEED_SAMPLES {
                let u = s as f64 / SPEED_SAMPLES as f64;
                let [x, y, _] = velocity(u);
                xy2 = xy2.max(x * x + y * y);
            }
            // B''(u) = 6[(1−u)(d1 − d0) + u(d2 − d1)]: linear, so largest at an end.
            let a0 = sub(d1, d0).map(|c| 6.0 * c);
            let a1 = sub(d2, d1).map(|c| 6.0 * c);
            e.accel = e.accel.max(norm(a0)).max(norm(a1));
        }
        e.speed_xy = xy2.sqrt();
        e.at_period(track.segment_s(k))
    })
}

/// The extremes over all segments.
pub fn curve_extremes(track: &Track, v: &[Vec<[f64; 3]>]) -> CurveExtremes {
    CurveExtremes::max_of(&segment_extremes(track, v))
}

/// `measure` of every segment of `track`, in order, on every core: each segment's curves
/// depend only on its own keypoints and their velocities.
pub(crate) fn per_segment(
    track: &Track,
    measure: impl Fn(usize) -> CurveExtremes + Sync,
) -> Vec<CurveExtremes> {
    let segments = track.frames.len().saturating_sub(1);
    par_map(segments, track.drones(), || (), |(), k| measure(k))
}

/// `f(state, i)` for i in 0..n, in order, with the items shared out over the cores in
/// contiguous runs, each run with its own `state` from `init` (buffers reused within a run).
/// `cost` (work per item, in drones) keeps small jobs on one thread, where starting threads
/// would cost more than it saves.
pub(crate) fn par_map<S, T: Send>(
    n: usize,
    cost: usize,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, usize) -> T + Sync,
) -> Vec<T> {
    let threads = genswarms_common::threads::per_core();
    let run = |range: Range<usize>| {
        let mut state = init();
        range.map(|i| f(&mut state, i)).collect::<Vec<_>>()
    };
    if threads < 2 || n.saturating_mul(cost) < 4096 {
        return run(0..n);
    }
    let chunk = n.div_ceil(threads);
    std::thread::scope(|scope| {
        let run = &run;
        let parts: Vec<_> = (0..n)
            .step_by(chunk)
            .map(|start| scope.spawn(move || run(start..(start + chunk).min(n))))
            .collect();
        parts
            .into_iter()
            .flat_map(|p| p.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

impl CurveExtremes {
    /// The largest of each value over `all`.
    pub fn max_of<'a>(all: impl IntoIterator<Item = &'a Self>) -> Self {
        all.into_iter().fold(Self::default(), |a, e| a.max(e))
    }

    /// The larger of each value.
    pub fn max(&self, o: &Self) -> Self {
        Self {
            speed_xy: self.speed_xy.max(o.speed_xy),
            speed_z_up: self.speed_z_up.max(o.speed_z_up),
            speed_z_down: self.speed_z_down.max(o.speed_z_down),
            accel: self.accel.max(o.accel),
        }
    }

    /// In SI units at period `h` (s): speeds scale as 1/h, the acceleration as 1/h².
    pub fn at_period(&self, h: f64) -> Self {
        Self {
            speed_xy: self.speed_xy / h,
            speed_z_up: self.speed_z_up / h,
            speed_z_down: self.speed_z_down / h,
            accel: self.accel / (h * h),
        }
    }
}

/// The factor by which a segment's duration must grow for extremes `e` (m/s, m/s²) to keep
/// `limits`: speeds fall as 1/h and the acceleration as 1/h², so at most 1 keeps them.
pub fn limit_ratio(e: &CurveExtremes, limits: &Limits) -> f64 {
    [
        e.speed_xy / limits.max_speed_xy,
        e.speed_z_up / limits.max_speed_z_up,
        e.speed_z_down / limits.max_speed_z_down,
        (e.accel / limits.max_accel).sqrt(),
    ]
    .into_iter()
    .fold(0.0f64, f64::max)
}

/// The shortest whole-millisecond period at which curves whose extremes are `e` at a period
/// of one second keep `limits`.
pub fn shortest_period_ms(e: &CurveExtremes, limits: &Limits) -> u64 {
    // A tiny tolerance keeps an exact whole number from rounding up through float noise.
    ((limit_ratio(e, limits) * 1000.0 - 1e-9).ceil() as u64).max(1)
}

/// How much further than its breach a free segment is slowed.
const FREE_MARGIN: f64 = 0.02;

/// Rounds of [`time_phases`] before it gives the whole track one period.
const TIMING_ROUNDS: usize = 60;

/// The most a free phase's segment may last longer than its neighbour: sudden changes of pace
/// are accelerations.
pub const NEIGHBOUR_RATIO: f64 = 1.15;

/// How a phase's segments are timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pace {
    /// One period for all its segments: a recorded show, whose frames are the flow's even
    /// steps, plays at one pace.
    Even,
    /// Each segment as short as the limits allow, neighbours within [`NEIGHBOUR_RATIO`] of
    /// each other: a planned flight, whose steps are the planner's.
    Free,
    /// Free steps, and then one last segment that keeps the duration the track gives it: a
    /// swarm braking onto its formation, and then holding it still.
    Hold,
}

/// A phase to time: a range of a track's segments and its pace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimedPhase {
    /// Its segments.
    pub segments: Range<usize>,
    /// How they are timed.
    pub pace: Pace,
}

/// How many of a phase's `segments` are timed step by step: all of a free phase's, all but a
/// hold's last.
fn free_steps(pace: Pace, segments: usize) -> usize {
    match pace {
        Pace::Hold => segments.saturating_sub(1),
        Pace::Free | Pace::Even => segments,
    }
}

/// Lengthens durations so that no segment lasts more than [`NEIGHBOUR_RATIO`] times its
/// neighbour: each becomes the largest of h_j / ratio^|k − j| over the phase.
fn smooth(h: &mut [u64]) {
    let up = |a: u64| (a as f64 / NEIGHBOUR_RATIO).ceil() as u64;
    for k in 1..h.len() {
        h[k] = h[k].max(up(h[k - 1]));
    }
    for k in (0..h.len().saturating_sub(1)).rev() {
        h[k] = h[k].max(up(h[k + 1]));
    }
}

/// Times `track` phase by phase (the phases in order, covering its segments): each segment of
/// an even phase gets the phase's shortest whole-millisecond period that keeps `limits`, each
/// of a free phase its own; `measure` returns every segment's extremes (m/s, m/s²) at a track's
/// durations, and the last measure of `track` is returned.
///
/// Each phase starts from its keypoints measured as a track of their own, at one second a
/// segment, where every segment's extremes scale exactly with its duration: an even phase
/// takes the period its worst segment needs, a free phase each segment's need, smoothed.
/// Where two phases (or two free segments) meet, a keypoint's velocity mixes both sides, so
/// the whole track is measured again, and an even phase, or a free segment, that still breaks
/// a limit is slowed, until none does; an even phase's end segment beside a free phase is
/// eased by slowing the free phase's step next to it instead. Should that not settle, the whole track gets one
/// period, where all segments scale together.
pub fn time_phases(
    track: &mut Track,
    phases: &[TimedPhase],
    limits: &Limits,
    mut measure: impl FnMut(&Track) -> Vec<CurveExtremes>,
) -> Vec<CurveExtremes> {
    for p in phases {
        let r = &p.segments;
        let alone = Track::uniform(track.frames[r.start..=r.end].to_vec(), 1000);
        let e = measure(&alone);
        let h = &mut track.segment_ms[r.clone()];
        match p.pace {
            Pace::Even => h.fill(shortest_period_ms(&CurveExtremes::max_of(&e), limits)),
            Pace::Free | Pace::Hold => {
                let steps = free_steps(p.pace, h.len());
                for (h, e) in h[..steps].iter_mut().zip(&e) {
                    *h = shortest_period_ms(e, limits);
                }
                smooth(&mut h[..steps]);
            }
        }
    }
    // A free segment is slowed a little beyond its breach: slowing it changes the velocity it
    // shares with its neighbours, and without the margin they breach by a hair in turn, round
    // after round.
    let (exact, margin) = (1.0, 1.0 + FREE_MARGIN);
    let free = |i: Option<usize>| {
        i.and_then(|i| phases.get(i))
            .is_some_and(|p| p.pace != Pace::Even)
    };
    for _ in 0..TIMING_ROUNDS {
        let e = measure(track);
        let mut settled = true;
        // Slows segment `k` when `breach` is over 1: by the breach, times `by`.
        let mut slow = |track: &mut Track, k: usize, breach: f64, by: f64| {
            if breach > 1.0 + 1e-9 {
                let ms = track.segment_ms[k];
                track.segment_ms[k] = (ms + 1).max((ms as f64 * breach * by).ceil() as u64);
                settled = false;
            }
        };
        for (i, p) in phases.iter().enumerate() {
            let r = p.segments.clone();
            if r.is_empty() {
                continue;
            }
            match p.pace {
                Pace::Even => {
                    // An end segment beside a free phase is eased from that side: a longer
                    // neighbouring step brings the shared keypoint's velocity to this
                    // phase's own, where the phase alone keeps the limits. Not before a
                    // hold: there the drones slow down to stop, and a longer step would only
                    // lower that velocity further; the phase itself slows instead.
                    let mut own = r.clone();
                    if free(i.checked_sub(1)) {
                        slow(track, r.start - 1, limit_ratio(&e[r.start], limits), margin);
                        own.start += 1;
                    }
                    let hold_next = phases.get(i + 1).is_some_and(|p| p.pace == Pace::Hold);
                    if free(Some(i + 1)) && !hold_next && own.end > own.start {
                        slow(track, r.end, limit_ratio(&e[r.end - 1], limits), margin);
                        own.end -= 1;
                    }
                    let breach = limit_ratio(&CurveExtremes::max_of(&e[own]), limits);
                    slow(track, r.start, breach, exact);
                    let ms = track.segment_ms[r.start];
                    track.segment_ms[r].fill(ms);
                }
                Pace::Free | Pace::Hold => {
                    for k in r {
                        slow(track, k, limit_ratio(&e[k], limits), margin);
                    }
                }
            }
        }
        for p in phases.iter().filter(|p| p.pace != Pace::Even) {
            let r = p.segments.clone();
            let steps = free_steps(p.pace, r.len());
            smooth(&mut track.segment_ms[r][..steps]);
        }
        if settled {
            return e;
        }
    }
    // One period: a measure at one second a segment times the whole track exactly. A hold's
    // still segment keeps its duration (its swarm is at rest at both ends).
    let held: Vec<(usize, u64)> = phases
        .iter()
        .filter(|p| p.pace == Pace::Hold && !p.segments.is_empty())
        .map(|p| (p.segments.end - 1, track.segment_ms[p.segments.end - 1]))
        .collect();
    let keep_holds = |track: &mut Track| {
        for &(k, ms) in &held {
            track.segment_ms[k] = ms;
        }
    };
    track.segment_ms.fill(1000);
    keep_holds(track);
    let at_one_second = CurveExtremes::max_of(&measure(track));
    track
        .segment_ms
        .fill(shortest_period_ms(&at_one_second, limits));
    keep_holds(track);
    measure(track)
}
