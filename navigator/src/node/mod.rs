//! The navigator node: it drives the run. It opens its ports, waits for its peers, then flies
//! every episode in one of two loops:
//!
//! - [`lockstep`]: state k out, wait for the field computed from it, step, state k + 1 out (the
//!   paper's tables and the method's tests);
//! - [`realtime`]: a fixed-rate control loop on the wall clock that takes the newest field if
//!   one has arrived, never waits for one, and brakes to a hover when the newest is stale.
//!
//! Both publish the same frames on the same services, so the generator and the monitor serve
//! either.

mod clock;
mod lockstep;
mod program;
pub mod realtime;
mod sched;

use genswarms_common::refusals::{Refusal, Refusals};
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_common::ipc::{IpcNode, IpcSettings};
use genswarms_common::msg::{FrameHeader, Role};
use genswarms_common::session::{NavigatorSession, SessionError};
use genswarms_common::topic::{FramePublisher, FrameSubscriber, FrameTopic, Topics};
use genswarms_common::usage::UsageReporter;
use genswarms_motion::transition::TransitionEnd;

use crate::Result;

/// The navigator's ports in a run, open for either loop.
pub(crate) struct Link<'c> {
    pub(crate) config: &'c ShowConfig,
    pub(crate) node: IpcNode,
    pub(crate) session: NavigatorSession,
    pub(crate) states: FramePublisher,
    pub(crate) fields: FrameSubscriber,
    /// The navigator's CPU time and memory, reported to the monitor about once a second.
    pub(crate) usage: UsageReporter,
    /// The generator's answers to live cues (realtime flies the accepted ones).
    pub(crate) cues: genswarms_common::topic::JsonSubscriber,
    /// The drones' MAVLink link, when `[fleet]` names one (realtime).
    pub(crate) fleet: Option<crate::fleet::FleetLink>,
}

/// What the navigator did, for the launcher's summary.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NavReport {
    /// Episodes completed.
    pub episodes: u64,
    /// State frames published (K + 1 per episode).
    pub ticks: u64,
    /// Field deadlines missed (the navigator held position meanwhile).
    pub held: u64,
    /// Drones quarantined over the run (non-finite or absurd field values, `intake`).
    pub quarantined: u64,
    /// Fields refused off the shared memory, by kind (docs/architecture.md, "Hostile peers").
    #[serde(skip_serializing_if = "Refusals::is_empty")]
    pub refused: Refusals,
    /// Avoidance stage used.
    pub avoidance: String,
    /// Degenerate-input guards the avoidance stage applied (ORCA: zero normals, clamped
    /// discriminants, non-finite preferred velocities).
    pub avoidance_guards: u64,
    /// Wall time of the episodes, start to end (s).
    pub wall_s: f64,
    /// Median time from publishing a state to receiving its field (µs): generator + IPC.
    pub median_field_wait_us: f64,
    /// Median time of avoidance + integration per tick (µs).
    pub median_step_us: f64,
    /// The longest wait for an episode's first field (ms): the generator's per-episode setup
    /// (a target assignment, a latent draw) plus one field and the IPC.
    pub max_setup_ms: f64,
    /// Whether the run was stopped by a signal before it completed.
    pub interrupted: bool,
    /// A required monitor (`ipc.require_monitor`) was lost, or did not confirm an episode's
    /// end: the show flew on, but its recording is incomplete, and the navigator exits 1.
    pub recording_incomplete: bool,
    /// Hold frames published (transition mode's copies of each episode's final frame), which
    /// `ticks` does not count.
    pub hold_frames: u64,
    /// Transition mode's flights (docs/method.md §5.5), one per episode after the first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub transitions: Vec<TransitionReport>,
    /// The control loop's figures, in realtime.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<realtime::RealtimeReport>,
}

/// One transition flight, for the launcher's summary. It published `steps − 1` frames (its
/// last state is the episode's tick 0), which [`NavReport::ticks`] does not count.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TransitionReport {
    /// The episode it led into.
    pub episode: u64,
    /// How it ended.
    #[serde(flatten)]
    pub end: TransitionEnd,
    /// Wall time of the flight, publication included (ms).
    pub wall_ms: f64,
}

/// Why a field of `(episode, hash, drones)` would be refused for what it says it is, whatever
/// state it answers: another show, another episode, another swarm size.
fn refusal_of(h: &FrameHeader, (episode, hash, drones): (u64, u64, u32)) -> Option<Refusal> {
    if h.config_hash != hash {
        Some(Refusal::WrongConfig)
    } else if h.episode != episode {
        Some(Refusal::WrongEpisode)
    } else if h.n != drones {
        Some(Refusal::WrongSize)
    } else {
        None
    }
}

/// The median of nanosecond durations, in µs.
fn median_us(v: &[u64]) -> f64 {
    let mut us: Vec<f64> = v.iter().map(|&ns| ns as f64 / 1e3).collect();
    genswarms_common::stats::median(&mut us)
}

/// Runs all episodes of `config`, in lockstep or in realtime as it says.
pub fn run(ipc: &IpcSettings, config: &ShowConfig) -> Result<NavReport> {
    let node = ipc.create_node(Role::Navigator.name())?;
    // A peer killed in an earlier run of this id leaves ports behind that would count against
    // the services' limits.
    let _ = node.try_cleanup_dead_nodes();
    let topics = Topics::new(ipc);
    let mut required = vec![Role::Generator];
    if config.ipc.require_monitor {
        required.push(Role::Monitor);
    }
    let session = NavigatorSession::open(&node, ipc, required)?;
    let states = topics
        .open_frames(&node, FrameTopic::State, &config.ipc)?
        .publisher(config.drones as usize)?;
    let fields = topics
        .open_frames(&node, FrameTopic::Field, &config.ipc)?
        .subscriber(genswarms_common::topic::LOCKSTEP_BUFFER)?;
    let usage = UsageReporter::new(Role::Navigator, topics.open_usage(&node)?.publisher()?);
    let cues = topics.open_cues(&node)?.reply_subscriber()?;
    let startup = Duration::from_millis(config.ipc.startup_timeout_ms);
    match session.wait_for_peers(startup) {
        Err(SessionError::Interrupted) => {
            let _ = session.shutdown();
            return Ok(NavReport {
                interrupted: true,
                ..NavReport::default()
            });
        }
        other => other?,
    }
    let fleet = if config.fleet.enabled() {
        Some(crate::fleet::FleetLink::open(
            &config.fleet,
            config.drones as usize,
        )?)
    } else {
        None
    };
    let mut link = Link {
        config,
        node,
        session,
        states,
        fields,
        usage,
        cues,
        fleet,
    };
    let mut report = if config.realtime.enabled {
        realtime::run(&mut link)
    } else {
        lockstep::run(&mut link)
    };
    // Whatever ended the show, each drone is told to hold where it is before the stream stops.
    if let Some(fleet) = link.fleet.as_mut() {
        fleet.hold(Duration::from_secs_f64(config.realtime.period_s()));
        if let Ok(Some(r)) = report.as_mut().map(|r| r.realtime.as_mut()) {
            r.fleet = Some(fleet.report());
        }
    }
    let dropped = report
        .as_ref()
        .ok()
        .and_then(|r| r.realtime.as_ref())
        .map_or(0, |r| r.fields_dropped);
    link.usage.finish(dropped);
    report
}
