//! The MCAP writer of a run.
//!
//! Channels (JSON messages, each with its embedded JSON Schema):
//!
//! | topic             | schema                  | content                                          |
//! |-------------------|-------------------------|--------------------------------------------------|
//! | `/swarm/points`   | `foxglove.PointCloud`   | drone positions (m, show frame `world`, Z up), colour per drone (red: in collision), velocities `vx, vy, vz` |
//! | `/swarm/field`    | `foxglove.PointCloud`   | the generator's field `fx, fy, fz` at the positions it was evaluated at |
//! | `/swarm/metrics`  | `genswarms.TickMetrics` | per-tick safety metrics and stage latencies      |
//! | `/swarm/episode`  | `genswarms.EpisodeEvent`| episode start and end (with its summary)         |
//! | `/swarm/latency`  | `genswarms.LatencyWindow`| the last second's p50/p90/p99/max per latency stage, about once a second |
//! | `/swarm/process`  | `genswarms.ProcessUsage`| each process's CPU time and peak memory, about once a second and at its end |
//! | `/swarm/cue`      | `genswarms.CueEvent`    | every live cue and its answer (accepted or refused, why) |
//!
//! Message log times follow the show's timeline, one frame period per tick, so Foxglove plays
//! a show at its intended pace; publish times are the wall-clock times of recording.
//!
//! Chunks: the clouds (and events) of up to `record.span_ms` ([`CHUNK_INTERVAL`] by default) of
//! recording go into one zstd
//! chunk, and that span's metrics, latency and process messages into the next, so a reader of
//! the metrics alone (`monitor latency`) skips the clouds by the file's index. Both are flushed
//! to disk together: a killed monitor leaves a file readable up to its last flushed span, at
//! most [`CHUNK_INTERVAL`] old. Not a chunk per tick, as before: the writer keeps every chunk's
//! index entry in memory for the summary (about 350 bytes each), so two chunks a tick grew the
//! monitor by 115 MB an hour at 50 Hz; two every four seconds grow it by 0.6 MB.
//! [`Recorder::finish`] writes the summary and footer.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine;
use genswarms_common::clock;
use genswarms_common::planes::Planes;
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use super::schemas;
use crate::metrics::TickMetrics;

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating or writing the file failed.
    #[error("recording to {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP library's error.
        #[source]
        source: mcap::McapError,
    },
    /// Creating the file failed.
    #[error("creating {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// The recorder's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// `/swarm/points`.
    Points,
    /// `/swarm/field`.
    Field,
    /// `/swarm/metrics`.
    Metrics,
    /// `/swarm/episode`.
    Episode,
    /// `/swarm/latency`.
    Latency,
    /// `/swarm/process`.
    Process,
    /// `/swarm/cue`.
    Cue,
}

/// Number of channels.
const TOPICS: usize = 7;

/// Every channel: its topic, schema name and JSON Schema, in [`Topic`] order. The recording
/// and the live view ([`crate::view`]) serve the same ones.
pub const CHANNELS: [(Topic, &str, &str); TOPICS] = [
    (Topic::Points, "foxglove.PointCloud", schemas::POINT_CLOUD),
    (Topic::Field, "foxglove.PointCloud", schemas::POINT_CLOUD),
    (
        Topic::Metrics,
        "genswarms.TickMetrics",
        schemas::TICK_METRICS,
    ),
    (
        Topic::Episode,
        "genswarms.EpisodeEvent",
        schemas::EPISODE_EVENT,
    ),
    (
        Topic::Latency,
        "genswarms.LatencyWindow",
        schemas::LATENCY_WINDOW,
    ),
    (
        Topic::Process,
        "genswarms.ProcessUsage",
        schemas::PROCESS_USAGE,
    ),
    (Topic::Cue, "genswarms.CueEvent", schemas::CUE_EVENT),
];

impl Topic {
    /// The MCAP topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Points => "/swarm/points",
            Topic::Field => "/swarm/field",
            Topic::Metrics => "/swarm/metrics",
            Topic::Episode => "/swarm/episode",
            Topic::Latency => "/swarm/latency",
            Topic::Process => "/swarm/process",
            Topic::Cue => "/swarm/cue",
        }
    }
}

#[derive(Serialize)]
struct Time {
    sec: u32,
    nsec: u32,
}

