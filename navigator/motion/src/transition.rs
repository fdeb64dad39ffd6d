//! Transition mode (docs/method.md §5.5): the flight from where one episode ended to the next
//! episode's X_T, so a run of several episodes is one continuous show instead of drones that
//! jump from a finished shape to a fresh random cloud.
//!
//! The flight is the navigator's own tick ([`Stepper`]: intake → avoidance → Euler, Δt = 1/K)
//! with a goal-directed preferred velocity in place of the generator's field:
//! - through ORCA, `g − x` (unit gain), capped at `orca.max_speed` (the rule of the CFM+ORCA
//!   baseline, docs/method.md §7.3);
//! - without avoidance, `orca.max_speed` along the unit vector to the goal (the spec's rule),
//!   shortened on the last step so that a drone stops on its goal instead of jumping across it.
//!
//! It ends once ‖g − X‖_F ≤ `transition.tolerance` over all M × 3 coordinates in model
//! units. A jammed swarm ends it earlier, still kept apart, and starts the episode from where it
//! is: after `transition.patience` steps without 1 % of progress, or after
//! `transition.max_steps` steps.

use genswarms_common::approach::capped;
use std::time::{Duration, Instant};

use genswarms_common::assign::{AssignError, optimal_assignment_within};
use genswarms_common::config::{Assignment, Avoidance, ShowConfig};
use genswarms_common::planes::{Planes, to_planes};

use crate::step::{Stepper, Timing};
use crate::swarm::Swarm;

/// The longest the optimal pairing of a transition may take before the drones fly by index.
/// The work depends on the shape far more than on the swarm's size: 0.46 s for the README's
/// airplane at 2048 drones, minutes for a crowded 20 000-drone one.
pub const PAIRING_BUDGET: Duration = Duration::from_secs(10);

/// The goal of each drone (planes, like `from`): X_T's point i for drone i, or with
/// `Assignment::Optimal` X_T's points reordered so that the drones' total squared distance to
/// them is least. An optimal pairing that outlasts [`PAIRING_BUDGET`] falls back to index,
/// with a warning.
pub fn pair_goal(from: &[f32], goal: Vec<f32>, how: Assignment) -> Result<Vec<f32>, AssignError> {
    if how == Assignment::Index {
        return Ok(goal);
    }
    let m = from.len() / 3;
    let points = |planes: &[f32]| -> Vec<[f32; 3]> {
        let p = Planes::new(planes, m).expect("3·M planes");
        (0..m).map(|i| p.point(i)).collect()
    };
    let (here, there) = (points(from), points(&goal));
    let started = Instant::now();
    match optimal_assignment_within(&here, &there, PAIRING_BUDGET)? {
        Some(pairs) => {
            log::info!(
                "paired {m} drones with X_T's points by the optimal assignment in {:.2} s",
                started.elapsed().as_secs_f64()
            );
            Ok(to_planes(
                &pairs.iter().map(|&j| there[j]).collect::<Vec<_>>(),
            ))
        }
        None => {
            log::warn!(
                "the optimal pairing of {m} drones with X_T's points did not finish in {} s; \
                 they fly to X_T by index (transition.assignment = \"index\")",
                PAIRING_BUDGET.as_secs()
            );
            Ok(goal)
        }
    }
}

/// A transition in progress: the goal and the preferred-velocity rule, stepped by the caller
/// so that each state can be published as soon as it exists.
#[derive(Debug)]
pub struct Transition {
    goal: Vec<f32>,
    preferred: Vec<f32>,
    /// Largest preferred speed (m per unit of the swarm's velocity time: flow time in lockstep,
    /// a second in realtime).
    max_speed: f32,
    /// Flow time per unit of the swarm's velocity time (1 in lockstep, 1/formation_s in
    /// realtime): unit gain is per unit of flow time.
    flow_per_time: f32,
    /// Whether the avoidance stage is ORCA (unit gain) or none (constant speed).
    through_orca: bool,
    dt: f32,
    scale_m: f32,
    tolerance_m: f32,
    max_steps: u32,
    /// Steps without 1 % of progress that end the flight (0: never).
    patience: u32,
    steps: u32,
    /// The distance (m) that the next step must beat by 1 % to count as progress, and the step
    /// that set it.
    best_m: f32,
    best_step: u32,
}

/// The share of the best distance that a step must close to count as progress.
const PROGRESS: f32 = 0.01;

