//! The show configuration: one TOML schema read by every process.
//!
//! [`ShowConfig::default`] is the `paper` profile of method-spec §5.6; [`ShowConfig::release`]
//! is the `release` profile. Each field documents its unit. [`ShowConfig::validate`] names the
//! first bad field and value. [`ShowConfig::hash`] is what the processes compare before an
//! episode starts, so two processes with different settings never fly one show together.
//!
//! Units: "model units" are the normalised shape space of the generative model (a `shape_unit`
//! airplane spans about ±3.3); the show is in metres, `metres = model units × show.scale_m`.
//! Flow time runs from t = 1 (noise) to t = 0 (data) over the K ticks of an episode.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Which reconstruction of the method the defaults follow (method-spec §0, §5.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// The setting behind the paper's tables (default).
    Paper,
    /// What the public reference code and checkpoint do.
    Release,
}

/// The flow-time grid of the sampler (method-spec §5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// t_k = 1 − k/K, k = 0..K−1 (Algorithm 2; last evaluation at t = 1/K).
    Paper,
    /// t_k = 1 − k/(K−1) (K points from 1 to 0; the step stays 1/K).
    Release,
}

/// Built-in target formations, in model units (centred at the origin).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BuiltinShape {
    /// Sphere surface of radius 1.5 (50 m at the paper scale).
    Sphere,
    /// Torus with major radius 1.5 and minor radius 0.5, around the vertical axis.
    Torus,
    /// Surface of a cube of side 3.
    Cube,
}

impl BuiltinShape {
    /// Lower-case name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinShape::Sphere => "sphere",
            BuiltinShape::Torus => "torus",
            BuiltinShape::Cube => "cube",
        }
    }
}

/// Coordinate frame of a point file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// Model units, model axes (Y up), as written by `generator dataset` and the model.
    Model,
    /// Show frame: metres, Z up (show-formats.md §1).
    Show,
}

/// How drones are paired with target points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Assignment {
    /// Minimum total squared distance (an exact linear assignment).
    Optimal,
    /// Drone i flies to target point i.
    Index,
}

/// What the generative model was trained to predict (method-spec §4.1, §7.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Conditional flow matching: a velocity field (Gen-Swarms; default).
    #[default]
    Cfm,
    /// DPM's DDPM: the noise of x_t, sampled with DPM's stochastic update (the Diffusion
    /// baseline).
    Diffusion,
}

impl Objective {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Cfm => "cfm",
            Objective::Diffusion => "diffusion",
        }
    }
}

/// How a drone approaches its target point (when the field flies to a target).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Approach {
    /// The CFM conditional field: lands on the target at t = 0 (default).
    #[default]
    Cfm,
    /// Goal-directed: prefer (goal − x), unit gain, capped at `orca.max_speed` (the CFM+ORCA
    /// baseline of method-spec §7.3; it closes about 63% of the gap in one unit of time).
    Goal,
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

/// Where the generator's velocity field comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// A built-in target formation (used when `target` is not set).
    pub shape: BuiltinShape,
    /// A target point file (.npy float32/float64 [N, 3] or CSV x,y,z); overrides `shape`.
    /// A .npy [E, N, 3] holds one target per episode: episode e flies to cloud e.
    pub target: Option<PathBuf>,
    /// Frame of `target`.
    pub target_frame: Frame,
    /// Pairing of drones and target points.
    pub assignment: Assignment,
    /// How drones approach their target points.
    pub approach: Approach,
    /// Sample this category from the Gen-Swarms network instead of flying to a target
    /// (`airplane`, `car`, `chair`, `table`, `guitar` with the bundled model). Several,
    /// separated by commas, take turns: episode e samples the (e mod n)-th, so a run in
    /// transition mode is one continuous show of several shapes.
    pub category: Option<String>,
    /// Model folder (`model.toml` + `model.safetensors`) for `category`; default: the
    /// bundled model of `objective`.
    pub model: Option<PathBuf>,
    /// What the model predicts; the generator checks it against the model it loads.
    pub objective: Objective,
}

