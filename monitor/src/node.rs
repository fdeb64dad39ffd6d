//! The monitor node: it joins the handshake as a required peer, copies every state and field
//! frame out of shared memory into a bounded channel, and lets the [`Worker`] thread measure
//! and record. The channel is bounded by the bytes of the frames it holds, not by their count,
//! so a fast show of a small swarm queues as many frames as a slow one of a large swarm
//! ([`CHANNEL_BYTES`]). When it is full a frame is dropped and counted, never waited for; gaps
//! in a publisher's sequence numbers (frames overwritten in shared memory) count the same way.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use crossbeam::channel::{self, Receiver, Sender};
use genswarms_common::Error as CommonError;
use genswarms_common::config::ShowConfig;
use genswarms_common::ipc::{IpcSettings, attach_polled, due, process_until_stopped};
use genswarms_common::msg::{Role, Stage};
use genswarms_common::refusals::{Refusal, Refusals};
use genswarms_common::session::{ControlEvent, PeerSession, READY_INTERVAL, Stop};
use genswarms_common::topic::{FrameSubscriber, FrameTopic, Topics, UsageSubscriber};
use genswarms_common::usage::role_of;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::*;

use crate::record::Recorder;
use crate::record::mcap_sink::CHANNELS;
use crate::view::{ClientCue, LiveView};
use crate::worker::{Begin, Item, OwnConfig, RunSummary, Worker};
use crate::{Error, Result};
use genswarms_common::cue::{CueReply, CueRequest};
use genswarms_common::topic::{JsonPublisher, JsonSubscriber};

/// Bytes of frames the channel may hold before it drops (bounds the monitor's memory).
pub const CHANNEL_BYTES: usize = 512 << 20;

/// Options of a monitor run.
#[derive(Debug, Clone)]
pub struct MonitorOptions {
    /// The recording to write.
    pub mcap: PathBuf,
    /// Show time between ticks on the recording's timeline (ns).
    pub frame_period_ns: u64,
    /// Where to write the run summary (JSON), if anywhere.
    pub summary: Option<PathBuf>,
    /// Serve the show live over the Foxglove WebSocket protocol on this `HOST:PORT`.
    pub live: Option<String>,
}

/// Bytes of frames queued between the intake and the worker.
#[derive(Debug, Default)]
struct Queued(AtomicUsize);

impl Queued {
    /// Takes `bytes` of the budget, or refuses when they would pass [`CHANNEL_BYTES`].
    fn take(&self, bytes: usize) -> bool {
        self.0
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |q| {
                (q + bytes <= CHANNEL_BYTES).then_some(q + bytes)
            })
            .is_ok()
    }

    fn release(&self, bytes: usize) {
        self.0.fetch_sub(bytes, Ordering::AcqRel);
    }
}

struct Intake {
    /// Unbounded: [`Queued`] bounds it by bytes.
    tx: Sender<Item>,
    queued: Arc<Queued>,
    free: Receiver<Vec<f32>>,
    /// The last `seq` of each publisher, by topic slot: gaps in one publisher's numbers are
    /// frames lost; two publishers (a restarted generator, or a stranger) number apart.
    last_seq: std::collections::HashMap<(usize, UniquePublisherId), u64>,
    dropped: u64,
    /// Frames refused before recording (docs/architecture.md, "Hostile peers").
    refused: Refusals,
    /// The processes that sent their end-of-process usage report.
    ended: std::collections::HashSet<Role>,
}

impl Intake {
    fn buffer(&self, len: usize) -> Vec<f32> {
        let mut v = self.free.try_recv().unwrap_or_default();
        v.clear();
        v.reserve(len);
        v
    }

    /// Queues `item`; a frame that does not fit in [`CHANNEL_BYTES`] is dropped and counted.
    fn send(&mut self, item: Item) {
        let bytes = item.frame_bytes();
        if !self.queued.take(bytes) {
            self.dropped += 1;
            return;
        }
        if self.tx.send(item).is_err() {
            self.queued.release(bytes); // the worker has gone (it failed and said why)
        }
    }

