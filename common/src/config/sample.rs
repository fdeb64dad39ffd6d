//! `[sample]`: the sampler's flow-time grid and noise floor (docs/method.md §1, §5.2).

use serde::{Deserialize, Serialize};

use super::bad;
use crate::error::Result;

/// The flow-time grid of the sampler (docs/method.md §5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// t_k = 1 − k/K, k = 0..K−1 (Algorithm 2; last evaluation at t = 1/K).
    Paper,
    /// t_k = 1 − k/(K−1) (K points from 1 to 0; the step stays 1/K).
    Release,
}

/// How the sampler steps through flow time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleConfig {
    /// Flow-time grid.
    pub grid: Grid,
    /// CFM minimum noise σ_min (default 1e-4).
    pub sigma_min: f32,
}

impl Default for SampleConfig {
    fn default() -> Self {
        Self {
            grid: Grid::Paper,
            sigma_min: 1e-4,
        }
    }
}

impl SampleConfig {
    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        let s = self.sigma_min;
        if !(s.is_finite() && s > 0.0 && s < 1.0) {
            return Err(bad("sample.sigma_min", s, "must be in (0, 1)"));
        }
        Ok(())
    }
}
