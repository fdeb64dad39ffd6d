//! The generator node: it publishes the field of the states it receives, computed by its
//! [`VelocityField`] at exactly those positions, and tagged with the state's sequence number,
//! tick and flow time. It sleeps on a WaitSet between frames.
//!
//! In lockstep it answers every state, in order. In realtime it always works on the newest
//! state: the states that arrived while it computed are dropped and counted, so the field it
//! publishes is as fresh as it can be, and a slow field costs the swarm staleness, never a
//! backlog. A generator that starts while an episode is under way (a restart) joins it from
//! the first state it receives: the state's config hash must equal its own, and the episode's
//! seed follows from the config and the episode number.

use genswarms_common::config::ShowConfig;
use genswarms_common::cue::{self, CueReply, CueRequest};
use genswarms_common::episode::episode_seed;
use genswarms_common::ipc::{IpcSettings, attach_polled, due, process_until_stopped};
use genswarms_common::msg::{FrameHeader, Role, Stage, flags};
use genswarms_common::planes::{Planes, PlanesMut};
use genswarms_common::refusals::{Refusal, Refusals};
use genswarms_common::session::{ControlEvent, PeerSession, READY_INTERVAL, Stop};
use genswarms_common::topic::{FramePublisher, FrameSample, FrameTopic, Topics};
use genswarms_common::topic::{JsonPublisher, JsonSubscriber};
use genswarms_common::usage::UsageReporter;
use genswarms_common::{Error as CommonError, clock};
use iceoryx2::prelude::*;

use crate::field::VelocityField;
use crate::{Error, Result};

/// What the node did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NodeReport {
    /// Episodes served.
    pub episodes: u64,
    /// Field frames published.
    pub fields: u64,
    /// Frames and messages refused off the shared memory, by kind (docs/architecture.md,
    /// "Hostile peers"): states of another show or size, malformed ones, bad control
    /// messages, bad cues.
    pub refused: Refusals,
    /// Realtime: states skipped for a newer one that arrived before their field was begun.
    pub superseded: u64,
    /// Episodes joined from their frames (a restarted generator), not from their start.
    pub joined: u64,
    /// Total time spent in the field source (ns).
    pub field_ns: u64,
    /// States found by polling, not by their iceoryx2 wake-up: lost ones, see
    /// [`genswarms_common::ipc::POLL_QUIET_LISTENER`].
    pub lost_wakeups: u64,
}

struct Episode {
    id: u64,
    seed: u64,
    config: ShowConfig,
    /// `config.hash()`: a live cue's episode has its own.
    hash: u64,
    began: bool,
}

/// The node's state between wake-ups.
struct Generator<'a> {
    config: &'a ShowConfig,
    hash: u64,
    session: &'a PeerSession,
    source: Box<dyn VelocityField + Send>,
    fields: FramePublisher,
    out: Vec<f32>,
    episode: Option<Episode>,
    report: NodeReport,
    /// The field the source computes (the show's, or the last cue's).
    source_field: genswarms_common::config::FieldSource,
    /// The field of an accepted cue, built when it was checked, for its episode's start.
    cued: Option<(
        genswarms_common::config::FieldSource,
        Box<dyn VelocityField + Send>,
    )>,
}

