//! The raw timestamps of one state frame, as the monitor records them in `/swarm/metrics`
//! (`stamps_ns`): every stage stamp the frame carried ([`Stage`]) and the monitor's own.

use genswarms_common::msg::{FrameHeader, Stage};
use serde::{Deserialize, Serialize};

/// `CLOCK_MONOTONIC` nanoseconds of one host; 0 where a stamp does not apply (X_T has no
/// field, a transition step no tick deadline in lockstep).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Stamps {
    /// The navigator published the state.
    pub state_published: u64,
    /// The state the applied field was computed from was published.
    pub source_published: u64,
    /// The generator received that state.
    pub state_received: u64,
    /// The generator finished computing the field.
    pub field_computed: u64,
    /// The generator published the field.
    pub field_published: u64,
    /// The navigator received the field (lockstep) or took it into a control tick (realtime).
    pub field_received: u64,
    /// The navigator's intake finished.
    pub intake_done: u64,
    /// The navigator's avoidance (ORCA) finished.
    pub avoidance_done: u64,
    /// The navigator finished integrating.
    pub integrated: u64,
    /// Realtime: the control tick's deadline.
    pub tick_deadline: u64,
    /// Realtime: when the control loop woke for it.
    pub tick_woke: u64,
    /// The monitor took the frame out of shared memory.
    pub monitor_received: u64,
    /// The monitor's worker took the frame from its queue.
    pub monitor_dequeued: u64,
    /// The monitor's metrics of the frame were computed.
    pub monitor_measured: u64,
    /// A duration, not a stamp: how long the monitor took to record the frame before this one
    /// (its point clouds, metrics and field, and the chunk's flush).
    pub previous_write_ns: u64,
}

impl Stamps {
    /// The stamps `h` carries (the monitor's copy, with [`Stage::MonitorReceived`]).
    pub fn of(h: &FrameHeader) -> Self {
        let s = |st: Stage| h.stamp_of(st);
        Self {
            state_published: s(Stage::StatePublished),
            source_published: s(Stage::SourcePublished),
            state_received: s(Stage::StateReceived),
            field_computed: s(Stage::FieldComputed),
            field_published: s(Stage::FieldPublished),
            field_received: s(Stage::FieldReceived),
            intake_done: s(Stage::IntakeDone),
            avoidance_done: s(Stage::AvoidanceDone),
            integrated: s(Stage::Integrated),
            tick_deadline: s(Stage::TickDeadline),
            tick_woke: s(Stage::TickWoke),
            monitor_received: s(Stage::MonitorReceived),
            ..Self::default()
        }
    }
}

/// What kind of frame a state frame is, from its flags.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameKind {
    /// A step of transition mode's flight (asks for no field).
    pub transition: bool,
    /// A copy of the final state (asks for no field).
    pub hold: bool,
    /// Realtime: flown without a fresh field.
    pub hover: bool,
    /// The episode's final formation frame (asks for no field).
    pub final_frame: bool,
}

impl FrameKind {
    /// Whether the generator is asked for the field of such a state.
    pub fn asks_field(self) -> bool {
        !(self.transition || self.hold || self.final_frame)
    }
}

/// The timing of one recorded state frame: what the latency stages are computed from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameTiming {
    /// Episode.
    pub episode: u64,
    /// Tick.
    pub tick: u32,
    /// The navigator's sequence number of the state.
    pub seq: u64,
    /// The state whose field the step applied, if one.
    pub source_seq: Option<u64>,
    /// Its flags.
    pub kind: FrameKind,
    /// Its stamps.
    pub stamps: Stamps,
}
