//! The lockstep loop: for every episode it announces the config, publishes state k, waits (on a
//! WaitSet, with a deadline) for the field computed from it, steps, and publishes state k + 1,
//! until state K; then it ends the episode. In transition mode it flies the swarm to each later
//! episode's X_T first and holds each episode's final frame after it.

use std::time::{Duration, Instant};

use genswarms_common::config::ShowConfig;
use genswarms_common::episode::{episode_seed, initial_positions};
use genswarms_common::ipc::{POLL_QUIET_LISTENER, stop_requested};
use genswarms_common::liveness::LOOK_AFTER;
use genswarms_common::msg::{FrameHeader, PeerEvent, Role, Stage, flags};
use genswarms_common::planes::Planes;
use genswarms_common::refusals::Refusal;
use genswarms_common::session::{NavigatorSession, SessionError};
use genswarms_common::topic::{FrameSubscriber, drain_peer_events};
use genswarms_common::{Error as CommonError, clock};
use iceoryx2::prelude::*;

use super::{Link, NavReport, TransitionReport, median_us};
use crate::{Error, Result};
use genswarms_motion::step::Stepper;
use genswarms_motion::swarm::Swarm;
use genswarms_motion::transition::{self, Transition, TransitionEnd};

pub(super) enum Wait {
    Field,
    Interrupted,
}