impl Generator<'_> {
    /// The episode of state `h`: the one under way, or (a restart, or a realtime state that
    /// overtook its episode's start) the one its header names when its config is ours.
    fn episode_of(&mut self, h: &FrameHeader) -> Option<&mut Episode> {
        let known = self
            .episode
            .as_ref()
            .is_some_and(|e| e.id == h.episode && h.config_hash == e.hash);
        if !known {
            if h.config_hash != self.hash {
                let ours = self.hash;
                self.report
                    .refused
                    .refuse(Refusal::WrongConfig, "a state", || {
                        format!(
                            "episode {}, config {:016x} (ours {ours:016x})",
                            h.episode, h.config_hash
                        )
                    });
                return None;
            }
            log::info!(
                "joining episode {} from its frames (tick {})",
                h.episode,
                h.tick
            );
            self.use_field(self.config.field.clone());
            self.episode = Some(Episode {
                id: h.episode,
                seed: episode_seed(self.config.seed, h.episode),
                config: self.config.clone(),
                hash: self.hash,
                began: false,
            });
            self.report.episodes += 1;
            self.report.joined += 1;
        }
        self.episode.as_mut()
    }

    /// Computes and publishes the field of `sample`.
    fn answer(&mut self, sample: &FrameSample) -> Result<()> {
        let received = clock::monotonic_ns();
        let h = *sample.user_header();
        if h.has(flags::TRANSITION) || h.has(flags::FINAL_HOLD) || h.has(flags::FINAL) {
            return Ok(()); // a flight, a hold and the final state need no field
        }
        let Some(ep) = self.episode_of(&h) else {
            return Ok(());
        };
        let drones = ep.config.drones;
        if h.n != drones {
            self.report
                .refused
                .refuse(Refusal::WrongSize, "a state", || {
                    format!("{} drones, the swarm has {drones}", h.n)
                });
            return Ok(());
        }
        let n = h.n as usize;
        let data = sample.payload();
        let positions = Planes::new(&data[..3 * n], n).expect("payload length checked on receive");
        let (session, source) = (self.session, &mut self.source);
        let ep = self.episode.as_mut().expect("episode_of found one");
        if !ep.began {
            // The setup can take seconds (a large swarm's target assignment): the navigator
            // hears that the generator is working, not silent.
            session
                .while_working(|| source.begin_episode(&ep.config, ep.id, ep.seed, positions))?;
            ep.began = true;
        }
        self.out.resize(3 * n, 0.0);
        let t0 = clock::monotonic_ns();
        source.field(
            h.t_flow,
            positions,
            PlanesMut::new(&mut self.out, n).expect("3·n buffer"),
        );
        let t1 = clock::monotonic_ns();
        self.report.field_ns += t1 - t0;
        let mut header = FrameHeader {
            source_seq: h.seq,
            source_tick: h.tick,
            flags: 0,
            stamps: [0; genswarms_common::msg::STAGE_SLOTS],
            ..h
        };
        header.stamps[Stage::StatePublished as usize] = h.stamp_of(Stage::StatePublished);
        header.stamps[Stage::StateReceived as usize] = received;
        header.stamps[Stage::FieldComputed as usize] = t1;
        header.stamp(Stage::FieldPublished);
        self.fields.publish(header, &self.out)?;
        self.report.fields += 1;
        Ok(())
    }

    /// Makes the source compute `field`: the cue's, built when it was checked, or a new one
    /// (a restarted generator joining a cued episode). A field that cannot be built keeps the
    /// source as it was, and says so.
    fn use_field(&mut self, field: genswarms_common::config::FieldSource) {
        if field == self.source_field {
            return;
        }
        let built = match self.cued.take() {
            Some((f, source)) if f == field => Ok(source),
            _ => crate::network::velocity_field(&self.config.with_field(field.clone())),
        };
        match built {
            Ok(source) => {
                log::info!("the field is now {}", cue::describe(&field));
                self.source = source;
                self.source_field = field;
            }
            Err(e) => log::error!("cannot fly {}: {e}", cue::describe(&field)),
        }
    }

    /// Checks every cue that arrived and answers each on `cued`.
    fn serve_cues(&mut self, requests: &JsonSubscriber, replies: &JsonPublisher) {
        loop {
            let request: CueRequest = match requests.receive() {
                Ok(Some(r)) => r,
                Ok(None) => return,
                Err(e) => {
                    self.report
                        .refused
                        .refuse(Refusal::BadCue, "a cue", || e.to_string());
                    continue;
                }
            };
            let what = cue::describe(&request.field);
            let checked = if !self.config.realtime.enabled {
                Err("live cues change realtime shows only (this show is lockstep)".to_string())
            } else {
                let cued = self.config.with_field(request.field.clone());
                cued.validate()
                    .map_err(|e| e.to_string())
                    .and_then(|()| crate::network::velocity_field(&cued).map_err(|e| e.to_string()))
            };
            let (accepted, message) = match checked {
                Ok(source) => {
                    self.cued = Some((request.field.clone(), source));
                    (true, format!("{what}: accepted, the drones fly to it next"))
                }
                Err(why) => (false, format!("{what}: refused: {why}")),
            };
            if accepted {
                log::info!("cue from {}: {message}", request.sender);
            } else {
                log::warn!("cue from {}: {message}", request.sender);
            }
            let reply = CueReply {
                id: request.id,
                sender: request.sender,
                accepted,
                message,
                field: request.field,
            };
            if let Err(e) = replies.send(&reply) {
                log::warn!("the reply to a cue was not sent: {e}");
            }
        }
    }

    /// Applies the control events the session read.
    fn control(&mut self, events: Vec<ControlEvent>) -> Option<Stop> {
        for ev in events {
            match ev {
                ControlEvent::Start {
                    episode: id,
                    seed,
                    config,
                    ..
                } => {
                    let hash = config.hash();
                    if self
                        .episode
                        .as_ref()
                        .is_some_and(|e| e.id == id && e.hash == hash)
                    {
                        continue; // joined from its frames before its start arrived
                    }
                    log::debug!("episode {id} starts");
                    self.use_field(config.field.clone());
                    self.episode = Some(Episode {
                        id,
                        seed,
                        config: *config,
                        hash,
                        began: false,
                    });
                    self.report.episodes += 1;
                }
                ControlEvent::End { episode, .. } => {
                    if self.episode.as_ref().is_some_and(|e| e.id == episode) {
                        self.episode = None;
                    }
                }
                ControlEvent::Shutdown => return Some(Stop::Shutdown),
            }
        }
        None
    }
}