    /// Queues every usage report that arrived.
    fn drain_usage(&mut self, sub: &UsageSubscriber) {
        loop {
            match sub.receive() {
                Ok(Some(u)) => {
                    if let Some(r) = role_of(u.role)
                        && u.at_end != 0
                    {
                        self.ended.insert(r);
                    }
                    // Reports are tiny and never dropped for the frames' budget.
                    let _ = self.tx.send(Item::Usage(u));
                }
                Ok(None) => return,
                Err(e) => {
                    log::debug!("usage reports: {e}");
                    return;
                }
            }
        }
    }

    /// Copies every queued frame of `sub` into the channel; returns how many arrived.
    fn drain(&mut self, sub: &FrameSubscriber, topic: FrameTopic) -> Result<usize> {
        sub.clear_wakeups();
        let slot = (topic == FrameTopic::Field) as usize;
        let mut arrived = 0;
        loop {
            let Some(sample) = sub.receive_unchecked()? else {
                return Ok(arrived);
            };
            let mut h = *sample.user_header();
            h.stamp(Stage::MonitorReceived);
            let publisher = (slot, sample.header().publisher_id());
            if let Some(&last) = self.last_seq.get(&publisher)
                && h.seq > last.saturating_add(1)
            {
                self.dropped += h.seq - last - 1;
            }
            self.last_seq.insert(publisher, h.seq);
            if let Err(CommonError::Frame { topic, message }) = sub.check(&sample) {
                self.refused
                    .refuse(Refusal::Malformed, &format!("a {topic} frame"), || message);
                continue;
            }
            arrived += 1;
            let mut data = self.buffer(sample.payload().len());
            data.extend_from_slice(sample.payload());
            drop(sample);
            self.send(match topic {
                FrameTopic::State => Item::State(h, data),
                FrameTopic::Field => Item::Field(h, data),
            });
        }
    }
}

