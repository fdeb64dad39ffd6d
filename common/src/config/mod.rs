//! The show configuration: one TOML schema read by every process, one module per section,
//! each validating itself.
//!
//! | section        | module         | what it sets                                              |
//! |----------------|----------------|-----------------------------------------------------------|
//! | (top level)    | here           | profile, drones M, steps K, episodes, seed                |
//! | `[sample]`     | [`sample`]     | the flow-time grid and σ_min                              |
//! | `[transition]` | [`transition`] | transition mode between episodes                          |
//! | `[start]`      | here           | a start point file instead of X_T ~ N(0, I)               |
//! | `[field]`      | [`field`]      | where the field comes from: shape, target file or category |
//! | `[generator]`  | [`generator`]  | the field's threads                                       |
//! | `[navigator]`  | [`navigator`]  | the avoidance stage and its threads                       |
//! | `[orca]`       | [`orca`]       | ORCA-3D's parameters                                      |
//! | `[metrics]`    | [`metrics`]    | the show scale and κ                                      |
//! | `[ipc]`        | [`ipc`]        | deadlines, timeouts, queue depths                         |
//! | `[realtime]`   | [`realtime`]   | a show on the wall clock: control rate, show time, hover  |
//! | `[fleet]`      | [`fleet`]      | the MAVLink link a realtime show streams setpoints on     |
//!
//! [`ShowConfig::default`] is the `paper` profile of docs/method.md §5.6; [`ShowConfig::release`]
//! is the `release` profile. [`ShowConfig::validate`] names the first bad key and value.
//! [`ShowConfig::hash`] is what the processes compare before an episode starts, so two
//! processes with different settings never fly one show together. [`overrides`] sets any key
//! from the command line (`--set orca.radius=0.05`).
//!
//! Units: "model units" are the normalised shape space of the generative model (a `shape_unit`
//! airplane spans about ±3.3); the show is in metres, `metres = model units × metrics.scale_m`.
//! Flow time runs from t = 1 (noise) to t = 0 (data) over the K ticks of an episode.

pub mod diff;
pub mod field;
pub mod fleet;
pub mod generator;
pub mod ipc;
pub mod metrics;
pub mod navigator;
pub mod orca;
pub mod overrides;
pub mod realtime;
pub mod record;
pub mod sample;
pub mod transition;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

pub use field::{
    Approach, Assignment, BuiltinShape, CategoryField, FieldSource, Frame, Objective, ShapeField,
    TargetFile,
};
pub use fleet::FleetConfig;
pub use generator::GeneratorConfig;
pub use ipc::IpcConfig;
pub use metrics::MetricsConfig;
pub use navigator::{Avoidance, NavigatorConfig};
pub use orca::{NeighborIndexKind, OrcaConfig};
pub use realtime::RealtimeConfig;
pub use record::RecordConfig;
pub use sample::{Grid, SampleConfig};
pub use transition::TransitionConfig;

/// Which reconstruction of the method the defaults follow (docs/method.md §0, §5.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// The setting behind the paper's tables (default).
    Paper,
    /// What the public reference code and checkpoint do.
    Release,
}

/// Largest swarm for which an optimal assignment is computed: about 50 s of tick 0 on a
/// 2-core machine (`cargo bench -p genswarms-common --bench assignment -- 30000`), and the
/// work grows faster than n² beyond it.
pub const MAX_OPTIMAL_ASSIGNMENT: u32 = 30_000;

/// Refuses an optimal assignment of more than [`MAX_OPTIMAL_ASSIGNMENT`] drones, naming the
/// setting (`field`) that asked for it.
pub fn check_optimal_assignment_size(field: &'static str, drones: usize) -> Result<()> {
    if drones > MAX_OPTIMAL_ASSIGNMENT as usize {
        return Err(bad(
            field,
            "optimal",
            "the optimal assignment is limited to 30000 drones (about a minute); use \"index\"",
        ));
    }
    Ok(())
}

