//! ORCA-3D step time: this port with its grid and its k-d tree index, 1 and 2 threads, against
//! the `dodgy_3d` crate on the same states, in the same process.
//!
//! Scenario (issue 3): N drones from an isotropic Gaussian with σ = 33 m fly toward goals
//! uniform on a sphere of radius 60 m; radius 1 m, max speed 10 m/s, neighbour distance 10 m,
//! max neighbours 10, time horizon 2 s, Δt 0.1 s, 100 steps. Preferred velocity: toward the
//! goal, capped at max speed.
//!
//! `dodgy_3d` has no neighbour search of its own worth timing (its simulator compares every
//! pair through a hash map), so it gets the neighbour lists of this port's k-d tree, and its
//! time includes building that tree and querying it: the comparison is of full steps on the
//! same states. It runs single-threaded on every 10th state of the 1-thread run.
//!
//! Run: `cargo bench -p genswarms-navigator --bench orca_step` (add `-- --quick` to skip
//! 100 000 drones).

use std::borrow::Cow;
use std::time::Instant;

use genswarms_navigator::orca::kdtree::KdTree;
use genswarms_navigator::orca::vec3::{self, V3};
use genswarms_navigator::orca::{NeighborIndex, Orca, OrcaParams};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

const STEPS: usize = 100;
const PARAMS: OrcaParams = OrcaParams {
    time_step: 0.1,
    neighbor_dist: 10.0,
    max_neighbors: 10,
    time_horizon: 2.0,
    radius: 1.0,
    max_speed: 10.0,
    index: NeighborIndex::Grid,
};

fn scenario(n: usize) -> (Vec<V3>, Vec<V3>) {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(n as u64);
    let mut g = || -> f32 { StandardNormal.sample(&mut rng) };
    let start = (0..n)
        .map(|_| [33.0 * g(), 33.0 * g(), 33.0 * g()])
        .collect();
    let goals = (0..n)
        .map(|_| vec3::scale(60.0, vec3::normalize([g(), g(), g()])))
        .collect();
    (start, goals)
}

