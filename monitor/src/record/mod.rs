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
    let mut rec = Recorder::create(path, 1_000_000).unwrap();
    write_test_frames(&mut rec, episode, 0, ticks, cloud);
    rec.finish().unwrap();
}

/// Writes `ticks` frames of episode `episode` for tests, from frame number `first` on.
#[cfg(test)]
pub(crate) fn write_test_frames(
    rec: &mut Recorder,
    episode: u64,
    first: u64,
    ticks: u32,
    cloud: impl Fn(u32) -> Vec<[f32; 3]>,
) {
    use genswarms_common::planes::{Planes, to_planes};
    for tick in 0..ticks {
        let positions = cloud(tick);
        let m = positions.len();
        let planes = to_planes(&positions);
        let still = vec![0.0f32; 3 * m];
        let frame = first + tick as u64;
        rec.points(
            frame,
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
        rec.metrics(frame, &metrics).unwrap();
    }
}