/// Runs the monitor until the navigator shuts the run down or a signal arrives; the recording
/// is finalised either way.
pub fn run(ipc: &IpcSettings, config: &ShowConfig, opts: &MonitorOptions) -> Result<RunSummary> {
    let node = ipc.create_node(Role::Monitor.name())?;
    // A monitor killed before this one leaves its ports behind.
    let _ = node.try_cleanup_dead_nodes();
    let topics = Topics::new(ipc);
    let session = PeerSession::open(&node, ipc, Role::Monitor, config.clone())?;
    let buffer = config.ipc.subscriber_buffer as usize;
    let states = topics
        .open_frames(&node, FrameTopic::State, &config.ipc)?
        .subscriber(buffer)?;
    let fields = topics
        .open_frames(&node, FrameTopic::Field, &config.ipc)?
        .subscriber(buffer)?;
    if let Some(dir) = opts.mcap.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| CommonError::Io {
            action: "creating output folder",
            path: dir.to_path_buf(),
            source,
        })?;
    }
    // A realtime show's frames are one control period apart on its timeline, so Foxglove plays
    // it at the pace it flew.
    let frame_period_ns = if config.realtime.enabled {
        config.realtime.period_ns()
    } else {
        opts.frame_period_ns
    };
    // The view first: a taken address fails before the recording's file is touched.
    let (client_cues_tx, client_cues) = channel::bounded::<ClientCue>(64);
    let view = match &opts.live {
        Some(addr) => Some(Arc::new(LiveView::start(addr, &CHANNELS, client_cues_tx)?)),
        None => None,
    };
    let mut recorder = Recorder::create(&opts.mcap, frame_period_ns)?
        .with_span(std::time::Duration::from_millis(config.record.span_ms));
    if let Some(view) = &view {
        recorder.attach_live(Arc::clone(view));
    }
    let frame_bytes = 4 * 6 * config.drones as usize;
    // Spare buffers kept for reuse: as many as a full channel of state frames, at most 4096.
    let spares = (CHANNEL_BYTES / frame_bytes.max(1)).clamp(16, 4096);
    let (tx, rx) = channel::unbounded::<Item>();
    let queued = Arc::new(Queued::default());
    let (free_tx, free_rx) = channel::bounded::<Vec<f32>>(spares);
    let worker_queued = Arc::clone(&queued);
    let worker = Worker::new(recorder, opts.mcap.clone(), OwnConfig::of(config));
    let realtime = config.realtime.enabled;
    let handle = std::thread::Builder::new()
        .name("monitor-worker".into())
        .spawn(
            move || -> std::result::Result<RunSummary, crate::record::mcap_sink::RecordError> {
                if realtime {
                    yield_to_the_show();
                }
                let mut worker = worker;
                let mut failure = None;
                for item in rx {
                    worker_queued.release(item.frame_bytes());
                    if failure.is_some() {
                        continue; // keep draining so the intake never blocks
                    }
                    match worker.handle(item) {
                        Ok(Some(buf)) => {
                            let _ = free_tx.try_send(buf);
                        }
                        Ok(None) => {}
                        Err(e) => failure = Some(e),
                    }
                    while let Some(buf) = worker.take_spare() {
                        let _ = free_tx.try_send(buf);
                    }
                }
                if let Some(e) = failure {
                    let _ = worker.finish();
                    return Err(e);
                }
                worker.finish()
            },
        )
        .map_err(|source| CommonError::Io {
            action: "spawning the monitor worker",
            path: PathBuf::from("monitor-worker"),
            source,
        })?;

    let mut intake = Intake {
        tx,
        queued,
        free: free_rx,
        last_seq: Default::default(),
        dropped: 0,
        refused: Refusals::default(),
        ended: Default::default(),
    };
    let cues = topics.open_cues(&node)?;
    let side = Side {
        usage: topics.open_usage(&node)?.subscriber()?,
        cue_requests: cues.request_publisher()?,
        cue_replies: cues.reply_subscriber()?,
        client_cues,
        view: view.clone(),
    };
    let loop_result = receive_loop(&session, (&states, &fields), &side, config, &mut intake);
    if let Err(e) = &loop_result {
        // Said now: finishing the recording (the frames still queued) takes a while.
        log::warn!("{e}; finishing the recording with what arrived");
    }
    if matches!(loop_result, Ok(Stop::Shutdown)) {
        final_usage(&side.usage, &mut intake);
    }
    side.forward_cues(&mut intake);
    session.bye();
    let mut refused = std::mem::take(&mut intake.refused);
    refused.merge(&session.refusals());
    drop(intake); // closes the channel: the worker finishes the file
    let mut summary = handle
        .join()
        .map_err(|_| Error::WorkerPanicked)?
        .map_err(Error::Record)?;
    summary.refused = refused;
    drop(side);
    if let Some(view) = view {
        summary.live = Some(crate::worker::LiveSummary {
            addr: view.addr().to_string(),
            messages_offered: view.offered(),
        });
        if let Ok(view) = Arc::try_unwrap(view) {
            view.stop();
        }
    }
    // The summary of what was recorded is written even when the run failed (a lost
    // navigator): it lists every episode that ended.
    if let Some(path) = &opts.summary {
        write_summary(path, &summary)?;
    }
    loop_result?;
    Ok(summary)
}

/// Nice value of the worker thread: the metrics and the recording yield the cores to the
/// generator and the navigator, so the monitor never stands on the show's critical path
/// (docs/realtime.md, "Latency": on 2 cores it cut the generator's wake-up p99 from
/// 1.9–2.6 ms to 0.3–1.3 ms at 2048 drones, and the worker still keeps up; SCHED_IDLE cut it
/// further but let the worker's queue grow to 24 ms). The intake thread keeps the default, as
/// it must take frames out of shared memory promptly. Realtime only: a lockstep show of a
/// small swarm runs thousands of ticks a second, and a worker yielding on a loaded machine fell
/// so far behind that draining its queue after a SIGTERM outlasted the launcher's grace (the
/// recording was cut unfinished in a CI run); in realtime the ticks come at the control rate.
const WORKER_NICE: i32 = 10;

