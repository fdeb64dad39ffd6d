//! The per-tick metrics record, as written to the MCAP metrics channel.

use genswarms_common::planes::Planes;
use serde::Serialize;

use super::NearestNeighbours;

/// Metrics of one state frame. Distances in metres; speeds as displacement per tick (metres per
/// frame, the per-frame convention of method-spec §8.5).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TickMetrics {
    /// Episode id.
    pub episode: u64,
    /// Tick k (0 = X_T).
    pub tick: u32,
    /// Flow time of the frame's field evaluation.
    pub t_flow: f32,
    /// Drones in the frame.
    pub drones: u32,
    /// Drones whose nearest neighbour is closer than κ (strict).
    pub collisions: u32,
    /// `collisions` as a percentage of the drones.
    pub collision_pct: f64,
    /// Smallest distance between two drones (m); `None` for a lone drone.
    pub min_distance_m: Option<f32>,
    /// Mean displacement per tick over the drones (m).
    pub mean_speed_m_per_tick: f64,
    /// Largest displacement per tick (m).
    pub max_speed_m_per_tick: f32,
    /// Drones quarantined in the step that produced this frame (non-finite field).
    pub quarantined: u32,
    /// Frames lost by the monitor so far in this episode (state and field).
    pub dropped_frames: u64,
    /// Running ACC of the episode so far (m/frame², method-spec §8.5).
    pub acc: f64,
    /// Running JERK of the episode so far (m/frame³).
    pub jerk: f64,
    /// Stage latencies of the cycle that produced this frame (µs), when known.
    pub latency_us: Option<Latency>,
    /// Whether the frame is step `tick` (from 1) of transition mode's flight into the episode
    /// (method-spec §5.5), before its X_T; such frames count in no episode metric.
    pub transition: bool,
    /// Whether the frame is copy `tick − K` (from 1) of the episode's final frame, held after
    /// it in transition mode (method-spec §5.5); such frames count in no episode metric.
    pub hold: bool,
}

/// Where one tick's time went (µs), from the stage stamps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Latency {
    /// State published → received by the generator.
    pub state_ipc: f64,
    /// Field computation in the generator.
    pub field: f64,
    /// Field published → received by the navigator.
    pub field_ipc: f64,
    /// Avoidance stage.
    pub avoidance: f64,
    /// Integration.
    pub integrate: f64,
    /// State published → next state's inputs ready (the whole cycle minus publication).
    pub cycle: f64,
}

/// Computes the metrics of one frame; `nn_out` is scratch of M values that receives the
/// nearest-neighbour distances.
pub fn frame_metrics(
    nn: &mut NearestNeighbours,
    positions: Planes<'_>,
    velocities: Planes<'_>,
    dt: f32,
    kappa_m: f32,
    nn_out: &mut Vec<f32>,
) -> TickMetrics {
    let m = positions.len();
    nn_out.resize(m, 0.0);
    nn.distances(positions, nn_out);
    let collisions = nn_out.iter().filter(|&&d| d < kappa_m).count() as u32;
    let min = nn_out.iter().copied().fold(f32::INFINITY, f32::min);
    let mut sum = 0.0f64;
    let mut max = 0.0f32;
    for i in 0..m {
        let s = (velocities.x[i].powi(2) + velocities.y[i].powi(2) + velocities.z[i].powi(2))
            .sqrt()
            * dt;
        sum += s as f64;
        max = max.max(s);
    }
    TickMetrics {
        drones: m as u32,
        collisions,
        collision_pct: if m > 0 {
            100.0 * collisions as f64 / m as f64
        } else {
            0.0
        },
        min_distance_m: min.is_finite().then_some(min),
        mean_speed_m_per_tick: if m > 0 { sum / m as f64 } else { 0.0 },
        max_speed_m_per_tick: max,
        ..TickMetrics::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_share_counts_both_drones_of_a_close_pair() {
        // Drones 0 and 1 are 1.5 m apart (< κ = 2 m); drone 2 is 10 m away.
        let pos = [0.0, 1.5, 11.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let vel = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0];
        let mut nn = NearestNeighbours::default();
        let mut scratch = Vec::new();
        let m = frame_metrics(
            &mut nn,
            Planes::new(&pos, 3).unwrap(),
            Planes::new(&vel, 3).unwrap(),
            0.5,
            2.0,
            &mut scratch,
        );
        assert_eq!(m.collisions, 2);
        assert!((m.collision_pct - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(m.min_distance_m, Some(1.5));
        assert_eq!(m.max_speed_m_per_tick, 1.0);
        assert!((m.mean_speed_m_per_tick - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_pair_exactly_at_kappa_is_not_a_collision() {
        let pos = [0.0, 2.0, 0.0, 0.0, 0.0, 0.0];
        let mut nn = NearestNeighbours::default();
        let mut scratch = Vec::new();
        let m = frame_metrics(
            &mut nn,
            Planes::new(&pos, 2).unwrap(),
            Planes::new(&[0.0; 6], 2).unwrap(),
            1.0,
            2.0,
            &mut scratch,
        );
        assert_eq!(m.collisions, 0);
    }
}
