//! `navigator fly`: goal-directed formation flight with ORCA-3D alone, no generator.
//!
//! Each step drone i prefers (goal_i − x_i), scaled down to the speed limit when longer (the
//! rule of RVO2-3D's `examples/Sphere.cc`, with a cap). This is the engine of the CFM+ORCA
//! baseline and of formation transitions. Everything is in metres and seconds.

use std::path::PathBuf;
use std::time::Instant;

use genswarms_common::approach::capped;
use genswarms_common::config::Assignment;
use genswarms_common::nearest::NearestNeighbours;
use genswarms_common::planes::{Planes, to_planes};
use genswarms_common::points;
use serde::Serialize;

#[cfg(test)]
use crate::orca::NeighborIndex;
use crate::orca::vec3::{self, V3};
use crate::orca::{OrcaParams, Simulator};

/// Inputs of a flight.
#[derive(Debug, Clone)]
pub struct FlyOptions {
    /// Start positions (m).
    pub from: Vec<V3>,
    /// Goals (m), one per drone.
    pub to: Vec<V3>,
    /// Steps to fly.
    pub steps: usize,
    /// ORCA parameters (m, s).
    pub params: OrcaParams,
    /// Worker threads.
    pub threads: usize,
}

/// The flight's summary (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct FlySummary {
    /// Drones.
    pub drones: usize,
    /// Steps flown.
    pub steps: usize,
    /// Share (%) of drones whose nearest neighbour is closer than 2·radius at the end.
    pub final_pct_within_2r: f64,
    /// Share (%) closer than 0.995 · 2·radius at the end (tolerates rounding at contact).
    pub final_pct_within_0995_2r: f64,
    /// Smallest distance between two drones at the end (m).
    pub final_min_distance_m: Option<f32>,
    /// Smallest distance between two drones over the whole flight (m).
    pub min_distance_m: Option<f32>,
    /// Mean distance from each drone to its goal at the end (m).
    pub mean_distance_to_goal_m: f64,
    /// Median wall time of one ORCA step (ms).
    pub median_step_ms: f64,
    /// Degenerate-input guards applied.
    pub guard_hits: u64,
    /// The trajectory file.
    pub trajectory: Option<PathBuf>,
    /// How the caller paired drones with goals (the goals [`fly`] gets are already in drone
    /// order).
    pub assignment: Assignment,
}

fn nn_stats(
    nn: &mut NearestNeighbours,
    pts: &[V3],
    two_r: f32,
    d: &mut Vec<f32>,
) -> (f64, f64, f32) {
    let planes = to_planes(pts);
    let n = pts.len();
    d.resize(n, 0.0);
    nn.distances(Planes::new(&planes, n).expect("3·n planes"), d);
    let within =
        |limit: f32| 100.0 * d.iter().filter(|&&v| v < limit).count() as f64 / n.max(1) as f64;
    let min = d.iter().copied().fold(f32::INFINITY, f32::min);
    (within(two_r), within(0.995 * two_r), min)
}

/// Flies the swarm; returns the trajectory ([steps + 1] frames of N positions) and a summary.
pub fn fly(opts: &FlyOptions) -> (Vec<V3>, FlySummary) {
    let n = opts.from.len();
    let mut sim = Simulator::new(opts.params, opts.threads, &opts.from, [0.0; 3]);
    let mut traj = Vec::with_capacity((opts.steps + 1) * n);
    traj.extend_from_slice(sim.positions());
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    let two_r = 2.0 * opts.params.radius;
    let mut min_all = nn_stats(&mut nn, sim.positions(), two_r, &mut d).2;
    let mut times = Vec::with_capacity(opts.steps);
    let v_max = opts.params.max_speed;
    for _ in 0..opts.steps {
        let positions = sim.positions().to_vec();
        for ((pref, p), g) in sim
            .pref_velocities_mut()
            .iter_mut()
            .zip(&positions)
            .zip(&opts.to)
        {
            *pref = capped(vec3::sub(*g, *p), v_max);
        }
        let t0 = Instant::now();
        sim.step();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        traj.extend_from_slice(sim.positions());
        min_all = min_all.min(nn_stats(&mut nn, sim.positions(), two_r, &mut d).2);
    }
    let (pct, pct995, min_final) = nn_stats(&mut nn, sim.positions(), two_r, &mut d);
    let mean_goal = sim
        .positions()
        .iter()
        .zip(&opts.to)
        .map(|(p, g)| vec3::abs(vec3::sub(*g, *p)) as f64)
        .sum::<f64>()
        / n.max(1) as f64;
    times.sort_by(f64::total_cmp);
    let g = sim.guards();
    let summary = FlySummary {
        drones: n,
        steps: opts.steps,
        final_pct_within_2r: pct,
        final_pct_within_0995_2r: pct995,
        final_min_distance_m: min_final.is_finite().then_some(min_final),
        min_distance_m: min_all.is_finite().then_some(min_all),
        mean_distance_to_goal_m: mean_goal,
        median_step_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
        guard_hits: g.zero_normal + g.negative_discriminant + g.nonfinite_pref,
        trajectory: None,
        assignment: Assignment::Index,
    };
    (traj, summary)
}

/// Writes a trajectory as float32 `.npy` of shape [frames, N, 3].
pub fn write_trajectory(
    path: &std::path::Path,
    traj: &[V3],
    n: usize,
) -> genswarms_common::Result<()> {
    let flat: Vec<f32> = traj.iter().flatten().copied().collect();
    let frames = traj.len().checked_div(n).unwrap_or(0);
    points::write_npy_f32(path, &[frames as u64, n as u64, 3], &flat)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_drones_swap_places_safely() {
        let from = vec![[-5.0, 0.0, 0.0], [5.0, 0.3, 0.0]];
        let to = vec![from[1], from[0]];
        let params = OrcaParams {
            time_step: 0.1,
            neighbor_dist: 10.0,
            max_neighbors: 10,
            time_horizon: 2.0,
            radius: 1.0,
            max_speed: 10.0,
            index: NeighborIndex::Grid,
        };
        let (traj, s) = fly(&FlyOptions {
            from,
            to,
            steps: 200,
            params,
            threads: 1,
        });
        assert_eq!(traj.len(), 201 * 2);
        assert_eq!(s.final_pct_within_2r, 0.0);
        assert!(s.min_distance_m.unwrap() >= 2.0 * (1.0 - 1e-3));
        assert!(s.mean_distance_to_goal_m < 0.05, "{s:?}");
    }
}
