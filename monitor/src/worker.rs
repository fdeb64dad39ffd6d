//! The monitor's worker thread: everything that takes time (metrics, JSON, compression, disk)
//! happens here, fed through a bounded channel, so the thread that receives frames from shared
//! memory only copies them and never makes a publisher wait.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use genswarms_common::clock::monotonic_ns;
use genswarms_common::msg::{FrameHeader, Role, flags};
use genswarms_common::planes::Planes;
use genswarms_common::usage::ProcessUsage;
use serde::Serialize;

use crate::latency::hist::StageStat;
use crate::latency::live::LiveLatency;
use crate::latency::process::{ProcessRecord, Processes};
use crate::latency::stages::Mode;
use crate::latency::stamps::{FrameKind, FrameTiming, Stamps};
use crate::metrics::{NearestNeighbours, frame_metrics};
use crate::record::Recorder;
use crate::record::mcap_sink::RecordError;
use genswarms_common::metrics::smoothness::{Smoothness, SmoothnessMetrics};

/// Most states kept waiting for their field frame (bounds the worker's memory).
const RECENT_STATES: usize = 64;

/// One unit of work for the worker.
#[derive(Debug)]
pub enum Item {
    /// An episode starts.
    Start(Begin),
    /// A state frame (6·n values).
    State(FrameHeader, Vec<f32>),
    /// A field frame (3·n values).
    Field(FrameHeader, Vec<f32>),
    /// A process's usage report.
    Usage(ProcessUsage),
    /// The generator's answer to a live cue.
    Cue(genswarms_common::cue::CueReply),
    /// The episode ended; `dropped` frames were lost before reaching the worker.
    End {
        /// Episode id.
        episode: u64,
        /// The state frames of its trajectory, X_T to its final frame, as the navigator
        /// published them.
        ticks: u32,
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
            Item::Start(_) | Item::End { .. } | Item::Usage(_) | Item::Cue(_) => 0,
        }
    }
}

/// Summary of one episode, as written to the recording and the summary file.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct EpisodeSummary {
    /// Episode id.
    pub episode: u64,
    /// What it forms (`category airplane`, `shape sphere`, `target FILE`): the show's field,
    /// or a live cue's.
    pub field: String,
    /// State frames the episode's trajectory had, X_T to its final frame (K + 1 in lockstep),
    /// as the navigator said when it ended it.
    pub ticks_expected: u64,
    /// Whether the monitor joined the episode from its frames (started after it began), so
    /// its first frames are missing.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub joined: bool,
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
    /// The most drones silent at once in the episode (a show flown on telemetry).
    #[serde(skip_serializing_if = "is_zero")]
    pub max_silent: u32,
    /// ACC, JERK, DIR, DIST of the recorded frames (docs/method.md §8.5; per frame, metres).
    pub smoothness: SmoothnessMetrics,
    /// Transition mode's flight into the episode (docs/method.md §5.5), if one was recorded. Its
    /// frames count in none of the figures above.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transition: Option<TransitionSummary>,
    /// Copies of the final frame recorded after the episode (transition mode's hold); they
    /// count in none of the figures above.
    #[serde(skip_serializing_if = "is_zero")]
    pub hold_frames: u64,
    /// The episode was cut before its end (a stop or a lost navigator): its frames up to the
    /// cut are recorded and counted above, and it has no final frame.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub cut: bool,
}

fn is_zero<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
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
    /// The whole run's latency per stage (docs/realtime.md, "Latency").
    pub latency: Vec<SummaryStage>,
    /// Frames whose stamps were missing or out of order (left out of the latency).
    pub latency_broken_frames: u64,
    /// Each process's CPU time and memory, its last report.
    pub processes: Vec<ProcessRecord>,
    /// Every live cue and its answer, in order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub cues: Vec<serde_json::Value>,
    /// The live view, if the show was served.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveSummary>,
    /// Frames and control messages refused off the shared memory, by kind
    /// (docs/architecture.md, "Hostile peers").
    #[serde(skip_serializing_if = "genswarms_common::refusals::Refusals::is_empty")]
    pub refused: genswarms_common::refusals::Refusals,
}