/// Flies every episode of `link.config` in lockstep.
pub(super) fn run(link: &mut Link<'_>) -> Result<NavReport> {
    let config = link.config;
    let node = &link.node;
    let session = &link.session;
    let fields = &link.fields;
    let states = &mut link.states;
    let usage = &mut link.usage;
    let startup = Duration::from_millis(config.ipc.startup_timeout_ms);
    let mut report = NavReport::default();
    let mut stepper = Stepper::new(config);
    report.avoidance = stepper.avoidance_name().to_string();
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| CommonError::ipc("create waitset", e))?;
    let _field_guard = waitset
        .attach_notification(fields.listener())
        .map_err(|e| CommonError::ipc("attach field listener", e))?;
    let _peers_guard = waitset
        .attach_notification(session.listener())
        .map_err(|e| CommonError::ipc("attach peers listener", e))?;

    let hash = config.hash();
    let mut waits = Vec::with_capacity(config.steps as usize);
    let mut steps_ns = Vec::with_capacity(config.steps as usize);
    let started = Instant::now();
    // Where the last episode ended: transition mode flies from there.
    let mut last_state: Option<Vec<f32>> = None;
    let episodes = config.first_episode..config.first_episode + config.episodes as u64;
    'episodes: for episode in episodes {
        let seed = episode_seed(config.seed, episode);
        match session.start_episode(config, episode, seed, startup) {
            Err(SessionError::Interrupted) => {
                report.interrupted = true;
                break 'episodes;
            }
            other => other?,
        }
        let start = initial_positions(config, episode)?;
        let mut swarm = match last_state.take() {
            Some(from) if config.transition.enabled => {
                let flown = Instant::now();
                let Some((swarm, end)) = fly_transition(
                    node,
                    config,
                    &mut stepper,
                    states,
                    (episode, hash),
                    &from,
                    transition::pair_goal(&from, start, config.transition.assignment).map_err(
                        |source| CommonError::Assign {
                            origin: format!("episode {episode}'s X_T"),
                            source,
                        },
                    )?,
                )?
                else {
                    report.interrupted = true;
                    break 'episodes;
                };
                if !end.reached {
                    let why = if end.stalled {
                        format!(
                            "jammed: no 1 % of progress in transition.patience = {} steps",
                            config.transition.patience
                        )
                    } else {
                        "transition.max_steps".to_string()
                    };
                    log::warn!(
                        "episode {episode}: the transition stopped after {} steps ({why}) at \
                         ‖g − X‖ = {:.2}, above transition.tolerance = {}; the episode \
                         starts from there",
                        end.steps,
                        end.distance,
                        config.transition.tolerance
                    );
                }
                report.transitions.push(TransitionReport {
                    episode,
                    end,
                    wall_ms: flown.elapsed().as_secs_f64() * 1e3,
                });
                swarm
            }
            _ => Swarm::new(&start),
        };
        stepper.begin_episode(&swarm);
        let mut header = FrameHeader {
            episode,
            config_hash: hash,
            steps: config.steps,
            ..FrameHeader::default()
        };
        for k in 0..=config.steps {
            header.tick = k;
            header.t_flow = config.t_flow(k);
            if k == config.steps {
                header.flags |= flags::FINAL;
            }
            header.stamp(Stage::StatePublished);
            let published_seq = states.publish(header, swarm.frame())?;
            report.ticks += 1;
            usage.maybe(0);
            if k == config.steps {
                last_state = Some(swarm.frame()[..3 * swarm.len()].to_vec());
                if config.transition.enabled {
                    let held = publish_hold(node, config, states, header, &swarm)?;
                    report.hold_frames += held as u64;
                    if held < config.transition.hold {
                        report.interrupted = true;
                        break 'episodes;
                    }
                }
                break;
            }
            // Tick 0 may include the generator's per-episode setup (an assignment, a latent draw).
            let deadline = if k == 0 {
                Duration::from_millis(config.ipc.peer_timeout_ms)
            } else {
                Duration::from_millis(config.ipc.field_deadline_ms)
            };
            let published = header.stamp_of(Stage::StatePublished);
            let mut next = FrameHeader {
                episode,
                config_hash: hash,
                steps: config.steps,
                ..FrameHeader::default()
            };
            match wait_for_field(
                &waitset,
                fields,
                session,
                config,
                (episode, k, published_seq, hash),
                deadline,
                &mut report,
                |field_header, field| {
                    let received = clock::monotonic_ns();
                    let step = stepper.step(&mut swarm, field);
                    next.stamps = field_header.stamps;
                    next.stamps[Stage::SourcePublished as usize] =
                        field_header.stamp_of(Stage::StatePublished);
                    next.source_seq = field_header.source_seq;
                    next.source_tick = field_header.tick;
                    next.stamps[Stage::FieldReceived as usize] = received;
                    next.stamps[Stage::IntakeDone as usize] = step.intake_at;
                    next.stamps[Stage::AvoidanceDone as usize] = step.avoided_at;
                    next.stamps[Stage::Integrated as usize] = step.integrated_at;
                    next.quarantined = step.quarantined;
                    waits.push(received.saturating_sub(published));
                    steps_ns.push(step.integrated_at.saturating_sub(received));
                },
            )? {
                Wait::Field if k == 0 => {
                    let setup_ns = waits.last().copied().unwrap_or(0);
                    report.max_setup_ms = report.max_setup_ms.max(setup_ns as f64 / 1e6);
                }
                Wait::Field => {}
                Wait::Interrupted => {
                    report.interrupted = true;
                    break 'episodes;
                }
            }
            if next.quarantined > 0 && report.quarantined == 0 {
                log::warn!(
                    "tick {k}: {} drones had non-finite or absurd field values; they hold \
                     position (later ones are counted in the summary, not logged)",
                    next.quarantined
                );
            }
            report.quarantined += next.quarantined as u64;
            header = next;
        }
        let ticks = config.steps + 1;
        match session.end_episode(
            episode,
            ticks,
            Duration::from_millis(config.ipc.peer_timeout_ms),
        ) {
            Err(SessionError::Interrupted) => {
                report.interrupted = true;
                break 'episodes;
            }
            Ok(confirmed) => report.recording_incomplete |= !confirmed,
            Err(e) => return Err(e.into()),
        }
        report.episodes += 1;
    }
    report.wall_s = started.elapsed().as_secs_f64();
    report.avoidance_guards = stepper.guard_hits();
    report.median_field_wait_us = median_us(&waits);
    report.median_step_us = median_us(&steps_ns);
    session.shutdown()?;
    Ok(report)
}