/// Where the drones start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct StartConfig {
    /// A start point file in the show frame (metres). When unset, X_T ~ N(0, I) in model units,
    /// drawn from the episode seed (docs/method.md §5.1).
    pub path: Option<PathBuf>,
}

/// Most drones a show may have.
pub const MAX_DRONES: u32 = 1_000_000;
/// Most steps K an episode may have.
pub const MAX_STEPS: u32 = 100_000;
/// Largest episode number a show may reach (2⁵³: exact in every JSON reader, and far from
/// the wrap-around of a u64 counter).
pub const MAX_EPISODE: u64 = 1 << 53;

/// The complete show configuration shared by all processes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShowConfig {
    /// Which profile the defaults came from (informational once loaded).
    pub profile: Profile,
    /// Number of drones M.
    pub drones: u32,
    /// Sampling steps K per episode (Δt = 1/K).
    pub steps: u32,
    /// Episodes flown one after another (each with its own seed).
    pub episodes: u32,
    /// Number of the first episode: a show flies episodes first_episode ..
    /// first_episode + episodes, so a long evaluation can run in resumable parts.
    pub first_episode: u64,
    /// Base seed; episode e uses [`crate::episode::episode_seed`]`(seed, e)`.
    pub seed: u64,
    /// Sampler settings.
    pub sample: SampleConfig,
    /// Transition mode.
    #[serde(skip_serializing_if = "TransitionConfig::is_default")]
    pub transition: TransitionConfig,
    /// Start positions.
    pub start: StartConfig,
    /// Field source.
    pub field: FieldSource,
    /// Generator settings.
    #[serde(skip_serializing_if = "GeneratorConfig::is_default")]
    pub generator: GeneratorConfig,
    /// Navigator settings.
    pub navigator: NavigatorConfig,
    /// ORCA parameters.
    pub orca: OrcaConfig,
    /// Scale and safety metrics.
    pub metrics: MetricsConfig,
    /// Inter-process settings.
    pub ipc: IpcConfig,
    /// Realtime show mode.
    #[serde(skip_serializing_if = "RealtimeConfig::is_default")]
    pub realtime: RealtimeConfig,
    /// The drones' MAVLink link.
    #[serde(skip_serializing_if = "FleetConfig::is_default")]
    pub fleet: FleetConfig,
    /// How the monitor writes its recording.
    #[serde(skip_serializing_if = "RecordConfig::is_default")]
    pub record: RecordConfig,
}

impl Default for ShowConfig {
    fn default() -> Self {
        Self {
            profile: Profile::Paper,
            drones: 2048,
            steps: 100,
            episodes: 1,
            first_episode: 0,
            seed: 998,
            sample: SampleConfig::default(),
            transition: TransitionConfig::default(),
            start: StartConfig::default(),
            field: FieldSource::default(),
            generator: GeneratorConfig::default(),
            navigator: NavigatorConfig::default(),
            orca: OrcaConfig::default(),
            metrics: MetricsConfig::default(),
            ipc: IpcConfig::default(),
            realtime: RealtimeConfig::default(),
            fleet: FleetConfig::default(),
            record: RecordConfig::default(),
        }
    }
}

pub(crate) fn bad(
    field: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> Error {
    Error::Config {
        field,
        value: value.to_string(),
        expected,
    }
}

pub(crate) fn positive(field: &'static str, v: f32) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be a finite number > 0"))
    }
}

impl ShowConfig {
    /// The `release` profile of docs/method.md §5.6.
    pub fn release() -> Self {
        Self {
            profile: Profile::Release,
            steps: 50,
            sample: SampleConfig {
                grid: Grid::Release,
                ..SampleConfig::default()
            },
            orca: OrcaConfig {
                neighbor_dist: 0.5,
                max_neighbors: 50,
                radius: 0.03,
                ..OrcaConfig::default()
            },
            ..Self::default()
        }
    }

    /// The defaults of `profile`.
    pub fn of_profile(profile: Profile) -> Self {
        match profile {
            Profile::Paper => Self::default(),
            Profile::Release => Self::release(),
        }
    }

