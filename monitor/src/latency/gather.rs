//! Reading one recording for `monitor latency`, streaming either way:
//!
//! - a finished recording (it has a summary) is read by its chunk index: the recorder closes
//!   the frames' point clouds and their metrics in separate chunks, so only the small chunks
//!   (metrics, events, usage) are opened, a few percent of the file;
//! - a recording cut short (a killed monitor: no summary) is read record by record, every chunk
//!   opened, to its last whole record.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use genswarms_common::config::ShowConfig;
use serde::Deserialize;

use super::hist::StageSet;
use super::process::{ProcessRecord, Processes};
use super::report::{ControlLoop, LatencyError, RecordingLatency};
use super::stages::{Collector, Mode, STAGES, StageId};
use super::stamps::{FrameKind, FrameTiming, Stamps};
use crate::report::reader::{ReadError, stream_records};

/// Show seconds per window of the figure over time.
const WINDOW_S: f64 = 1.0;

/// Channels of the bulk data, which the latency never reads.
const BULK: [&str; 2] = ["/swarm/points", "/swarm/field"];

/// A window of show time, for the figure of the stages over time.
#[derive(Debug, Clone, Default)]
struct Window {
    /// Its start (s of show time from the first frame).
    t_s: f64,
    /// Samples of each main stage (ns).
    samples: Vec<Vec<u64>>,
}

/// What reading one recording gathers.
pub(super) struct Gathered {
    pub(super) latency: RecordingLatency,
    pub(super) set: StageSet,
    /// The main stages, in the order of `over_time`'s values.
    pub(super) main: Vec<StageId>,
    /// p99 of each main stage per window: (t_s, [p99 ns or None]).
    pub(super) over_time: Vec<(f64, Vec<Option<u64>>)>,
}

/// The fields of a `/swarm/metrics` message the latency needs.
#[derive(Debug, Deserialize)]
struct MetricsRecord {
    episode: u64,
    tick: u32,
    #[serde(default)]
    drones: u32,
    #[serde(default)]
    dropped_frames: u64,
    seq: Option<u64>,
    #[serde(default)]
    source_seq: Option<u64>,
    stamps_ns: Option<Stamps>,
    #[serde(default)]
    transition: bool,
    #[serde(default)]
    hold: bool,
    #[serde(default)]
    hover: bool,
    #[serde(default, rename = "final")]
    final_frame: bool,
}

fn p99(v: &mut [u64]) -> Option<u64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let rank = (0.99 * v.len() as f64).ceil() as usize;
    Some(v[rank.clamp(1, v.len()) - 1])
}

/// What the messages of one recording add up to, message by message.
struct Gatherer<'p> {
    path: &'p Path,
    metadata: Option<BTreeMap<String, String>>,
    mode: Mode,
    state: Option<(Collector, StageSet)>,
    processes: Processes,
    drones: u32,
    dropped: u64,
    unstamped: u64,
    bad_json: u64,
    main: Vec<StageId>,
    window: Option<Window>,
    over_time: Vec<(f64, Vec<Option<u64>>)>,
    first_log: Option<u64>,
}

impl<'p> Gatherer<'p> {
    fn new(path: &'p Path) -> Self {
        Self {
            path,
            metadata: None,
            mode: Mode::Lockstep,
            state: None,
            processes: Processes::default(),
            drones: 0,
            dropped: 0,
            unstamped: 0,
            bad_json: 0,
            main: STAGES.iter().filter(|d| d.main).map(|d| d.id).collect(),
            window: None,
            over_time: Vec::new(),
            first_log: None,
        }
    }

    /// The recording's `genswarms` metadata: its config says the mode.
    fn metadata(&mut self, m: BTreeMap<String, String>) -> Result<(), LatencyError> {
        let toml = m.get("config_toml").map_or("", String::as_str);
        self.mode = match ShowConfig::from_toml(toml, self.path) {
            Ok(c) if c.realtime.enabled => Mode::Realtime {
                period_ns: c.realtime.period_ns(),
            },
            Ok(_) => Mode::Lockstep,
            Err(e) => {
                return Err(LatencyError::Unusable {
                    path: self.path.to_path_buf(),
                    why: format!("its config does not read back ({e})"),
                });
            }
        };
        self.metadata = Some(m);
        Ok(())
    }

