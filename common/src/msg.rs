//! The payload headers exchanged between the processes.
//!
//! Every header is `#[repr(C)]`, [`ZeroCopySend`], built from fixed-size fields with explicit
//! padding, and pinned by a `size_of` assertion so a layout change breaks the build rather than a
//! live show. Bulk data travels as one `[f32]` slice next to the header, laid out as planes
//! (see [`crate::planes`]).

use iceoryx2::prelude::ZeroCopySend;

/// Bits of [`FrameHeader::flags`].
pub mod flags {
    /// The frame is step `tick` (from 1) of the transition that flies the drones from the
    /// previous episode's last state to this episode's X_T (docs/method.md §5.5, transition
    /// mode). It precedes the episode's tick 0 and asks for no field.
    pub const TRANSITION: u32 = 1 << 4;
    /// The frame is copy `tick − steps` (from 1) of the episode's final state, held after its
    /// last tick in transition mode (docs/method.md §5.5's copies of the final frame): the same
    /// positions, at rest. It follows the last tick and asks for no field.
    pub const FINAL_HOLD: u32 = 1 << 5;
    /// The frame ends its episode's formation (flow time 0): the frame FIN is measured on
    /// (docs/method.md §8.4). In lockstep it is tick K; in realtime the tick count depends on
    /// the hovers along the way.
    pub const FINAL: u32 = 1 << 6;
    /// Realtime: the step that produced the frame had no fresh field (none yet, or older than
    /// `realtime.max_field_age_ms`), so its preferred velocity braked toward a hover and flow
    /// time did not advance.
    pub const HOVER: u32 = 1 << 7;
}

/// [`FrameHeader::source_seq`] of a state whose step applied no field (X_T, a transition
/// step, a hold).
pub const NO_SOURCE: u64 = u64::MAX;

/// The stages of one tick whose timestamps travel in [`FrameHeader::stamps`], in
/// `CLOCK_MONOTONIC` nanoseconds ([`crate::clock::monotonic_ns`]), the same clock in every
/// process of a host.
///
/// A field frame carries the publication of the state it was computed from (`StatePublished`)
/// and the generator's stages. A state frame carries its own publication (`StatePublished`),
/// the field it applied (`SourcePublished`, the publication of *that field's* state, and the
/// generator's stages, copied from the field) and the navigator's stages of the step that
/// produced it. So one state frame holds a whole sense-to-act cycle: state published →
/// generator → field → navigator's step; the monitor adds when it received the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Stage {
    /// The navigator published the state.
    StatePublished = 0,
    /// The generator received it.
    StateReceived = 1,
    /// The generator finished computing the field.
    FieldComputed = 2,
    /// The generator published the field.
    FieldPublished = 3,
    /// The navigator received the field (lockstep), or took it into the tick (realtime).
    FieldReceived = 4,
    /// The navigator's intake (the non-finite guard) finished.
    IntakeDone = 5,
    /// The navigator's avoidance stage finished.
    AvoidanceDone = 6,
    /// The navigator finished integrating.
    Integrated = 7,
    /// Realtime: the control tick's deadline (start + k·period).
    TickDeadline = 8,
    /// Realtime: when the control loop woke for the tick.
    TickWoke = 9,
    /// A state frame: when the state the applied field was computed from was published.
    SourcePublished = 10,
    /// The monitor took the state out of shared memory (stamped on the monitor's own copy;
    /// 0 on the wire).
    MonitorReceived = 11,
}

/// Number of stamp slots in a frame header.
pub const STAGE_SLOTS: usize = 12;

