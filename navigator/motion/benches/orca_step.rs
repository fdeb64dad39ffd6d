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
//! same states. It runs single-threaded on every 10th state.
//!
//! Every step, all four configurations of this port (grid and k-d tree, 1 and 2 threads)
//! and, every 10th step, dodgy_3d compute the same state back to back, so a noisy machine
//! slows them alike and the ratios stay meaningful. 1 and 2 threads must agree bit for bit
//! (the bench fails otherwise); grid and k-d tree may only order exact ties differently.
//!
//! Run: `cargo bench -p genswarms-motion --bench orca_step` (add `-- --quick` to skip
//! 100 000 drones, `-- --sizes 10000` for one size).

use std::borrow::Cow;
use std::time::Instant;

use genswarms_motion::orca::kdtree::KdTree;
use genswarms_motion::orca::vec3::{self, V3};
use genswarms_motion::orca::{NeighborIndex, Orca, OrcaParams};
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

use genswarms_common::stats::median;

/// One recorded state: positions, velocities, preferred velocities.
type State = (Vec<V3>, Vec<V3>, Vec<V3>);

/// The configurations timed, each its own `Orca` (indexes and thread counts).
const VARIANTS: [(NeighborIndex, usize); 4] = [
    (NeighborIndex::Grid, 1),
    (NeighborIndex::Grid, 2),
    (NeighborIndex::KdTree, 1),
    (NeighborIndex::KdTree, 2),
];

/// What one swarm size measured.
struct Run {
    /// Per-step ms of each variant.
    times: Vec<Vec<f64>>,
    /// Per-step ms of dodgy_3d (every 10th step).
    dodgy: Vec<f64>,
    /// Steps where 2 threads differed from 1 (must be none).
    thread_mismatches: usize,
    /// Steps where the k-d tree's result differed from the grid's (exact ties only).
    index_mismatches: usize,
    /// The state half-way through.
    middle: State,
}

/// Flies 100 steps. Every step, each variant computes the new velocities of the same state
/// one after the other (and dodgy_3d on every 10th), so a noisy machine slows them alike;
/// the first variant's result advances the swarm.
fn run(n: usize) -> Run {
    let (mut pos, goals) = scenario(n);
    let mut vel = vec![[0.0f32; 3]; n];
    let mut pref = vec![[0.0f32; 3]; n];
    let mut next = vec![vec![[0.0f32; 3]; n]; VARIANTS.len()];
    let mut orcas: Vec<Orca> = VARIANTS
        .iter()
        .map(|&(index, threads)| Orca::new(OrcaParams { index, ..PARAMS }, threads))
        .collect();
    let mut r = Run {
        times: vec![Vec::with_capacity(STEPS); VARIANTS.len()],
        dodgy: Vec::new(),
        thread_mismatches: 0,
        index_mismatches: 0,
        middle: Default::default(),
    };
    for step in 0..STEPS {
        prefs(&pos, &goals, &mut pref);
        for ((orca, out), t) in orcas.iter_mut().zip(&mut next).zip(&mut r.times) {
            let t0 = Instant::now();
            orca.new_velocities(&pos, &vel, &pref, out);
            t.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        if step % 10 == 5 {
            r.dodgy.push(dodgy_step(&pos, &vel, &pref));
        }
        if step == STEPS / 2 {
            r.middle = (pos.clone(), vel.clone(), pref.clone());
        }
        r.thread_mismatches += usize::from(next[1] != next[0] || next[3] != next[2]);
        r.index_mismatches += usize::from(next[2] != next[0]);
        for ((p, v), nv) in pos.iter_mut().zip(&mut vel).zip(&next[0]) {
            *v = *nv;
            p[0] += v[0] * PARAMS.time_step;
            p[1] += v[1] * PARAMS.time_step;
            p[2] += v[2] * PARAMS.time_step;
        }
    }
    r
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
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    // `--sizes 10000,50000` times only those swarm sizes (for profiling one of them).
    let sizes: Vec<usize> = match args.iter().position(|a| a == "--sizes") {
        Some(i) => args
            .get(i + 1)
            .map(|v| v.split(',').filter_map(|n| n.parse().ok()).collect())
            .unwrap_or_default(),
        None if quick => vec![2048, 10_000, 50_000],
        None => vec![2048, 10_000, 50_000, 100_000],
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
    let mut failed = false;
    for &n in &sizes {
        let mut r = run(n);
        let [mg1, mg2, mk1, mk2] = std::array::from_fn(|v| median(&mut r.times[v]));
        let md = median(&mut r.dodgy);
        let share = neighbour_share(&r.middle, mk1);
        println!(
            "{n:>7} {mg1:>10.3} {mg2:>10.3} {:>7.2} {mk1:>9.3} {mk2:>9.3} {md:>9.3} {:>12.2} {:>9.0}%",
            mg1 / mg2,
            md / mg2,
            share,
        );
        if r.index_mismatches > 0 {
            println!(
                "        (k-d tree and grid ordered exact ties differently in {} of {STEPS} steps)",
                r.index_mismatches
            );
        }
        if r.thread_mismatches > 0 {
            println!(
                "        ERROR: 2 threads differed from 1 in {} steps",
                r.thread_mismatches
            );
            failed = true;
        }
    }
    println!("command: cargo bench -p genswarms-motion --bench orca_step");
    if failed {
        std::process::exit(1);
    }
}
