//! Take-off: a flight from a ground grid up to a formation, for shows that must start on the
//! ground (show-formats.md §1: a generated show starts from a random cloud in the air).
//!
//! The drones stand on a square grid under the formation. Each takes the goal of the same rank
//! in a planar sort (goals sorted by x into rows of the grid, each row by y), so that neighbours
//! on the ground stay neighbours in the air and few paths cross. They fly with ORCA-3D, each
//! preferring the velocity toward its goal at the lowest of three speeds: the speed limit, the
//! speed from which it can still brake to a stop at its goal, and the speed that lands on the
//! goal within one step; and its preferred velocity changes by at most the acceleration limit
//! per step. Metres and seconds; Z up.

use crate::orca::vec3::{self, V3};
use crate::orca::{NeighborIndex, OrcaParams, Simulator};

/// How the take-off flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffOptions {
    /// Distance between neighbouring drones on the ground grid (m).
    pub spacing_m: f32,
    /// Height of the ground (m).
    pub ground_z: f32,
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

/// A planned take-off.
#[derive(Debug, Clone)]
pub struct Takeoff {
    /// Positions at every step, the ground grid first and the goals, exactly, last.
    pub frames: Vec<Vec<V3>>,
    /// Whether every drone reached its goal (within 1 mm) before `max_steps`.
    pub arrived: bool,
    /// Drones that had not reached their goal when the flight stopped.
    pub stragglers: usize,
}

/// Distance from a goal at which a drone counts as arrived (m).
const ARRIVED_M: f32 = 1e-3;

/// The ground grid for `goals`, one home per goal in goal order: a square grid of side
/// ⌈√n⌉ centred under the goals' centroid, assigned by the planar rank sort.
pub fn ground_grid(goals: &[V3], spacing: f32, ground_z: f32) -> Vec<V3> {
    let n = goals.len();
    if n == 0 {
        return Vec::new();
    }
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let (mut cx, mut cy) = (0.0f64, 0.0f64);
    for g in goals {
        cx += f64::from(g[0]);
        cy += f64::from(g[1]);
    }
    let (cx, cy) = (cx / n as f64, cy / n as f64);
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

/// The velocity drone at `p` with velocity `v` prefers toward `goal`.
fn preferred(p: V3, v: V3, goal: V3, o: &TakeoffOptions) -> V3 {
    let to = vec3::sub(goal, p);
    let d = vec3::abs(to);
    let desired = if d <= f32::EPSILON {
        [0.0; 3]
    } else {
        let brake = (2.0 * o.max_accel * d).sqrt();
        let speed = o.max_speed.min(brake).min(d / o.dt);
        vec3::scale(speed / d, to)
    };
    let change = vec3::sub(desired, v);
    let step = o.max_accel * o.dt;
    let len = vec3::abs(change);
    if len > step {
        vec3::add(v, vec3::scale(step / len, change))
    } else {
        desired
    }
}

/// Flies from the ground grid to `goals`.
pub fn plan(goals: &[V3], o: &TakeoffOptions) -> Takeoff {
    let homes = ground_grid(goals, o.spacing_m, o.ground_z);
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
    let mut sim = Simulator::new(params, o.threads, &homes, [0.0; 3]);
    let mut frames = vec![homes];
    let remaining = |sim: &Simulator| {
        sim.positions()
            .iter()
            .zip(goals)
            .filter(|(p, g)| vec3::abs(vec3::sub(**g, **p)) > ARRIVED_M)
            .count()
    };
    let mut left = remaining(&sim);
    while left > 0 && frames.len() <= o.max_steps {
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
        *frames.last_mut().expect("the homes are a frame") = goals.to_vec();
    }
    Takeoff {
        frames,
        arrived: left == 0,
        stragglers: left,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> TakeoffOptions {
        TakeoffOptions {
            spacing_m: 3.0,
            ground_z: 0.0,
            radius_m: 1.0,
            max_speed: 2.0,
            max_accel: 4.0,
            dt: 0.5,
            max_steps: 2000,
            threads: 1,
        }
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
        let homes = ground_grid(&goals, 3.0, 0.0);
        for (g, h) in goals.iter().zip(&homes) {
            // Goal (10x, 10y) stands at grid cell (x, y), the grid centred under (10, 10).
            assert_eq!(*h, [7.0 + 0.3 * g[0], 7.0 + 0.3 * g[1], 0.0], "goal {g:?}");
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
        let t = plan(&goals, &o);
        assert!(t.arrived, "{} drones did not arrive", t.stragglers);
        assert_eq!(t.frames.last().unwrap(), &goals);
        assert!(t.frames[0].iter().all(|p| p[2] == 0.0));
        let mut closest = f32::INFINITY;
        for (k, f) in t.frames.iter().enumerate() {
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
    fn a_goal_that_cannot_be_reached_is_reported() {
        // Two goals closer than 2·radius: ORCA keeps the drones apart, so one never arrives.
        let goals = vec![[0.0, 0.0, 10.0], [0.5, 0.0, 10.0]];
        let o = TakeoffOptions {
            max_steps: 200,
            ..options()
        };
        let t = plan(&goals, &o);
        assert!(!t.arrived);
        assert!(t.stragglers >= 1);
        assert_eq!(t.frames.len(), 201);
    }
}