/// Header of a state or field frame.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("genswarms.FrameHeader")]
#[repr(C)]
pub struct FrameHeader {
    /// Episode id (0-based, counted by the navigator).
    pub episode: u64,
    /// Publisher sequence number, +1 per frame over the publisher's lifetime; gaps mean loss.
    pub seq: u64,
    /// A field frame: the `seq` of the state it was computed from. A state frame: the `seq`
    /// of the state whose field its step applied ([`NO_SOURCE`] when none). So a field is
    /// paired with its state, and a step with the field it used, by number, never by timing.
    pub source_seq: u64,
    /// Hash of the episode's show config ([`crate::config::ShowConfig::hash`]).
    pub config_hash: u64,
    /// Tick k: state k holds X_k (k = 0 is X_T); a field frame carries its state's tick. In
    /// realtime a tick is one control period, and ticks whose deadline was missed are skipped.
    pub tick: u32,
    /// Number of ticks K of the episode (lockstep; realtime: its control ticks).
    pub steps: u32,
    /// Flow time t of the frame (1 = noise): the state's, at which its field is evaluated.
    pub t_flow: f32,
    /// Number of drones n; the payload holds exactly `planes · n` values.
    pub n: u32,
    /// [`flags`] bits.
    pub flags: u32,
    /// Drones whose field value was non-finite in the step (they were given zero).
    pub quarantined: u32,
    /// The tick of the state named by `source_seq` (its field's age in ticks is `tick −
    /// source_tick` for a state frame).
    pub source_tick: u32,
    /// A state frame of a show flown on telemetry: drones silent at this tick (kept at their
    /// last reported position, docs/realtime.md "Fleet link"); 0 otherwise.
    pub silent: u32,
    /// Stage timestamps, indexed by [`Stage`]; 0 where unknown.
    pub stamps: [u64; STAGE_SLOTS],
}

const _: () = assert!(core::mem::size_of::<FrameHeader>() == 160);

impl Default for FrameHeader {
    fn default() -> Self {
        Self {
            episode: 0,
            seq: 0,
            source_seq: NO_SOURCE,
            config_hash: 0,
            tick: 0,
            steps: 0,
            t_flow: 0.0,
            n: 0,
            flags: 0,
            quarantined: 0,
            source_tick: 0,
            silent: 0,
            stamps: [0; STAGE_SLOTS],
        }
    }
}

impl FrameHeader {
    /// Records `stage` at the current monotonic time.
    pub fn stamp(&mut self, stage: Stage) {
        self.stamps[stage as usize] = crate::clock::monotonic_ns();
    }

    /// Returns the timestamp of `stage` (0 if it was not recorded).
    pub fn stamp_of(&self, stage: Stage) -> u64 {
        self.stamps[stage as usize]
    }

    /// Whether `bit` (one of [`flags`]) is set.
    pub fn has(&self, bit: u32) -> bool {
        self.flags & bit != 0
    }
}

/// What an episode-control message announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlKind {
    /// An episode starts; the payload is the full show config (TOML, UTF-8).
    Start = 1,
    /// The episode ended after its last tick.
    End = 2,
    /// The navigator is done: peers finish their work and exit.
    Shutdown = 3,
}

impl ControlKind {
    /// Decodes the wire value, `None` for an unknown one.
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Start),
            2 => Some(Self::End),
            3 => Some(Self::Shutdown),
            _ => None,
        }
    }
}

/// Header of an episode-control message; its `[u8]` payload is the config text for
/// [`ControlKind::Start`] and empty otherwise.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("genswarms.ControlHeader")]
#[repr(C)]
pub struct ControlHeader {
    /// [`ControlKind`] as `u32`.
    pub kind: u32,
    /// Number of ticks K.
    pub steps: u32,
    /// Episode id.
    pub episode: u64,
    /// Hash of the config in the payload ([`crate::config::ShowConfig::hash`]).
    pub config_hash: u64,
    /// Seed of this episode ([`crate::episode::episode_seed`]).
    pub seed: u64,
    /// Number of drones.
    pub n: u32,
    /// A start: 1 when the episode flies a live cue (its config is the show's with another
    /// `[field]`, docs/realtime.md "Live cues"), else 0.
    pub cued: u32,
}

const _: () = assert!(core::mem::size_of::<ControlHeader>() == 40);

/// The role of a process in the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Publishes the velocity field.
    Generator,
    /// Integrates and publishes the swarm state.
    Navigator,
    /// Records and measures.
    Monitor,
}