    /// One message of `topic`.
    fn message(&mut self, topic: &str, log_time: u64, data: &[u8]) {
        match topic {
            "/swarm/metrics" => self.metrics(log_time, data),
            "/swarm/process" => match serde_json::from_slice::<ProcessRecord>(data) {
                Ok(r) => self.processes.update(r),
                Err(_) => self.bad_json += 1,
            },
            _ => {}
        }
    }

    fn metrics(&mut self, log_time: u64, data: &[u8]) {
        let Ok(m) = serde_json::from_slice::<MetricsRecord>(data) else {
            self.bad_json += 1;
            return;
        };
        let (Some(seq), Some(stamps)) = (m.seq, m.stamps_ns) else {
            self.unstamped += 1;
            return;
        };
        self.drones = self.drones.max(m.drones);
        self.dropped = self.dropped.max(m.dropped_frames);
        let mode = self.mode;
        let (collector, set) = self
            .state
            .get_or_insert_with(|| (Collector::new(mode), StageSet::new(mode)));
        let timing = FrameTiming {
            episode: m.episode,
            tick: m.tick,
            seq,
            source_seq: m.source_seq,
            kind: FrameKind {
                transition: m.transition,
                hold: m.hold,
                hover: m.hover,
                final_frame: m.final_frame,
            },
            stamps,
        };
        let t_s = (log_time.saturating_sub(*self.first_log.get_or_insert(log_time))) as f64 / 1e9;
        let main = &self.main;
        let w = self.window.get_or_insert_with(|| Window {
            t_s: 0.0,
            samples: vec![Vec::new(); main.len()],
        });
        if t_s >= w.t_s + WINDOW_S {
            let t0 = w.t_s;
            self.over_time
                .push((t0, w.samples.iter_mut().map(|v| p99(v)).collect()));
            w.samples.iter_mut().for_each(Vec::clear);
            w.t_s = (t_s / WINDOW_S).floor() * WINDOW_S;
        }
        collector.frame(&timing, |id, ns| {
            set.record(id, ns);
            if let Some(k) = main.iter().position(|&m| m == id) {
                w.samples[k].push(ns);
            }
        });
    }

    fn finish(mut self, truncated: bool) -> Result<Gathered, LatencyError> {
        if let Some(w) = self.window.as_mut()
            && w.samples.iter().any(|v| !v.is_empty())
        {
            self.over_time
                .push((w.t_s, w.samples.iter_mut().map(|v| p99(v)).collect()));
        }
        let path = self.path;
        let Some((collector, set)) = self.state else {
            let why = if self.unstamped > 0 {
                format!(
                    "its {} frames carry no stage stamps (recorded by a monitor before \
                     `stamps_ns`); nothing to measure",
                    self.unstamped
                )
            } else if self.metadata.is_none() {
                "no genswarms metadata and no frame: not a show recording".to_string()
            } else {
                "no state frame was recorded".to_string()
            };
            return Err(LatencyError::Unusable {
                path: path.to_path_buf(),
                why,
            });
        };
        let mut problems: Vec<String> = collector.problems.iter().map(|p| p.to_string()).collect();
        if self.bad_json > 0 {
            problems.push(format!(
                "{} /swarm/metrics or /swarm/process messages are not the JSON this version writes",
                self.bad_json
            ));
        }
        let period_us = match self.mode {
            Mode::Realtime { period_ns } => Some(period_ns as f64 / 1e3),
            Mode::Lockstep => None,
        };
        Ok(Gathered {
            latency: RecordingLatency {
                path: path.to_path_buf(),
                mode: self.mode.name().to_string(),
                drones: self.drones,
                stages: set.stats(),
                control: ControlLoop {
                    period_us,
                    frames: collector.frames,
                    missed_deadlines: collector.missed_deadlines,
                    hover_ticks: collector.hover_ticks,
                },
                processes: self.processes.all().to_vec(),
                dropped_frames: self.dropped,
                broken_frames: collector.broken_frames + self.bad_json,
                problems,
                truncated,
                corrected: period_us.is_some(),
            },
            set,
            main: self.main,
            over_time: self.over_time,
        })
    }
}

