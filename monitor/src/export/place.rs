//! Stage 2, place: every part in show metres at one scale, lifted by one height so that the
//! lowest drone of the whole show is at `--min-altitude`, and as the millimetre tracks the
//! files store.

use super::read::{Arrival, Part, Show};
use super::{Frames, Track, milli};

/// The parts as placed.
pub(super) struct Placed {
    /// Each part's recorded frames, scaled and lifted (m).
    pub(super) lifted: Vec<Frames>,
    /// Each part's recorded flight into it, scaled and lifted (empty where the export flies
    /// its own).
    pub(super) arrivals: Vec<Frames>,
    /// The same frames as millimetre tracks, one keypoint a frame.
    pub(super) recorded: Vec<Track>,
    /// Height added to the recorded positions (m).
    pub(super) offset_m: f64,
}

/// Places `show`'s parts with their lowest drone at `min_altitude_m`.
pub(super) fn place(show: &Show, min_altitude_m: f64) -> Placed {
    let (lifted, arrivals, offset_m) = scaled_and_lifted(&show.parts, show.scale_m, min_altitude_m);
    // The tracks hold what the files store: millimetres.
    let recorded = lifted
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
    Placed {
        lifted,
        arrivals,
        recorded,
        offset_m,
    }
}

pub(super) fn lowest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min)
}

pub(super) fn highest(f: &[[f64; 3]]) -> f64 {
    f.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
}

/// Every part's recorded frames scaled to `scale_m` metres per model unit and lifted, all by
/// one height, so that the lowest drone of the whole show is at `min_altitude_m`; returns them,
/// the recorded flights into them likewise, and the height added.
fn scaled_and_lifted(
    parts: &[Part],
    scale_m: f64,
    min_altitude_m: f64,
) -> (Vec<Frames>, Vec<Frames>, f64) {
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
        .map(|p| match &p.arrival {
            Arrival::Recorded(flight) => scaled(p, flight),
            Arrival::Flown(_) => Vec::new(),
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