impl Time {
    fn from_ns(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Vec3,
    orientation: Quat,
}

#[derive(Serialize)]
struct Field {
    name: &'static str,
    offset: u32,
    #[serde(rename = "type")]
    kind: u8,
}

#[derive(Serialize)]
struct PointCloud<'a> {
    timestamp: Time,
    frame_id: &'static str,
    pose: Pose,
    point_stride: u32,
    fields: &'a [Field],
    data: &'a str,
}

const FLOAT32: u8 = 7;
const UINT8: u8 = 1;

const fn f32_field(name: &'static str, offset: u32) -> Field {
    Field {
        name,
        offset,
        kind: FLOAT32,
    }
}

/// Layout of `/swarm/points`: x y z (f32), red green blue alpha (u8), vx vy vz (f32).
const POINT_FIELDS: [Field; 10] = [
    f32_field("x", 0),
    f32_field("y", 4),
    f32_field("z", 8),
    Field {
        name: "red",
        offset: 12,
        kind: UINT8,
    },
    Field {
        name: "green",
        offset: 13,
        kind: UINT8,
    },
    Field {
        name: "blue",
        offset: 14,
        kind: UINT8,
    },
    Field {
        name: "alpha",
        offset: 15,
        kind: UINT8,
    },
    f32_field("vx", 16),
    f32_field("vy", 20),
    f32_field("vz", 24),
];
/// Bytes per point of `/swarm/points`.
pub const POINT_STRIDE: usize = 28;

/// Layout of `/swarm/field`: x y z (f32), fx fy fz (f32).
const FIELD_FIELDS: [Field; 6] = [
    f32_field("x", 0),
    f32_field("y", 4),
    f32_field("z", 8),
    f32_field("fx", 12),
    f32_field("fy", 16),
    f32_field("fz", 20),
];
/// Bytes per point of `/swarm/field`.
pub const FIELD_STRIDE: usize = 24;

