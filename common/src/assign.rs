//! Exact linear assignment of drones to target points (minimum total squared distance).
//!
//! The shortest-augmenting-path Hungarian method with row and column potentials (Kuhn–Munkres
//! in its O(n²·m) form). Costs are computed from the coordinates on the fly, so memory stays
//! O(m) whatever the swarm size. Pairing by minimum total squared distance keeps the straight
//! paths of the conditional flow from crossing needlessly.

/// Pairs every row point with a distinct column point (rows ≤ columns), minimising the sum of
/// squared distances. Returns, for each row, the index of its column.
///
/// # Panics
/// If there are more rows than columns (callers check this and report it as bad input).
pub fn optimal_assignment(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> Vec<usize> {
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

/// Total squared distance of an assignment.
pub fn assignment_cost(rows: &[[f32; 3]], cols: &[[f32; 3]], pairs: &[usize]) -> f64 {
    rows.iter()
        .zip(pairs)
        .map(|(a, &j)| {
            let b = cols[j];
            (0..3).map(|k| ((a[k] - b[k]) as f64).powi(2)).sum::<f64>()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for pos in 0..=p.len() {
                let mut q = p.clone();
                q.insert(pos, n - 1);
                out.push(q);
            }
        }
        out
    }

    fn random_points(rng: &mut impl rand::Rng, n: usize) -> Vec<[f32; 3]> {
        (0..n)
            .map(|_| {
                [
                    rng.random::<f32>(),
                    rng.random::<f32>(),
                    rng.random::<f32>(),
                ]
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_on_small_square_and_rectangular_cases() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
        for case in 0..40 {
            let n = 1 + case % 6;
            let m = n + case % 3;
            let rows = random_points(&mut rng, n);
            let cols = random_points(&mut rng, m);
            let got = optimal_assignment(&rows, &cols);
            let mut distinct = got.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), n, "case {case}: columns reused");
            // Brute force over injective maps: permutations of every n-subset of columns.
            let mut best = f64::INFINITY;
            for p in permutations(m) {
                best = best.min(assignment_cost(&rows, &cols, &p[..n]));
            }
            let c = assignment_cost(&rows, &cols, &got);
            assert!(
                (c - best).abs() < 1e-9,
                "case {case}: {c} vs optimum {best}"
            );
        }
    }

    #[test]
    fn identical_clouds_pair_each_point_with_itself() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
        let pts = random_points(&mut rng, 300);
        let got = optimal_assignment(&pts, &pts);
        assert_eq!(got, (0..300).collect::<Vec<_>>());
    }
}