/// Runs the generator node until the navigator shuts the run down or a signal arrives.
pub fn run(
    ipc: &IpcSettings,
    config: &ShowConfig,
    source: Box<dyn VelocityField + Send>,
) -> Result<(NodeReport, Stop)> {
    let node = ipc.create_node(Role::Generator.name())?;
    // A generator killed before this one (a restart) leaves its ports behind; they would count
    // against the field service's publishers.
    let _ = node.try_cleanup_dead_nodes();
    let topics = Topics::new(ipc);
    let session = PeerSession::open(&node, ipc, Role::Generator, config.clone())?;
    let states = topics
        .open_frames(&node, FrameTopic::State, &config.ipc)?
        .subscriber(genswarms_common::topic::LOCKSTEP_BUFFER)?;
    let fields = topics
        .open_frames(&node, FrameTopic::Field, &config.ipc)?
        .publisher(config.drones as usize)?;
    let newest_only = config.realtime.enabled;
    let mut usage = UsageReporter::new(Role::Generator, topics.open_usage(&node)?.publisher()?);
    let cues = topics.open_cues(&node)?;
    let (cue_requests, cue_replies) = (cues.request_subscriber()?, cues.reply_publisher()?);

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| CommonError::ipc("create waitset", e))?;
    // Polled as well as notified: an iceoryx2 wake-up can be lost (`ipc::POLL_QUIET_LISTENER`).
    let state_guard = attach_polled(&waitset, states.listener(), "state")?;
    let control_guard = attach_polled(&waitset, session.listener(), "control")?;
    let ready_guard = waitset
        .attach_interval(READY_INTERVAL)
        .map_err(|e| CommonError::ipc("attach ready interval", e))?;
    session.announce_ready()?;
    log::info!("generator up ({}), run {}", source.name(), ipc.run_id());

    let mut g = Generator {
        config,
        hash: config.hash(),
        session: &session,
        source,
        fields,
        out: vec![0.0f32; 3 * config.drones as usize],
        episode: None,
        report: NodeReport::default(),
        source_field: config.field.clone(),
        cued: None,
    };
    let mut failure: Option<Error> = None;
    let mut stop = Stop::Signal;
    let mut last_seq: Option<u64> = None;

    let result = process_until_stopped(&waitset, |id| {
        if id.has_event_from(&ready_guard)
            && let Err(e) = session.on_ready_interval(g.episode.is_some())
        {
            failure = Some(e.into());
            return CallbackProgression::Stop;
        }
        if due(&id, &control_guard) {
            match session.poll() {
                Ok(events) => {
                    if let Some(s) = g.control(events) {
                        stop = s;
                        return CallbackProgression::Stop;
                    }
                }
                Err(e) => {
                    failure = Some(e.into());
                    return CallbackProgression::Stop;
                }
            }
        }
        if due(&id, &state_guard) {
            let polled = !id.has_event_from(&state_guard);
            states.clear_wakeups();
            let mut newest: Option<FrameSample> = None;
            loop {
                let sample = match states.receive() {
                    Ok(Some(sample)) => sample,
                    Ok(None) => break,
                    Err(CommonError::Frame { topic, message }) => {
                        g.report.refused.refuse(
                            Refusal::Malformed,
                            &format!("a {topic} frame"),
                            || message,
                        );
                        continue;
                    }
                    Err(e) => {
                        failure = Some(e.into());
                        return CallbackProgression::Stop;
                    }
                };
                let seq = sample.user_header().seq;
                if let Some(last) = last_seq
                    && seq > last.saturating_add(1)
                    && newest_only
                {
                    g.report.superseded += seq - last - 1; // overwritten in shared memory
                }
                last_seq = Some(seq);
                if polled {
                    g.report.lost_wakeups += 1;
                    log::info!(
                        "state of tick {} found by polling, not by its iceoryx2 wake-up (lost, \
                         or late by more than 50 ms)",
                        sample.user_header().tick
                    );
                }
                session.heard_navigator();
                if newest_only {
                    if newest.replace(sample).is_some() {
                        g.report.superseded += 1;
                    }
                } else if let Err(e) = g.answer(&sample) {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
            if let Some(sample) = newest
                && let Err(e) = g.answer(&sample)
            {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
        }
        // After the field: a report or a cue never delays one.
        g.serve_cues(&cue_requests, &cue_replies);
        usage.maybe(g.report.superseded);
        CallbackProgression::Continue
    });
    usage.finish(g.report.superseded);
    g.report.refused.merge(&session.refusals());
    session.bye();
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| CommonError::ipc("generator waitset", e))?;
    if stop == Stop::Signal {
        log::info!("generator stopping on a signal");
    }
    Ok((g.report, stop))
}
