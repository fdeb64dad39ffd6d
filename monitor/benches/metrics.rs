//! Metric costs: per-frame collision computation (nearest-neighbour grid) at 2048, 10 000 and
//! 100 000 drones, and the full quality evaluation (607 generated × 607 reference clouds of
//! 2048 points: COV, MMD and 1-NNA), each against a baseline run in the same process.
//!
//! Run: `cargo bench -p genswarms-monitor --bench metrics` (`-- --quick` evaluates 607 × 100).

use std::time::Instant;

use genswarms_common::metrics::quality::{Cloud, chamfer, quality};
use genswarms_common::nearest::NearestNeighbours;
use genswarms_common::planes::Planes;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn gaussian(rng: &mut impl rand::Rng, n: usize, sigma: f32) -> Vec<[f32; 3]> {
    (0..n)
        .map(|_| {
            let mut g = || -> f32 { StandardNormal.sample(&mut *rng) };
            [sigma * g(), sigma * g(), sigma * g()]
        })
        .collect()
}

use genswarms_common::stats::median;

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(607);
    println!("metrics: per-frame collisions (exact nearest neighbour of every drone, grid)");
    println!(
        "{:>8} {:>12} {:>18} {:>8}",
        "drones", "grid ms", "brute-force ms", "ratio"
    );
    for n in [2048usize, 10_000, 100_000] {
        // The paper's initial frame: N(0, I) at s = 100/3 m.
        let pts = gaussian(&mut rng, n, 100.0 / 3.0);
        let planes: Vec<f32> = (0..3).flat_map(|k| pts.iter().map(move |p| p[k])).collect();
        let p = Planes::new(&planes, n).expect("3·n planes");
        let mut nn = NearestNeighbours::default();
        let mut out = vec![0.0f32; n];
        let mut times = Vec::new();
        for _ in 0..7 {
            let t0 = Instant::now();
            nn.distances(p, &mut out);
            let kappa = 2.0f32;
            std::hint::black_box(out.iter().filter(|&&d| d < kappa).count());
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let grid = median(&mut times);
        // Baseline: brute force over a sample of drones, scaled to all of them.
        let sample = 200.min(n);
        let t0 = Instant::now();
        let mut acc = 0.0f32;
        for i in 0..sample {
            let mut best = f32::INFINITY;
            for (j, q) in pts.iter().enumerate() {
                if j != i {
                    let d = (pts[i][0] - q[0]).powi(2)
                        + (pts[i][1] - q[1]).powi(2)
                        + (pts[i][2] - q[2]).powi(2);
                    best = best.min(d);
                }
            }
            acc += best;
        }
        std::hint::black_box(acc);
        let brute = t0.elapsed().as_secs_f64() * 1e3 * n as f64 / sample as f64;
        println!("{n:>8} {grid:>12.3} {brute:>18.1} {:>8.0}", brute / grid);
    }

    let refs_n = 607;
    let gen_n = if quick { 100 } else { 607 };
    let threads = genswarms_common::threads::per_core();
    let refs: Vec<Cloud> = (0..refs_n)
        .map(|_| Cloud::new(&gaussian(&mut rng, 2048, 1.0)))
        .collect();
    let gens: Vec<Cloud> = (0..gen_n)
        .map(|_| Cloud::new(&gaussian(&mut rng, 2048, 1.0)))
        .collect();
    // Baseline: one pair, single thread.
    let mut scratch = Vec::new();
    let mut pair = Vec::new();
    for k in 0..20 {
        let t0 = Instant::now();
        std::hint::black_box(chamfer(&refs[k], &gens[k % gen_n], &mut scratch));
        pair.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let pair_ms = median(&mut pair);
    let pairs = refs_n * gen_n + refs_n * (refs_n - 1) / 2 + gen_n * (gen_n - 1) / 2;
    let t0 = Instant::now();
    let q = quality(&gens, &refs, true, threads);
    let wall = t0.elapsed().as_secs_f64();
    let gflops = pairs as f64 * 2048.0 * 2048.0 * 8.0 / wall / 1e9;
    println!(
        "\nquality: {gen_n} generated × {refs_n} references, 2048 points, COV + MMD + 1-NNA, {threads} threads"
    );
    println!(
        "  {pairs} Chamfer pairs in {wall:.1} s ({:.3} ms per pair; one pair alone on one thread {pair_ms:.3} ms; {gflops:.1} GFLOP/s at 8 flops per distance)",
        wall * 1e3 / pairs as f64
    );
    println!(
        "  COV {:.3}  MMD {:.4}  1-NNA {:.3} (random Gaussian clouds)",
        q.cov,
        q.mmd,
        q.nna.unwrap_or(f64::NAN)
    );
    println!("command: cargo bench -p genswarms-monitor --bench metrics");
}