fn prefs(pos: &[V3], goals: &[V3], out: &mut [V3]) {
    for ((o, p), g) in out.iter_mut().zip(pos).zip(goals) {
        let d = vec3::sub(*g, *p);
        let len = vec3::abs(d);
        *o = if len > PARAMS.max_speed {
            vec3::scale(PARAMS.max_speed / len, d)
        } else {
            d
        };
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One recorded state: positions, velocities, preferred velocities.
type State = (Vec<V3>, Vec<V3>, Vec<V3>);

/// Runs 100 steps with `threads`; returns per-step ms and every 10th state.
fn run_ours(n: usize, threads: usize, index: NeighborIndex) -> (Vec<f64>, Vec<State>) {
    let (mut pos, goals) = scenario(n);
    let mut vel = vec![[0.0f32; 3]; n];
    let mut pref = vec![[0.0f32; 3]; n];
    let mut next = vec![[0.0f32; 3]; n];
    let mut orca = Orca::new(OrcaParams { index, ..PARAMS }, threads);
    let mut times = Vec::with_capacity(STEPS);
    let mut states = Vec::new();
    for step in 0..STEPS {
        prefs(&pos, &goals, &mut pref);
        if step % 10 == 5 {
            states.push((pos.clone(), vel.clone(), pref.clone()));
        }
        let t0 = Instant::now();
        orca.new_velocities(&pos, &vel, &pref, &mut next);
        for ((p, v), nv) in pos.iter_mut().zip(&mut vel).zip(&next) {
            *v = *nv;
            p[0] += v[0] * PARAMS.time_step;
            p[1] += v[1] * PARAMS.time_step;
            p[2] += v[2] * PARAMS.time_step;
        }
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    (times, states)
}

/// Time of one full step with dodgy_3d computing the velocities (same tree for neighbours).
fn dodgy_step(pos: &[V3], vel: &[V3], pref: &[V3]) -> f64 {
    let t0 = Instant::now();
    let mut tree = KdTree::default();
    tree.build(pos);
    let agents: Vec<dodgy_3d::Agent> = pos
        .iter()
        .zip(vel)
        .map(|(p, v)| dodgy_3d::Agent {
            position: dodgy_3d::Vec3::from_array(*p),
            velocity: dodgy_3d::Vec3::from_array(*v),
            radius: PARAMS.radius,
            avoidance_responsibility: 1.0,
        })
        .collect();
    let opts = dodgy_3d::AvoidanceOptions {
        time_horizon: PARAMS.time_horizon,
    };
    let mut found = Vec::new();
    let mut checksum = 0.0f32;
    for (i, agent) in agents.iter().enumerate() {
        let r2 = PARAMS.neighbor_dist * PARAMS.neighbor_dist;
        tree.neighbors(i as u32, pos[i], r2, PARAMS.max_neighbors, &mut found);
        let neighbours: Vec<Cow<'_, dodgy_3d::Agent>> = found
            .iter()
            .map(|&(_, j)| Cow::Borrowed(&agents[j as usize]))
            .collect();
        let v = agent.compute_avoiding_velocity(
            &neighbours,
            dodgy_3d::Vec3::from_array(pref[i]),
            PARAMS.max_speed,
            PARAMS.time_step,
            &opts,
        );
        checksum += v.x;
    }
    std::hint::black_box(checksum);
    t0.elapsed().as_secs_f64() * 1e3
}

/// Share of a 1-thread step spent in the neighbour search (tree build + queries, single
/// thread).
fn neighbour_share(state: &State, step_ms: f64) -> f64 {
    let (pos, _, _) = state;
    let t0 = Instant::now();
    let mut tree = KdTree::default();
    tree.build(pos);
    let mut found = Vec::with_capacity(PARAMS.max_neighbors);
    let mut total = 0usize;
    // In tree order, as `Orca::new_velocities` queries.
    for (slot, p) in tree.positions().iter().enumerate() {
        let r2 = PARAMS.neighbor_dist.powi(2);
        tree.neighbors_of_slot(slot as u32, *p, r2, PARAMS.max_neighbors, &mut found);
        total += found.len();
    }
    std::hint::black_box(total);
    100.0 * t0.elapsed().as_secs_f64() * 1e3 / step_ms
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let sizes: &[usize] = if quick {
        &[2048, 10_000, 50_000]
    } else {
        &[2048, 10_000, 50_000, 100_000]
    };
    println!(
        "orca_step: median ms per ORCA step over {STEPS} steps (Gaussian σ 33 m → sphere 60 m)"
    );
    println!(
        "(grid: this port's default index; kd: RVO2-3D's k-d tree; dodgy_3d gets k-d tree neighbours)"
    );
    println!(
        "{:>7} {:>10} {:>10} {:>7} {:>9} {:>9} {:>9} {:>12} {:>10}",
        "drones",
        "grid 1thr",
        "grid 2thr",
        "2 vs 1",
        "kd 1thr",
        "kd 2thr",
        "dodgy",
        "dodgy/grid2",
        "kd nbr %"
    );
    for &n in sizes {
        let (mut g1, _) = run_ours(n, 1, NeighborIndex::Grid);
        let (mut g2, _) = run_ours(n, 2, NeighborIndex::Grid);
        let (mut k1, states) = run_ours(n, 1, NeighborIndex::KdTree);
        let (mut k2, _) = run_ours(n, 2, NeighborIndex::KdTree);
        let (mg1, mg2) = (median(&mut g1), median(&mut g2));
        let (mk1, mk2) = (median(&mut k1), median(&mut k2));
        let mut td: Vec<f64> = states
            .iter()
            .map(|(p, v, pr)| dodgy_step(p, v, pr))
            .collect();
        let md = median(&mut td);
        let share = neighbour_share(&states[states.len() / 2], mk1);
        println!(
            "{n:>7} {mg1:>10.3} {mg2:>10.3} {:>7.2} {mk1:>9.3} {mk2:>9.3} {md:>9.3} {:>12.2} {:>9.0}%",
            mg1 / mg2,
            md / mg2,
            share
        );
    }
    println!("command: cargo bench -p genswarms-navigator --bench orca_step");
}
