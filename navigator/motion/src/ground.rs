//! Flights between the ground and a formation, for shows that must start and end on the ground
//! (docs/formats.md §1: a generated show starts from a random cloud in the air and ends on a
//! formation): a take-off from a ground grid up to a formation, and a landing from a formation
//! down to a ground grid; and, for a show of several shapes, the flight from one formation to
//! the next.
//!
//! The grid is square, under the formation (or around a given centre). Each drone takes the
//! spot of the same rank in a planar sort (formation points sorted by x into rows of the grid,
//! each row by y), so that neighbours on the ground stay neighbours in the air and few paths
//! cross. They fly with ORCA-3D, each
//! preferring the velocity toward its goal at the lowest of three speeds: the speed limit, the
//! speed from which it can still brake to a stop at its goal, and the speed that lands on the
//! goal within one step; and its preferred velocity changes by at most the acceleration limit
//! per step. Metres and seconds; Z up.
//!
//! Between the ground and the formation the drones line up on the grid at a hover height: a
//! take-off climbs straight up to it and a landing comes straight down from it, every drone
//! alike, so that no avoidance manoeuvre (which may dip a drone a metre or more below its
//! path) reaches the ground.
//!
//! A landing is flown forwards, not as a take-off played backwards: drones leave a dense
//! formation easily and come down between the spots already taken, while a take-off into a
//! dense formation can leave a few drones circling for minutes, outside shells of drones
//! already in place.

use crate::orca::vec3::{self, V3};
use crate::orca::{NeighborIndex, OrcaParams, Simulator};

/// How a take-off or landing flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundOptions {
    /// Distance between neighbouring drones on the ground grid (m).
    pub spacing_m: f32,
    /// Height of the ground (m).
    pub ground_z: f32,
    /// Centre of the ground grid (m); `None`: under the formation's centroid.
    pub centre_xy: Option<[f64; 2]>,
    /// Height above the ground at which the drones line up on the grid (m), at least: see
    /// [`PlannedFlight::hover_m`].
    pub hover_m: f32,
    /// ORCA agent radius (m): the flight keeps centres 2·radius apart.
    pub radius_m: f32,
    /// Speed limit (m/s).
    pub max_speed: f32,
    /// Acceleration limit of the preferred velocity (m/s²).
    pub max_accel: f32,
    /// Time step (s).
    pub dt: f32,
    /// Steps after which the flight gives up.
    pub max_steps: usize,
    /// Threads of the ORCA step (at least 1).
    pub threads: usize,
}

/// A planned take-off, landing or flight between two formations.
#[derive(Debug, Clone)]
pub struct PlannedFlight {
    /// Positions at every step: the start first and the goals, exactly, last (the ground grid
    /// and the formation for a take-off, the other way round for a landing).
    pub frames: Vec<Vec<V3>>,
    /// Whether every drone reached its goal (within 1 mm) before `max_steps`.
    pub arrived: bool,
    /// Drones that had not reached their goal when the flight stopped.
    pub stragglers: usize,
    /// Centre of the ground grid (m).
    pub centre_xy: [f64; 2],
    /// Height of the hover grid above the ground (m): the asked one, or higher where ORCA's
    /// avoidance came closer than [`CLEARANCE_M`] to the ground.
    pub hover_m: f32,
}

/// Distance from a goal at which a drone counts as arrived (m).
const ARRIVED_M: f32 = 1e-3;

/// The horizontal centroid of `points` (m; the origin when there are none).
pub fn centroid_xy(points: &[V3]) -> [f64; 2] {
    let (mut cx, mut cy) = (0.0f64, 0.0f64);
    for g in points {
        cx += f64::from(g[0]);
        cy += f64::from(g[1]);
    }
    let n = points.len().max(1) as f64;
    [cx / n, cy / n]
}