impl Role {
    /// Lower-case name, used for node names and messages.
    pub fn name(self) -> &'static str {
        match self {
            Role::Generator => "generator",
            Role::Navigator => "navigator",
            Role::Monitor => "monitor",
        }
    }

    fn code(self) -> usize {
        match self {
            Role::Generator => 0,
            Role::Navigator => 1,
            Role::Monitor => 2,
        }
    }

    fn from_code(c: usize) -> Option<Self> {
        match c {
            0 => Some(Role::Generator),
            1 => Some(Role::Navigator),
            2 => Some(Role::Monitor),
            _ => None,
        }
    }
}

/// What a peer tells the navigator on the `peers` event service.
///
/// Encoded in the event id as `16 · kind + role`, decoded with an `Unknown` fallback so a
/// stray id is reported rather than misread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerEvent {
    /// The peer's ports exist; it waits for a start (repeated until one arrives).
    Ready(Role),
    /// The peer accepted the episode config (hash matches its own).
    Accept(Role),
    /// The peer refused the episode config (hash differs from its own).
    Refuse(Role),
    /// The peer is leaving (shutdown or a fatal error).
    Bye(Role),
    /// The peer has taken every frame of the episode that just ended out of shared memory
    /// (the monitor sends it, so the publishers may go away without losing frames).
    Drained(Role),
    /// The peer is alive and busy with work that holds up its next frame (the generator's
    /// per-episode setup: the target assignment can take seconds for a large swarm), sent
    /// every [`READY_INTERVAL`](crate::session::READY_INTERVAL) while it lasts.
    Working(Role),
    /// An id this version does not know.
    Unknown(usize),
}

impl From<PeerEvent> for iceoryx2::prelude::EventId {
    fn from(e: PeerEvent) -> Self {
        let v = match e {
            PeerEvent::Ready(r) => 16 + r.code(),
            PeerEvent::Accept(r) => 32 + r.code(),
            PeerEvent::Refuse(r) => 48 + r.code(),
            PeerEvent::Bye(r) => 64 + r.code(),
            PeerEvent::Drained(r) => 80 + r.code(),
            PeerEvent::Working(r) => 96 + r.code(),
            PeerEvent::Unknown(v) => v,
        };
        iceoryx2::prelude::EventId::new(v)
    }
}

impl From<iceoryx2::prelude::EventId> for PeerEvent {
    fn from(id: iceoryx2::prelude::EventId) -> Self {
        let v = id.as_value();
        let Some(role) = Role::from_code(v % 16) else {
            return PeerEvent::Unknown(v);
        };
        match v / 16 {
            1 => PeerEvent::Ready(role),
            2 => PeerEvent::Accept(role),
            3 => PeerEvent::Refuse(role),
            4 => PeerEvent::Bye(role),
            5 => PeerEvent::Drained(role),
            6 => PeerEvent::Working(role),
            _ => PeerEvent::Unknown(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::EventId;

    #[test]
    fn every_peer_event_round_trips_through_its_event_id() {
        for role in [Role::Generator, Role::Navigator, Role::Monitor] {
            for e in [
                PeerEvent::Ready(role),
                PeerEvent::Accept(role),
                PeerEvent::Refuse(role),
                PeerEvent::Bye(role),
                PeerEvent::Drained(role),
                PeerEvent::Working(role),
            ] {
                let id: EventId = e.into();
                assert_eq!(PeerEvent::from(id), e);
            }
        }
        assert_eq!(PeerEvent::from(EventId::new(7)), PeerEvent::Unknown(7));
        assert_eq!(
            PeerEvent::from(EventId::new(16 + 9)),
            PeerEvent::Unknown(25)
        );
    }

    #[test]
    fn control_kind_round_trips_and_rejects_unknown() {
        for k in [ControlKind::Start, ControlKind::End, ControlKind::Shutdown] {
            assert_eq!(ControlKind::from_wire(k as u32), Some(k));
        }
        assert_eq!(ControlKind::from_wire(0), None);
        assert_eq!(ControlKind::from_wire(99), None);
    }

    #[test]
    fn stamps_are_indexed_by_stage() {
        let mut h = FrameHeader::default();
        h.stamp(Stage::FieldComputed);
        assert!(h.stamp_of(Stage::FieldComputed) > 0);
        assert_eq!(h.stamp_of(Stage::StatePublished), 0);
    }
}