impl FieldConfig {
    /// The categories of `category`, in turn order (empty without one).
    pub fn categories(&self) -> Vec<&str> {
        self.category
            .as_deref()
            .map(|c| c.split(',').map(str::trim).collect())
            .unwrap_or_default()
    }

    /// The category episode `episode` samples, if the show samples any.
    pub fn category_of(&self, episode: u64) -> Option<&str> {
        let all = self.categories();
        (!all.is_empty()).then(|| all[(episode % all.len() as u64) as usize])
    }
}

impl Default for FieldConfig {
    fn default() -> Self {
        Self {
            shape: BuiltinShape::Sphere,
            target: None,
            target_frame: Frame::Model,
            assignment: Assignment::Optimal,
            approach: Approach::Cfm,
            category: None,
            model: None,
            objective: Objective::Cfm,
        }
    }
}

/// Sampling settings (method-spec §1, §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleConfig {
    /// Flow-time grid.
    pub grid: Grid,
    /// CFM minimum noise σ_min (default 1e-4).
    pub sigma_min: f32,
    /// Transition mode (method-spec §5.5; off in both profiles): every episode after a run's
    /// first starts where the one before it ended, and the drones fly from there to the
    /// episode's own X_T (goal-directed, through the avoidance stage) before the field takes
    /// over, instead of jumping to it. Left out of the config text and hash while off, so
    /// configs and recordings from before it keep their hashes.
    #[serde(skip_serializing_if = "is_false")]
    pub transition: bool,
    /// The transition ends once ‖g − X‖_F ≤ this, over all M × 3 coordinates in model units
    /// (method-spec §5.5: 5).
    #[serde(skip_serializing_if = "is_default_transition_tolerance")]
    pub transition_tolerance: f32,
    /// Most steps a transition may take (a jammed swarm stops there, apart, and the episode
    /// starts from where it is).
    #[serde(skip_serializing_if = "is_default_transition_max_steps")]
    pub transition_max_steps: u32,
    /// A transition whose ‖g − X‖_F has not fallen 1 % below its best for this many steps is
    /// jammed and ends there, as at the step cap (0: never). A dense swarm can jam for good
    /// long before the cap, and every step it flies there is a frame of milling drones.
    #[serde(skip_serializing_if = "is_default_transition_patience")]
    pub transition_patience: u32,
    /// Copies of each episode's final frame the navigator publishes after its last tick in
    /// transition mode (method-spec §5.5: 20), so that a continuous show holds every shape
    /// before it flies on. They are flagged as a hold and count in no episode metric.
    #[serde(skip_serializing_if = "is_default_transition_hold")]
    pub transition_hold: u32,
    /// Which drone flies to which point of the next X_T: `index` (drone i to point i, the rule
    /// gⁱ − xⁱ of method-spec §5.5) or `optimal` (the least total squared distance). X_T is
    /// the same cloud either way (its points are independent draws), so the episode is the
    /// same in distribution, and the optimal pairing's flight is far shorter. A pairing that
    /// takes over 10 s falls back to index, with a warning.
    #[serde(skip_serializing_if = "is_index")]
    pub transition_assignment: Assignment,
}

/// The transition tolerance of method-spec §5.5.
pub const TRANSITION_TOLERANCE: f32 = 5.0;
/// The default cap on a transition's steps: 20 units of flow time at K = 100, seven times
/// what an unobstructed 2048-drone transition takes.
pub const TRANSITION_MAX_STEPS: u32 = 2000;
/// Copies of the final frame after each episode in transition mode (method-spec §5.5).
pub const TRANSITION_HOLD: u32 = 20;
/// The default patience of a transition: two units of flow time at K = 100, in which an
/// unobstructed flight (unit gain) closes 86 % of its gap.
pub const TRANSITION_PATIENCE: u32 = 200;

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_default_transition_tolerance(v: &f32) -> bool {
    *v == TRANSITION_TOLERANCE
}

fn is_default_transition_max_steps(v: &u32) -> bool {
    *v == TRANSITION_MAX_STEPS
}

fn is_default_transition_hold(v: &u32) -> bool {
    *v == TRANSITION_HOLD
}