/// The ground grid for `goals`, one home per goal in goal order: a square grid of side
/// ⌈√n⌉ centred at `centre`, assigned by the planar rank sort.
pub fn ground_grid(goals: &[V3], spacing: f32, ground_z: f32, centre: [f64; 2]) -> Vec<V3> {
    let n = goals.len();
    if n == 0 {
        return Vec::new();
    }
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let [cx, cy] = centre;
    let x0 = cx - (rows - 1) as f64 * f64::from(spacing) / 2.0;
    let y0 = cy - (cols - 1) as f64 * f64::from(spacing) / 2.0;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| goals[a][0].total_cmp(&goals[b][0]).then(a.cmp(&b)));
    let mut homes = vec![[0.0; 3]; n];
    for (r, row) in order.chunks_mut(cols).enumerate() {
        row.sort_by(|&a, &b| goals[a][1].total_cmp(&goals[b][1]).then(a.cmp(&b)));
        for (c, &i) in row.iter().enumerate() {
            homes[i] = [
                (x0 + r as f64 * f64::from(spacing)) as f32,
                (y0 + c as f64 * f64::from(spacing)) as f32,
                ground_z,
            ];
        }
    }
    homes
}

/// The fastest speed from which a drone stepping `dt` at a time, each step at its new
/// velocity and each slower by at most `accel`·`dt`, stops within `d`: at speed u·a·dt the
/// steps cover a·dt²·Σ_{j=0}^{⌊u⌋} (u − j), solved here for u. Below a·dt it is d/dt, the
/// speed that lands on the goal in one step. (The continuous √(2ad) brakes too late at
/// coarse steps: a drone a step from its goal overshoots it.)
fn braking_speed(d: f32, accel: f32, dt: f32) -> f32 {
    let unit = accel * dt * dt;
    if unit <= 0.0 {
        return d / dt;
    }
    let x = d / unit;
    // m = ⌊u⌋, the largest whole m whose u = m + 1 would cover (m + 1)(m + 2)/2 ≤ x units
    // (the root of m² + 3m + 2 − 2x, nudged past float rounding).
    let mut m = ((-3.0 + (1.0 + 8.0 * x).sqrt()) / 2.0).floor().max(0.0);
    while m > 0.0 && m * (m + 1.0) / 2.0 > x {
        m -= 1.0;
    }
    while (m + 1.0) * (m + 2.0) / 2.0 <= x {
        m += 1.0;
    }
    let u = (x + m * (m + 1.0) / 2.0) / (m + 1.0);
    u * accel * dt
}

/// The velocity drone at `p` with velocity `v` prefers toward `goal`: toward it at the lowest
/// of the speed limit and the braking speed, its change capped by the acceleration limit, and
/// never so fast toward the goal that one step passes it.
fn preferred(p: V3, v: V3, goal: V3, o: &GroundOptions) -> V3 {
    let to = vec3::sub(goal, p);
    let d = vec3::abs(to);
    if d <= f32::EPSILON {
        return [0.0; 3];
    }
    let speed = o.max_speed.min(braking_speed(d, o.max_accel, o.dt));
    let desired = vec3::scale(speed / d, to);
    let change = vec3::sub(desired, v);
    let step = o.max_accel * o.dt;
    let len = vec3::abs(change);
    let pref = if len > step {
        vec3::add(v, vec3::scale(step / len, change))
    } else {
        desired
    };
    let toward = vec3::dot(pref, to) / d;
    if toward * o.dt > d {
        vec3::scale(d / (toward * o.dt), pref)
    } else {
        pref
    }
}

/// Flies from the ground grid straight up to the hover height, and from there to `goals`.
pub fn take_off(goals: &[V3], o: &GroundOptions) -> PlannedFlight {
    let centre_xy = o.centre_xy.unwrap_or_else(|| centroid_xy(goals));
    let ground = ground_grid(goals, o.spacing_m, o.ground_z, centre_xy);
    clear_of_ground(o, |hover_m| {
        let hover = lifted(&ground, hover_m);
        let climb = fly(ground.clone(), &[], &hover, centre_xy, o, o.max_steps);
        if !climb.arrived {
            return (climb, None);
        }
        let left = o.max_steps + 1 - climb.frames.len();
        let leg = fly(hover, &[], goals, centre_xy, o, left);
        let lowest = lowest(&leg.frames);
        (climb.then(leg), Some(lowest))
    })
}

