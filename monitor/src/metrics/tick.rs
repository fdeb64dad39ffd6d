//! The per-tick metrics record, as written to the MCAP metrics channel.

use genswarms_common::metrics::frame;
use genswarms_common::planes::Planes;
use serde::Serialize;

use super::NearestNeighbours;
use crate::latency::stamps::Stamps;

/// Metrics of one state frame. Distances in metres; speeds as displacement per tick (metres per
/// frame, the per-frame convention of docs/method.md §8.5; a realtime tick is one control
/// period).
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
    /// Mean displacement since the previous frame over the drones (m per tick; 0 at X_T).
    pub mean_speed_m_per_tick: f64,
    /// Largest displacement since the previous frame (m per tick).
    pub max_speed_m_per_tick: f64,
    /// Drones quarantined in the step that produced this frame (non-finite field).
    pub quarantined: u32,
    /// A show flown on telemetry: drones silent at this frame, kept where they last reported.
    pub silent: u32,
    /// Frames lost by the monitor so far in this episode (state and field).
    pub dropped_frames: u64,
    /// Running ACC of the episode so far (m/frame², docs/method.md §8.5).
    pub acc: f64,
    /// Running JERK of the episode so far (m/frame³).
    pub jerk: f64,
    /// The navigator's sequence number of the state.
    pub seq: u64,
    /// The state whose field the step applied (`None`: X_T, a hover, a transition step).
    pub source_seq: Option<u64>,
    /// The frame's stage stamps, raw (`monitor latency` and `/swarm/latency` make stages of
    /// them).
    pub stamps_ns: Stamps,
    /// Whether the frame is step `tick` (from 1) of transition mode's flight into the episode
    /// (docs/method.md §5.5), before its X_T; such frames count in no episode metric.
    pub transition: bool,
    /// Whether the frame is copy `tick − K` (from 1) of the episode's final frame, held after
    /// it in transition mode (docs/method.md §5.5); such frames count in no episode metric.
    pub hold: bool,
    /// Realtime: whether the frame was flown without a fresh field (braking toward a hover,
    /// flow time paused).
    pub hover: bool,
    /// Whether the frame ends its episode's formation (flow time 0): FIN's frame.
    #[serde(rename = "final")]
    pub final_frame: bool,
}

/// Computes the metrics of one frame by the shared definitions
/// (`genswarms_common::metrics::frame`): collisions at `kappa_m`, and speeds from `previous`
/// (the positions `frames` frames before; `None` at an episode's first frame, whose speeds
/// are 0). `nn_out` is scratch of M values that receives the nearest-neighbour distances.
pub fn frame_metrics(
    nn: &mut NearestNeighbours,
    positions: Planes<'_>,
    previous: Option<(Planes<'_>, u64)>,
    kappa_m: f32,
    nn_out: &mut Vec<f32>,
) -> TickMetrics {
    let c = frame::collisions(nn, positions, kappa_m, nn_out);
    let s = previous.map_or_else(frame::Speeds::default, |(p, frames)| {
        frame::speeds(p, positions, frames)
    });
    TickMetrics {
        drones: positions.len() as u32,
        collisions: c.count,
        collision_pct: c.pct,
        min_distance_m: c.min_distance_m,
        mean_speed_m_per_tick: s.mean,
        max_speed_m_per_tick: s.max,
        ..TickMetrics::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_counts_close_pairs_and_measures_speed_as_displacement() {
        // Drones 0 and 1 are 1.5 m apart (< κ = 2 m); drone 2 is 10 m away and moved 2 m.
        let pos = [0.0, 1.5, 11.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let before = [0.0, 1.5, 9.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut nn = NearestNeighbours::default();
        let mut scratch = Vec::new();
        let planes = Planes::new(&pos, 3).unwrap();
        let m = frame_metrics(
            &mut nn,
            planes,
            Some((Planes::new(&before, 3).unwrap(), 1)),
            2.0,
            &mut scratch,
        );
        assert_eq!(m.collisions, 2);
        assert!((m.collision_pct - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(m.min_distance_m, Some(1.5));
        assert_eq!(m.max_speed_m_per_tick, 2.0);
        assert!((m.mean_speed_m_per_tick - 2.0 / 3.0).abs() < 1e-9);
        let first = frame_metrics(&mut nn, planes, None, 2.0, &mut scratch);
        assert_eq!(first.max_speed_m_per_tick, 0.0, "X_T has no previous frame");
    }
}