fn is_index(v: &Assignment) -> bool {
    *v == Assignment::Index
}

fn is_default_transition_patience(v: &u32) -> bool {
    *v == TRANSITION_PATIENCE
}

impl Default for SampleConfig {
    fn default() -> Self {
        Self {
            grid: Grid::Paper,
            sigma_min: 1e-4,
            transition: false,
            transition_tolerance: TRANSITION_TOLERANCE,
            transition_max_steps: TRANSITION_MAX_STEPS,
            transition_patience: TRANSITION_PATIENCE,
            transition_hold: TRANSITION_HOLD,
            transition_assignment: Assignment::Index,
        }
    }
}

/// Where the drones start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[derive(Default)]
pub struct StartConfig {
    /// A start point file in the show frame (metres). When unset, X_T ~ N(0, I) in model units,
    /// drawn from the episode seed (method-spec §5.1).
    pub path: Option<PathBuf>,
}

/// The navigator's collision-avoidance stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Avoidance {
    /// ORCA-3D inside the loop (Gen-Swarms, Algorithm 2), with the `[orca]` parameters.
    Orca,
    /// Pass-through: the new velocity is the field (the open-loop CFM baseline).
    None,
}

/// Navigator settings.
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

/// The spatial index of ORCA's neighbour search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum NeighborIndexKind {
    /// A uniform grid (default; faster on this project's swarms).
    Grid,
    /// RVO2-3D's k-d tree (bit-for-bit agreement with the C++ library, ties included).
    #[value(name = "kdtree")]
    KdTree,
}

/// ORCA-3D agent parameters, in model units and flow time (method-spec §5.6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OrcaConfig {
    /// Neighbour search radius (model units; paper 0.1).
    pub neighbor_dist: f32,
    /// Neighbours considered per agent (paper 100).
    pub max_neighbors: u32,
    /// Time horizon τ (flow time; paper 0.05).
    pub time_horizon: f32,
    /// Agent radius (model units; paper 0.06, the combined radius is twice this).
    pub radius: f32,
    /// Speed limit (model units per unit flow time; paper 6, i.e. 0.06 per tick at K = 100).
    pub max_speed: f32,
    /// Spatial index of the neighbour search (same neighbours either way; ties may order
    /// differently).
    pub index: NeighborIndexKind,
    /// Search at least as far as the one-step reach (see [`OrcaConfig::search_dist`]) when
    /// `neighbor_dist` is shorter. `false` searches exactly `neighbor_dist`, as RVO2-3D does.
    pub safe_reach: bool,
}

impl OrcaConfig {
    /// The distance from which two drones at the speed limit can come closer than the
    /// combined radius within one step of `dt`: 2·radius + 2·max_speed·dt.
    pub fn one_step_reach(&self, dt: f32) -> f32 {
        2.0 * self.radius + 2.0 * self.max_speed * dt
    }

    /// The radius the neighbour search uses at step `dt`. RVO2-3D leaves `neighbor_dist` to the
    /// user ("if the number is too low, the simulation will not be safe"): a drone beyond it is
    /// unseen, yet one within the one-step reach can close to a collision before the next
    /// step sees it. The paper profile's 0.1 lies below even its combined radius 0.12 (reach
    /// 0.24 at K = 100), and its shows end with drones closer than κ (docs/results.md), so by
    /// default the search extends to the reach.
    pub fn search_dist(&self, dt: f32) -> f32 {
        if self.safe_reach {
            self.neighbor_dist.max(self.one_step_reach(dt))
        } else {
            self.neighbor_dist
        }
    }
}

impl Default for OrcaConfig {
    fn default() -> Self {
        Self {
            neighbor_dist: 0.1,
            max_neighbors: 100,
            time_horizon: 0.05,
            radius: 0.06,
            max_speed: 6.0,
            index: NeighborIndexKind::Grid,
            safe_reach: true,
        }
    }
}

/// Show scale and safety metric settings (method-spec §8.1, §8.4).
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
}

