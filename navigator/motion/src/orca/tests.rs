//! ORCA-3D behaviour tests (docs/method.md §12 and issue 3's list).

use super::*;
use genswarms_common::config::OrcaConfig;
use rand::{RngExt, SeedableRng};

/// The benchmark's agent parameters: radius 1 m, 10 m/s, neighbours within 10 m, τ 2 s, Δt 0.1 s.
fn params(max_neighbors: usize) -> OrcaParams {
    OrcaParams {
        time_step: 0.1,
        neighbor_dist: 10.0,
        max_neighbors,
        time_horizon: 2.0,
        radius: 1.0,
        max_speed: 10.0,
        index: NeighborIndex::Grid,
    }
}

fn dist(a: V3, b: V3) -> f32 {
    vec3::abs(vec3::sub(a, b))
}

fn min_pair_distance(p: &[V3]) -> f32 {
    let mut m = f32::INFINITY;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            m = m.min(dist(p[i], p[j]));
        }
    }
    m
}

/// Sphere.cc's rule with a cap: preferred velocity toward the goal, at most max speed.
fn steer(sim: &mut Simulator, goals: &[V3], max_speed: f32) {
    let positions = sim.positions().to_vec();
    for ((pref, p), g) in sim
        .pref_velocities_mut()
        .iter_mut()
        .zip(&positions)
        .zip(goals)
    {
        let d = vec3::sub(*g, *p);
        let len = vec3::abs(d);
        *pref = if len > max_speed {
            vec3::scale(max_speed / len, d)
        } else {
            d
        };
    }
}

#[test]
fn head_on_pair_passes_without_getting_closer_than_the_combined_radius() {
    let start = [[-10.0, 0.0, 0.0], [10.0, 0.05, 0.0]];
    let goals = [start[1], start[0]];
    let mut sim = Simulator::new(params(10), 1, &start, [0.0; 3]);
    let mut closest = f32::INFINITY;
    for _ in 0..400 {
        steer(&mut sim, &goals, 10.0);
        sim.step();
        closest = closest.min(dist(sim.positions()[0], sim.positions()[1]));
    }
    assert!(closest >= 2.0 * (1.0 - 1e-3), "closest approach {closest}");
    for (p, g) in sim.positions().iter().zip(&goals) {
        assert!(dist(*p, *g) < 0.05, "did not arrive: {p:?} vs {g:?}");
    }
}

#[test]
fn sphere_swap_keeps_every_pair_apart_and_everyone_arrives() {
    // Agents on a sphere fly to their antipodes (RVO2-3D's examples/Sphere.cc, smaller). Every
    // agent considers every other: with `max_neighbors` below the crowd at the centre (or
    // with an infeasible program there), ORCA lets pairs penetrate a little, as RVO2-3D does.
    let n = 24;
    let r = 12.0f32;
    let start: Vec<V3> = (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let s = (1.0 - y * y).sqrt();
            let phi = i as f32 * 2.399_963;
            [r * s * phi.cos(), r * y, r * s * phi.sin()]
        })
        .collect();
    let goals: Vec<V3> = start.iter().map(|p| vec3::scale(-1.0, *p)).collect();
    let mut sim = Simulator::new(params(n - 1), 2, &start, [0.0; 3]);
    for step in 0..3000 {
        steer(&mut sim, &goals, 10.0);
        sim.step();
        let m = min_pair_distance(sim.positions());
        assert!(m >= 2.0 * (1.0 - 1e-3), "step {step}: pair at {m}");
    }
    for (i, (p, g)) in sim.positions().iter().zip(&goals).enumerate() {
        assert!(
            dist(*p, *g) < 0.5,
            "agent {i} did not arrive: {:.2} away",
            dist(*p, *g)
        );
    }
    assert_eq!(
        sim.guards(),
        Guards::default(),
        "no guard on a regular start"
    );
}

#[test]
fn without_neighbours_the_preferred_velocity_comes_back_clipped_to_max_speed() {
    let start = [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]];
    let mut orca = Orca::new(params(10), 1);
    let pref = [[3.0, -4.0, 0.0], [30.0, 40.0, 0.0]];
    let mut out = [[0.0; 3]; 2];
    orca.new_velocities(&start, &[[0.0; 3]; 2], &pref, &mut out);
    assert_eq!(out[0], pref[0]);
    let expected = vec3::scale(10.0, vec3::normalize(pref[1]));
    assert_eq!(out[1], expected);
    assert!((vec3::abs(out[1]) - 10.0).abs() < 1e-5);
}

#[test]
fn an_overlapping_pair_separates() {
    let start = [[0.0, 0.0, 0.0], [0.5, 0.2, 0.0]];
    let mut sim = Simulator::new(params(10), 1, &start, [0.0; 3]);
    for _ in 0..20 {
        sim.pref_velocities_mut().fill([0.0; 3]);
        sim.step();
    }
    let d = dist(sim.positions()[0], sim.positions()[1]);
    assert!(d >= 2.0 * (1.0 - 1e-3), "still overlapping at {d}");
}

#[test]
fn coincident_drones_with_equal_velocity_separate_through_the_guard() {
    let start = [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]];
    let mut sim = Simulator::new(params(10), 1, &start, [0.0; 3]);
    for _ in 0..10 {
        sim.step();
        assert!(sim.positions().iter().flatten().all(|v| v.is_finite()));
    }
    assert!(sim.guards().zero_normal > 0);
    let d = dist(sim.positions()[0], sim.positions()[1]);
    assert!(d >= 2.0 * (1.0 - 1e-3), "apart at {d}");
}

