//! The monitor's worker thread: everything that takes time (metrics, JSON, compression, disk)
//! happens here, fed through a bounded channel, so the thread that receives frames from shared
//! memory only copies them and never makes a publisher wait.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use genswarms_common::msg::{FrameHeader, Stage, flags};
use genswarms_common::planes::Planes;
use serde::Serialize;

use crate::metrics::smoothness::{Smoothness, SmoothnessMetrics};
use crate::metrics::tick::Latency;
use crate::metrics::{NearestNeighbours, frame_metrics};
use crate::record::Recorder;
use crate::record::mcap_sink::RecordError;

/// Most states kept waiting for their field frame (bounds the worker's memory).
const RECENT_STATES: usize = 64;

/// One unit of work for the worker.
#[derive(Debug)]
pub enum Item {
    /// An episode starts.
    Start {
        /// Episode id.
        episode: u64,
        /// Episode seed.
        seed: u64,
        /// Config hash.
        config_hash: u64,
        /// Config TOML text.
        config_text: String,
        /// Drones.
        drones: u32,
        /// Ticks K.
        steps: u32,
        /// κ in metres.
        kappa_m: f32,
    },
    /// A state frame (6·n values).
    State(FrameHeader, Vec<f32>),
    /// A field frame (3·n values).
    Field(FrameHeader, Vec<f32>),
    /// The episode ended; `dropped` frames were lost before reaching the worker.
    End {
        /// Episode id.
        episode: u64,
        /// Frames lost in shared memory or in the channel during the episode.
        dropped: u64,
    },
}

impl Item {
    /// Bytes of frame data it carries (0 for the episode's start and end), as the intake's
    /// channel budget counts them.
    pub fn frame_bytes(&self) -> usize {
        match self {
            Item::State(_, v) | Item::Field(_, v) => {
                std::mem::size_of::<FrameHeader>() + 4 * v.capacity()
            }
            Item::Start { .. } | Item::End { .. } => 0,
        }
    }
}

/// Summary of one episode, as written to the recording and the summary file.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct EpisodeSummary {
    /// Episode id.
    pub episode: u64,
    /// State frames the episode had (K + 1).
    pub ticks_expected: u64,
    /// State frames recorded.
    pub ticks_recorded: u64,
    /// Frames lost before reaching the recorder.
    pub dropped_frames: u64,
    /// Mean collision percentage over the recorded frames (TRAJ, X_T included).
    pub traj_pct: f64,
    /// Collision percentage of the final frame (FIN), if it was recorded.
    pub fin_pct: Option<f64>,
    /// Collision percentage of X_T (INIT), if it was recorded.
    pub init_pct: Option<f64>,
    /// Smallest distance between two drones over the episode (m).
    pub min_distance_m: Option<f32>,
    /// Drones quarantined over the episode.
    pub quarantined: u64,
    /// ACC, JERK, DIR, DIST of the recorded frames (method-spec §8.5; per frame, metres).
    pub smoothness: SmoothnessMetrics,
    /// Transition mode's flight into the episode (method-spec §5.5), if one was recorded. Its
    /// frames count in none of the figures above.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transition: Option<TransitionSummary>,
    /// Copies of the final frame recorded after the episode (transition mode's hold); they
    /// count in none of the figures above.
    #[serde(skip_serializing_if = "is_zero")]
    pub hold_frames: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// Safety of one transition flight (its recorded frames, X_T not included).
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct TransitionSummary {
    /// Transition frames recorded.
    pub frames: u64,
    /// Frames with at least one drone closer than κ to its nearest neighbour.
    pub frames_with_collisions: u64,
    /// Largest collision percentage of any frame.
    pub max_collision_pct: f64,
    /// Smallest distance between two drones over the flight (m).
    pub min_distance_m: Option<f32>,
}

/// The summary file of a monitor run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunSummary {
    /// The recording.
    pub mcap: PathBuf,
    /// Per-episode summaries.
    pub episodes: Vec<EpisodeSummary>,
    /// Frames lost over the run.
    pub dropped_frames: u64,
    /// Whether the file was finalised.
    pub finalised: bool,
}

