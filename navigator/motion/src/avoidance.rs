//! The avoidance stage: preferred velocities (the sanitised field) in, new velocities out.
//!
//! One trait so that the pass-through of the open-loop CFM baseline and the ORCA-3D layer of
//! Gen-Swarms are interchangeable behind `navigator.avoidance` in the config.

use genswarms_common::config::{Avoidance as AvoidanceKind, ShowConfig};
use genswarms_common::planes::{Planes, PlanesMut};

use crate::orca::{Orca, OrcaParams};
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

    /// Degenerate-input guards the stage has applied so far (see `orca::agent`).
    fn guard_hits(&self) -> u64 {
        0
    }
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

/// ORCA-3D in model units and flow time (docs/method.md §5.4): the swarm's metres are
/// divided by the show scale on the way in and the new velocities multiplied by it on the way
/// out, so the `[orca]` parameters and RVO2-3D's ε keep the meaning they have in the method.
/// The planes go to ORCA as they are ([`Orca::new_velocities_planes`]), scaled in its gather.
#[derive(Debug)]
pub struct OrcaAvoidance {
    orca: Orca,
    scale_m: f32,
    flow_per_time: f32,
}

impl OrcaAvoidance {
    /// The stage of `config` at ORCA time step `dt` (flow time; 1/K in lockstep), with the
    /// `[orca]` parameters and `navigator.threads`; the swarm's velocities are metres per
    /// unit of a time of which one unit is `flow_per_time` of flow time (1 in lockstep).
    pub fn new(config: &ShowConfig, dt: f32, flow_per_time: f32) -> Self {
        let threads = genswarms_common::threads::resolve(config.navigator.threads as usize);
        let params = OrcaParams::from_config(&config.orca, dt);
        if params.neighbor_dist > config.orca.neighbor_dist {
            log::info!(
                "ORCA searches neighbours within {:.3}, the one-step reach, beyond \
                 orca.neighbor_dist = {} (orca.safe_reach = false keeps RVO2-3D's search)",
                params.neighbor_dist,
                config.orca.neighbor_dist
            );
        }
        Self {
            orca: Orca::new(params, threads),
            scale_m: config.metrics.scale_m,
            flow_per_time,
        }
    }
}

impl Avoidance for OrcaAvoidance {
    fn name(&self) -> &'static str {
        "orca"
    }

    fn begin_episode(&mut self, _swarm: &Swarm) {}

    fn step(&mut self, swarm: &Swarm, preferred: Planes<'_>, new_velocity: PlanesMut<'_>) {
        let inv = 1.0 / self.scale_m;
        // Lockstep: the velocities are already per unit of flow time, and the factors are
        // exactly those of the method's conversion (bit for bit the same shows).
        let (vel_in, vel_out) = if self.flow_per_time == 1.0 {
            (inv, self.scale_m)
        } else {
            (inv / self.flow_per_time, self.scale_m * self.flow_per_time)
        };
        self.orca.new_velocities_planes(
            swarm.positions(),
            swarm.velocities(),
            preferred,
            (inv, vel_in),
            new_velocity,
            vel_out,
        );
    }

    fn guard_hits(&self) -> u64 {
        let g = self.orca.guards();
        g.zero_normal + g.negative_discriminant + g.nonfinite_pref
    }
}

/// The stage named by `config.navigator.avoidance`, at ORCA time step `dt` (flow time), the
/// swarm's velocities measured per unit of a time worth `flow_per_time` of flow time.
pub fn from_config(config: &ShowConfig, dt: f32, flow_per_time: f32) -> Box<dyn Avoidance> {
    match config.navigator.avoidance {
        AvoidanceKind::Orca => Box::new(OrcaAvoidance::new(config, dt, flow_per_time)),
        AvoidanceKind::None => Box::new(PassThrough),
    }
}
