//! Time of the exact drone-to-target assignment (`assign::optimal_assignment`), what tick 0 of
//! a `--shape`/`--target` show costs, at several swarm sizes.
//!
//! The drones start as the show's X_T (N(0, I)) and the targets are the points of a sphere
//! surface of radius 1.5, the `--shape sphere` formation. Two baselines run in the same
//! process: the textbook Hungarian method this solver replaced (the speed-up; both must reach
//! the same total), and one pass over all n² squared distances, what any exact method must at
//! least look at (so "passes" says how many such passes the solver costs).
//!
//! Run: `cargo bench -p genswarms-common --bench assignment` (`-- 12000` for other sizes,
//! `--repeat 5` for the median of five runs, `--no-baseline` to skip the slow textbook solver,
//! `--from-shape` for a transition's pairing: from drones packed on a shell of radius 0.5, a
//! finished shape, to a fresh X_T).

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

fn sphere(n: usize, radius: f32) -> Vec<[f32; 3]> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - y * y).sqrt();
            let a = golden * i as f32;
            [radius * r * a.cos(), radius * y, radius * r * a.sin()]
        })
        .collect()
}

/// The textbook Hungarian method (shortest augmenting paths with a full sweep of the duals at
/// every step, the O(n²·m) form of Kuhn–Munkres), which `optimal_assignment` was before
/// Jonker–Volgenant's augmentation replaced it: the baseline the ratio is taken against.
fn textbook_hungarian(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> Vec<usize> {
    let n = rows.len();
    let m = cols.len();
    assert!(
        n <= m,
        "assignment needs at least as many targets as drones"
    );
    if n == 0 {
        return Vec::new();
    }
    let cost = |a: [f32; 3], b: [f32; 3]| -> f64 {
        let dx = (a[0] - b[0]) as f64;
        let dy = (a[1] - b[1]) as f64;
        let dz = (a[2] - b[2]) as f64;
        dx * dx + dy * dy + dz * dz
    };
    // 1-based arrays; index 0 is the virtual column/row of the method.
    let mut u = vec![0.0f64; n + 1];
    let mut v = vec![0.0f64; m + 1];
    let mut owner = vec![0usize; m + 1]; // owner[j]: row assigned to column j (0 = free)
    let mut way = vec![0usize; m + 1];
    let mut minv = vec![f64::INFINITY; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        owner[0] = i;
        let mut j0 = 0usize;
        minv.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let a = rows[i0 - 1];
            let ui0 = u[i0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost(a, cols[j - 1]) - ui0 - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0usize; n];
    for j in 1..=m {
        if owner[j] != 0 {
            out[owner[j] - 1] = j - 1;
        }
    }
    out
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

/// Median wall time of `f` over `repeat` runs, and its last result.
fn timed<T>(repeat: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        out = Some(f());
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], out.expect("ran once"))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| args.iter().position(|a| a == name);
    let repeat = flag("--repeat")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(1usize);
    let baseline = flag("--no-baseline").is_none();
    // A transition's pairing: from a finished shape (packed on a small shell) to a fresh X_T.
    let from_shape = flag("--from-shape").is_some();
    let sizes: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|&(i, _)| i == 0 || args[i - 1] != "--repeat")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1000, 2048, 5000]
    } else {
        sizes
    };
    println!(
        "{}; median of {repeat} run(s) per size",
        if from_shape {
            "from a shell of radius 0.5 to X_T (a transition)"
        } else {
            "from X_T to a sphere of radius 1.5 (a target flight)"
        }
    );
    println!(
        "| drones | assignment s | textbook Hungarian s | speed-up | one pass over n² costs s | passes | total squared distance |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for n in sizes {
        let (rows, cols) = if from_shape {
            (sphere(n, 0.5), cloud(n, 1))
        } else {
            (cloud(n, 1), sphere(n, 1.5))
        };
        let (pass, lower) = timed(repeat, || all_costs(&rows, &cols));
        let (solve, pairs) = timed(repeat, || {
            optimal_assignment(&rows, &cols).expect("finite clouds")
        });
        let cost = assignment_cost(&rows, &cols, &pairs);
        assert!(cost >= lower - 1e-6 * lower.abs());
        let (old, ratio) = if baseline {
            let (old, pairs) = timed(repeat, || textbook_hungarian(&rows, &cols));
            let old_cost = assignment_cost(&rows, &cols, &pairs);
            assert!(
                (old_cost - cost).abs() <= 1e-9 * cost.abs(),
                "the two solvers disagree at {n} drones: {cost} against {old_cost}"
            );
            (format!("{old:.3}"), format!("{:.1}×", old / solve))
        } else {
            ("–".into(), "–".into())
        };
        println!(
            "| {n} | {solve:.3} | {old} | {ratio} | {pass:.4} | {:.0} | {cost:.2} |",
            solve / pass
        );
    }
}
