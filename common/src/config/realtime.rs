//! `[realtime]`: a show that runs on the wall clock. The navigator runs ORCA and integration at
//! a fixed control rate whatever the model does, flow time advances with show time, and the
//! generator feeds it the newest field it can (`realtime.md`, "Realtime"). Off by default:
//! lockstep is what the paper's tables and the tests of the method use.
//!
//! The section is left out of the config text while it is at its defaults.

use serde::{Deserialize, Serialize};

use super::{bad, positive};
use crate::error::Result;

/// Realtime settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// Whether the show runs on the wall clock (`generator show --realtime`).
    pub enabled: bool,
    /// The navigator's control rate (Hz): ORCA, integration and a state frame every period
    /// (`--rate`).
    pub control_hz: f32,
    /// Seconds of show that one unit of flow time lasts, an episode's formation from its
    /// random cloud to its shape (`--duration`). 100 s keeps the README's airplane at 2048
    /// drones within the real-show limits: ORCA's speed limit, 6 model units per unit of flow
    /// time, is 6 · 33.3 m / 100 s = 2.0 m/s, the vertical limit (docs/formats.md §6).
    pub formation_s: f32,
    /// A field older than this (ms, from the publication of the state it was computed from)
    /// is stale: the drones brake to a hover, with ORCA on, until a fresh one arrives.
    pub max_field_age_ms: f32,
    /// The most the preferred velocity of a drone may change per second (m/s²): how fast it
    /// starts, brakes to a hover and resumes. 4 m/s² is Skybrush's limit.
    pub max_accel: f32,
    /// After this long without a fresh field (s), the show ends, hovering, with an error: the
    /// generator is not coming back. The drones hold their positions meanwhile.
    pub max_hover_s: f32,
    /// SCHED_FIFO priority of the navigator's control thread (1–99; 0: the default scheduler).
    /// Needs CAP_SYS_NICE or RLIMIT_RTPRIO; without it, one warning and the show runs.
    pub priority: u8,
    /// CPUs the navigator's control thread is pinned to (empty: any).
    pub cpus: Vec<u16>,
    /// Lock the navigator's memory (`mlockall`), so no page fault stalls a tick. Needs
    /// CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK; without it, one warning.
    pub lock_memory: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            control_hz: 50.0,
            formation_s: 100.0,
            max_field_age_ms: 500.0,
            max_accel: 4.0,
            max_hover_s: 30.0,
            priority: 0,
            cpus: Vec::new(),
            lock_memory: false,
        }
    }
}

impl RealtimeConfig {
    /// Whether the section says nothing a default one would not.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The control period (s).
    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.control_hz)
    }

    /// The control period (ns).
    pub fn period_ns(&self) -> u64 {
        (1e9 / f64::from(self.control_hz)).round() as u64
    }

    /// Control ticks that one lockstep step of an episode of `steps` stands for: a step is
    /// 1/K of flow time, `formation_s / K` seconds. Transition mode's step counts (its cap,
    /// patience and hold) are scaled by it, so they keep their meaning in flow time.
    pub fn ticks_per_step(&self, steps: u32) -> f64 {
        f64::from(self.formation_s) * f64::from(self.control_hz) / f64::from(steps.max(1))
    }

    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        positive("realtime.control_hz", self.control_hz)?;
        if self.control_hz > 1000.0 {
            return Err(bad(
                "realtime.control_hz",
                self.control_hz,
                "must be at most 1000 (Hz)",
            ));
        }
        positive("realtime.formation_s", self.formation_s)?;
        if self.formation_s > 86_400.0 {
            return Err(bad(
                "realtime.formation_s",
                self.formation_s,
                "must be at most 86400 (s, a day)",
            ));
        }
        positive("realtime.max_field_age_ms", self.max_field_age_ms)?;
        if f64::from(self.max_field_age_ms) < 1e3 * self.period_s() {
            return Err(bad(
                "realtime.max_field_age_ms",
                self.max_field_age_ms,
                "must be at least one control period (1000 / realtime.control_hz ms): a field \
                 is always at least a period old when a tick takes it",
            ));
        }
        positive("realtime.max_accel", self.max_accel)?;
        positive("realtime.max_hover_s", self.max_hover_s)?;
        if self.priority > 99 {
            return Err(bad(
                "realtime.priority",
                self.priority,
                "must be in 0..=99 (SCHED_FIFO priorities; 0: the default scheduler)",
            ));
        }
        Ok(())
    }
}
