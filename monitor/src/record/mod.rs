//! Recording to MCAP: the embedded schemas and the writer that turns frames into Foxglove
//! messages.

pub mod concat;
pub mod mcap_sink;
pub mod schemas;

pub use mcap_sink::{Recorder, Topic};

/// Writes a recording of episode `episode` for tests: `ticks` ticks, tick t's drones at
/// `cloud(t)`, at rest, each tick flushed as the monitor flushes it.
#[cfg(test)]
pub(crate) fn write_test_recording(
    path: &std::path::Path,
    episode: u64,
    ticks: u32,
    cloud: impl Fn(u32) -> Vec<[f32; 3]>,
) {
    use genswarms_common::planes::{Planes, to_planes};
    let mut rec = Recorder::create(path, 1_000_000).unwrap();
    for tick in 0..ticks {
        let positions = cloud(tick);
        let m = positions.len();
        let planes = to_planes(&positions);
        let still = vec![0.0f32; 3 * m];
        rec.points(
            tick as u64,
            Planes::new(&planes, m).unwrap(),
            Planes::new(&still, m).unwrap(),
            |_| false,
        )
        .unwrap();
        let metrics = crate::metrics::TickMetrics {
            episode,
            tick,
            ..Default::default()
        };
        rec.metrics(tick as u64, &metrics).unwrap();
    }
    rec.finish().unwrap();
}
