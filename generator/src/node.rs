//! The generator node: for every state frame k it publishes field frame k, computed by its
//! [`VelocityField`] at exactly those positions. It sleeps on a WaitSet between frames.

use genswarms_common::config::ShowConfig;
use genswarms_common::ipc::{IpcSettings, attach_polled, due, process_until_stopped};
use genswarms_common::msg::{FrameHeader, Role, Stage, flags};
use genswarms_common::planes::{Planes, PlanesMut};
use genswarms_common::session::{ControlEvent, PeerSession, READY_INTERVAL, Stop};
use genswarms_common::topic::{FrameTopic, Topics};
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
    /// State frames ignored (wrong episode, hash or a malformed payload).
    pub ignored: u64,
    /// Total time spent in the field source (ns).
    pub field_ns: u64,
    /// States found by polling, not by their iceoryx2 wake-up: lost ones, see
    /// [`genswarms_common::ipc::POLL_QUIET_LISTENER`].
    pub lost_wakeups: u64,
}

struct Episode {
    id: u64,
    hash: u64,
    seed: u64,
    config: ShowConfig,
    began: bool,
}

/// Runs the generator node until the navigator shuts the run down or a signal arrives.
pub fn run(
    ipc: &IpcSettings,
    config: &ShowConfig,
    mut source: Box<dyn VelocityField + Send>,
) -> Result<(NodeReport, Stop)> {
    let node = ipc.create_node(Role::Generator.name())?;
    let topics = Topics::new(ipc);
    let session = PeerSession::open(&node, ipc, Role::Generator, config.clone())?;
    let states = topics
        .open_frames(&node, FrameTopic::State, &config.ipc)?
        .subscriber(genswarms_common::topic::LOCKSTEP_BUFFER)?;
    let mut fields = topics
        .open_frames(&node, FrameTopic::Field, &config.ipc)?
        .publisher(config.drones as usize)?;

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

    let mut report = NodeReport::default();
    let mut episode: Option<Episode> = None;
    let mut out = vec![0.0f32; 3 * config.drones as usize];
    let mut failure: Option<Error> = None;
    let mut stop = Stop::Signal;

    let mut on_state = |sample: &genswarms_common::topic::FrameSample,
                        episode: &mut Option<Episode>,
                        report: &mut NodeReport|
     -> Result<()> {
        let received = clock::monotonic_ns();
        let h = *sample.user_header();
        let Some(ep) = episode.as_mut() else {
            report.ignored += 1;
            return Ok(());
        };
        if h.episode != ep.id || h.config_hash != ep.hash {
            log::warn!(
                "ignoring state of episode {} (hash {:016x}) during episode {}",
                h.episode,
                h.config_hash,
                ep.id
            );
            report.ignored += 1;
            return Ok(());
        }
        if h.tick >= h.steps || h.has(flags::TRANSITION) {
            return Ok(()); // the final state and transition flights need no field
        }
        let n = h.n as usize;
        let data = sample.payload();
        let positions = Planes::new(&data[..3 * n], n).expect("payload length checked on receive");
        if !ep.began {
            // The setup can take seconds (a large swarm's target assignment): the navigator
            // hears that the generator is working, not silent.
            session
                .while_working(|| source.begin_episode(&ep.config, ep.id, ep.seed, positions))?;
            ep.began = true;
        }
        out.resize(3 * n, 0.0);
        let t0 = clock::monotonic_ns();
        source.field(
            h.t_flow,
            positions,
            PlanesMut::new(&mut out, n).expect("3·n buffer"),
        );
        let t1 = clock::monotonic_ns();
        report.field_ns += t1 - t0;
        let mut header = FrameHeader {
            source_seq: h.seq,
            flags: 0,
            stamps: [0; genswarms_common::msg::STAGE_SLOTS],
            ..h
        };
        header.stamps[Stage::StatePublished as usize] = h.stamp_of(Stage::StatePublished);
        header.stamps[Stage::StateReceived as usize] = received;
        header.stamps[Stage::FieldComputed as usize] = t1;
        header.stamp(Stage::FieldPublished);
        fields.publish(header, &out)?;
        report.fields += 1;
        Ok(())
    };

    let result = process_until_stopped(&waitset, |id| {
        if id.has_event_from(&ready_guard)
            && let Err(e) = session.on_ready_interval(episode.is_some())
        {
            failure = Some(e.into());
            return CallbackProgression::Stop;
        }
        if due(&id, &control_guard) {
            match session.poll() {
                Ok(events) => {
                    for ev in events {
                        match ev {
                            ControlEvent::Start {
                                episode: id,
                                seed,
                                config,
                                ..
                            } => {
                                log::debug!("episode {id} starts");
                                episode = Some(Episode {
                                    id,
                                    hash: config.hash(),
                                    seed,
                                    config: *config,
                                    began: false,
                                });
                                report.episodes += 1;
                            }
                            ControlEvent::End { .. } => episode = None,
                            ControlEvent::Shutdown => {
                                stop = Stop::Shutdown;
                                return CallbackProgression::Stop;
                            }
                        }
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
            loop {
                match states.receive() {
                    Ok(Some(sample)) => {
                        if polled {
                            report.lost_wakeups += 1;
                            log::info!(
                                "state of tick {} found by polling, not by its iceoryx2 \
                                 wake-up (lost, or late by more than 50 ms)",
                                sample.user_header().tick
                            );
                        }
                        session.heard_navigator();
                        if let Err(e) = on_state(&sample, &mut episode, &mut report) {
                            failure = Some(e);
                            return CallbackProgression::Stop;
                        }
                    }
                    Ok(None) => break,
                    Err(CommonError::Frame { topic, message }) => {
                        log::warn!("dropping malformed {topic} frame: {message}");
                        report.ignored += 1;
                    }
                    Err(e) => {
                        failure = Some(e.into());
                        return CallbackProgression::Stop;
                    }
                }
            }
        }
        CallbackProgression::Continue
    });
    session.bye();
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| CommonError::ipc("generator waitset", e))?;
    if stop == Stop::Signal {
        log::info!("generator stopping on a signal");
    }
    Ok((report, stop))
}
