//! The schema of `monitor report`'s `report.json`: one [`RunReport`] per recording. The
//! monitor writes it; `generator tables` reads it back to build the paper's tables, so the two
//! processes share the file's meaning without sharing code.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::stats::Stat;

/// One run's row: the paper's metrics over its episodes (docs/method.md §8).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunReport {
    /// Row label (the file stem, with folders in front where two runs share a stem).
    pub name: String,
    /// The recording.
    pub path: PathBuf,
    /// Method, from the config ([`crate::method::Method::label_of`]).
    pub method: String,
    /// Metric profile the values follow (`paper` or `release`).
    pub metrics_profile: String,
    /// Episodes read.
    pub episodes: usize,
    /// Whether the recording ended early.
    pub truncated: bool,
    /// Episodes the recording holds without their end (cut mid-flight: a killed monitor, a
    /// show stopped): left out of the metrics, whose FIN would be measured on a mid-flight
    /// frame, unless no episode ended at all.
    #[serde(default)]
    pub cut_episodes: Vec<u64>,
    /// Collisions over the trajectory (%), per episode → stats.
    pub traj: Stat,
    /// Collisions at the final frame (%).
    pub fin: Stat,
    /// Collisions at the initial frame (%), logged, not tabled.
    pub init: Stat,
    /// ACC (m/frame²).
    pub acc: Stat,
    /// JERK (m/frame³).
    pub jerk: Stat,
    /// DIR (rad).
    pub dir: Stat,
    /// DIST (m).
    pub dist: Stat,
    /// Smallest distance between two drones anywhere in the run (m).
    pub min_distance_m: f64,
    /// COV of the final shapes against the reference set (with --reference).
    pub cov: Option<f64>,
    /// MMD (CD at shape_bbox ×100, m²) against the reference set.
    pub mmd: Option<f64>,
    /// 1-NNA (with --nna).
    pub nna: Option<f64>,
    /// Collision threshold κ (m).
    pub kappa_m: f64,
    /// The config's hash.
    pub config_hash: String,
    /// The config (TOML) the run was recorded with.
    pub config_toml: String,
    /// Figures written for this run.
    pub figures: Vec<PathBuf>,
}
