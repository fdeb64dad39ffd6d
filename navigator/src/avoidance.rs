//! The avoidance stage: preferred velocities (the sanitised field) in, new velocities out.
//!
//! One trait so that the pass-through of the open-loop CFM baseline and the ORCA-3D layer of
//! Gen-Swarms are interchangeable behind `navigator.avoidance` in the config.

use genswarms_common::config::{Avoidance as AvoidanceKind, ShowConfig};
use genswarms_common::planes::{Planes, PlanesMut};

use crate::swarm::Swarm;

/// A collision-avoidance stage.
pub trait Avoidance {
    /// Short name for logs and summaries.
    fn name(&self) -> &'static str;

    /// Resets per-episode state for `swarm`.
    fn begin_episode(&mut self, swarm: &Swarm);

    /// Computes the new velocity of every drone from the swarm's current state and the
    /// preferred velocities (all finite).
    fn step(&mut self, swarm: &Swarm, preferred: Planes<'_>, new_velocity: PlanesMut<'_>);
}

/// No avoidance: the new velocity is the preferred one.
#[derive(Debug, Clone, Copy, Default)]
pub struct PassThrough;

impl Avoidance for PassThrough {
    fn name(&self) -> &'static str {
        "none"
    }

    fn begin_episode(&mut self, _swarm: &Swarm) {}

    fn step(&mut self, _swarm: &Swarm, preferred: Planes<'_>, new_velocity: PlanesMut<'_>) {
        new_velocity.x.copy_from_slice(preferred.x);
        new_velocity.y.copy_from_slice(preferred.y);
        new_velocity.z.copy_from_slice(preferred.z);
    }
}

/// The stage named by `config.navigator.avoidance`.
pub fn from_config(config: &ShowConfig) -> Box<dyn Avoidance> {
    match config.navigator.avoidance {
        AvoidanceKind::None => Box::new(PassThrough),
    }
}