struct Active {
    summary: EpisodeSummary,
    steps: u32,
    kappa_m: f32,
    dt: f32,
    collision_sum: f64,
    /// The latest states, by tick, for pairing field frames: field k can arrive after
    /// state k + 1 when the monitor drains both queues in one wake-up.
    recent: VecDeque<(u32, Vec<f32>)>,
    /// Fields that arrived before their states, oldest first.
    pending_fields: VecDeque<(FrameHeader, Vec<f32>)>,
    frame_base: u64,
    /// Transition frames before tick 0: the episode's ticks follow them on the timeline.
    transition_frames: u64,
    config_hash: u64,
    smooth: Smoothness,
}

/// The worker's state across episodes.
pub struct Worker {
    recorder: Recorder,
    nn: NearestNeighbours,
    nn_out: Vec<f32>,
    active: Option<Active>,
    frames_written: u64,
    run: RunSummary,
    wrote_metadata: bool,
    /// State buffers released while pairing, handed back for reuse.
    spare: Vec<Vec<f32>>,
}

fn us(later: u64, earlier: u64) -> f64 {
    if later == 0 || earlier == 0 {
        return 0.0;
    }
    later.saturating_sub(earlier) as f64 / 1000.0
}

fn latency(h: &FrameHeader) -> Option<Latency> {
    let s = |st: Stage| h.stamp_of(st);
    if s(Stage::Integrated) == 0 {
        return None; // X_T: no cycle produced it
    }
    Some(Latency {
        state_ipc: us(s(Stage::StateReceived), s(Stage::StatePublished)),
        field: us(s(Stage::FieldComputed), s(Stage::StateReceived)),
        field_ipc: us(s(Stage::FieldReceived), s(Stage::FieldPublished)),
        avoidance: us(s(Stage::AvoidanceDone), s(Stage::FieldReceived)),
        integrate: us(s(Stage::Integrated), s(Stage::AvoidanceDone)),
        cycle: us(s(Stage::Integrated), s(Stage::StatePublished)),
    })
}

impl Worker {
    /// A worker writing to `recorder`.
    pub fn new(recorder: Recorder, mcap: PathBuf) -> Self {
        Self {
            recorder,
            nn: NearestNeighbours::default(),
            nn_out: Vec::new(),
            active: None,
            frames_written: 0,
            run: RunSummary {
                mcap,
                ..RunSummary::default()
            },
            wrote_metadata: false,
            spare: Vec::new(),
        }
    }

    /// Buffers the worker no longer needs, for the intake to reuse.
    pub fn take_spare(&mut self) -> Option<Vec<f32>> {
        self.spare.pop()
    }

    /// Handles one item; returns the frame buffer for reuse, if the item carried one.
    pub fn handle(&mut self, item: Item) -> Result<Option<Vec<f32>>, RecordError> {
        match item {
            Item::Start {
                episode,
                seed,
                config_hash,
                config_text,
                drones,
                steps,
                kappa_m,
            } => {
                if !self.wrote_metadata {
                    let mut meta = BTreeMap::new();
                    meta.insert("config_toml".into(), config_text.clone());
                    meta.insert("config_hash".into(), format!("{config_hash:016x}"));
                    meta.insert("genswarms_version".into(), env!("CARGO_PKG_VERSION").into());
                    meta.insert("git_revision".into(), env!("GENSWARMS_GIT_REV").into());
                    meta.insert("mcap_crate".into(), "0.26".into());
                    self.recorder.metadata("genswarms", meta)?;
                    self.wrote_metadata = true;
                }
                let event = serde_json::json!({
                    "episode": episode,
                    "event": "start",
                    "config_hash": format!("{config_hash:016x}"),
                    "seed": seed,
                    "drones": drones,
                    "steps": steps,
                });
                self.recorder.episode(self.frames_written, &event)?;
                self.active = Some(Active {
                    summary: EpisodeSummary {
                        episode,
                        ticks_expected: steps as u64 + 1,
                        ..EpisodeSummary::default()
                    },
                    steps,
                    kappa_m,
                    dt: 1.0 / steps as f32,
                    collision_sum: 0.0,
                    recent: VecDeque::with_capacity(RECENT_STATES + 1),
                    pending_fields: VecDeque::new(),
                    frame_base: self.frames_written,
                    transition_frames: 0,
                    config_hash,
                    smooth: Smoothness::default(),
                });
                Ok(None)
            }
            Item::State(h, data) => self.state(h, data),
            Item::Field(h, data) => self.field(h, data),
            Item::End { episode, dropped } => {
                self.end(episode, dropped)?;
                Ok(None)
            }
        }
    }