/// What the live view served.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LiveSummary {
    /// The address it listened on.
    pub addr: String,
    /// Messages handed to subscribed clients (the SDK drops the oldest of a client more than
    /// `view::BACKLOG` behind).
    pub messages_offered: u64,
}

/// A stage's figures in the run summary, marked when the show's one-screen summary prints it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SummaryStage {
    /// The figures.
    #[serde(flatten)]
    pub stat: StageStat,
    /// One of the main stages.
    pub main: bool,
}

/// A recorded state kept for the field computed from it.
struct Recent {
    /// The state's sequence number (what its field's `source_seq` names).
    seq: u64,
    /// Its frame on the recording's timeline.
    frame: u64,
    /// Its six planes.
    data: Vec<f32>,
}

struct Active {
    summary: EpisodeSummary,
    kappa_m: f32,
    collision_sum: f64,
    /// The latest states, for the fields computed from them (a field names its state by
    /// `source_seq`; in realtime it may answer a state several ticks old).
    recent: VecDeque<Recent>,
    /// Fields whose state has not arrived yet (the intake drains states before fields, but a
    /// state can land in its queue after that drain), oldest first.
    pending_fields: VecDeque<(FrameHeader, Vec<f32>)>,
    /// The positions of the frame before this one on the timeline, and its frame number,
    /// for speeds (none at an episode's X_T and before its transition's first step).
    previous: Option<(u64, Vec<f32>)>,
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
    /// The monitor's own config: an episode whose frames carry its hash can be joined from
    /// them (a monitor started after the show, or a realtime frame ahead of its start).
    own: OwnConfig,
    /// The run's latency so far, and its current window.
    latency: LiveLatency,
    /// How long recording the last frame took (ns), recorded with the next.
    last_write_ns: u64,
    /// Every process's latest usage report.
    processes: Processes,
    /// When the monitor started, for its own usage.
    started: std::time::Instant,
}

/// What the worker needs of the monitor's config to open an episode from a frame header.
#[derive(Debug, Clone)]
pub struct OwnConfig {
    /// Its TOML text.
    pub text: String,
    /// Its hash.
    pub hash: u64,
    /// Its base seed.
    pub seed: u64,
    /// Drones.
    pub drones: u32,
    /// Steps K.
    pub steps: u32,
    /// κ in metres.
    pub kappa_m: f32,
    /// Lockstep, or realtime at its control period.
    pub mode: Mode,
    /// What its episodes form.
    pub field: String,
}

impl OwnConfig {
    /// The parts of `config` the worker uses.
    pub fn of(config: &genswarms_common::config::ShowConfig) -> Self {
        Self {
            text: config.to_toml(),
            hash: config.hash(),
            seed: config.seed,
            drones: config.drones,
            steps: config.steps,
            kappa_m: config.metrics.kappa_m(),
            field: genswarms_common::cue::describe(&config.field),
            mode: if config.realtime.enabled {
                Mode::Realtime {
                    period_ns: config.realtime.period_ns(),
                }
            } else {
                Mode::Lockstep
            },
        }
    }
}

/// An episode to open: from its start message, or from its frames when the monitor joined late.
#[derive(Debug)]
pub struct Begin {
    /// Episode id.
    pub episode: u64,
    /// Episode seed.
    pub seed: u64,
    /// Config hash.
    pub config_hash: u64,
    /// Config TOML text.
    pub config_text: String,
    /// Drones.
    pub drones: u32,
    /// Ticks K.
    pub steps: u32,
    /// κ in metres.
    pub kappa_m: f32,
    /// What the episode forms (`category chair`), for the summary.
    pub field: String,
}

/// The ticks an episode that ends without its end message had: the frames recorded, as far
/// as anyone can tell.
fn open_ticks(a: &Active) -> u32 {
    a.summary.ticks_recorded as u32
}

