//! What one frame says about safety and pace: the collision share at κ (docs/method.md §8.4) and
//! the drones' speeds. Both the live monitor and `monitor report` call these, so a recording's
//! live metrics and its report agree by construction (a test in `monitor` checks it).
//!
//! **Speed is displacement.** A drone's speed at frame k is ‖x_k − x_{k−1}‖ (metres per frame):
//! what the recorded positions say, whatever produced them (an integrator, a real drone's
//! telemetry), and the first difference of docs/method.md §8.5. A frame's velocity planes are the
//! navigator's commanded velocity, which ORCA and the integrator agree with only up to
//! rounding.

use crate::nearest::NearestNeighbours;
use crate::planes::Planes;

/// Collisions of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Collisions {
    /// Drones whose nearest neighbour is closer than κ (strict); a close pair counts twice.
    pub count: u32,
    /// `count` as a percentage of the drones (0 for an empty frame).
    pub pct: f64,
    /// Smallest distance between two drones (m); `None` for fewer than two drones.
    pub min_distance_m: Option<f32>,
}

/// The collisions of `positions` at `kappa_m` (metres); `nn_out` receives every drone's
/// nearest-neighbour distance (self excluded by subscript, docs/method.md §8.4).
pub fn collisions(
    nn: &mut NearestNeighbours,
    positions: Planes<'_>,
    kappa_m: f32,
    nn_out: &mut Vec<f32>,
) -> Collisions {
    let m = positions.len();
    nn_out.resize(m, 0.0);
    nn.distances(positions, nn_out);
    let count = nn_out.iter().filter(|&&d| d < kappa_m).count() as u32;
    let min = nn_out.iter().copied().fold(f32::INFINITY, f32::min);
    Collisions {
        count,
        pct: if m > 0 {
            100.0 * count as f64 / m as f64
        } else {
            0.0
        },
        min_distance_m: min.is_finite().then_some(min),
    }
}

/// Mean and largest speed of one frame (metres per frame).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Speeds {
    /// Mean over the drones.
    pub mean: f64,
    /// The fastest drone.
    pub max: f64,
}

/// The speeds from `previous` to `current` (the same drones, in order), as displacement per
/// frame over `frames` frames (1 for consecutive frames; more when frames between them were
/// lost). Coordinates are differenced in f32 and measured in f64.
pub fn speeds(previous: Planes<'_>, current: Planes<'_>, frames: u64) -> Speeds {
    let m = current.len().min(previous.len());
    if m == 0 {
        return Speeds::default();
    }
    let per = 1.0 / frames.max(1) as f64;
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for i in 0..m {
        let d = [
            current.x[i] - previous.x[i],
            current.y[i] - previous.y[i],
            current.z[i] - previous.z[i],
        ];
        let s = d.iter().map(|&c| (c as f64).powi(2)).sum::<f64>().sqrt() * per;
        sum += s;
        max = max.max(s);
    }
    Speeds {
        mean: sum / m as f64,
        max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_drones_of_a_close_pair_count_and_a_pair_at_kappa_does_not() {
        // Drones 0 and 1 are 1.5 m apart (< κ = 2 m); drone 2 is 10 m away.
        let pos = [0.0, 1.5, 11.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut nn = NearestNeighbours::default();
        let mut scratch = Vec::new();
        let c = collisions(&mut nn, Planes::new(&pos, 3).unwrap(), 2.0, &mut scratch);
        assert_eq!(c.count, 2);
        assert!((c.pct - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(c.min_distance_m, Some(1.5));
        let at = [0.0, 2.0, 0.0, 0.0, 0.0, 0.0];
        let c = collisions(&mut nn, Planes::new(&at, 2).unwrap(), 2.0, &mut scratch);
        assert_eq!(c.count, 0);
        let lone = collisions(
            &mut nn,
            Planes::new(&[1.0, 2.0, 3.0], 1).unwrap(),
            2.0,
            &mut scratch,
        );
        assert_eq!((lone.count, lone.min_distance_m), (0, None));
    }

    #[test]
    fn speed_is_the_displacement_per_frame() {
        let a = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = [3.0, 0.0, 4.0, 0.0, 0.0, 0.0];
        let s = speeds(Planes::new(&a, 2).unwrap(), Planes::new(&b, 2).unwrap(), 1);
        assert_eq!((s.mean, s.max), (2.5, 5.0));
        let s = speeds(Planes::new(&a, 2).unwrap(), Planes::new(&b, 2).unwrap(), 2);
        assert_eq!(s.max, 2.5, "two frames apart");
    }
}
