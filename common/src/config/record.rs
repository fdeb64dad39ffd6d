//! `[record]`: how the monitor writes its recording.

use serde::{Deserialize, Serialize};

use super::bad;
use crate::error::Result;

/// Recording settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// The longest span of recording the monitor holds before it writes it out as a flushed
    /// pair of chunks (ms; docs/formats.md §2.1): what a killed monitor may lose, against the
    /// memory of the file's index, about 700 bytes a span (4000: 0.6 MB an hour).
    pub span_ms: u64,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self { span_ms: 4_000 }
    }
}

/// The longest span a recording may hold in memory (ms).
pub const MAX_SPAN_MS: u64 = 60_000;

impl RecordConfig {
    /// Whether the section says nothing a default one would not.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        if self.span_ms == 0 || self.span_ms > MAX_SPAN_MS {
            return Err(bad("record.span_ms", self.span_ms, "must be in 1..=60000"));
        }
        Ok(())
    }
}