    fn state(&mut self, h: FrameHeader, data: Vec<f32>) -> Result<Option<Vec<f32>>, RecordError> {
        let Some(ep) = self.active.as_mut() else {
            return Ok(Some(data));
        };
        let n = h.n as usize;
        let positions = Planes::new(&data[..3 * n], n).expect("length checked on receive");
        let velocities = Planes::new(&data[3 * n..], n).expect("length checked on receive");
        let mut m = frame_metrics(
            &mut self.nn,
            positions,
            velocities,
            ep.dt,
            ep.kappa_m,
            &mut self.nn_out,
        );
        m.episode = h.episode;
        m.tick = h.tick;
        m.t_flow = h.t_flow;
        m.quarantined = h.quarantined;
        m.dropped_frames = ep.summary.dropped_frames;
        m.latency_us = latency(&h);
        if h.has(flags::TRANSITION) {
            m.transition = true;
            return self.interlude_state(&h, data, m);
        }
        if h.has(flags::HOLD) {
            m.hold = true;
            let sm = ep.smooth.metrics();
            m.acc = sm.acc;
            m.jerk = sm.jerk;
            return self.interlude_state(&h, data, m);
        }
        ep.smooth
            .push((0..n).map(|i| [positions.x[i], positions.y[i], positions.z[i]]));
        let sm = ep.smooth.metrics();
        m.acc = sm.acc;
        m.jerk = sm.jerk;
        let frame = ep.frame_base + ep.transition_frames + h.tick as u64;
        let kappa = ep.kappa_m;
        let nn = &self.nn_out;
        self.recorder
            .points(frame, positions, velocities, |i| nn[i] < kappa)?;
        self.recorder.metrics(frame, &m)?;
        ep.summary.ticks_recorded += 1;
        ep.summary.quarantined += h.quarantined as u64;
        ep.collision_sum += m.collision_pct;
        if h.tick == 0 {
            ep.summary.init_pct = Some(m.collision_pct);
        }
        if h.tick == ep.steps {
            ep.summary.fin_pct = Some(m.collision_pct);
        }
        if let Some(d) = m.min_distance_m {
            ep.summary.min_distance_m = Some(ep.summary.min_distance_m.map_or(d, |x| x.min(d)));
        }
        self.frames_written = self.frames_written.max(frame + 1);
        // Keep the positions to pair with field k; recycle the oldest buffer.
        ep.recent.push_back((h.tick, data));
        let oldest = (ep.recent.len() > RECENT_STATES).then(|| ep.recent.pop_front());
        // A field that overtook this state can be written now; older ones never will be.
        let mut matched = None;
        while let Some((fh, field)) = ep.pending_fields.pop_front_if(|(fh, _)| fh.tick <= h.tick) {
            if fh.tick == h.tick {
                matched = Some((fh, field));
            } else {
                self.spare.push(field);
            }
        }
        if let Some((fh, field)) = matched {
            self.write_field(&fh, &field)?;
            self.spare.push(field);
        }
        // One chunk per tick, flushed: a killed monitor loses at most the tick in progress.
        self.recorder.flush()?;
        Ok(oldest.flatten().map(|(_, buf)| buf))
    }

