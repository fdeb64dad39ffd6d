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
    /// The most a drone's commanded velocity may change in one step (realtime: the
    /// acceleration limit × the period), ORCA's corrections included; `None` in lockstep.
    velocity_change: Option<f32>,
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
            velocity_change: None,
        }
    }

    /// Holds every drone's commanded velocity (the avoidance stage's output) to within
    /// `max_change` of its velocity at the last step: what a real drone can follow. ORCA's
    /// reciprocal guarantee assumes a velocity is taken at once; with its time horizon well
    /// above the time a limited correction takes (realtime: τ = 0.05 of flow time, 5 s at
    /// the default pace, against 0.5 s to change by 2 m/s at 4 m/s²) it keeps the drones apart,
    /// as the realtime measurements of `architecture.md` show.
    pub fn limit_velocity_change(&mut self, max_change: Option<f32>) {
        self.velocity_change = max_change;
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

    /// Sets every preferred velocity to zero: a hover (realtime, when the field is stale).
    pub fn intake_hover(&mut self, drones: usize) {
        self.preferred.clear();
        self.preferred.resize(3 * drones, 0.0);
    }

    /// Holds each drone's preferred velocity to within `max_change` (the units of the swarm's
    /// velocities) of the velocity it flies at, moving it that far toward the one asked: so a
    /// drone starts, brakes and resumes at a bounded acceleration (realtime's `max_accel` × the
    /// period), however far the field's wish is from what it does. Returns how many drones
    /// were held back.
    pub fn limit_change(&mut self, swarm: &Swarm, max_change: f32) -> u32 {
        let m = self.preferred.len() / 3;
        hold_change(
            PlanesMut::new(&mut self.preferred, m).expect("3·M preferred buffer"),
            swarm.velocities(),
            max_change,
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
        self.advance_by(swarm, self.timing.dt)
    }

    /// [`advance`](Self::advance) with an Euler step of `dt` (the timing's unit) instead of the
    /// timing's own: a realtime tick that follows a skipped deadline moves the drones by the
    /// time that really passed.
    pub fn advance_by(&mut self, swarm: &mut Swarm, dt: f32) -> (u64, u64) {
        let m = swarm.len();
        self.velocity.resize(3 * m, 0.0);
        self.avoidance.step(
            swarm,
            Planes::new(&self.preferred, m).expect("3·M preferred buffer"),
            PlanesMut::new(&mut self.velocity, m).expect("3·M velocity buffer"),
        );
        if let Some(limit) = self.velocity_change {
            hold_change(
                PlanesMut::new(&mut self.velocity, m).expect("3·M velocity buffer"),
                swarm.velocities(),
                limit,
            );
        }
        let avoided_at = clock::monotonic_ns();
        swarm.integrate(
            dt,
            Planes::new(&self.velocity, m).expect("3·M velocity buffer"),
        );
        (avoided_at, clock::monotonic_ns())
    }
}

/// Moves each drone of `wanted` to within `limit` of `from` along its change; returns how many
/// were held back.
fn hold_change(wanted: PlanesMut<'_>, from: Planes<'_>, limit: f32) -> u32 {
    let mut held = 0;
    for i in 0..from.len() {
        let d = [
            wanted.x[i] - from.x[i],
            wanted.y[i] - from.y[i],
            wanted.z[i] - from.z[i],
        ];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if norm > limit {
            let f = limit / norm;
            wanted.x[i] = from.x[i] + d[0] * f;
            wanted.y[i] = from.y[i] + d[1] * f;
            wanted.z[i] = from.z[i] + d[2] * f;
            held += 1;
        }
    }
    held
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A drone asked for 3 m/s from rest at 1 m/s per step reaches it in three steps, and a
    /// hover brakes it back over three, along its velocity.
    #[test]
    fn the_preferred_velocity_changes_by_at_most_the_limit_per_step() {
        let config = ShowConfig {
            drones: 1,
            navigator: genswarms_common::config::NavigatorConfig {
                avoidance: genswarms_common::config::Avoidance::None,
                threads: 1,
            },
            ..ShowConfig::default()
        };
        let mut s = Stepper::with_timing(&config, Timing::realtime(0.02, 100.0));
        let mut swarm = Swarm::new(&[0.0; 3]);
        s.begin_episode(&swarm);
        let mut seen = Vec::new();
        for _ in 0..4 {
            s.intake(Planes::new(&[3.0, 0.0, 0.0], 1).unwrap());
            s.limit_change(&swarm, 1.0);
            s.advance(&mut swarm);
            seen.push(swarm.velocities().x[0]);
        }
        assert_eq!(seen, [1.0, 2.0, 3.0, 3.0]);
        let mut braking = Vec::new();
        for _ in 0..4 {
            s.intake_hover(1);
            s.limit_change(&swarm, 1.0);
            s.advance(&mut swarm);
            braking.push(swarm.velocities().x[0]);
        }
        assert_eq!(braking, [2.0, 1.0, 0.0, 0.0]);
    }
}