    /// Parses a TOML document; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::ConfigParse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Reads and parses a TOML file (not validated: call [`Self::validate`]).
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            action: "reading config",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// The TOML text of this config (what travels in an episode start).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every ShowConfig field serialises to TOML")
    }

    /// Writes the TOML text to `path`.
    pub fn save(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_toml()).map_err(|source| Error::Io {
            action: "writing config",
            path: path.to_path_buf(),
            source,
        })
    }

    /// This config with `field` as its `[field]`: a live cue's episode.
    pub fn with_field(&self, field: FieldSource) -> ShowConfig {
        ShowConfig {
            field,
            ..self.clone()
        }
    }

    /// Whether `other` is this show with another `[field]` (or none): what a live cue may
    /// change.
    pub fn same_show(&self, other: &ShowConfig) -> bool {
        other.with_field(self.field.clone()).hash() == self.hash()
    }

    /// A stable 64-bit hash of every value (SHA-256 of the canonical JSON, first 8 bytes).
    pub fn hash(&self) -> u64 {
        let json = serde_json::to_vec(self).expect("every ShowConfig field serialises to JSON");
        let digest = Sha256::digest(&json);
        let mut first = [0u8; 8];
        first.copy_from_slice(&digest[..8]);
        u64::from_le_bytes(first)
    }

    /// Flow-time step Δt = 1/K.
    pub fn dt(&self) -> f32 {
        1.0 / self.steps as f32
    }

    /// Flow time t_k at which tick k evaluates the field (docs/method.md §5.2).
    pub fn t_flow(&self, k: u32) -> f32 {
        let kf = k as f32;
        let steps = self.steps as f32;
        match self.sample.grid {
            Grid::Paper => 1.0 - kf / steps,
            Grid::Release if self.steps > 1 => 1.0 - kf / (steps - 1.0),
            Grid::Release => 1.0,
        }
    }

    /// The episodes the show flies.
    pub fn episode_range(&self) -> std::ops::Range<u64> {
        self.first_episode..self.first_episode + self.episodes as u64
    }

    /// Checks every value; the error names the first bad key, its value and the rule.
    pub fn validate(&self) -> Result<()> {
        if self.drones == 0 || self.drones > MAX_DRONES {
            return Err(bad("drones", self.drones, "must be in 1..=1000000"));
        }
        if self.steps == 0 || self.steps > MAX_STEPS {
            return Err(bad("steps", self.steps, "must be in 1..=100000"));
        }
        if self.episodes == 0 {
            return Err(bad("episodes", self.episodes, "must be ≥ 1"));
        }
        if self.first_episode > MAX_EPISODE - self.episodes as u64 {
            return Err(bad(
                "first_episode",
                self.first_episode,
                "first_episode + episodes must stay within 2^53",
            ));
        }
        self.sample.validate()?;
        self.transition.validate()?;
        self.field.validate(self.drones)?;
        if self.transition.enabled && self.transition.assignment == Assignment::Optimal {
            check_optimal_assignment_size("transition.assignment", self.drones as usize)?;
        }
        self.generator.validate()?;
        self.navigator.validate()?;
        self.orca.validate()?;
        self.metrics.validate()?;
        self.ipc.validate()?;
        self.realtime.validate()?;
        self.fleet.validate(self.drones)?;
        self.record.validate()?;
        if self.fleet.enabled() && !self.realtime.enabled {
            return Err(bad(
                "fleet.link",
                &self.fleet.link,
                "streams setpoints in a realtime show only (--realtime): a lockstep show's \
                 ticks are not on the wall clock",
            ));
        }
        if self.realtime.enabled {
            if self.episodes > 1 && !self.transition.enabled {
                return Err(bad(
                    "episodes",
                    self.episodes,
                    "a realtime show of several episodes needs transition.enabled (--transition): \
                     real drones cannot jump from one shape to the next random cloud",
                ));
            }
            if self.field.objective() == Objective::Diffusion {
                return Err(bad(
                    "field.objective",
                    "diffusion",
                    "realtime flies a velocity field; the diffusion baseline's DDPM steps are \
                     discrete (fly it in lockstep)",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