/// Inter-process settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// How long the navigator waits for the generator's field before it holds position and
    /// reports the gap (ms).
    pub field_deadline_ms: u64,
    /// How long a silent generator is tolerated in total before the navigator gives up (ms).
    pub peer_timeout_ms: u64,
    /// How long the navigator waits for its peers to come up (ms).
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
    /// Start positions.
    pub start: StartConfig,
    /// Field source.
    pub field: FieldConfig,
    /// Navigator settings.
    pub navigator: NavigatorConfig,
    /// ORCA parameters.
    pub orca: OrcaConfig,
    /// Scale and safety metrics.
    pub metrics: MetricsConfig,
    /// Inter-process settings.
    pub ipc: IpcConfig,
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
            start: StartConfig::default(),
            field: FieldConfig::default(),
            navigator: NavigatorConfig::default(),
            orca: OrcaConfig::default(),
            metrics: MetricsConfig::default(),
            ipc: IpcConfig::default(),
        }
    }
}

fn bad(field: &'static str, value: impl std::fmt::Display, expected: &'static str) -> Error {
    Error::Config {
        field,
        value: value.to_string(),
        expected,
    }
}

fn positive(field: &'static str, v: f32) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "must be a finite number > 0"))
    }
}

impl ShowConfig {
    /// The `release` profile of method-spec §5.6.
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

    /// Flow time t_k at which tick k evaluates the field (method-spec §5.2).
    pub fn t_flow(&self, k: u32) -> f32 {
        let kf = k as f32;
        let steps = self.steps as f32;
        match self.sample.grid {
            Grid::Paper => 1.0 - kf / steps,
            Grid::Release if self.steps > 1 => 1.0 - kf / (steps - 1.0),
            Grid::Release => 1.0,
        }
    }