    /// Records a frame outside the episode's trajectory: step `h.tick` of the transition into
    /// it (on the timeline before its tick 0, in the transition's summary) or a copy of its
    /// final frame held after it (on the timeline after its last tick). Neither counts in an
    /// episode metric.
    fn interlude_state(
        &mut self,
        h: &FrameHeader,
        data: Vec<f32>,
        m: crate::metrics::TickMetrics,
    ) -> Result<Option<Vec<f32>>, RecordError> {
        let Some(ep) = self.active.as_mut() else {
            return Ok(Some(data));
        };
        let n = h.n as usize;
        let positions = Planes::new(&data[..3 * n], n).expect("length checked on receive");
        let velocities = Planes::new(&data[3 * n..], n).expect("length checked on receive");
        let frame = if m.transition {
            let step = (h.tick as u64).max(1);
            ep.transition_frames = ep.transition_frames.max(step);
            ep.frame_base + step - 1
        } else {
            ep.frame_base + ep.transition_frames + h.tick as u64
        };
        let kappa = ep.kappa_m;
        let nn = &self.nn_out;
        self.recorder
            .points(frame, positions, velocities, |i| nn[i] < kappa)?;
        self.recorder.metrics(frame, &m)?;
        if m.transition {
            let t = ep.summary.transition.get_or_insert_with(Default::default);
            t.frames += 1;
            t.frames_with_collisions += (m.collisions > 0) as u64;
            t.max_collision_pct = t.max_collision_pct.max(m.collision_pct);
            if let Some(d) = m.min_distance_m {
                t.min_distance_m = Some(t.min_distance_m.map_or(d, |x| x.min(d)));
            }
        } else {
            ep.summary.hold_frames += 1;
        }
        self.frames_written = self.frames_written.max(frame + 1);
        self.recorder.flush()?;
        Ok(Some(data))
    }

    fn field(&mut self, h: FrameHeader, data: Vec<f32>) -> Result<Option<Vec<f32>>, RecordError> {
        let Some(ep) = self.active.as_mut() else {
            return Ok(Some(data));
        };
        // States older than this field will get no field any more.
        while ep.recent.front().is_some_and(|(tick, _)| *tick < h.tick) {
            if let Some((_, buf)) = ep.recent.pop_front() {
                self.spare.push(buf);
            }
        }
        if ep.recent.front().is_some_and(|(tick, _)| *tick == h.tick) {
            self.write_field(&h, &data)?;
            return Ok(Some(data));
        }
        // The intake drains the state queue before the field queue, so field k can overtake
        // state k when both arrive in one wake-up: hold it until its state comes.
        if ep.recent.back().is_none_or(|(tick, _)| *tick < h.tick)
            && ep.pending_fields.len() < RECENT_STATES
        {
            ep.pending_fields.push_back((h, data));
            return Ok(None);
        }
        log::debug!("field {} has no matching state; not recorded", h.tick);
        Ok(Some(data))
    }

    fn write_field(&mut self, h: &FrameHeader, data: &[f32]) -> Result<(), RecordError> {
        let Some(ep) = self.active.as_ref() else {
            return Ok(());
        };
        let n = h.n as usize;
        let frame = ep.frame_base + ep.transition_frames + h.tick as u64;
        match ep.recent.iter().find(|(tick, _)| *tick == h.tick) {
            Some((_, state)) if state.len() == 6 * n => {
                let positions = Planes::new(&state[..3 * n], n).expect("6·n state values");
                let field = Planes::new(data, n).expect("length checked on receive");
                self.recorder.field(frame, positions, field)
            }
            _ => Ok(()),
        }
    }

    fn end(&mut self, episode: u64, dropped: u64) -> Result<(), RecordError> {
        let Some(mut ep) = self.active.take() else {
            return Ok(());
        };
        if ep.summary.episode != episode {
            log::warn!(
                "end of episode {episode} while recording {}",
                ep.summary.episode
            );
        }
        ep.summary.dropped_frames = dropped;
        ep.summary.smoothness = ep.smooth.metrics();
        ep.summary.traj_pct = if ep.summary.ticks_recorded > 0 {
            ep.collision_sum / ep.summary.ticks_recorded as f64
        } else {
            0.0
        };
        let event = serde_json::json!({
            "episode": ep.summary.episode,
            "event": "end",
            "config_hash": format!("{:016x}", ep.config_hash),
            "summary": ep.summary,
        });
        let last = self.frames_written.saturating_sub(1);
        self.recorder.episode(last, &event)?;
        self.recorder.flush()?;
        self.run.dropped_frames += dropped;
        self.run.episodes.push(ep.summary);
        Ok(())
    }

    /// Finalises the recording and returns the run summary.
    pub fn finish(mut self) -> Result<RunSummary, RecordError> {
        self.recorder.finish()?;
        self.run.finalised = true;
        Ok(self.run)
    }
}