/// Flies from `formation`, where the drones move at `velocities` (empty: at rest), to the grid
/// at the hover height, and from there straight down to the ground.
pub fn land(formation: &[V3], velocities: &[V3], o: &GroundOptions) -> PlannedFlight {
    let centre_xy = o.centre_xy.unwrap_or_else(|| centroid_xy(formation));
    let ground = ground_grid(formation, o.spacing_m, o.ground_z, centre_xy);
    clear_of_ground(o, |hover_m| {
        let hover = lifted(&ground, hover_m);
        let start = formation.to_vec();
        let approach = fly(start, velocities, &hover, centre_xy, o, o.max_steps);
        if !approach.arrived {
            return (approach, None);
        }
        let lowest = lowest(&approach.frames);
        let left = o.max_steps + 1 - approach.frames.len();
        (
            approach.then(fly(hover, &[], &ground, centre_xy, o, left)),
            Some(lowest),
        )
    })
}

/// Flies from one formation, `start`, where the drones move at `velocities` (empty: at rest),
/// to another, `goals` (drone i to goal i): a show's transition between two shapes.
pub fn to_formation(
    start: &[V3],
    velocities: &[V3],
    goals: &[V3],
    o: &GroundOptions,
) -> PlannedFlight {
    let centre_xy = o.centre_xy.unwrap_or_else(|| centroid_xy(goals));
    fly(start.to_vec(), velocities, goals, centre_xy, o, o.max_steps)
}

/// The least height above the ground of a drone flying with ORCA (m): closer, the flight is
/// planned again from a higher hover grid.
pub const CLEARANCE_M: f32 = 1.0;

/// Times a flight is planned again from a higher hover grid before it is returned as it is.
const HOVER_TRIES: usize = 5;

/// Plans `flight(hover_m)` (the flight, and the lowest altitude of its ORCA part when it
/// arrived) from `o.hover_m` up: ORCA's avoidance can dip a drone below its path, by more
/// than the hover height in a crowded landing, so while a plan comes closer than
/// [`CLEARANCE_M`] to the ground the hover grid is raised by twice the shortfall.
fn clear_of_ground(
    o: &GroundOptions,
    mut flight: impl FnMut(f32) -> (PlannedFlight, Option<f32>),
) -> PlannedFlight {
    let mut hover_m = o.hover_m;
    for _ in 0..HOVER_TRIES {
        let (mut plan, lowest) = flight(hover_m);
        plan.hover_m = hover_m;
        let shortfall = lowest.map_or(0.0, |z| o.ground_z + CLEARANCE_M - z);
        if shortfall <= 0.0 {
            return plan;
        }
        hover_m += 2.0 * shortfall;
    }
    let (mut plan, _) = flight(hover_m);
    plan.hover_m = hover_m;
    plan
}

/// The lowest altitude in `frames`.
fn lowest(frames: &[Vec<V3>]) -> f32 {
    frames
        .iter()
        .flatten()
        .map(|p| p[2])
        .fold(f32::INFINITY, f32::min)
}

/// `points` raised by `dz`.
fn lifted(points: &[V3], dz: f32) -> Vec<V3> {
    points.iter().map(|p| [p[0], p[1], p[2] + dz]).collect()
}

impl PlannedFlight {
    /// This flight followed by `next`, which starts where this one ends.
    fn then(mut self, next: PlannedFlight) -> PlannedFlight {
        self.frames.extend(next.frames.into_iter().skip(1));
        PlannedFlight {
            frames: self.frames,
            arrived: next.arrived,
            stragglers: next.stragglers,
            centre_xy: next.centre_xy,
            hover_m: self.hover_m,
        }
    }
}