/// How often a transition flight logs its progress.
const FLIGHT_PROGRESS_EVERY: Duration = Duration::from_secs(10);

/// Flies transition mode's flight from `from` to the episode's X_T `goal`, publishing every
/// state but the last as a [`flags::TRANSITION`] frame numbered from 1; the last is where the
/// episode starts (returned, at rest, as the episode's swarm, so it is published as tick 0).
/// `None` when SIGINT or SIGTERM stopped it (nothing waits during the flight, so each step
/// looks).
fn fly_transition(
    node: &Node<ipc::Service>,
    config: &ShowConfig,
    stepper: &mut Stepper,
    states: &mut genswarms_common::topic::FramePublisher,
    (episode, hash): (u64, u64),
    from: &[f32],
    goal: Vec<f32>,
) -> Result<Option<(Swarm, TransitionEnd)>> {
    let mut swarm = Swarm::new(from);
    stepper.begin_episode(&swarm);
    let mut transition = Transition::new(config, goal);
    let mut header = FrameHeader {
        episode,
        config_hash: hash,
        steps: config.steps,
        t_flow: config.t_flow(0),
        flags: flags::TRANSITION,
        ..FrameHeader::default()
    };
    let start = transition.end(&swarm);
    log::info!(
        "episode {episode}: flying to X_T from ‖g − X‖ = {:.2} (transition.tolerance = {}, \
         at most transition.max_steps = {} steps)",
        start.distance,
        config.transition.tolerance,
        config.transition.max_steps
    );
    let mut last_report = Instant::now();
    let mut pending = false;
    while !transition.done(&swarm) {
        // A large swarm's flight can take minutes with nothing else to say it is alive.
        if last_report.elapsed() >= FLIGHT_PROGRESS_EVERY {
            let now = transition.end(&swarm);
            log::info!(
                "episode {episode}: transition step {} of at most {}, ‖g − X‖ = {:.2}",
                now.steps,
                config.transition.max_steps,
                now.distance
            );
            last_report = Instant::now();
        }
        if node.wait(Duration::ZERO).is_err() {
            return Ok(None);
        }
        if pending {
            header.tick += 1;
            header.stamp(Stage::StatePublished);
            states.publish(header, swarm.frame())?;
        }
        transition.step(stepper, &mut swarm);
        pending = true;
    }
    let end = transition.end(&swarm);
    Ok(Some((Swarm::new(&swarm.frame()[..3 * swarm.len()]), end)))
}

/// Publishes transition mode's hold after the episode's last tick (`last`, the header it went
/// out with): `transition.hold` copies of the final positions at rest, flagged
/// [`flags::FINAL_HOLD`] and numbered on from the last tick. Returns the copies published: fewer when
/// SIGINT or SIGTERM stopped it.
fn publish_hold(
    node: &Node<ipc::Service>,
    config: &ShowConfig,
    states: &mut genswarms_common::topic::FramePublisher,
    last: FrameHeader,
    swarm: &Swarm,
) -> Result<u32> {
    let held = Swarm::new(&swarm.frame()[..3 * swarm.len()]);
    let mut header = FrameHeader {
        episode: last.episode,
        config_hash: last.config_hash,
        steps: last.steps,
        t_flow: last.t_flow,
        flags: flags::FINAL_HOLD,
        ..FrameHeader::default()
    };
    for copy in 1..=config.transition.hold {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(copy - 1);
        }
        header.tick = config.steps + copy;
        header.stamp(Stage::StatePublished);
        states.publish(header, held.frame())?;
    }
    Ok(config.transition.hold)
}

