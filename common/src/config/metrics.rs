//! `[metrics]`: the show scale and the safety distance κ (docs/method.md §8.1, §8.4).

use serde::{Deserialize, Serialize};

use super::positive;
use crate::error::Result;

/// Show scale and safety metric settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Show scale s: metres per model unit (paper 100/3).
    pub scale_m: f32,
    /// Safety distance κ in model units (paper 0.06 = 2 m at the paper scale).
    pub kappa: f32,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            scale_m: 100.0 / 3.0,
            kappa: 0.06,
        }
    }
}

impl MetricsConfig {
    /// κ in metres.
    pub fn kappa_m(&self) -> f32 {
        self.kappa * self.scale_m
    }

    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        positive("metrics.scale_m", self.scale_m)?;
        positive("metrics.kappa", self.kappa)
    }
}
