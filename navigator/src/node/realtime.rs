//! The realtime loop: a fixed-rate control loop on the wall clock, with the model off its
//! critical path (docs/method.md §13).
//!
//! Tick k is due at start + k·period and never drifts. Each tick takes the newest field that
//! has arrived (it never waits for one), turns it into preferred velocities (m/s: the field is
//! metres per unit of flow time, and a unit of flow time lasts `realtime.formation_s`), holds
//! their change to `realtime.max_accel`, runs ORCA on them, integrates by the time that really
//! passed, and publishes the state. A field older than `realtime.max_field_age_ms` is stale:
//! the preferred velocities brake to zero, ORCA still on, and **flow time pauses** until a fresh
//! field arrives, so the formation goes on from where the drones are and the show still ends on
//! a formed shape (had flow time run on, a long outage would end the episode unformed, and the
//! field would ask the drones to catch up with a schedule they missed). A tick that overruns
//! its period is a missed deadline; the loop goes on at the next deadline, with no burst of
//! catch-up ticks.
//!
//! An episode is its formation (flow time 1 → 0, its last frame flagged `FINAL`); in transition
//! mode, then its hold (the drones brake onto the shape and stay, `FINAL_HOLD`) and the flight to
//! the next episode's X_T (`TRANSITION`), all on the same clock. Transition mode's step counts
//! (cap, patience, hold) are lockstep steps, `formation_s / K` seconds each.
//!
//! This function is long on purpose: it is the control loop, one pass per tick, and its phases
//! share the tick's state (the clock, the swarm, the field, the counters); split across
//! functions they would pass all of it around.

use std::time::Duration;

use genswarms_common::clock::monotonic_ns;
use genswarms_common::config::FieldSource;
use genswarms_common::cue::CueReply;
use genswarms_common::episode::{episode_seed, initial_positions};
use genswarms_common::ipc::termination_requested;
use genswarms_common::msg::{FrameHeader, PeerEvent, Role, Stage, flags};
use genswarms_common::planes::Planes;
use genswarms_common::refusals::{Refusal, Refusals};
use genswarms_common::session::SessionError;
use genswarms_common::topic::{JsonSubscriber, drain_peer_events};
use genswarms_common::{Error as CommonError, config::ShowConfig};
use genswarms_motion::step::{Stepper, Timing};
use genswarms_motion::swarm::Swarm;
use genswarms_motion::transition::{self, Transition};
use hdrhistogram::Histogram;
use serde::Serialize;

use super::clock::{Deadlines, sleep_until};
use super::lockstep::{Wait, wait_for_field};
use super::program::{Entry, Program};
use super::sched::{self, Scheduling};
use super::{Link, NavReport, TransitionReport};
use crate::{Error, Result};

/// p50, p99 and max of a distribution.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Samples.
    pub count: u64,
}

impl Percentiles {
    fn of(h: &Histogram<u64>, unit: f64) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            p50: h.value_at_quantile(0.5) as f64 / unit,
            p99: h.value_at_quantile(0.99) as f64 / unit,
            max: h.max() as f64 / unit,
            count: h.len(),
        }
    }
}

/// The control loop's figures, for the launcher's summary and `--json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RealtimeReport {
    /// The control rate (Hz).
    pub control_hz: f32,
    /// Control ticks run (each published a state).
    pub control_ticks: u64,
    /// Deadlines missed: ticks skipped because a tick overran its period.
    pub missed_deadlines: u64,
    /// Fields taken into use (each computed from a newer state than the last).
    pub field_updates: u64,
    /// Field updates per second of show.
    pub field_hz: f64,
    /// Age of the field each tick applied (ms): from the publication of the state it was
    /// computed from to the tick.
    pub field_age_ms: Percentiles,
    /// The same age in control ticks.
    pub field_age_ticks: Percentiles,
    /// |actual period − nominal period| between consecutive ticks (µs).
    pub period_jitter_us: Percentiles,
    /// How late the loop woke for its deadline (µs).
    pub wake_lateness_us: Percentiles,
    /// One tick's work, intake to publication (µs).
    pub tick_work_us: Percentiles,
    /// Ticks without a fresh field (braking to, or in, a hover).
    pub hover_ticks: u64,
    /// Drones whose preferred velocity the acceleration limit held back, summed over ticks.
    pub accel_limited: u64,
    /// Seconds of show, the first state to the last.
    pub show_s: f64,
    /// Fields dropped because they were older than the one in use, or malformed.
    pub fields_dropped: u64,
    /// What the scheduling settings did.
    pub scheduling: Scheduling,
    /// What the fleet link sent, when there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fleet: Option<crate::fleet::FleetReport>,
}

