//! `[ipc]`: deadlines, timeouts and queue depths of the processes' exchange.

use serde::{Deserialize, Serialize};

use super::bad;
use crate::error::Result;

/// Inter-process settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// How long the navigator waits for the generator's field before it holds position and
    /// reports the gap (ms; lockstep).
    pub field_deadline_ms: u64,
    /// How long a silent generator is tolerated in total before the navigator gives up (ms;
    /// lockstep).
    pub peer_timeout_ms: u64,
    /// How long every process waits for its peers to come up (ms).
    pub startup_timeout_ms: u64,
    /// Frames the monitor may queue before the oldest is overwritten: its slack against
    /// scheduling delays (each slot can hold one state frame in shared memory).
    pub subscriber_buffer: u32,
    /// Whether the navigator waits for a monitor before it starts an episode.
    pub require_monitor: bool,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            field_deadline_ms: 1_000,
            peer_timeout_ms: 10_000,
            startup_timeout_ms: 30_000,
            subscriber_buffer: 256,
            require_monitor: true,
        }
    }
}

/// The longest timeout any `[ipc]` setting may ask for: one day (ms).
pub const MAX_TIMEOUT_MS: u64 = 86_400_000;

impl IpcConfig {
    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("ipc.field_deadline_ms", self.field_deadline_ms),
            ("ipc.peer_timeout_ms", self.peer_timeout_ms),
            ("ipc.startup_timeout_ms", self.startup_timeout_ms),
        ] {
            if v == 0 || v > MAX_TIMEOUT_MS {
                return Err(bad(field, v, "must be in 1..=86400000 (ms, one day)"));
            }
        }
        if self.peer_timeout_ms < self.field_deadline_ms {
            return Err(bad(
                "ipc.peer_timeout_ms",
                self.peer_timeout_ms,
                "must be ≥ ipc.field_deadline_ms",
            ));
        }
        if !(2..=4096).contains(&self.subscriber_buffer) {
            return Err(bad(
                "ipc.subscriber_buffer",
                self.subscriber_buffer,
                "must be in 2..=4096",
            ));
        }
        Ok(())
    }
}
