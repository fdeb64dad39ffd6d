//! Time of the exact drone-to-target assignment (`assign::optimal_assignment`), what tick 0 of
//! a `--shape`/`--target` show costs, at several swarm sizes.
//!
//! The drones start as the show's X_T (N(0, I)) and the targets are the points of a sphere
//! surface of radius 1.5, the `--shape sphere` formation. The baseline, in the same process, is
//! one pass over all n² squared distances (what any exact method must at least look at), so
//! the ratio says how many such passes the solver costs.
//!
//! Run: `cargo bench -p genswarms-common --bench assignment` (`-- 12000` for other sizes).

use std::time::Instant;

use genswarms_common::assign::{assignment_cost, optimal_assignment};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn cloud(n: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            ]
        })
        .collect()
}

fn sphere(n: usize) -> Vec<[f32; 3]> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - y * y).sqrt();
            let a = golden * i as f32;
            [1.5 * r * a.cos(), 1.5 * y, 1.5 * r * a.sin()]
        })
        .collect()
}

/// One pass over every squared distance, kept from being optimised away.
fn all_costs(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> f64 {
    let mut best = 0.0f64;
    for a in rows {
        let mut m = f64::INFINITY;
        for b in cols {
            let d = (0..3).map(|k| ((a[k] - b[k]) as f64).powi(2)).sum::<f64>();
            m = m.min(d);
        }
        best += m;
    }
    best
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1000, 2048, 5000]
    } else {
        sizes
    };
    println!(
        "| drones | assignment s | one pass over n² costs s | ratio | total squared distance |"
    );
    println!("|---:|---:|---:|---:|---:|");
    for n in sizes {
        let rows = cloud(n, 1);
        let cols = sphere(n);
        let t = Instant::now();
        let lower = all_costs(&rows, &cols);
        let pass = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let pairs = optimal_assignment(&rows, &cols);
        let solve = t.elapsed().as_secs_f64();
        let cost = assignment_cost(&rows, &cols, &pairs);
        assert!(cost >= lower - 1e-6 * lower.abs());
        println!(
            "| {n} | {solve:.3} | {pass:.4} | {:.0}× | {cost:.2} |",
            solve / pass
        );
    }
}