/// Colour of drone i of m: a smooth hue ramp over the swarm, so neighbours in the formation are
/// told apart; red marks a drone in collision.
fn colour(i: usize, m: usize, colliding: bool) -> [u8; 4] {
    if colliding {
        return [255, 30, 30, 255];
    }
    // Hue from blue (240°) to green (120°) to yellow (60°).
    let f = if m > 1 {
        i as f32 / (m - 1) as f32
    } else {
        0.0
    };
    let hue = 240.0 - 180.0 * f;
    let c = 0.85f32;
    let x = c * (1.0 - ((hue / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (hue / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        _ => (x, 0.0, c),
    };
    let base = 0.15;
    let to = |v: f32| ((v + base).min(1.0) * 255.0) as u8;
    [to(r), to(g), to(b), 255]
}

/// Writes one run's MCAP file.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// The metrics, latency and process messages of the open span, for their own chunk.
    side: Vec<(MessageHeader, Vec<u8>)>,
    /// Bytes of the open span (both chunks), and when it opened.
    span_bytes: usize,
    span_opened: std::time::Instant,
    /// The longest span ([`CHUNK_INTERVAL`] unless set by [`with_span`](Self::with_span)).
    span: std::time::Duration,
    channels: [u16; TOPICS],
    sequence: u32,
    frame_period_ns: u64,
    start_ns: u64,
    bytes: Vec<u8>,
    text: String,
    /// The live view, fed every message the file gets.
    live: Option<std::sync::Arc<crate::view::LiveView>>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish()
    }
}

/// The longest a span of recording stays in memory before it is written out as its two
/// chunks (see the module docs): the default of `record.span_ms`.
pub const CHUNK_INTERVAL: std::time::Duration = std::time::Duration::from_secs(4);
/// The most bytes of messages a span holds before it is written out, whatever its age: a
/// decompressed chunk stays well inside a reader's record limit at any swarm size.
pub const CHUNK_BYTES: usize = 16 << 20;

/// An MCAP writer on a new file at `path` (truncating it), with the options every genswarms
/// recording uses: zstd chunks, no profile, the library named.
pub fn create_writer(path: &Path) -> Result<mcap::Writer<BufWriter<File>>, RecordError> {
    let file = File::create(path).map_err(|source| RecordError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("genswarms-monitor ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(|source| RecordError::Mcap {
            path: path.to_path_buf(),
            source,
        })
}

impl Recorder {
    /// Creates `path` (truncating it) with every schema and channel registered.
    /// `frame_period_ns` is the show time between ticks on the recording's timeline.
    pub fn create(path: &Path, frame_period_ns: u64) -> Result<Self, RecordError> {
        let mcap_err = |source| RecordError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = create_writer(path)?;
        // One schema record per type (the two point-cloud channels share one).
        let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
        let none = BTreeMap::new();
        let mut channels = [0u16; TOPICS];
        for (slot, (topic, name, schema)) in CHANNELS.iter().enumerate() {
            let id = match schema_ids.get(name) {
                Some(id) => *id,
                None => {
                    let id = writer
                        .add_schema(name, "jsonschema", schema.as_bytes())
                        .map_err(mcap_err)?;
                    schema_ids.insert(name, id);
                    id
                }
            };
            debug_assert_eq!(*topic as usize, slot);
            channels[slot] = writer
                .add_channel(id, topic.name(), "json", &none)
                .map_err(mcap_err)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            side: Vec::new(),
            span_bytes: 0,
            span_opened: std::time::Instant::now(),
            span: CHUNK_INTERVAL,
            channels,
            sequence: 0,
            frame_period_ns,
            start_ns: clock::unix_ns(),
            bytes: Vec::new(),
            text: String::new(),
            live: None,
        })
    }

    fn err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Log time of frame number `frame` on the show timeline.
    pub fn log_time(&self, frame: u64) -> u64 {
        self.start_ns + frame * self.frame_period_ns
    }

    /// Serves every message from now on on `view` as well.
    pub fn attach_live(&mut self, view: std::sync::Arc<crate::view::LiveView>) {
        self.live = Some(view);
    }

    fn write(&mut self, topic: Topic, frame: u64, data: &[u8]) -> Result<(), RecordError> {
        if let Some(view) = &self.live {
            view.log(topic, self.log_time(frame), data);
        }
        let header = MessageHeader {
            channel_id: self.channels[topic as usize],
            sequence: self.sequence,
            log_time: self.log_time(frame),
            publish_time: clock::unix_ns(),
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.span_bytes += data.len();
        if matches!(topic, Topic::Metrics | Topic::Latency | Topic::Process) {
            self.side.push((header, data.to_vec()));
            return Ok(());
        }
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))
    }

    /// Writes spans of at most `span` (`record.span_ms`) instead of [`CHUNK_INTERVAL`].
    pub fn with_span(mut self, span: std::time::Duration) -> Self {
        self.span = span;
        self
    }

    /// Ends a tick: the open span is written out ([`flush`](Self::flush)) once it is as old as
    /// the longest span, or holds [`CHUNK_BYTES`].
    pub fn commit(&mut self) -> Result<(), RecordError> {
        if self.span_opened.elapsed() >= self.span || self.span_bytes >= CHUNK_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    fn write_json(
        &mut self,
        topic: Topic,
        frame: u64,
        value: &impl Serialize,
    ) -> Result<(), RecordError> {
        let data = serde_json::to_vec(value).expect("recorded records serialise to JSON");
        self.write(topic, frame, &data)
    }

    fn write_cloud(
        &mut self,
        topic: Topic,
        frame: u64,
        fields: &[Field],
        stride: usize,
    ) -> Result<(), RecordError> {
        self.text.clear();
        base64::engine::general_purpose::STANDARD.encode_string(&self.bytes, &mut self.text);
        let text = std::mem::take(&mut self.text);
        let cloud = PointCloud {
            timestamp: Time::from_ns(self.log_time(frame)),
            frame_id: "world",
            pose: Pose {
                position: Vec3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                },
                orientation: Quat {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            },
            point_stride: stride as u32,
            fields,
            data: &text,
        };
        let result = self.write_json(topic, frame, &cloud);
        self.text = text;
        result
    }

    /// Writes the positions and velocities of a state frame; `colliding(i)` marks drones red.
    pub fn points(
        &mut self,
        frame: u64,
        positions: Planes<'_>,
        velocities: Planes<'_>,
        colliding: impl Fn(usize) -> bool,
    ) -> Result<(), RecordError> {
        let m = positions.len();
        self.bytes.clear();
        self.bytes.reserve(m * POINT_STRIDE);
        for i in 0..m {
            for v in [positions.x[i], positions.y[i], positions.z[i]] {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
            self.bytes.extend_from_slice(&colour(i, m, colliding(i)));
            for v in [velocities.x[i], velocities.y[i], velocities.z[i]] {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        self.write_cloud(Topic::Points, frame, &POINT_FIELDS, POINT_STRIDE)
    }

    /// Writes a field frame evaluated at `positions`.
    pub fn field(
        &mut self,
        frame: u64,
        positions: Planes<'_>,
        field: Planes<'_>,
    ) -> Result<(), RecordError> {
        let m = positions.len();
        self.bytes.clear();
        self.bytes.reserve(m * FIELD_STRIDE);
        for i in 0..m {
            for v in [
                positions.x[i],
                positions.y[i],
                positions.z[i],
                field.x[i],
                field.y[i],
                field.z[i],
            ] {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        self.write_cloud(Topic::Field, frame, &FIELD_FIELDS, FIELD_STRIDE)
    }

    /// Writes a tick's metrics.
    pub fn metrics(&mut self, frame: u64, metrics: &TickMetrics) -> Result<(), RecordError> {
        self.write_json(Topic::Metrics, frame, metrics)
    }

    /// Writes a latency window.
    pub fn latency(
        &mut self,
        frame: u64,
        window: &crate::latency::live::LatencyWindow,
    ) -> Result<(), RecordError> {
        self.write_json(Topic::Latency, frame, window)
    }

    /// Writes a process's usage.
    pub fn process(
        &mut self,
        frame: u64,
        usage: &crate::latency::process::ProcessRecord,
    ) -> Result<(), RecordError> {
        self.write_json(Topic::Process, frame, usage)
    }

    /// Writes a live cue's answer.
    pub fn cue(&mut self, frame: u64, event: &serde_json::Value) -> Result<(), RecordError> {
        self.write_json(Topic::Cue, frame, event)
    }

    /// Writes an episode event, after everything recorded before it (a reader files the
    /// episode's frames before it reads its end), and flushes it.
    pub fn episode(&mut self, frame: u64, event: &serde_json::Value) -> Result<(), RecordError> {
        self.flush()?;
        self.write_json(Topic::Episode, frame, event)?;
        self.flush()
    }

    /// Writes an MCAP metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let record = Metadata {
            name: name.to_string(),
            metadata: entries,
        };
        self.writer.write_metadata(&record).map_err(|e| self.err(e))
    }

    /// Writes the open span out: closes the clouds' chunk, writes the span's metrics, latency
    /// and process messages into a chunk of their own, and flushes both to disk.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(|e| self.err(e))?;
        if !self.side.is_empty() {
            let side = std::mem::take(&mut self.side);
            for (header, data) in &side {
                self.writer
                    .write_to_known_channel(header, data)
                    .map_err(|e| self.err(e))?;
            }
            self.side = side;
            self.side.clear();
            self.writer.flush().map_err(|e| self.err(e))?;
        }
        self.span_bytes = 0;
        self.span_opened = std::time::Instant::now();
        Ok(())
    }

    /// Finalises the file (summary, footer) and closes it.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.flush()?;
        self.writer.finish().map_err(|e| self.err(e))?;
        Ok(self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_are_opaque_and_collisions_red() {
        assert_eq!(colour(3, 10, true), [255, 30, 30, 255]);
        for i in 0..10 {
            let c = colour(i, 10, false);
            assert_eq!(c[3], 255);
            assert_ne!(c, [255, 30, 30, 255]);
        }
    }

    #[test]
    fn a_recording_reads_back_with_every_message() {
        let dir = std::env::temp_dir().join(format!("gs-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.mcap");
        let mut r = Recorder::create(&path, 100_000_000).unwrap();
        let pos = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        let vel = [0.0f32; 6];
        let p = Planes::new(&pos, 2).unwrap();
        r.points(0, p, Planes::new(&vel, 2).unwrap(), |i| i == 1)
            .unwrap();
        r.field(0, p, Planes::new(&vel, 2).unwrap()).unwrap();
        r.metrics(0, &TickMetrics::default()).unwrap();
        r.flush().unwrap();
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(msgs.len(), 3);
        let cloud: serde_json::Value = serde_json::from_slice(&msgs[0].data).unwrap();
        assert_eq!(cloud["frame_id"], "world");
        let data = base64::engine::general_purpose::STANDARD
            .decode(cloud["data"].as_str().unwrap())
            .unwrap();
        assert_eq!(data.len(), 2 * POINT_STRIDE);
        let x1 = f32::from_le_bytes(data[POINT_STRIDE..POINT_STRIDE + 4].try_into().unwrap());
        assert_eq!(x1, 2.0);
        assert_eq!(data[POINT_STRIDE + 12], 255); // drone 1 is red
    }
}
