//! `[generator]`: how the generator computes the field.

use serde::{Deserialize, Serialize};

use super::bad;
use super::navigator::MAX_THREADS;
use crate::error::Result;

/// Generator settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    /// Threads of the network's field (its matrix products); 0 = one per core. Results do not
    /// depend on it.
    pub threads: u32,
}

impl GeneratorConfig {
    /// Whether the section says nothing a default one would not.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        if self.threads > MAX_THREADS {
            return Err(bad(
                "generator.threads",
                self.threads,
                "must be in 0..=1024 (0: one per core)",
            ));
        }
        Ok(())
    }
}