/// Adds a transition or hold frame's metrics to the episode's interlude summaries.
fn interlude_summary(ep: &mut Active, m: &crate::metrics::TickMetrics) {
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
}

impl Worker {
    /// A worker writing to `recorder`, for a show of `own` config.
    pub fn new(recorder: Recorder, mcap: PathBuf, own: OwnConfig) -> Self {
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
            latency: LiveLatency::new(own.mode),
            own,
            last_write_ns: 0,
            processes: Processes::default(),
            started: std::time::Instant::now(),
        }
    }

    /// Buffers the worker no longer needs, for the intake to reuse.
    pub fn take_spare(&mut self) -> Option<Vec<f32>> {
        self.spare.pop()
    }

    /// Handles one item; returns the frame buffer for reuse, if the item carried one.
    pub fn handle(&mut self, item: Item) -> Result<Option<Vec<f32>>, RecordError> {
        match item {
            Item::Start(b) => {
                if let Some(a) = self
                    .active
                    .as_mut()
                    .filter(|a| a.summary.episode == b.episode)
                {
                    // Joined from its frames before its start arrived, or a live cue changed
                    // the episode's field during the flight into it: its frames carry the new
                    // hash from here on.
                    a.config_hash = b.config_hash;
                    a.summary.field = b.field;
                    return Ok(None);
                }
                if let Some(a) = self.active.as_ref() {
                    let open = a.summary.episode;
                    self.end(open, open_ticks(a), 0)?;
                }
                self.begin(b, false)?;
                Ok(None)
            }
            Item::State(h, data) => self.state(h, data),
            Item::Field(h, data) => self.field(h, data),
            Item::Usage(u) => {
                self.usage(ProcessRecord::of(&u))?;
                Ok(None)
            }
            Item::Cue(reply) => {
                let event = serde_json::json!({
                    "id": reply.id,
                    "sender": reply.sender,
                    "accepted": reply.accepted,
                    "message": reply.message,
                    "field": reply.field,
                    "episode": self.active.as_ref().map(|a| a.summary.episode),
                });
                let frame = self.frames_written.saturating_sub(1);
                self.recorder.cue(frame, &event)?;
                self.recorder.commit()?;
                self.run.cues.push(event);
                Ok(None)
            }
            Item::End {
                episode,
                ticks,
                dropped,
            } => {
                if self
                    .active
                    .as_ref()
                    .is_some_and(|a| a.summary.episode == episode)
                {
                    self.end(episode, ticks, dropped)?;
                }
                Ok(None)
            }
        }
    }

    /// Opens an episode: the recording's metadata (once), its start event, its state.
    fn begin(&mut self, b: Begin, joined: bool) -> Result<(), RecordError> {
        if !self.wrote_metadata {
            let mut meta = BTreeMap::new();
            meta.insert("config_toml".into(), b.config_text.clone());
            meta.insert("config_hash".into(), format!("{:016x}", b.config_hash));
            meta.insert("genswarms_version".into(), env!("CARGO_PKG_VERSION").into());
            meta.insert("git_revision".into(), env!("GENSWARMS_GIT_REV").into());
            meta.insert("mcap_crate".into(), "0.26".into());
            self.recorder.metadata("genswarms", meta)?;
            self.wrote_metadata = true;
        }
        let event = serde_json::json!({
            "episode": b.episode,
            "event": "start",
            "config_hash": format!("{:016x}", b.config_hash),
            "seed": b.seed,
            "drones": b.drones,
            "steps": b.steps,
            "joined": joined,
        });
        self.recorder.episode(self.frames_written, &event)?;
        self.active = Some(Active {
            summary: EpisodeSummary {
                episode: b.episode,
                field: b.field,
                ticks_expected: b.steps as u64 + 1,
                joined,
                ..EpisodeSummary::default()
            },
            kappa_m: b.kappa_m,
            collision_sum: 0.0,
            recent: VecDeque::with_capacity(RECENT_STATES + 1),
            pending_fields: VecDeque::new(),
            previous: None,
            frame_base: self.frames_written,
            transition_frames: 0,
            config_hash: b.config_hash,
            smooth: Smoothness::default(),
        });
        Ok(())
    }

    /// The episode a frame of episode `episode` with config hash `hash` belongs to: the open
    /// one, or one opened from the frame (the open one, if another, ends with what it has).
    /// `None`: not a frame of this show.
    fn episode_for(&mut self, episode: u64, hash: u64) -> Result<bool, RecordError> {
        if self
            .active
            .as_ref()
            .is_some_and(|a| a.summary.episode == episode && a.config_hash == hash)
        {
            return Ok(true);
        }
        if hash != self.own.hash {
            return Ok(false);
        }
        if let Some(a) = self.active.as_ref() {
            let open = a.summary.episode;
            self.end(open, open_ticks(a), 0)?;
        }
        log::info!("recording episode {episode} from its frames (joined after its start)");
        let own = self.own.clone();
        self.begin(
            Begin {
                episode,
                seed: genswarms_common::episode::episode_seed(own.seed, episode),
                config_hash: own.hash,
                config_text: own.text,
                drones: own.drones,
                steps: own.steps,
                kappa_m: own.kappa_m,
                field: own.field,
            },
            true,
        )?;
        Ok(true)
    }

    fn state(&mut self, h: FrameHeader, data: Vec<f32>) -> Result<Option<Vec<f32>>, RecordError> {
        let dequeued = monotonic_ns();
        if !self.episode_for(h.episode, h.config_hash)? {
            return Ok(Some(data));
        }
        let Some(ep) = self.active.as_mut() else {
            return Ok(Some(data));
        };
        let n = h.n as usize;
        let frame = if h.has(flags::TRANSITION) {
            let step = (h.tick as u64).max(1);
            ep.transition_frames = ep.transition_frames.max(step);
            ep.frame_base + step - 1
        } else {
            ep.frame_base + ep.transition_frames + h.tick as u64
        };
        // X_T starts the episode's own timeline: its speed is 0, as the report's.
        if h.tick == 0 && !h.has(flags::TRANSITION) {
            ep.previous = None;
        }
        let positions = Planes::new(&data[..3 * n], n).expect("length checked on receive");
        let velocities = Planes::new(&data[3 * n..], n).expect("length checked on receive");
        let previous = ep
            .previous
            .as_ref()
            .filter(|(f, p)| *f < frame && p.len() == 3 * n)
            .map(|(f, p)| (Planes::new(p, n).expect("3·n positions"), frame - f));
        let mut m = frame_metrics(
            &mut self.nn,
            positions,
            previous,
            ep.kappa_m,
            &mut self.nn_out,
        );
        let mut kept = ep.previous.take().map(|(_, p)| p).unwrap_or_default();
        kept.clear();
        kept.extend_from_slice(&data[..3 * n]);
        ep.previous = Some((frame, kept));
        let interlude = h.has(flags::TRANSITION) || h.has(flags::FINAL_HOLD);
        if !interlude {
            ep.smooth
                .push((0..n).map(|i| [positions.x[i], positions.y[i], positions.z[i]]));
        }
        m.episode = h.episode;
        m.tick = h.tick;
        m.t_flow = h.t_flow;
        m.quarantined = h.quarantined;
        m.silent = h.silent;
        m.dropped_frames = ep.summary.dropped_frames;
        m.hover = h.has(flags::HOVER);
        m.final_frame = h.has(flags::FINAL);
        m.transition = h.has(flags::TRANSITION);
        m.hold = h.has(flags::FINAL_HOLD);
        // Transition steps keep the episode's smoothness as it stands (0 before its X_T).
        if !m.transition {
            let sm = ep.smooth.metrics();
            (m.acc, m.jerk) = (sm.acc, sm.jerk);
        }
        m.seq = h.seq;
        m.source_seq = (h.source_seq != genswarms_common::msg::NO_SOURCE).then_some(h.source_seq);
        m.stamps_ns = Stamps {
            monitor_dequeued: dequeued,
            monitor_measured: monotonic_ns(),
            previous_write_ns: self.last_write_ns,
            ..Stamps::of(&h)
        };
        let write_start = monotonic_ns();
        let kappa = ep.kappa_m;
        let nn = &self.nn_out;
        self.recorder
            .points(frame, positions, velocities, |i| nn[i] < kappa)?;
        self.frames_written = self.frames_written.max(frame + 1);
        let timing = FrameTiming {
            episode: h.episode,
            tick: h.tick,
            seq: h.seq,
            source_seq: m.source_seq,
            kind: FrameKind {
                transition: m.transition,
                hold: m.hold,
                hover: m.hover,
                final_frame: m.final_frame,
            },
            stamps: m.stamps_ns,
        };
        let released = if interlude {
            interlude_summary(ep, &m);
            Some(data)
        } else {
            self.trajectory_frame(&h, &m, frame, data)?
        };
        // Clouds and metrics go into chunks of their own, written out every few seconds
        // (`record::mcap_sink`'s spans).
        self.recorder.metrics(frame, &m)?;
        let now = monotonic_ns();
        self.last_write_ns = now - write_start;
        if let Some(window) = self.latency.frame(&timing, now) {
            self.recorder.latency(frame, &window)?;
            let own =
                ProcessUsage::measure(Role::Monitor, self.started, self.run.dropped_frames, false);
            self.usage(ProcessRecord::of(&own))?;
        }
        self.recorder.commit()?;
        Ok(released)
    }

    /// A formation frame's part of the episode's summary, and the field that waited for it.
    /// Returns a buffer to reuse (the oldest state kept for its field).
    fn trajectory_frame(
        &mut self,
        h: &FrameHeader,
        m: &crate::metrics::TickMetrics,
        frame: u64,
        data: Vec<f32>,
    ) -> Result<Option<Vec<f32>>, RecordError> {
        let Some(ep) = self.active.as_mut() else {
            return Ok(Some(data));
        };
        ep.summary.ticks_recorded += 1;
        ep.summary.quarantined += h.quarantined as u64;
        ep.summary.max_silent = ep.summary.max_silent.max(h.silent);
        ep.collision_sum += m.collision_pct;
        if h.tick == 0 {
            ep.summary.init_pct = Some(m.collision_pct);
        }
        if h.has(flags::FINAL) {
            ep.summary.fin_pct = Some(m.collision_pct);
        }
        if let Some(d) = m.min_distance_m {
            ep.summary.min_distance_m = Some(ep.summary.min_distance_m.map_or(d, |x| x.min(d)));
        }
        // Keep the state for the field computed from it; recycle the oldest buffer.
        ep.recent.push_back(Recent {
            seq: h.seq,
            frame,
            data,
        });
        let oldest = (ep.recent.len() > RECENT_STATES).then(|| ep.recent.pop_front());
        // A field that overtook this state can be written now; older ones never will be.
        let mut matched = None;
        while let Some((fh, field)) = ep
            .pending_fields
            .pop_front_if(|(fh, _)| fh.source_seq <= h.seq)
        {
            if fh.source_seq == h.seq {
                matched = Some((fh, field));
            } else {
                self.spare.push(field);
            }
        }
        if let Some((fh, field)) = matched {
            self.write_field(&fh, &field)?;
            self.spare.push(field);
        }
        Ok(oldest.flatten().map(|r| r.data))
    }

    /// Records a process's usage report and keeps it as that process's latest.
    fn usage(&mut self, r: ProcessRecord) -> Result<(), RecordError> {
        let frame = self.frames_written.saturating_sub(1);
        self.recorder.process(frame, &r)?;
        self.processes.update(r);
        Ok(())
    }

    fn field(&mut self, h: FrameHeader, data: Vec<f32>) -> Result<Option<Vec<f32>>, RecordError> {
        let Some(ep) = self
            .active
            .as_mut()
            .filter(|a| a.summary.episode == h.episode && a.config_hash == h.config_hash)
        else {
            return Ok(Some(data));
        };
        if ep.recent.iter().any(|r| r.seq == h.source_seq) {
            self.write_field(&h, &data)?;
            return Ok(Some(data));
        }
        // The intake drains the state queue before the field queue, yet a state can land in
        // its queue after that drain and its field before the next: hold the field for it.
        if ep.recent.back().is_none_or(|r| r.seq < h.source_seq)
            && ep.pending_fields.len() < RECENT_STATES
        {
            ep.pending_fields.push_back((h, data));
            return Ok(None);
        }
        log::debug!(
            "the field computed from state {} has no recorded state; not recorded",
            h.source_seq
        );
        Ok(Some(data))
    }

    /// Records `data` (the field of the state `h.source_seq`) at that state's positions and
    /// on its frame of the timeline.
    fn write_field(&mut self, h: &FrameHeader, data: &[f32]) -> Result<(), RecordError> {
        let Some(ep) = self.active.as_ref() else {
            return Ok(());
        };
        let n = h.n as usize;
        match ep.recent.iter().find(|r| r.seq == h.source_seq) {
            Some(r) if r.data.len() == 6 * n => {
                let positions = Planes::new(&r.data[..3 * n], n).expect("6·n state values");
                let field = Planes::new(data, n).expect("length checked on receive");
                self.recorder.field(r.frame, positions, field)
            }
            _ => Ok(()),
        }
    }

    fn end(&mut self, episode: u64, ticks: u32, dropped: u64) -> Result<(), RecordError> {
        let Some(mut ep) = self.active.take() else {
            return Ok(());
        };
        ep.summary.ticks_expected = u64::from(ticks);
        if ep.summary.episode != episode {
            log::warn!(
                "end of episode {episode} while recording {}",
                ep.summary.episode
            );
        }
        ep.summary.dropped_frames = dropped;
        Self::close(&mut ep);
        let event = serde_json::json!({
            "episode": ep.summary.episode,
            "event": "end",
            "config_hash": format!("{:016x}", ep.config_hash),
            "summary": ep.summary,
        });
        let last = self.frames_written.saturating_sub(1);
        self.recorder.episode(last, &event)?;
        self.run.dropped_frames += dropped;
        self.run.episodes.push(ep.summary);
        Ok(())
    }

    /// The figures of `ep` that are known once its frames are in.
    fn close(ep: &mut Active) {
        ep.summary.smoothness = ep.smooth.metrics();
        ep.summary.traj_pct = if ep.summary.ticks_recorded > 0 {
            ep.collision_sum / ep.summary.ticks_recorded as f64
        } else {
            0.0
        };
    }

    /// Finalises the recording and returns the run summary. An episode still under way (the
    /// run was stopped, or its navigator lost) is listed as cut, with the frames it recorded:
    /// the summary said nothing of them, as if none had been recorded.
    pub fn finish(mut self) -> Result<RunSummary, RecordError> {
        if let Some(mut ep) = self.active.take() {
            Self::close(&mut ep);
            ep.summary.cut = true;
            self.run.episodes.push(ep.summary);
        }
        let own = ProcessUsage::measure(Role::Monitor, self.started, self.run.dropped_frames, true);
        self.usage(ProcessRecord::of(&own))?;
        self.recorder.finish()?;
        self.run.finalised = true;
        self.run.latency = self
            .latency
            .run_stats()
            .into_iter()
            .map(|stat| SummaryStage {
                main: crate::latency::stages::STAGES
                    .iter()
                    .any(|d| d.main && d.name == stat.name),
                stat,
            })
            .collect();
        self.run.latency_broken_frames = self.latency.collector().broken_frames;
        self.run.processes = self.processes.all().to_vec();
        Ok(self.run)
    }
}