/// Histograms of the loop (µs, up to an hour).
struct Stats {
    age_us: Histogram<u64>,
    age_ticks: Histogram<u64>,
    jitter_us: Histogram<u64>,
    late_us: Histogram<u64>,
    work_us: Histogram<u64>,
}

impl Stats {
    fn new() -> Self {
        let h = || Histogram::new_with_bounds(1, 3_600_000_000, 3).expect("valid bounds");
        Self {
            age_us: h(),
            age_ticks: h(),
            jitter_us: h(),
            late_us: h(),
            work_us: h(),
        }
    }
}

/// What a tick does with the drones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Flying the field: flow time runs when the field is fresh.
    Formation,
    /// Holding the final shape for this many more ticks (transition mode).
    Hold(u64),
    /// Flying to the next episode's X_T.
    Transition,
}

/// The newest field of the current episode, copied out of shared memory.
struct Field {
    header: Option<FrameHeader>,
    data: Vec<f32>,
}

/// Flies every episode of `link.config` on the wall clock.
#[allow(clippy::too_many_lines)] // the control loop; see the module doc
pub(crate) fn run(link: &mut Link<'_>) -> Result<NavReport> {
    let config: &ShowConfig = link.config;
    let rt = &config.realtime;
    let m = config.drones as usize;
    let scheduling = sched::apply(rt);
    let period_s = rt.period_s() as f32;
    let timing = Timing::realtime(period_s, rt.formation_s);
    let mut stepper = Stepper::with_timing(config, timing);
    stepper.limit_velocity_change(Some(rt.max_accel * period_s));
    let mut report = NavReport {
        avoidance: stepper.avoidance_name().to_string(),
        ..NavReport::default()
    };
    let mut rtr = RealtimeReport {
        control_hz: rt.control_hz,
        scheduling,
        ..RealtimeReport::default()
    };
    let mut stats = Stats::new();
    let mut program = Program::new(config);
    let mut hash = program.current().hash;
    let max_change = rt.max_accel * period_s;
    let max_age_ns = (f64::from(rt.max_field_age_ms) * 1e6) as u64;
    let per_step = rt.ticks_per_step(config.steps);
    let hold_ticks = (f64::from(config.transition.hold) * per_step).round() as u64;
    let give_up_ns = (f64::from(rt.max_hover_s) * 1e9) as u64;
    let mut field = Field {
        header: None,
        data: vec![0.0; 3 * m],
    };
    let startup = Duration::from_millis(config.ipc.startup_timeout_ms);
    let telemetry = config.fleet.telemetry();
    let telemetry_timeout_ns = u64::from(config.fleet.telemetry_timeout_ms) * 1_000_000;
    let mut sensed: Vec<f32> = Vec::with_capacity(6 * m);

    // The first episode is accepted before the clock starts: the drones wait at X_T.
    let first = program.current().id;
    match link
        .session
        .start_episode(config, first, episode_seed(config.seed, first), startup)
    {
        Err(SessionError::Interrupted) => {
            report.interrupted = true;
            link.session.shutdown()?;
            return Ok(report);
        }
        other => other?,
    }
    let mut swarm = Swarm::new(&initial_positions(config, first)?);
    stepper.begin_episode(&swarm);
    // X_T, then the show's clock starts with the field computed from it (the generator's
    // per-episode setup comes first: a large swarm's target assignment can take seconds).
    let mut x_t = FrameHeader {
        episode: first,
        config_hash: hash,
        steps: config.steps,
        t_flow: 1.0,
        ..FrameHeader::default()
    };
    x_t.stamp(Stage::StatePublished);
    let x_t_seq = link.states.publish(x_t, swarm.frame())?;
    if let Some(fleet) = link.fleet.as_mut() {
        fleet.tick(swarm.frame());
    }
    report.ticks += 1;
    rtr.control_ticks += 1;
    match first_field(link, (first, x_t_seq, hash), &mut field, &mut report)? {
        Wait::Field => {}
        Wait::Interrupted => {
            report.interrupted = true;
            link.session.shutdown()?;
            return Ok(report);
        }
    }
    rtr.field_updates += 1;
    let clock = Deadlines::start(rt.period_ns());
    let show_start = x_t.stamp_of(Stage::StatePublished);
    let mut k: u64 = 1;
    let mut last_tick_at: Option<u64> = Some(0);
    let mut last_woke: Option<u64> = None;
    let mut episode = first;
    let mut phase = Phase::Formation;
    let mut t_flow = 1.0f32;
    // Seconds the formation has flown with a fresh field (f64: a float flow time stepped down
    // by f32 periods would end a tick late or early).
    let mut flown_s = 0.0f64;
    let mut formation_start = 0u64; // k of the episode's tick 0
    let mut transition: Option<Transition> = None;
    let mut transition_start = 0u64;
    let mut transition_frames = 0u32;
    let mut final_tick = 0u32;
    let mut fresh_since = monotonic_ns();
    let mut generator_lost = false;
    let mut interrupted = false;
    let mut failure: Option<Error> = None;
    report.episodes = 0;

    loop {
        let due = clock.due(k);
        let woke = sleep_until(due);
        let _ = stats.late_us.record(woke.saturating_sub(due) / 1000 + 1);
        if let Some(prev) = last_woke {
            let actual = woke.saturating_sub(prev);
            let nominal = clock.period_ns() * (k - last_tick_at.unwrap_or(k)).max(1);
            let _ = stats.jitter_us.record(actual.abs_diff(nominal) / 1000 + 1);
        }
        last_woke = Some(woke);
        if termination_requested() {
            interrupted = true;
            break;
        }
        // On telemetry, the drones are where they last reported (docs/realtime.md, "Fleet
        // link"); `sensed` keeps those positions for the state this tick publishes.
        let mut silent_now = 0;
        if telemetry && let Some(fleet) = link.fleet.as_mut() {
            fleet.poll();
            silent_now = fleet.apply_telemetry(swarm.frame_mut(), telemetry_timeout_ns);
            sensed.clear();
            sensed.extend_from_slice(&swarm.frame()[..3 * m]);
        }

        // Peers: a refusal ends the show; a lost or departed generator only hovers it; a
        // generator that (re)starts hears the episode under way (a cued one it could not
        // join from the frames alone).
        let mut refused = None;
        let mut left = false;
        let mut ready = false;
        drain_peer_events(link.session.listener(), |e| match e {
            PeerEvent::Refuse(r) => refused = Some(r),
            PeerEvent::Bye(Role::Generator) => left = true,
            PeerEvent::Ready(Role::Generator) => ready = true,
            PeerEvent::Unknown(id) => {
                report
                    .refused
                    .refuse(Refusal::UnknownEvent, "a peer event", || {
                        format!("id {id} is no event of this version")
                    })
            }
            _ => {}
        })?;
        if ready && program.current().cued {
            announce(link, config.seed, program.current())?;
        }
        if let Some(r) = refused {
            failure = Some(SessionError::Refused(r.name()).into());
            break;
        }
        if left && !generator_lost {
            log::warn!("the generator left: the drones hover until one comes back");
            generator_lost = true;
        }

        // Intake: the newest field of this episode, if a newer one has arrived.
        let newer = take_newest(
            link,
            &mut field,
            (episode, hash),
            &mut rtr,
            &mut report.refused,
        )?;
        if newer && generator_lost {
            log::info!("fields are back: the formation goes on");
            generator_lost = false;
        }
        let intake_start = monotonic_ns();
        let age_ns = field
            .header
            .map(|h| intake_start.saturating_sub(h.stamp_of(Stage::StatePublished)));
        let fresh = phase == Phase::Formation && age_ns.is_some_and(|a| a <= max_age_ns);
        if fresh {
            fresh_since = intake_start;
        } else if phase == Phase::Formation && intake_start - fresh_since > give_up_ns {
            failure = Some(Error::GeneratorSilent {
                episode,
                tick: (k - formation_start) as u32,
                waited_ms: (intake_start - fresh_since) / 1_000_000,
            });
            break;
        }
        if !generator_lost
            && phase == Phase::Formation
            && !fresh
            && let Err(e) = link
                .session
                .check_peers(&[Role::Generator], || format!("during episode {episode}"))
        {
            log::warn!("{e}: the drones hover until a generator comes back");
            generator_lost = true;
        }

        // The preferred velocities of this tick, by phase; the show's first tick publishes
        // X_T as it is.
        let mut header = FrameHeader {
            episode,
            config_hash: hash,
            steps: config.steps,
            ..FrameHeader::default()
        };
        let stepping = true;
        let dt = (k - last_tick_at.unwrap_or(k)).max(1) as f32 * period_s;
        if stepping {
            let mut quarantined = 0;
            match phase {
                Phase::Formation if fresh => {
                    let h = field.header.expect("a fresh field exists");
                    quarantined = stepper.intake(Planes::new(&field.data, m).expect("3·M field"));
                    let per_second = rt.formation_s.recip();
                    let p = stepper.preferred_mut();
                    for v in p.x.iter_mut().chain(p.y.iter_mut()).chain(p.z.iter_mut()) {
                        *v *= per_second;
                    }
                    header.source_seq = h.source_seq;
                    header.source_tick = h.tick;
                    header.stamps = h.stamps;
                    header.stamps[Stage::SourcePublished as usize] =
                        h.stamp_of(Stage::StatePublished);
                    let _ = stats.age_us.record(age_ns.unwrap_or(0) / 1000 + 1);
                    let here = (k - formation_start) as u32;
                    let _ = stats
                        .age_ticks
                        .record(u64::from(here.saturating_sub(h.tick)) + 1);
                }
                Phase::Formation | Phase::Hold(_) => stepper.intake_hover(m),
                Phase::Transition => {
                    let t = transition.as_mut().expect("a flight is under way");
                    let want = t.want(&swarm).to_vec();
                    stepper.intake(Planes::new(&want, m).expect("3·M preferred"));
                }
            }
            rtr.accel_limited += u64::from(stepper.limit_change(&swarm, max_change));
            header.stamps[Stage::FieldReceived as usize] = intake_start;
            header.stamps[Stage::IntakeDone as usize] = monotonic_ns();
            let (avoided, integrated) = stepper.advance_by(&mut swarm, dt);
            // A silent drone is held where it last was, at rest: an obstacle to the others.
            if telemetry && let Some(fleet) = link.fleet.as_ref() {
                let silent = fleet.silent();
                let f = swarm.frame_mut();
                for (i, _) in silent.iter().enumerate().filter(|(_, s)| **s) {
                    for d in 0..3 {
                        f[d * m + i] = sensed[d * m + i];
                        f[(3 + d) * m + i] = 0.0;
                    }
                }
            }
            header.stamps[Stage::AvoidanceDone as usize] = avoided;
            header.stamps[Stage::Integrated as usize] = integrated;
            header.quarantined = quarantined;
            if quarantined > 0 && report.quarantined == 0 {
                log::warn!(
                    "tick {k}: {quarantined} drones had non-finite or absurd field values; they \
                     hold position (later ones are counted in the summary, not logged)"
                );
            }
            report.quarantined += u64::from(quarantined);
        }
        header.stamps[Stage::TickDeadline as usize] = due;
        header.stamps[Stage::TickWoke as usize] = woke;

        // What the new state is: a flight's last state is the next episode's X_T.
        if phase == Phase::Transition {
            let t = transition.as_mut().expect("a flight is under way");
            t.counted();
            if t.done(&swarm) {
                let end = t.end(&swarm);
                report.transitions.push(TransitionReport {
                    episode,
                    end,
                    wall_ms: (k + 1 - transition_start) as f64 * f64::from(period_s) * 1e3,
                });
                transition = None;
                phase = Phase::Formation;
                t_flow = 1.0;
                flown_s = 0.0;
                formation_start = k;
                fresh_since = intake_start;
                let here = swarm.frame()[..3 * m].to_vec();
                swarm = Swarm::new(&here);
                stepper.begin_episode(&swarm);
            }
        }
        match phase {
            Phase::Formation => {
                if stepping && fresh {
                    flown_s += f64::from(dt);
                    let left = 1.0 - flown_s / f64::from(rt.formation_s);
                    // Within a thousandth of a period of the end is the end.
                    t_flow = if left * f64::from(rt.formation_s) < 1e-3 * rt.period_s() {
                        0.0
                    } else {
                        left as f32
                    };
                }
                header.tick = (k - formation_start) as u32;
                header.t_flow = t_flow;
                if header.tick > 0 && !fresh {
                    header.flags |= flags::HOVER;
                    rtr.hover_ticks += 1;
                }
                if t_flow <= 0.0 {
                    header.flags |= flags::FINAL;
                    final_tick = header.tick;
                }
            }
            Phase::Hold(_) => {
                header.tick = (k - formation_start) as u32;
                header.flags |= flags::FINAL_HOLD;
            }
            Phase::Transition => {
                transition_frames += 1;
                header.tick = transition_frames;
                header.t_flow = 1.0;
                header.flags |= flags::TRANSITION;
            }
        }
        header.silent = silent_now;
        header.stamp(Stage::StatePublished);
        // On telemetry the state is where the drones are (their reports) moving at the
        // velocities commanded; the setpoints are the commanded positions.
        if telemetry {
            sensed.truncate(3 * m);
            sensed.extend_from_slice(&swarm.frame()[3 * m..]);
            link.states.publish(header, &sensed)?;
        } else {
            link.states.publish(header, swarm.frame())?;
        }
        if let Some(fleet) = link.fleet.as_mut() {
            fleet.tick(swarm.frame());
        }
        link.usage.maybe(rtr.fields_dropped);
        match phase {
            Phase::Formation => report.ticks += 1,
            Phase::Hold(_) => report.hold_frames += 1,
            Phase::Transition => {}
        }
        rtr.control_ticks += 1;
        let _ = stats
            .work_us
            .record(monotonic_ns().saturating_sub(intake_start) / 1000 + 1);

        // The next phase: after a formation its hold and the flight to the next X_T; a live
        // cue cuts a formation or a hold short (docs/realtime.md, "Live cues").
        let formed = phase == Phase::Formation && t_flow <= 0.0;
        if formed {
            report.episodes += 1;
        }
        if let Some(cued) = newest_cue(&link.cues) {
            match phase {
                Phase::Formation | Phase::Hold(_) => {
                    if phase == Phase::Formation && !formed {
                        report.episodes += 1;
                        final_tick = header.tick;
                    }
                    let next = program.cue_after(cued).id;
                    log::info!("cue: episode {episode} ends here, episode {next} flies the cue");
                    phase = Phase::Transition;
                }
                Phase::Transition => {
                    let e = program.cue_current(cued).clone();
                    log::info!("cue: episode {} flies the cue instead", e.id);
                    announce(link, config.seed, &e)?;
                    hash = e.hash;
                    field.header = None;
                }
            }
        } else {
            let more = program.next().is_some();
            match phase {
                Phase::Formation if formed => {
                    // The last episode ends formed; a cued one holds its shape first.
                    if !more && !program.current().cued {
                        break;
                    }
                    phase = if hold_ticks > 0 {
                        Phase::Hold(hold_ticks)
                    } else if more {
                        Phase::Transition
                    } else {
                        break;
                    };
                }
                Phase::Hold(left) if left > 1 => phase = Phase::Hold(left - 1),
                Phase::Hold(_) if more => phase = Phase::Transition,
                Phase::Hold(_) => break,
                _ => {}
            }
        }
        if phase == Phase::Transition && transition.is_none() {
            let next_entry = program
                .next()
                .expect("a transition leads into an episode")
                .clone();
            let next = next_entry.id;
            // The episode ends after its hold: its hold frames are its own.
            link.session.announce_end(episode, final_tick + 1)?;
            announce(link, config.seed, &next_entry)?;
            let goal = transition::pair_goal(
                &swarm.frame()[..3 * m],
                initial_positions(&next_entry.config, next)?,
                config.transition.assignment,
            )
            .map_err(|source| CommonError::Assign {
                origin: format!("episode {next}'s X_T"),
                source,
            })?;
            transition = Some(Transition::with_timing(config, goal, timing, per_step));
            transition_start = k;
            transition_frames = 0;
            episode = next;
            program.advance();
            hash = next_entry.hash;
            field.header = None;
        }
        last_tick_at = Some(k);

        // The next deadline: skip those this tick overran.
        let done = monotonic_ns();
        let next = k + 1;
        if done > clock.due(next) {
            let resume = clock.tick_at(done) + 1;
            rtr.missed_deadlines += resume - next;
            k = resume;
        } else {
            k = next;
        }
    }
    rtr.show_s = last_woke.map_or(0.0, |w| (w.saturating_sub(show_start)) as f64 / 1e9);
    rtr.field_hz = if rtr.show_s > 0.0 {
        rtr.field_updates as f64 / rtr.show_s
    } else {
        0.0
    };
    rtr.field_age_ms = Percentiles::of(&stats.age_us, 1e3);
    rtr.field_age_ticks = ticks_of(&stats.age_ticks);
    rtr.period_jitter_us = Percentiles::of(&stats.jitter_us, 1.0);
    rtr.wake_lateness_us = Percentiles::of(&stats.late_us, 1.0);
    rtr.tick_work_us = Percentiles::of(&stats.work_us, 1.0);
    report.interrupted = interrupted;
    report.wall_s = rtr.show_s;
    report.avoidance_guards = stepper.guard_hits();
    report.median_step_us = rtr.tick_work_us.p50;
    report.median_field_wait_us = rtr.field_age_ms.p50 * 1e3;
    report.realtime = Some(rtr);
    // The last episode's recording must be complete before the publishers go.
    if !interrupted && failure.is_none() {
        let confirmed = link.session.end_episode(
            episode,
            final_tick + 1,
            Duration::from_millis(config.ipc.peer_timeout_ms),
        );
        report.recording_incomplete |= matches!(confirmed, Ok(false));
    }
    link.session.shutdown()?;
    match failure {
        Some(e) => {
            log::error!("{e}");
            Err(e)
        }
        None => Ok(report),
    }
}

