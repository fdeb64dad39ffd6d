//! `[orca]`: ORCA-3D's agent parameters, in model units and flow time (docs/method.md §5.6).

use serde::{Deserialize, Serialize};

use super::{bad, positive};
use crate::error::Result;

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

/// Largest value a length or time of the section may take (model units or flow time): a
/// show spans a few units, and beyond this the neighbour grid's cell arithmetic loses meaning.
pub const MAX_ORCA_VALUE: f32 = 1e4;
/// Most neighbours an agent may consider.
pub const MAX_NEIGHBORS: u32 = 10_000;

/// ORCA-3D agent parameters.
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

    /// Checks the section: every length, time and speed finite, > 0 and at most
    /// [`MAX_ORCA_VALUE`]; 1..=[`MAX_NEIGHBORS`] neighbours.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("orca.neighbor_dist", self.neighbor_dist),
            ("orca.time_horizon", self.time_horizon),
            ("orca.radius", self.radius),
            ("orca.max_speed", self.max_speed),
        ] {
            positive(field, v)?;
            if v > MAX_ORCA_VALUE {
                return Err(bad(
                    field,
                    v,
                    "must be at most 10000 (model units, flow time)",
                ));
            }
        }
        if self.max_neighbors == 0 || self.max_neighbors > MAX_NEIGHBORS {
            return Err(bad(
                "orca.max_neighbors",
                self.max_neighbors,
                "must be in 1..=10000",
            ));
        }
        Ok(())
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