/// How a transition ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TransitionEnd {
    /// Steps flown.
    pub steps: u32,
    /// ‖g − X‖_F at the end, in model units.
    pub distance: f32,
    /// Whether the distance reached `transition.tolerance` (false: the step cap ended it,
    /// or the patience).
    pub reached: bool,
    /// Whether it ended jammed: `transition.patience` steps without 1 % of progress.
    pub stalled: bool,
}

/// ‖a − b‖_F over all coordinates of two equal-length plane buffers.
fn frobenius(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        .sqrt() as f32
}

impl Transition {
    /// A lockstep transition of `config` to `goal` (3·M show-frame planes, metres).
    pub fn new(config: &ShowConfig, goal: Vec<f32>) -> Self {
        Self::with_timing(config, goal, Timing::lockstep(config), 1.0)
    }

    /// A transition of `config` to `goal` stepped by `timing`, each of its steps worth
    /// `steps_per_step` of the config's (lockstep) steps: its step cap and patience count
    /// lockstep steps, so they keep their meaning in flow time at a finer step (realtime).
    pub fn with_timing(
        config: &ShowConfig,
        goal: Vec<f32>,
        timing: Timing,
        steps_per_step: f64,
    ) -> Self {
        let scale = config.metrics.scale_m;
        let scaled = |n: u32| {
            (f64::from(n) * steps_per_step)
                .round()
                .min(f64::from(u32::MAX)) as u32
        };
        Self {
            preferred: vec![0.0; goal.len()],
            goal,
            max_speed: config.orca.max_speed * scale * timing.flow_per_time,
            flow_per_time: timing.flow_per_time,
            through_orca: config.navigator.avoidance == Avoidance::Orca,
            dt: timing.dt,
            scale_m: scale,
            tolerance_m: config.transition.tolerance * scale,
            max_steps: scaled(config.transition.max_steps).max(1),
            patience: scaled(config.transition.patience),
            steps: 0,
            best_m: f32::INFINITY,
            best_step: 0,
        }
    }

    /// Whether the last `patience` steps made no progress.
    fn stalled(&self) -> bool {
        self.patience > 0 && self.steps - self.best_step >= self.patience
    }

    /// ‖g − X‖_F of `swarm` in metres.
    fn distance_m(&self, swarm: &Swarm) -> f32 {
        frobenius(&swarm.frame()[..self.goal.len()], &self.goal)
    }

    /// Whether `swarm` is done: within the tolerance, jammed, or at the step cap. It measures
    /// ‖g − X‖_F once per step, and that measure is also the one the patience counts.
    pub fn done(&mut self, swarm: &Swarm) -> bool {
        let d = self.distance_m(swarm);
        if d < self.best_m * (1.0 - PROGRESS) {
            self.best_m = d;
            self.best_step = self.steps;
        }
        self.steps >= self.max_steps || self.stalled() || d <= self.tolerance_m
    }

    /// Flies one step. Call only while not [`Self::done`].
    pub fn step(&mut self, stepper: &mut Stepper, swarm: &mut Swarm) {
        let m = swarm.len();
        self.want(swarm);
        stepper.step(
            swarm,
            Planes::new(&self.preferred, m).expect("3·M preferred planes"),
        );
        self.steps += 1;
    }

    /// The preferred velocity of every drone for the next step (3·M planes), for a caller
    /// that shapes it before stepping (realtime); [`counted`](Self::counted) then counts the
    /// step.
    pub fn want(&mut self, swarm: &Swarm) -> &[f32] {
        let m = swarm.len();
        let pos = &swarm.frame()[..3 * m];
        for i in 0..m {
            let gap = [
                self.goal[i] - pos[i],
                self.goal[m + i] - pos[m + i],
                self.goal[2 * m + i] - pos[2 * m + i],
            ];
            // Without avoidance: the whole gap in one step, unless that is over the limit.
            let wanted = if self.through_orca {
                gap.map(|c| c * self.flow_per_time)
            } else {
                gap.map(|c| c / self.dt)
            };
            for (axis, v) in capped(wanted, self.max_speed).into_iter().enumerate() {
                self.preferred[axis * m + i] = v;
            }
        }
        &self.preferred
    }

    /// Counts a step the caller flew with [`want`](Self::want)'s velocities.
    pub fn counted(&mut self) {
        self.steps += 1;
    }

    /// The end of the flight, for `swarm` as it stands.
    pub fn end(&self, swarm: &Swarm) -> TransitionEnd {
        let d = self.distance_m(swarm);
        let reached = d <= self.tolerance_m;
        TransitionEnd {
            steps: self.steps,
            distance: d / self.scale_m,
            reached,
            stalled: !reached && self.stalled(),
        }
    }
}

