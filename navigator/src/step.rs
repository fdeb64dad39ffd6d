//! One tick of the navigator's math, without any IPC: intake → avoidance → Euler.
//!
//! The node runs exactly this per tick, and so does any in-process reference (the tests
//! recompute whole shows with it and compare bit for bit).

use genswarms_common::clock;
use genswarms_common::config::ShowConfig;
use genswarms_common::planes::{Planes, PlanesMut};

use crate::avoidance::{self, Avoidance};
use crate::intake;
use crate::swarm::Swarm;

/// Timings and counts of one step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepReport {
    /// Drones whose field value was non-finite.
    pub quarantined: u32,
    /// Monotonic time when avoidance finished (ns).
    pub avoided_at: u64,
    /// Monotonic time when integration finished (ns).
    pub integrated_at: u64,
}

/// The per-tick pipeline with its scratch buffers, sized once per swarm size.
pub struct Stepper {
    avoidance: Box<dyn Avoidance>,
    preferred: Vec<f32>,
    velocity: Vec<f32>,
    dt: f32,
}

impl std::fmt::Debug for Stepper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stepper")
            .field("avoidance", &self.avoidance.name())
            .field("dt", &self.dt)
            .finish()
    }
}

impl Stepper {
    /// The stepper of `config` (its avoidance stage, Δt = 1/K).
    pub fn new(config: &ShowConfig) -> Self {
        let m = config.drones as usize;
        Self {
            avoidance: avoidance::from_config(config),
            preferred: vec![0.0; 3 * m],
            velocity: vec![0.0; 3 * m],
            dt: config.dt(),
        }
    }

    /// Name of the avoidance stage.
    pub fn avoidance_name(&self) -> &'static str {
        self.avoidance.name()
    }

    /// Degenerate-input guards the avoidance stage applied so far.
    pub fn guard_hits(&self) -> u64 {
        self.avoidance.guard_hits()
    }

    /// Resets per-episode state.
    pub fn begin_episode(&mut self, swarm: &Swarm) {
        let m = swarm.len();
        self.preferred.resize(3 * m, 0.0);
        self.velocity.resize(3 * m, 0.0);
        self.avoidance.begin_episode(swarm);
    }

    /// Advances `swarm` by one tick under `field` (3·M planes).
    pub fn step(&mut self, swarm: &mut Swarm, field: Planes<'_>) -> StepReport {
        let m = swarm.len();
        let quarantined = intake::sanitize(
            field,
            PlanesMut::new(&mut self.preferred, m).expect("3·M preferred buffer"),
        );
        self.avoidance.step(
            swarm,
            Planes::new(&self.preferred, m).expect("3·M preferred buffer"),
            PlanesMut::new(&mut self.velocity, m).expect("3·M velocity buffer"),
        );
        let avoided_at = clock::monotonic_ns();
        swarm.integrate(
            self.dt,
            Planes::new(&self.velocity, m).expect("3·M velocity buffer"),
        );
        StepReport {
            quarantined,
            avoided_at,
            integrated_at: clock::monotonic_ns(),
        }
    }
}