/// Flies from `start`, at `velocities` (empty: at rest), to `goals` in at most `max_steps`
/// steps.
fn fly(
    start: Vec<V3>,
    velocities: &[V3],
    goals: &[V3],
    centre_xy: [f64; 2],
    o: &GroundOptions,
    max_steps: usize,
) -> PlannedFlight {
    let params = OrcaParams {
        time_step: o.dt,
        // Far enough to see every drone that can reach this one within the horizon.
        neighbor_dist: 2.0 * o.radius_m + 2.0 * o.max_speed * o.dt.max(1.0),
        max_neighbors: 20,
        time_horizon: 1.0_f32.max(2.0 * o.dt),
        radius: o.radius_m,
        max_speed: o.max_speed,
        index: NeighborIndex::Grid,
    };
    let mut sim = Simulator::new(params, o.threads, &start, [0.0; 3]);
    if velocities.len() == start.len() {
        sim.velocities_mut().copy_from_slice(velocities);
    }
    let mut frames = vec![start];
    let remaining = |sim: &Simulator| {
        sim.positions()
            .iter()
            .zip(goals)
            .filter(|(p, g)| vec3::abs(vec3::sub(**g, **p)) > ARRIVED_M)
            .count()
    };
    let mut left = remaining(&sim);
    while left > 0 && frames.len() <= max_steps {
        let (p, v) = (sim.positions().to_vec(), sim.velocities().to_vec());
        for (i, pref) in sim.pref_velocities_mut().iter_mut().enumerate() {
            *pref = preferred(p[i], v[i], goals[i], o);
        }
        sim.step();
        frames.push(sim.positions().to_vec());
        left = remaining(&sim);
    }
    if left == 0 {
        // Within a millimetre: the last frame is the goals themselves, so the show that
        // follows starts exactly where it was recorded.
        *frames.last_mut().expect("the start is a frame") = goals.to_vec();
    }
    PlannedFlight {
        frames,
        arrived: left == 0,
        stragglers: left,
        centre_xy,
        hover_m: o.hover_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> GroundOptions {
        GroundOptions {
            spacing_m: 3.0,
            ground_z: 0.0,
            centre_xy: None,
            hover_m: 3.0,
            radius_m: 1.0,
            max_speed: 2.0,
            max_accel: 4.0,
            dt: 0.5,
            max_steps: 2000,
            threads: 1,
        }
    }

    #[test]
    fn the_braking_speed_stops_a_stepped_drone_on_its_goal_without_passing_it() {
        let (a, dt) = (2.0f32, 0.86f32);
        // Below one step's worth of braking it lands in one step.
        assert!((braking_speed(0.5, a, dt) - 0.5 / dt).abs() < 1e-6);
        for d in [0.3f32, 1.0, 1.8, 3.0, 5.0, 12.0, 40.0] {
            // From the braking speed, slowing by a·dt a step, the steps add up to d.
            let mut u = braking_speed(d, a, dt);
            let mut covered = 0.0;
            while u > 0.0 {
                covered += u * dt;
                u -= a * dt;
            }
            assert!((covered - d).abs() < 1e-4 * d.max(1.0), "{d}: {covered}");
        }
        // A drone falling from 5 m at 2 m/s limits stops on the ground, never below it.
        let o = GroundOptions {
            dt,
            max_accel: a,
            max_speed: 2.0,
            ..options()
        };
        let (mut p, mut v) = ([0.0f32, 0.0, 5.0], [0.0f32; 3]);
        for _ in 0..100 {
            v = preferred(p, v, [0.0; 3], &o);
            p = vec3::add(p, vec3::scale(dt, v));
            assert!(p[2] >= -1e-5, "{p:?}");
        }
        assert!(p[2].abs() < 1e-4, "{p:?}");
    }

    #[test]
    fn the_ground_grid_keeps_the_goals_planar_order_under_their_centroid() {
        // A 3 × 3 formation at 10 m spacing, 40 m up, listed out of order.
        let mut goals = Vec::new();
        for (x, y) in [
            (2, 0),
            (0, 1),
            (1, 1),
            (0, 0),
            (2, 2),
            (1, 0),
            (2, 1),
            (0, 2),
            (1, 2),
        ] {
            goals.push([10.0 * x as f32, 10.0 * y as f32, 40.0]);
        }
        let homes = ground_grid(&goals, 3.0, 0.0, centroid_xy(&goals));
        for (g, h) in goals.iter().zip(&homes) {
            // Goal (10x, 10y) stands at grid cell (x, y), the grid centred under (10, 10).
            assert_eq!(*h, [7.0 + 0.3 * g[0], 7.0 + 0.3 * g[1], 0.0], "goal {g:?}");
        }
    }

    /// Every drone of `frame` below half the hover height is right above its spot in
    /// `ground` (ORCA may dip a drone a little below the hover height on the way to it).
    fn assert_straight_below_the_hover_height(frame: &[V3], ground: &[V3], hover_m: f32) {
        for (p, g) in frame.iter().zip(ground) {
            if p[2] < hover_m / 2.0 {
                let off = (p[0] - g[0]).hypot(p[1] - g[1]);
                assert!(
                    off < 1e-3,
                    "{p:?} is {off} m off its spot {g:?} below the hover height"
                );
            }
        }
    }

    #[test]
    fn a_formation_lands_at_rest_on_a_grid_around_the_given_centre() {
        // 27 drones in a 3 × 3 × 3 block, 2.5 m apart and 20–25 m up, stacked above one
        // another; the grid asked to centre 30 m to the east.
        let formation: Vec<V3> = (0..27)
            .map(|i| {
                let (a, b, c) = ((i % 3) as f32, ((i / 3) % 3) as f32, (i / 9) as f32);
                [2.5 * a, 2.5 * b, 20.0 + 2.5 * c]
            })
            .collect();
        let o = GroundOptions {
            centre_xy: Some([32.5, 2.5]),
            ..options()
        };
        let t = land(&formation, &[], &o);
        assert!(t.arrived, "{} drones did not land", t.stragglers);
        assert_eq!(t.centre_xy, [32.5, 2.5]);
        assert_eq!(t.frames[0], formation);
        let ground = t.frames.last().unwrap();
        assert!(ground.iter().all(|p| p[2] == 0.0));
        let c = centroid_xy(ground);
        // A 6 × 5 grid with 27 spots: its centre, not the spots' centroid, is the one asked.
        assert!(
            (c[0] - 32.5).abs() < 3.0 && (c[1] - 2.5).abs() < 3.0,
            "{c:?}"
        );
        let mut closest = f32::INFINITY;
        for f in &t.frames {
            for i in 0..f.len() {
                for j in 0..i {
                    closest = closest.min(vec3::abs(vec3::sub(f[i], f[j])));
                }
            }
            assert!(f.iter().all(|p| p[2] >= -1e-3), "below the ground");
            assert_straight_below_the_hover_height(f, ground, o.hover_m);
        }
        assert!(
            closest >= 2.0 * o.radius_m * 0.99,
            "closest pair {closest} m"
        );
        let n = t.frames.len();
        for (a, b) in t.frames[n - 2].iter().zip(&t.frames[n - 1]) {
            let speed = vec3::abs(vec3::sub(*b, *a)) / o.dt;
            assert!(
                speed <= o.max_accel * o.dt * 1.001,
                "touches down at {speed} m/s"
            );
        }
    }

    #[test]
    fn a_swarm_takes_off_to_its_formation_without_coming_closer_than_twice_the_radius() {
        // 36 drones to a tilted 6 × 6 formation 20–30 m up, goals 4 m apart.
        let goals: Vec<V3> = (0..36)
            .map(|i| {
                let (a, b) = ((i % 6) as f32, (i / 6) as f32);
                [4.0 * a, 4.0 * b, 20.0 + 2.0 * a]
            })
            .collect();
        let o = options();
        let t = take_off(&goals, &o);
        assert!(t.arrived, "{} drones did not arrive", t.stragglers);
        assert_eq!(t.frames.last().unwrap(), &goals);
        assert!(t.frames[0].iter().all(|p| p[2] == 0.0));
        let mut closest = f32::INFINITY;
        for (k, f) in t.frames.iter().enumerate() {
            assert_straight_below_the_hover_height(f, &t.frames[0], o.hover_m);
            for i in 0..f.len() {
                for j in 0..i {
                    closest = closest.min(vec3::abs(vec3::sub(f[i], f[j])));
                }
            }
            if k > 0 {
                let prev = &t.frames[k - 1];
                for (a, b) in prev.iter().zip(f) {
                    let speed = vec3::abs(vec3::sub(*b, *a)) / o.dt;
                    assert!(speed <= o.max_speed * 1.001, "frame {k}: {speed} m/s");
                }
            }
        }
        assert!(
            closest >= 2.0 * o.radius_m * 0.99,
            "closest pair {closest} m"
        );
        // 30 m up at 2 m/s with braking: more than 15 s, well under the cap.
        let secs = (t.frames.len() - 1) as f32 * o.dt;
        assert!((15.0..200.0).contains(&secs), "{secs} s");
    }

    #[test]
    fn a_swarm_flies_from_one_formation_to_another_apart() {
        // A 3 × 3 × 3 block 2.5 m apart flies to the same block 15 m east, turned upside down
        // (the bottom layer to the top): the middle layers cross paths.
        let block = |x0: f32, flip: bool| -> Vec<V3> {
            (0..27)
                .map(|i| {
                    let (a, b, c) = ((i % 3) as f32, ((i / 3) % 3) as f32, (i / 9) as f32);
                    let c = if flip { 2.0 - c } else { c };
                    [x0 + 2.5 * a, 2.5 * b, 20.0 + 2.5 * c]
                })
                .collect()
        };
        let (from, to) = (block(0.0, false), block(15.0, true));
        let o = GroundOptions {
            radius_m: 1.2,
            ..options()
        };
        let t = to_formation(&from, &[], &to, &o);
        assert!(t.arrived, "{} drones did not arrive", t.stragglers);
        assert_eq!(t.frames[0], from);
        assert_eq!(t.frames.last().unwrap(), &to);
        let mut closest = f32::INFINITY;
        for (k, f) in t.frames.iter().enumerate() {
            for i in 0..f.len() {
                for j in 0..i {
                    closest = closest.min(vec3::abs(vec3::sub(f[i], f[j])));
                }
            }
            if k > 0 {
                for (a, b) in t.frames[k - 1].iter().zip(f) {
                    let speed = vec3::abs(vec3::sub(*b, *a)) / o.dt;
                    assert!(speed <= o.max_speed * 1.001, "frame {k}: {speed} m/s");
                }
            }
        }
        // Crossing at coarse steps, ORCA lets pairs come closer than 2·radius: within the
        // 15 % by which the export sets the radius beyond κ.
        assert!(
            closest >= 2.0 * o.radius_m / 1.15,
            "closest pair {closest} m"
        );
    }

    #[test]
    fn a_goal_that_cannot_be_reached_is_reported() {
        // Two goals closer than 2·radius: ORCA keeps the drones apart, so one never arrives.
        let goals = vec![[0.0, 0.0, 10.0], [0.5, 0.0, 10.0]];
        let o = GroundOptions {
            max_steps: 200,
            ..options()
        };
        let t = take_off(&goals, &o);
        assert!(!t.arrived);
        assert!(t.stragglers >= 1);
        assert_eq!(t.frames.len(), 201);
    }
}