/// Lowers the calling thread's scheduling weight to [`WORKER_NICE`] (Linux: a thread's nice
/// value is its own).
fn yield_to_the_show() {
    // SAFETY: gettid and setpriority on the calling thread only.
    let ok = unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, WORKER_NICE) == 0
    };
    if !ok {
        log::debug!("the monitor's worker keeps its priority (setpriority failed)");
    }
}

fn write_summary(path: &Path, summary: &RunSummary) -> Result<()> {
    let json = serde_json::to_string_pretty(summary).expect("summaries serialise");
    std::fs::write(path, json).map_err(|source| {
        CommonError::Io {
            action: "writing summary",
            path: path.to_path_buf(),
            source,
        }
        .into()
    })
}

/// After the shutdown: the end reports of the navigator and the generator, for at most
/// [`FINAL_USAGE_WAIT`] (the generator sends its own as it leaves; a show shorter than a
/// second may have sent no other).
fn final_usage(usage: &UsageSubscriber, intake: &mut Intake) {
    let waiting_since = std::time::Instant::now();
    loop {
        intake.drain_usage(usage);
        let missing = [Role::Navigator, Role::Generator]
            .iter()
            .any(|r| !intake.ended.contains(r));
        if !missing || waiting_since.elapsed() >= FINAL_USAGE_WAIT {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// How long the monitor waits after the shutdown for its peers' end-of-process usage.
const FINAL_USAGE_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

/// What the monitor serves beside the frames: usage reports, live cues (its clients' and
/// their answers) and the live view.
struct Side {
    usage: UsageSubscriber,
    cue_requests: JsonPublisher,
    cue_replies: JsonSubscriber,
    client_cues: Receiver<ClientCue>,
    view: Option<Arc<LiveView>>,
}

impl Side {
    /// Sends the cues the live view's clients published to the generator (a malformed one is
    /// answered here), and records every answer the generator gave; the clients hear the
    /// answers as status messages.
    fn forward_cues(&self, intake: &mut Intake) {
        while let Ok(cue) = self.client_cues.try_recv() {
            match genswarms_common::cue::field_from_json(&cue.payload) {
                Ok(field) => {
                    let request = CueRequest {
                        id: cue.id,
                        sender: cue.sender,
                        field,
                    };
                    if let Err(e) = self.cue_requests.send(&request) {
                        log::warn!("a client's cue was not sent: {e}");
                    }
                }
                Err(why) => {
                    let message = format!("cue refused: {why}");
                    log::warn!("{}: {message}", cue.sender);
                    if let Some(v) = &self.view {
                        v.status(false, &message);
                    }
                    let _ = intake.tx.send(Item::Cue(CueReply {
                        id: cue.id,
                        sender: cue.sender,
                        accepted: false,
                        message,
                        field: Default::default(),
                    }));
                }
            }
        }
        loop {
            match self.cue_replies.receive::<CueReply>() {
                Ok(Some(reply)) => {
                    if let Some(v) = &self.view {
                        v.status(reply.accepted, &reply.message);
                    }
                    let _ = intake.tx.send(Item::Cue(reply));
                }
                Ok(None) => return,
                Err(e) => {
                    log::warn!("ignoring a cue answer: {e}");
                    return;
                }
            }
        }
    }
}

fn receive_loop(
    session: &PeerSession,
    (states, fields): (&FrameSubscriber, &FrameSubscriber),
    side: &Side,
    config: &ShowConfig,
    intake: &mut Intake,
) -> Result<Stop> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| CommonError::ipc("create waitset", e))?;
    // Polled as well as notified: an iceoryx2 wake-up can be lost (`ipc::POLL_QUIET_LISTENER`).
    let state_guard = attach_polled(&waitset, states.listener(), "state")?;
    let field_guard = attach_polled(&waitset, fields.listener(), "field")?;
    let control_guard = attach_polled(&waitset, session.listener(), "control")?;
    let ready_guard = waitset
        .attach_interval(READY_INTERVAL)
        .map_err(|e| CommonError::ipc("attach ready interval", e))?;
    session.announce_ready()?;
    log::info!("monitor up, run {}", config_label(config));

    let mut in_episode = false;
    let mut dropped_at_start = 0u64;
    let mut failure: Option<Error> = None;
    let mut stop = Stop::Signal;
    let result = process_until_stopped(&waitset, |id| {
        intake.drain_usage(&side.usage);
        side.forward_cues(intake);
        // A lost navigator ends the run: the recording is finished with what arrived.
        if id.has_event_from(&ready_guard)
            && let Err(e) = session.on_ready_interval(in_episode)
        {
            failure = Some(e.into());
            return CallbackProgression::Stop;
        }
        // States before fields: field k is always queued after state k.
        if due(&id, &state_guard) || due(&id, &field_guard) {
            let drained = intake
                .drain(states, FrameTopic::State)
                .and_then(|s| Ok(s + intake.drain(fields, FrameTopic::Field)?));
            match drained {
                Ok(0) => {}
                Ok(_) => session.heard_navigator(),
                Err(e) => {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
        }
        if due(&id, &control_guard) {
            let events = match session.poll() {
                Ok(ev) => ev,
                Err(e) => {
                    failure = Some(e.into());
                    return CallbackProgression::Stop;
                }
            };
            for ev in events {
                match ev {
                    ControlEvent::Start {
                        episode,
                        seed,
                        config,
                        config_text,
                        ..
                    } => {
                        in_episode = true;
                        dropped_at_start = intake.dropped;
                        intake.send(Item::Start(Begin {
                            episode,
                            seed,
                            config_hash: config.hash(),
                            config_text,
                            drones: config.drones,
                            steps: config.steps,
                            kappa_m: config.metrics.kappa_m(),
                            field: genswarms_common::cue::describe(&config.field),
                        }));
                    }
                    ControlEvent::End { episode, ticks } => {
                        // Everything of the episode was queued before its end was announced.
                        let drained = intake
                            .drain(states, FrameTopic::State)
                            .and_then(|_| intake.drain(fields, FrameTopic::Field));
                        if let Err(e) = drained {
                            failure = Some(e);
                            return CallbackProgression::Stop;
                        }
                        in_episode = false;
                        let dropped = intake.dropped - dropped_at_start;
                        // The end must reach the worker, whatever the frames' budget.
                        let _ = intake.tx.send(Item::End {
                            episode,
                            ticks,
                            dropped,
                        });
                        // Every frame is copied out: the publishers may go.
                        session.drained();
                    }
                    ControlEvent::Shutdown => {
                        stop = Stop::Shutdown;
                        return CallbackProgression::Stop;
                    }
                }
            }
        }
        CallbackProgression::Continue
    });
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| CommonError::ipc("monitor waitset", e))?;
    Ok(stop)
}

fn config_label(config: &ShowConfig) -> String {
    format!("{} drones, {} steps", config.drones, config.steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_queue_takes_frames_up_to_its_byte_budget_and_frees_them_as_the_worker_goes() {
        let q = Queued::default();
        assert!(q.take(CHANNEL_BYTES - 10));
        assert!(!q.take(11), "past the budget");
        assert!(q.take(10), "exactly to the budget");
        assert!(!q.take(1));
        q.release(CHANNEL_BYTES / 2);
        assert!(q.take(CHANNEL_BYTES / 2));
        assert!(!q.take(1));
    }
}
