//! One tick of the navigator's math, without any IPC: intake → avoidance → Euler.
//!
//! The node runs exactly this per tick, and so does any in-process reference (the tests
//! recompute whole shows with it and compare bit for bit). A lockstep tick is [`Stepper::step`];
//! a realtime tick shapes the preferred velocities between the intake and the rest
//! ([`Stepper::intake`], [`Stepper::preferred_mut`], [`Stepper::advance`]).

use genswarms_common::clock;
use genswarms_common::config::ShowConfig;
use genswarms_common::planes::{Planes, PlanesMut};

use crate::avoidance::{self, Avoidance};
use crate::intake;
use crate::swarm::Swarm;

/// How a step measures time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// ORCA's time step, in flow time.
    pub orca_dt: f32,
    /// The Euler step, in the unit of time of the swarm's velocities: flow time in lockstep
    /// (velocities in metres per unit flow time), seconds in realtime (metres per second).
    pub dt: f32,
    /// Flow time per unit of that time, as ORCA sees it: 1 in lockstep; in realtime
    /// 1/`formation_s`, so that a velocity of v m/s is v·formation_s metres per unit flow time.
    pub flow_per_time: f32,
}

impl Timing {
    /// Lockstep: Δt = 1/K of flow time for ORCA and the integrator alike (docs/method.md §5.4).
    pub fn lockstep(config: &ShowConfig) -> Self {
        Self {
            orca_dt: config.dt(),
            dt: config.dt(),
            flow_per_time: 1.0,
        }
    }

    /// Realtime: a control period of `period_s` seconds, with one unit of flow time lasting
    /// `formation_s` seconds of show at the nominal pace, so ORCA steps `period_s/formation_s`
    /// of flow time and keeps the method's units however the flow's own clock runs.
    pub fn realtime(period_s: f32, formation_s: f32) -> Self {
        Self {
            orca_dt: period_s / formation_s,
            dt: period_s,
            flow_per_time: 1.0 / formation_s,
        }
    }
}

/// Timings and counts of one step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepReport {
    /// Drones whose field value was non-finite.
    pub quarantined: u32,
    /// Monotonic time when the intake finished (ns).
    pub intake_at: u64,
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
    timing: Timing,
}

impl std::fmt::Debug for Stepper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stepper")
            .field("avoidance", &self.avoidance.name())
            .field("timing", &self.timing)
            .finish()
    }
}

impl Stepper {
    /// The lockstep stepper of `config` (its avoidance stage, Δt = 1/K).
    pub fn new(config: &ShowConfig) -> Self {
        Self::with_timing(config, Timing::lockstep(config))
    }

    /// The stepper of `config` measuring time by `timing`.
    pub fn with_timing(config: &ShowConfig, timing: Timing) -> Self {
        let m = config.drones as usize;
        Self {
            avoidance: avoidance::from_config(config, timing.orca_dt, timing.flow_per_time),
            preferred: vec![0.0; 3 * m],
            velocity: vec![0.0; 3 * m],
            timing,
        }
    }

    /// How the stepper measures time.
    pub fn timing(&self) -> Timing {
        self.timing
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
        self.preferred.clear();
        self.preferred.resize(3 * m, 0.0);
        self.velocity.resize(3 * m, 0.0);
        self.avoidance.begin_episode(swarm);
    }

    /// Advances `swarm` by one tick under `field` (3·M planes): intake, then
    /// [`advance`](Self::advance).
    pub fn step(&mut self, swarm: &mut Swarm, field: Planes<'_>) -> StepReport {
        let quarantined = self.intake(field);
        let intake_at = clock::monotonic_ns();
        let (avoided_at, integrated_at) = self.advance(swarm);
        StepReport {
            quarantined,
            intake_at,
            avoided_at,
            integrated_at,
        }
    }

    /// Takes `field` as the preferred velocities, zeroing every drone with a non-finite
    /// component ([`intake::sanitize`]); returns how many were zeroed.
    pub fn intake(&mut self, field: Planes<'_>) -> u32 {
        let m = field.len();
        self.preferred.resize(3 * m, 0.0);
        intake::sanitize(
            field,
            PlanesMut::new(&mut self.preferred, m).expect("3·M preferred buffer"),
        )
    }

    /// The preferred velocities the next [`advance`](Self::advance) uses (finite after an
    /// [`intake`](Self::intake)), for a caller that shapes them (realtime's acceleration limit
    /// and hover).
    pub fn preferred_mut(&mut self) -> PlanesMut<'_> {
        let m = self.preferred.len() / 3;
        PlanesMut::new(&mut self.preferred, m).expect("3·M preferred buffer")
    }

    /// The avoidance stage on the preferred velocities, then Euler; returns when each ended
    /// (monotonic ns).
    pub fn advance(&mut self, swarm: &mut Swarm) -> (u64, u64) {
        let m = swarm.len();
        self.velocity.resize(3 * m, 0.0);
        self.avoidance.step(
            swarm,
            Planes::new(&self.preferred, m).expect("3·M preferred buffer"),
            PlanesMut::new(&mut self.velocity, m).expect("3·M velocity buffer"),
        );
        let avoided_at = clock::monotonic_ns();
        swarm.integrate(
            self.timing.dt,
            Planes::new(&self.velocity, m).expect("3·M velocity buffer"),
        );
        (avoided_at, clock::monotonic_ns())
    }
}
