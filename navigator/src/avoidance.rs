//! The avoidance stage: preferred velocities (the sanitised field) in, new velocities out.
//!
//! One trait so that the pass-through of the open-loop CFM baseline and the ORCA-3D layer of
//! Gen-Swarms are interchangeable behind `navigator.avoidance` in the config.

use genswarms_common::config::{Avoidance as AvoidanceKind, ShowConfig};
use genswarms_common::planes::{Planes, PlanesMut};

use crate::orca::vec3::V3;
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

/// ORCA-3D in model units and flow time (method-spec §5.4): the swarm's metres are divided by
/// the show scale on the way in and the new velocities multiplied by it on the way out, so the
/// `[orca]` parameters and RVO2-3D's ε keep the meaning they have in the method.
#[derive(Debug)]
pub struct OrcaAvoidance {
    orca: Orca,
    scale_m: f32,
    pos: Vec<V3>,
    vel: Vec<V3>,
    pref: Vec<V3>,
    out: Vec<V3>,
}

impl OrcaAvoidance {
    /// The stage of `config` (time step 1/K, `[orca]` parameters, `navigator.threads`).
    pub fn new(config: &ShowConfig) -> Self {
        let threads = match config.navigator.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t as usize,
        };
        let m = config.drones as usize;
        let params = OrcaParams::from_config(&config.orca, config.dt());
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
            pos: Vec::with_capacity(m),
            vel: Vec::with_capacity(m),
            pref: Vec::with_capacity(m),
            out: Vec::with_capacity(m),
        }
    }
}

fn to_model(p: Planes<'_>, inv: f32, out: &mut Vec<V3>) {
    out.clear();
    out.extend(
        p.x.iter()
            .zip(p.y)
            .zip(p.z)
            .map(|((x, y), z)| [x * inv, y * inv, z * inv]),
    );
}

impl Avoidance for OrcaAvoidance {
    fn name(&self) -> &'static str {
        "orca"
    }

    fn begin_episode(&mut self, _swarm: &Swarm) {}

    fn step(&mut self, swarm: &Swarm, preferred: Planes<'_>, new_velocity: PlanesMut<'_>) {
        let inv = 1.0 / self.scale_m;
        to_model(swarm.positions(), inv, &mut self.pos);
        to_model(swarm.velocities(), inv, &mut self.vel);
        to_model(preferred, inv, &mut self.pref);
        self.out.resize(self.pos.len(), [0.0; 3]);
        self.orca
            .new_velocities(&self.pos, &self.vel, &self.pref, &mut self.out);
        for (i, v) in self.out.iter().enumerate() {
            new_velocity.x[i] = v[0] * self.scale_m;
            new_velocity.y[i] = v[1] * self.scale_m;
            new_velocity.z[i] = v[2] * self.scale_m;
        }
    }

    fn guard_hits(&self) -> u64 {
        let g = self.orca.guards();
        g.zero_normal + g.negative_discriminant + g.nonfinite_pref
    }
}

/// The stage named by `config.navigator.avoidance`.
pub fn from_config(config: &ShowConfig) -> Box<dyn Avoidance> {
    match config.navigator.avoidance {
        AvoidanceKind::Orca => Box::new(OrcaAvoidance::new(config)),
        AvoidanceKind::None => Box::new(PassThrough),
    }
}