/// Waits for the field computed from the state `(episode, seq, hash)` (its `source_seq` is the
/// state's `seq`) and hands it to `on_field`. Stale frames are dropped; a missed deadline is counted (the drones hold position meanwhile) until
/// `ipc.peer_timeout_ms` has passed in total since the wait began or since the generator last
/// said it was working ([`PeerEvent::Working`], during its setup at tick 0).
#[allow(clippy::too_many_arguments)] // one call site; a struct would only rename the arguments
pub(super) fn wait_for_field(
    waitset: &WaitSet<ipc::Service>,
    fields: &FrameSubscriber,
    session: &NavigatorSession,
    config: &ShowConfig,
    (episode, tick, state_seq, hash): (u64, u32, u64, u64),
    deadline: Duration,
    report: &mut NavReport,
    mut on_field: impl FnMut(&FrameHeader, Planes<'_>),
) -> Result<Wait> {
    let give_up =
        Duration::from_millis(config.ipc.peer_timeout_ms.max(deadline.as_millis() as u64));
    let began = Instant::now();
    let mut started = began;
    let mut last_wake = Instant::now();
    session.heard();
    loop {
        fields.clear_wakeups();
        loop {
            let sample = match fields.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(CommonError::Frame { topic, message }) => {
                    report
                        .refused
                        .refuse(Refusal::Malformed, &format!("a {topic} frame"), || message);
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            let h = *sample.user_header();
            let refusal = super::refusal_of(&h, (episode, hash, config.drones));
            if let Some(kind) = refusal.or((h.source_seq != state_seq).then_some(Refusal::Stale)) {
                report.refused.refuse(kind, "a field", || {
                    format!(
                        "episode {}, config {:016x}, {} drones, for state {} (awaited: episode \
                         {episode}, config {hash:016x}, {} drones, state {state_seq})",
                        h.episode, h.config_hash, h.n, h.source_seq, config.drones
                    )
                });
                continue;
            }
            let field =
                Planes::new(sample.payload(), h.n as usize).expect("length checked on receive");
            on_field(&h, field);
            return Ok(Wait::Field);
        }
        let mut left = false;
        let mut working = false;
        drain_peer_events(session.listener(), |e| match e {
            PeerEvent::Bye(Role::Generator) => left = true,
            PeerEvent::Working(Role::Generator) => working = true,
            PeerEvent::Unknown(id) => {
                report
                    .refused
                    .refuse(Refusal::UnknownEvent, "a peer event", || {
                        format!("id {id} is no event of this version")
                    })
            }
            _ => {}
        })?;
        if left {
            return Err(Error::GeneratorLeft { episode, tick });
        }
        // A generator that says it is working is not silent: its give-up time starts again.
        if working {
            started = Instant::now();
            session.heard();
        }
        session.check_peers(&[Role::Generator], || {
            format!("while the navigator waited for its field of tick {tick} of episode {episode}")
        })?;
        let waited = started.elapsed();
        if waited >= give_up {
            return Err(Error::GeneratorSilent {
                episode,
                tick,
                waited_ms: waited.as_millis() as u64,
            });
        }
        if last_wake.elapsed() >= deadline {
            if tick == 0 {
                // Tick 0's wait holds the generator's setup; it is not a late field.
                log::info!(
                    "episode {episode}: the generator is still preparing the episode after {:.0} s",
                    began.elapsed().as_secs_f64()
                );
            } else {
                report.held += 1;
                log::warn!(
                    "no field for tick {tick} after {} ms: holding position (ipc.field_deadline_ms = {})",
                    waited.as_millis(),
                    deadline.as_millis()
                );
            }
            last_wake = Instant::now();
        }
        let timeout = deadline
            .saturating_sub(last_wake.elapsed())
            .min(give_up.saturating_sub(waited))
            .min(LOOK_AFTER)
            // A field whose wake-up iceoryx2 lost is found by the next poll.
            .min(POLL_QUIET_LISTENER)
            .max(Duration::from_millis(1));
        let r = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
            .map_err(|e| CommonError::ipc("wait for field", e))?;
        if stop_requested(r) {
            return Ok(Wait::Interrupted);
        }
    }
}