fn dense_cloud(seed: u64, n: usize) -> (Vec<V3>, Vec<V3>) {
    // Rejection-sampled: every pair starts at least 2r apart, in a box that keeps them close.
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    let mut pts: Vec<V3> = Vec::new();
    while pts.len() < n {
        let p = [
            rng.random::<f32>() * 24.0,
            rng.random::<f32>() * 24.0,
            rng.random::<f32>() * 24.0,
        ];
        if pts.iter().all(|q| dist(p, *q) >= 2.05) {
            pts.push(p);
        }
    }
    let goals = (0..n)
        .map(|_| {
            [
                rng.random::<f32>() * 24.0,
                rng.random::<f32>() * 24.0,
                rng.random::<f32>() * 24.0,
            ]
        })
        .collect();
    (pts, goals)
}

#[test]
fn a_dense_random_cloud_keeps_every_pair_apart() {
    // 150 drones packed at ≥ 2.05 m in a 24 m box, each heading for a random point of the box
    // at up to 2 m/s (0.2 m per step), every other drone considered. In such a crowd the
    // program is sometimes infeasible and LP4 minimises the worst penetration instead: seed 2
    // reaches 1.9971 m at step 32 (0.15%), so the bound here is 0.5% (the sphere swap, which
    // stays feasible, is held to 0.1%).
    for seed in [1, 2] {
        let (start, goals) = dense_cloud(seed, 150);
        let mut p = params(149);
        p.max_speed = 2.0;
        let mut sim = Simulator::new(p, 2, &start, [0.0; 3]);
        for step in 0..200 {
            steer(&mut sim, &goals, 2.0);
            sim.step();
            let m = min_pair_distance(sim.positions());
            assert!(
                m >= 2.0 * (1.0 - 5e-3),
                "seed {seed} step {step}: pair at {m}"
            );
        }
    }
}

#[test]
fn grid_and_k_d_tree_fly_the_same_swarm_alike() {
    let (start, goals) = dense_cloud(4, 400);
    let run = |index| {
        let mut p = params(10);
        p.index = index;
        let mut sim = Simulator::new(p, 2, &start, [0.0; 3]);
        for _ in 0..20 {
            steer(&mut sim, &goals, 10.0);
            sim.step();
        }
        sim.positions().to_vec()
    };
    // The same neighbour sets in the same nearest-first order (no exact ties here).
    assert_eq!(run(NeighborIndex::Grid), run(NeighborIndex::KdTree));
}

#[test]
fn one_and_two_threads_give_bit_identical_results() {
    let (start, goals) = dense_cloud(9, 600);
    let run = |threads| {
        let mut sim = Simulator::new(params(10), threads, &start, [0.0; 3]);
        for _ in 0..30 {
            steer(&mut sim, &goals, 10.0);
            sim.step();
        }
        sim.positions()
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<u32>>()
    };
    assert_eq!(run(1), run(2));
    assert_eq!(run(1), run(3));
}

#[test]
fn a_nan_preferred_velocity_never_reaches_a_position() {
    let start = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [6.0, 0.0, 0.0]];
    let mut sim = Simulator::new(params(10), 1, &start, [0.0; 3]);
    for _ in 0..5 {
        let pref = sim.pref_velocities_mut();
        pref[0] = [f32::NAN, 0.0, 0.0];
        pref[1] = [f32::INFINITY, 1.0, 0.0];
        pref[2] = [1.0, 0.0, 0.0];
        sim.step();
        assert!(sim.positions().iter().flatten().all(|v| v.is_finite()));
    }
    assert_eq!(sim.guards().nonfinite_pref, 10);
}

#[test]
fn the_search_reaches_every_drone_that_could_collide_within_one_step() {
    // The paper profile (radius 0.06, speed limit 6, neighbour distance 0.1) at K = 100: two
    // drones 0.15 apart fly at each other at full speed. RVO2-3D's search (0.1) does not see
    // the other one, and one step closes 0.12; the one-step reach (0.24) does.
    let config = OrcaConfig::default();
    let dt = 0.01;
    assert!((config.one_step_reach(dt) - 0.24).abs() < 1e-6);
    let closest = |safe_reach: bool| {
        let config = OrcaConfig {
            safe_reach,
            ..config.clone()
        };
        let start = [[0.0, 0.0, 0.0], [0.15, 0.0, 0.0]];
        let goals = [[100.0, 0.0, 0.0], [-100.0, 0.0, 0.0]];
        let mut sim = Simulator::new(OrcaParams::from_config(&config, dt), 1, &start, [0.0; 3]);
        let mut closest = f32::INFINITY;
        for _ in 0..30 {
            steer(&mut sim, &goals, config.max_speed);
            sim.step();
            closest = closest.min(dist(sim.positions()[0], sim.positions()[1]));
        }
        closest
    };
    let raw = closest(false);
    assert!(
        raw < 0.06,
        "RVO2-3D's search should miss the pair: closest {raw}"
    );
    let safe = closest(true);
    assert!(safe >= 0.12 * (1.0 - 1e-3), "closest approach {safe}");
}
