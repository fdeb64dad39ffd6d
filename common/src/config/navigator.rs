//! `[navigator]`: the navigator's avoidance stage and its threads.

use serde::{Deserialize, Serialize};

use super::bad;
use crate::error::Result;

/// The navigator's collision-avoidance stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Avoidance {
    /// ORCA-3D inside the loop (Gen-Swarms, Algorithm 2), with the `[orca]` parameters.
    Orca,
    /// Pass-through: the new velocity is the field (the open-loop CFM baseline).
    None,
}

/// Most worker threads any stage may ask for: far beyond a show PC's cores, and small enough
/// that a typo (100000) fails here instead of starting a hundred thousand threads.
pub const MAX_THREADS: u32 = 1024;

/// What the navigator runs between the field and the integrator, and on how many threads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigatorConfig {
    /// Avoidance stage between the field and the integrator (default ORCA).
    pub avoidance: Avoidance,
    /// Worker threads of the avoidance stage; 0 = one per core. Results do not depend on it.
    pub threads: u32,
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        Self {
            avoidance: Avoidance::Orca,
            threads: 0,
        }
    }
}

impl NavigatorConfig {
    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        if self.threads > MAX_THREADS {
            return Err(bad(
                "navigator.threads",
                self.threads,
                "must be in 0..=1024 (0: one per core)",
            ));
        }
        Ok(())
    }
}