/// Reads one recording: by its chunk index when it has a summary, else record by record.
pub(super) fn gather(path: &Path, bar: &indicatif::ProgressBar) -> Result<Gathered, LatencyError> {
    if let Some(g) = gather_indexed(path, bar)? {
        return Ok(g);
    }
    log::debug!(
        "{}: no whole summary and index (cut short or damaged): read record by record",
        path.display()
    );
    let mut g = Gatherer::new(path);
    let mut channels: HashMap<u16, String> = HashMap::new();
    let offset = bar.position();
    let truncated = stream_records(
        path,
        |record| -> Result<(), LatencyError> {
            use mcap::records::Record;
            match record {
                Record::Channel(c) => {
                    channels.insert(c.id, c.topic.clone());
                }
                Record::Metadata(m) if m.name == "genswarms" => g.metadata(m.metadata)?,
                Record::Message { header, data } => {
                    if let Some(topic) = channels.get(&header.channel_id) {
                        g.message(topic, header.log_time, &data);
                    }
                }
                _ => {}
            }
            Ok(())
        },
        |bytes| bar.set_position(offset + bytes),
    )?;
    g.finish(truncated)
}

/// Reads a finished recording by its summary's chunk index, opening only the chunks that hold
/// more than point clouds; `None` when the file has no summary (cut short).
fn gather_indexed(
    path: &Path,
    bar: &indicatif::ProgressBar,
) -> Result<Option<Gathered>, LatencyError> {
    let read_err = |e: &dyn std::fmt::Display| ReadError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(|e| read_err(&e))?;
    // SAFETY: the file is only read; a recording being written is not (it has no summary yet,
    // and a truncated map would fail the summary's read, falling back to the linear pass).
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| read_err(&e))?;
    // A damaged summary, or a chunk its index places outside the file or claims too large,
    // is read by the linear pass, which says where the damage is.
    if !crate::report::record_check::summary_fits(&map) {
        return Ok(None);
    }
    let Ok(Some(summary)) = mcap::Summary::read(&map) else {
        return Ok(None);
    };
    let limit = crate::report::reader::RECORD_LIMIT as u64;
    // The index's entry, and the chunk record it points at (whose own header `mcap` reads
    // when it decompresses it: a damaged one claimed 4 GB).
    let sane = |c: &mcap::records::ChunkIndex| {
        let Some(end) = c
            .chunk_start_offset
            .checked_add(c.chunk_length)
            .filter(|&end| end <= map.len() as u64)
        else {
            return false;
        };
        let body = map[c.chunk_start_offset as usize..end as usize]
            .get(9..)
            .unwrap_or_default();
        let claimed = body
            .get(16..24)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
        c.uncompressed_size <= limit
            && claimed.is_some_and(|u| u <= limit)
            && crate::report::record_check::record_at(
                &map,
                c.chunk_start_offset,
                c.chunk_length,
                0x06,
            )
    };
    if !summary.chunk_indexes.iter().all(sane) {
        return Ok(None);
    }
    let mut g = Gatherer::new(path);
    for index in &summary.metadata_indexes {
        if !crate::report::record_check::record_at(&map, index.offset, index.length, 0x0C) {
            return Ok(None);
        }
        if index.name == "genswarms" {
            let m = mcap::read::metadata(&map, index).map_err(|e| read_err(&e))?;
            g.metadata(m.metadata)?;
        }
    }
    let bulk: Vec<u16> = summary
        .channels
        .iter()
        .filter(|(_, c)| BULK.contains(&c.topic.as_str()))
        .map(|(id, _)| *id)
        .collect();
    let offset = bar.position();
    let mut chunks: Vec<&mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    for chunk in chunks {
        bar.set_position(offset + chunk.chunk_start_offset + chunk.chunk_length);
        if chunk.message_index_offsets.keys().all(|c| bulk.contains(c)) {
            continue;
        }
        let start = chunk.chunk_start_offset as usize;
        let bytes = &map[start..start + chunk.chunk_length as usize];
        let whole = crate::report::reader::chunk_messages(bytes, |channel, log_time, data| {
            if let Some(c) = summary.channels.get(&channel) {
                g.message(&c.topic, log_time, data);
            }
        });
        if !whole {
            return Ok(None); // the linear pass says where the damage is
        }
    }
    // Messages stream in file order, chunk by chunk; within the recorder's chunks that is the
    // order they were written.
    g.finish(false).map(Some)
}