/// Flies the whole transition of `config` from `from` (3·M planes, metres) to `goal` and
/// returns every state after `from`, in order (the last is where the episode starts), with
/// how it ended. The node steps a [`Transition`] itself to publish as it goes; this is the same
/// flight for tests and in-process references.
pub fn fly(config: &ShowConfig, from: &[f32], goal: Vec<f32>) -> (Vec<Vec<f32>>, TransitionEnd) {
    let mut stepper = Stepper::new(config);
    let mut swarm = Swarm::new(from);
    stepper.begin_episode(&swarm);
    let mut t = Transition::new(config, goal);
    let mut states = Vec::new();
    while !t.done(&swarm) {
        t.step(&mut stepper, &mut swarm);
        states.push(swarm.frame().to_vec());
    }
    (states, t.end(&swarm))
}

#[cfg(test)]
mod tests {
    use super::*;
    use genswarms_common::episode::initial_positions;
    use genswarms_common::nearest::NearestNeighbours;

    fn config(avoidance: Avoidance) -> ShowConfig {
        let mut c = ShowConfig {
            drones: 128,
            ..ShowConfig::default()
        };
        c.navigator.avoidance = avoidance;
        c.navigator.threads = 1;
        c.transition.enabled = true;
        c
    }

    /// A packed start: every drone on a small sphere shell, as a finished shape leaves them.
    fn shell(m: usize, scale: f32) -> Vec<f32> {
        let mut p = vec![0.0f32; 3 * m];
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        for i in 0..m {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / m as f32;
            let r = (1.0 - y * y).sqrt();
            let a = golden * i as f32;
            p[i] = 0.5 * scale * r * a.cos();
            p[m + i] = 0.5 * scale * y;
            p[2 * m + i] = 0.5 * scale * r * a.sin();
        }
        p
    }

    fn min_distance(nn: &mut NearestNeighbours, planes: &[f32], m: usize) -> f32 {
        let mut d = vec![0.0; m];
        nn.distances(Planes::new(&planes[..3 * m], m).unwrap(), &mut d);
        d.into_iter().fold(f32::INFINITY, f32::min)
    }

    /// Through ORCA the swarm reaches the spec's tolerance and no pair comes closer than κ on
    /// the way (the start shell is κ-clear).
    #[test]
    fn an_orca_transition_reaches_the_tolerance_and_keeps_pairs_apart() {
        let c = config(Avoidance::Orca);
        let m = c.drones as usize;
        let scale = c.metrics.scale_m;
        let from = shell(m, scale);
        let goal = initial_positions(&c, 1).unwrap();
        let mut nn = NearestNeighbours::default();
        let kappa = c.metrics.kappa_m();
        assert!(min_distance(&mut nn, &from, m) > kappa);
        let start = frobenius(&from, &goal) / scale;
        assert!(start > 10.0, "the flight has somewhere to go: {start}");
        let (states, end) = fly(&c, &from, goal.clone());
        assert!(end.reached, "{end:?}");
        assert!(end.distance <= 5.0, "{end:?}");
        assert_eq!(states.len(), end.steps as usize);
        let last = states.last().unwrap();
        assert!((frobenius(&last[..3 * m], &goal) / scale - end.distance).abs() < 1e-4);
        for (j, s) in states.iter().enumerate() {
            let d = min_distance(&mut nn, s, m);
            assert!(d >= kappa, "step {}: pair at {d} m < κ = {kappa} m", j + 1);
        }
        // ORCA keeps every velocity within its speed limit.
        let vmax = c.orca.max_speed * scale * 1.0001;
        for s in &states {
            for i in 0..m {
                let v = (s[3 * m + i].powi(2) + s[4 * m + i].powi(2) + s[5 * m + i].powi(2)).sqrt();
                assert!(v <= vmax, "{v} > {vmax}");
            }
        }
        // The same inputs fly the same flight.
        assert_eq!(fly(&c, &from, goal).0, states);
    }