/// Announces the program's episode `e` (its own config and hash, marked when it flies a cue).
fn announce(link: &Link<'_>, show_seed: u64, e: &Entry) -> Result<()> {
    link.session
        .announce_episode(&e.config, e.id, episode_seed(show_seed, e.id), e.cued)?;
    Ok(())
}

/// The field of the newest accepted cue that arrived (older ones are superseded by it;
/// refused ones are the generator's to answer).
fn newest_cue(cues: &JsonSubscriber) -> Option<FieldSource> {
    let mut newest = None;
    loop {
        match cues.receive::<CueReply>() {
            Ok(Some(reply)) if reply.accepted => newest = Some(reply.field),
            Ok(Some(_)) => {}
            Ok(None) => return newest,
            Err(e) => {
                log::warn!("ignoring a cue reply: {e}");
                return newest;
            }
        }
    }
}

/// Takes the newest field of `(episode, hash)` that is newer than the one in use out of the
/// field queue, dropping (and counting) the rest; returns whether it took one.
fn take_newest(
    link: &mut Link<'_>,
    field: &mut Field,
    (episode, hash): (u64, u64),
    rtr: &mut RealtimeReport,
    refused: &mut Refusals,
) -> Result<bool> {
    let drones = link.config.drones;
    let mut took = false;
    loop {
        let sample = match link.fields.receive() {
            Ok(Some(s)) => s,
            Ok(None) => return Ok(took),
            Err(CommonError::Frame { topic, message }) => {
                refused.refuse(Refusal::Malformed, &format!("a {topic} frame"), || message);
                rtr.fields_dropped += 1;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let h = *sample.user_header();
        // A field names a state this navigator published: one from the future (a forged
        // number) would otherwise count as newer than every genuine field after it.
        let published = h.source_seq < link.states.next_seq();
        let newer = published && field.header.is_none_or(|f| h.source_seq > f.source_seq);
        let refusal = super::refusal_of(&h, (episode, hash, drones));
        if let Some(kind) = refusal.or((!newer).then_some(Refusal::Stale)) {
            refused.refuse(kind, "a field", || {
                format!(
                    "episode {}, config {:016x}, {} drones, for state {} (in use: episode \
                     {episode}, config {hash:016x}, {drones} drones, a field for state {})",
                    h.episode,
                    h.config_hash,
                    h.n,
                    h.source_seq,
                    field
                        .header
                        .map_or("none".to_string(), |f| f.source_seq.to_string())
                )
            });
            rtr.fields_dropped += 1;
            continue;
        }
        field.data.copy_from_slice(sample.payload());
        field.header = Some(h);
        rtr.field_updates += 1;
        took = true;
    }
}

/// Waits, as lockstep's tick 0 does, for the field computed from X_T (the state `seq`): the
/// generator's setup may take seconds, and it says it is working meanwhile.
fn first_field(
    link: &mut Link<'_>,
    (episode, seq, hash): (u64, u64, u64),
    field: &mut Field,
    report: &mut NavReport,
) -> Result<Wait> {
    let waitset = iceoryx2::prelude::WaitSetBuilder::new()
        .create::<iceoryx2::prelude::ipc::Service>()
        .map_err(|e| CommonError::ipc("create waitset", e))?;
    let _field_guard = waitset
        .attach_notification(link.fields.listener())
        .map_err(|e| CommonError::ipc("attach field listener", e))?;
    let _peers_guard = waitset
        .attach_notification(link.session.listener())
        .map_err(|e| CommonError::ipc("attach peers listener", e))?;
    let config = link.config;
    wait_for_field(
        &waitset,
        &link.fields,
        &link.session,
        config,
        (episode, 0, seq, hash),
        Duration::from_millis(config.ipc.peer_timeout_ms),
        report,
        |h, planes| {
            field.data[..planes.len()].copy_from_slice(planes.x);
            let m = planes.len();
            field.data[m..2 * m].copy_from_slice(planes.y);
            field.data[2 * m..].copy_from_slice(planes.z);
            field.header = Some(*h);
        },
    )
}

/// Percentiles of a histogram of counts recorded as count + 1.
fn ticks_of(h: &Histogram<u64>) -> Percentiles {
    let p = Percentiles::of(h, 1.0);
    Percentiles {
        p50: (p.p50 - 1.0).max(0.0),
        p99: (p.p99 - 1.0).max(0.0),
        max: (p.max - 1.0).max(0.0),
        count: p.count,
    }
}