    /// Checks every value; the error names the first bad field, its value and the rule.
    pub fn validate(&self) -> Result<()> {
        if self.drones == 0 || self.drones > 1_000_000 {
            return Err(bad("drones", self.drones, "must be in 1..=1000000"));
        }
        if self.steps == 0 || self.steps > 100_000 {
            return Err(bad("steps", self.steps, "must be in 1..=100000"));
        }
        if self.episodes == 0 {
            return Err(bad("episodes", self.episodes, "must be ≥ 1"));
        }
        let s = self.sample.sigma_min;
        if !(s.is_finite() && s > 0.0 && s < 1.0) {
            return Err(bad("sample.sigma_min", s, "must be in (0, 1)"));
        }
        positive(
            "sample.transition_tolerance",
            self.sample.transition_tolerance,
        )?;
        if self.sample.transition_max_steps == 0 {
            return Err(bad("sample.transition_max_steps", 0, "must be ≥ 1"));
        }
        if self.sample.transition_hold > 100_000 {
            return Err(bad(
                "sample.transition_hold",
                self.sample.transition_hold,
                "must be in 0..=100000",
            ));
        }
        // A model only samples a category: without one the generator flies to --shape/--target
        // with the CFM-to-target field, and a model or the diffusion objective would be ignored.
        if self.field.category.is_none() {
            if let Some(model) = &self.field.model {
                return Err(bad(
                    "field.model",
                    model.display(),
                    "needs field.category (--category): a model samples a category, a --shape or --target flight uses none",
                ));
            }
            if self.field.objective == Objective::Diffusion {
                return Err(bad(
                    "field.objective",
                    "diffusion",
                    "needs field.category (--category): the diffusion model samples a category, a --shape or --target flight is CFM to the target",
                ));
            }
        }
        if let Some(c) = &self.field.category
            && self.field.categories().iter().any(|name| name.is_empty())
        {
            return Err(bad(
                "field.category",
                c,
                "must name one category, or several separated by commas",
            ));
        }
        if let (Some(_), Some(target)) = (&self.field.category, &self.field.target) {
            return Err(bad(
                "field.target",
                target.display(),
                "conflicts with field.category: a show samples a category or flies to a target, not both",
            ));
        }
        // The optimal assignment pairs drones with target points (a target flight; a category
        // show has none) or with the next X_T's points (a transition).
        for (field, used) in [
            (
                "field.assignment",
                self.field.category.is_none() && self.field.assignment == Assignment::Optimal,
            ),
            (
                "sample.transition_assignment",
                self.sample.transition && self.sample.transition_assignment == Assignment::Optimal,
            ),
        ] {
            if used {
                check_optimal_assignment_size(field, self.drones as usize)?;
            }
        }
        positive("orca.neighbor_dist", self.orca.neighbor_dist)?;
        positive("orca.time_horizon", self.orca.time_horizon)?;
        positive("orca.radius", self.orca.radius)?;
        positive("orca.max_speed", self.orca.max_speed)?;
        if self.orca.max_neighbors == 0 {
            return Err(bad("orca.max_neighbors", 0, "must be ≥ 1"));
        }
        positive("metrics.scale_m", self.metrics.scale_m)?;
        positive("metrics.kappa", self.metrics.kappa)?;
        if self.ipc.field_deadline_ms == 0 {
            return Err(bad("ipc.field_deadline_ms", 0, "must be ≥ 1"));
        }
        if self.ipc.peer_timeout_ms < self.ipc.field_deadline_ms {
            return Err(bad(
                "ipc.peer_timeout_ms",
                self.ipc.peer_timeout_ms,
                "must be ≥ ipc.field_deadline_ms",
            ));
        }
        if self.ipc.startup_timeout_ms == 0 {
            return Err(bad("ipc.startup_timeout_ms", 0, "must be ≥ 1"));
        }
        if !(2..=4096).contains(&self.ipc.subscriber_buffer) {
            return Err(bad(
                "ipc.subscriber_buffer",
                self.ipc.subscriber_buffer,
                "must be in 2..=4096",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_profile_is_valid_and_matches_method_spec() {
        let c = ShowConfig::default();
        c.validate().unwrap();
        assert_eq!(c.steps, 100);
        assert_eq!(c.orca.radius, 0.06);
        assert_eq!(c.orca.max_neighbors, 100);
        assert!((c.metrics.kappa_m() - 2.0).abs() < 1e-5);
        ShowConfig::release().validate().unwrap();
    }

    #[test]
    fn config_round_trips_through_toml_with_the_same_hash() {
        let mut c = ShowConfig::release();
        c.field.target = Some("shape.npy".into());
        c.start.path = Some("start.csv".into());
        c.metrics.scale_m = 100.0 / 3.0;
        let text = c.to_toml();
        let back = ShowConfig::from_toml(&text, Path::new("<test>")).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.hash(), c.hash());
    }

    /// Transition mode is left out of the text (and so of the hash) while off, so configs and
    /// recordings from before it keep their hashes; on, it round-trips and changes the hash.
    #[test]
    fn transition_mode_is_absent_while_off_and_round_trips_when_on() {
        let off = ShowConfig::default();
        assert!(!off.to_toml().contains("transition"), "{}", off.to_toml());
        let mut on = off.clone();
        on.sample.transition = true;
        on.sample.transition_max_steps = 50;
        on.sample.transition_hold = 0;
        on.sample.transition_patience = 0;
        assert!(
            !on.to_toml().contains("transition_assignment"),
            "index is the default"
        );
        on.sample.transition_assignment = Assignment::Optimal;
        let text = on.to_toml();
        assert!(text.contains("transition = true"), "{text}");
        assert!(text.contains("transition_patience = 0"), "{text}");
        assert!(
            text.contains("transition_assignment = \"optimal\""),
            "{text}"
        );
        let back = ShowConfig::from_toml(&text, Path::new("<test>")).unwrap();
        assert_eq!(back, on);
        assert_ne!(on.hash(), off.hash());
        on.sample.transition_tolerance = 0.0;
        let e = on.validate().unwrap_err().to_string();
        assert!(e.starts_with("sample.transition_tolerance = 0"), "{e}");
        on.sample.transition_tolerance = 5.0;
        on.sample.transition_hold = 100_001;
        let e = on.validate().unwrap_err().to_string();
        assert!(e.starts_with("sample.transition_hold = 100001"), "{e}");
        on.sample.transition_hold = 20;
        on.drones = MAX_OPTIMAL_ASSIGNMENT + 1;
        on.field.category = Some("airplane".into());
        let e = on.validate().unwrap_err().to_string();
        assert!(
            e.starts_with("sample.transition_assignment = optimal"),
            "{e}"
        );
        on.sample.transition_assignment = Assignment::Index;
        on.validate().unwrap();
    }

    #[test]
    fn any_changed_value_changes_the_hash() {
        let a = ShowConfig::default();
        let mut b = a.clone();
        b.orca.radius = 0.0601;
        assert_ne!(a.hash(), b.hash());
        let mut c = a.clone();
        c.seed += 1;
        assert_ne!(a.hash(), c.hash());
    }

    #[test]
    fn validate_names_the_bad_field_and_value() {
        let mut c = ShowConfig::default();
        c.orca.radius = -0.1;
        let e = c.validate().unwrap_err().to_string();
        assert_eq!(e, "orca.radius = -0.1: must be a finite number > 0");
        let c = ShowConfig {
            drones: 0,
            ..ShowConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .starts_with("drones = 0")
        );
        let mut c = ShowConfig::default();
        c.metrics.scale_m = f32::NAN;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .starts_with("metrics.scale_m = NaN")
        );
    }

    /// Settings one kind of show would ignore are refused rather than silently dropped: a model
    /// folder or the diffusion objective on a --shape/--target flight, a target on a category.
    #[test]
    fn settings_the_show_would_ignore_are_refused() {
        let mut c = ShowConfig::default();
        c.field.model = Some("my_model".into());
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.starts_with("field.model = my_model: needs field.category"),
            "{e}"
        );
        c.field.category = Some("chair".into());
        c.validate().unwrap();
        let mut c = ShowConfig::default();
        c.field.objective = Objective::Diffusion;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.starts_with("field.objective = diffusion: needs field.category"),
            "{e}"
        );
        c.field.category = Some("airplane".into());
        c.validate().unwrap();
        c.field.target = Some("goals.npy".into());
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.starts_with("field.target = goals.npy: conflicts with field.category"),
            "{e}"
        );
    }

    /// Several categories take turns over the episodes; an empty name is refused.
    #[test]
    fn categories_take_turns_over_the_episodes() {
        let mut c = ShowConfig::default();
        assert_eq!(c.field.category_of(0), None);
        c.field.category = Some("airplane, chair,guitar".into());
        c.validate().unwrap();
        let turns: Vec<_> = (0..5).map(|e| c.field.category_of(e).unwrap()).collect();
        assert_eq!(turns, ["airplane", "chair", "guitar", "airplane", "chair"]);
        c.field.category = Some("airplane,,chair".into());
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("field.category = airplane,,chair"), "{e}");
    }

    /// The optimal assignment's drone limit binds target flights only: a category show pairs
    /// no drones with target points, so it may fly more drones than the assignment allows.
    #[test]
    fn the_assignment_limit_binds_target_flights_only() {
        let mut c = ShowConfig {
            drones: MAX_OPTIMAL_ASSIGNMENT + 1,
            ..ShowConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("field.assignment = optimal"), "{e}");
        assert!(e.contains(&MAX_OPTIMAL_ASSIGNMENT.to_string()), "{e}");
        c.field.category = Some("airplane".into());
        c.validate().unwrap();
    }

    #[test]
    fn unknown_or_mistyped_keys_are_parse_errors_naming_the_file() {
        let e = ShowConfig::from_toml("dronez = 5", Path::new("show.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("show.toml") && msg.contains("dronez"), "{msg}");
        let e = ShowConfig::from_toml("[orca]\nradius = \"big\"", Path::new("x.toml"));
        assert!(e.unwrap_err().to_string().contains("radius"));
    }

    #[test]
    fn time_grids_follow_method_spec_5_2() {
        let c = ShowConfig::default();
        assert_eq!(c.t_flow(0), 1.0);
        assert!((c.t_flow(99) - 0.01).abs() < 1e-6);
        let r = ShowConfig::release();
        assert_eq!(r.t_flow(0), 1.0);
        assert!(r.t_flow(49).abs() < 1e-6);
    }
}