    /// `transition.assignment = "optimal"` flies to the same X_T cloud (its points
    /// reordered among the drones), with a least total squared distance, and arrives sooner.
    #[test]
    fn the_optimal_pairing_flies_to_the_same_cloud_in_fewer_steps() {
        let c = config(Avoidance::Orca);
        let m = c.drones as usize;
        let from = shell(m, c.metrics.scale_m);
        let goal = initial_positions(&c, 1).unwrap();
        assert_eq!(
            pair_goal(&from, goal.clone(), Assignment::Index).unwrap(),
            goal
        );
        let paired = pair_goal(&from, goal.clone(), Assignment::Optimal).unwrap();
        let sorted = |planes: &[f32]| {
            let p = Planes::new(planes, m).unwrap();
            let mut v: Vec<[u32; 3]> = (0..m).map(|i| p.point(i).map(f32::to_bits)).collect();
            v.sort_unstable();
            v
        };
        assert_eq!(sorted(&paired), sorted(&goal), "the same points");
        assert!(frobenius(&from, &paired) < frobenius(&from, &goal));
        let (_, by_index) = fly(&c, &from, goal);
        let (_, optimal) = fly(&c, &from, paired);
        assert!(
            by_index.reached && optimal.reached,
            "{by_index:?} {optimal:?}"
        );
        assert!(
            optimal.steps < by_index.steps,
            "{optimal:?} against {by_index:?}"
        );
    }

    /// Without avoidance every drone flies at the speed limit straight at its goal and stops on
    /// it: no step is longer than max_speed · Δt, and none overshoots.
    #[test]
    fn an_open_loop_transition_flies_at_the_speed_limit_and_stops_on_the_goal() {
        let mut c = config(Avoidance::None);
        c.transition.tolerance = 1e-3;
        let m = c.drones as usize;
        let scale = c.metrics.scale_m;
        let from = shell(m, scale);
        let goal = initial_positions(&c, 1).unwrap();
        let (states, end) = fly(&c, &from, goal.clone());
        assert!(end.reached && end.distance <= 1e-3, "{end:?}");
        let reach = c.orca.max_speed * scale * c.dt();
        let longest_gap = (0..m)
            .map(|i| {
                (0..3)
                    .map(|a| (goal[a * m + i] - from[a * m + i]).powi(2))
                    .sum::<f32>()
                    .sqrt()
            })
            .fold(0.0f32, f32::max);
        // Constant speed: the flight takes as many steps as the farthest drone needs (or one
        // fewer, when its last stretch is already within the tolerance).
        let needed = (longest_gap / reach).ceil() as u32;
        assert!(
            (needed - 1..=needed).contains(&end.steps),
            "{end:?}, {needed}"
        );
        let mut prev = from.clone();
        for s in &states {
            for i in 0..m {
                let step = (0..3)
                    .map(|a| (s[a * m + i] - prev[a * m + i]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                assert!(step <= reach * 1.0001, "{step} > {reach}");
            }
            prev = s[..3 * m].to_vec();
        }
    }

    /// Two drones sent to one goal can never both arrive: the flight stops once it has made no
    /// progress for `transition.patience` steps, long before the cap, and says so.
    #[test]
    fn a_jammed_transition_ends_after_its_patience() {
        let mut c = config(Avoidance::Orca);
        c.drones = 2;
        c.transition.tolerance = 1e-4;
        c.transition.patience = 50;
        let scale = c.metrics.scale_m;
        // Planes x, y, z: drones at x = ∓1 model unit, both sent to the origin.
        let from = [-scale, scale, 0.0, 0.0, 0.0, 0.0];
        let goal = vec![0.0; 6];
        let (states, end) = fly(&c, &from, goal.clone());
        assert!(!end.reached && end.stalled, "{end:?}");
        assert!(end.steps < c.transition.max_steps, "{end:?}");
        // They came as close to it as ORCA lets two drones come to each other.
        let last = states.last().unwrap();
        let gap = (last[1] - last[0]).abs();
        assert!(gap >= 2.0 * c.orca.radius * scale * 0.99, "{gap}");
        assert!(end.distance < 2.0 * c.orca.radius * 1.5, "{end:?}");
        // Without the patience it flies to the cap.
        c.transition.patience = 0;
        c.transition.max_steps = 400;
        let (_, end) = fly(&c, &from, goal);
        assert_eq!((end.steps, end.reached, end.stalled), (400, false, false));
    }

    /// A cap of a few steps ends the flight early and says so.
    #[test]
    fn the_step_cap_ends_a_transition_that_has_not_arrived() {
        let mut c = config(Avoidance::Orca);
        c.transition.max_steps = 3;
        let m = c.drones as usize;
        let from = shell(m, c.metrics.scale_m);
        let (states, end) = fly(&c, &from, initial_positions(&c, 1).unwrap());
        assert_eq!(
            (states.len(), end.steps, end.reached, end.stalled),
            (3, 3, false, false)
        );
        assert!(end.distance > 5.0);
    }
}
