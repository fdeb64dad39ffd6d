//! Exact linear assignment of drones to target points (minimum total squared distance).
//!
//! Pairing by minimum total squared distance keeps the straight paths of the conditional flow
//! from crossing needlessly. The solver is the shortest-augmenting-path method (Jonker and
//! Volgenant's augmentation, in the rectangular form of Crouse, *On implementing 2D rectangular
//! assignment algorithms*, IEEE TAES 2016), with two things of our own:
//!
//! - **Costs from coordinates.** Nothing of size n·m is stored, so memory stays O(m) whatever
//!   the swarm. A squared distance is ‖a‖² + ‖b‖² − 2 a·b, and ‖b‖² is folded into the column's
//!   dual, so a reduced cost is three multiply-adds.
//! - **Columns kept in scan order.** The columns a search has not reached are kept at the front
//!   of the column arrays (a reached one is swapped to the back), so every step scans one
//!   contiguous, shrinking block, four columns per AVX2 instruction, and the duals of the
//!   reached columns are updated once per search, not once per step. The scan keeps no
//!   predecessors: the few columns of the augmenting path find theirs afterwards.
//!
//! Before the searches, every row takes its nearest column unless an earlier row has it (a row
//! reduction: u = the row's smallest cost and v = 0 are dual feasible, and those pairs are
//! tight), so only the rows that lost that race need a search: about a third of a swarm
//! flying from X_T to a shape.

use std::time::{Duration, Instant};

/// Why no assignment was made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AssignError {
    /// More points to assign than points to assign them to.
    #[error("{rows} drones but only {cols} target points: every drone needs its own point")]
    TooFewColumns {
        /// Drones.
        rows: usize,
        /// Target points.
        cols: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{which} point {index} has a coordinate that is not finite")]
    NotFinite {
        /// `drone` or `target`.
        which: &'static str,
        /// Its index.
        index: usize,
    },
}

/// No row (the `owner` of a free column).
const FREE: u32 = u32::MAX;

/// The columns, in scan order (position p is a column; `id[p]` says which).
#[derive(Clone)]
struct Columns {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// ‖b‖² − v: the column's part of every reduced cost.
    w: Vec<f64>,
    /// Length of the shortest alternating path to the column in the current search.
    dist: Vec<f64>,
    /// The row assigned to the column, or `FREE`.
    owner: Vec<u32>,
    id: Vec<u32>,
}

impl Columns {
    fn swap(&mut self, p: usize, q: usize, place: &mut [u32]) {
        self.x.swap(p, q);
        self.y.swap(p, q);
        self.z.swap(p, q);
        self.w.swap(p, q);
        self.dist.swap(p, q);
        self.owner.swap(p, q);
        self.id.swap(p, q);
        for r in [p, q] {
            if self.owner[r] != FREE {
                place[self.owner[r] as usize] = r as u32;
            }
        }
    }
}

/// Pairs every row point with a distinct column point (rows ≤ columns), minimising the sum of
/// squared distances. Returns, for each row, the index of its column.
pub fn optimal_assignment(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> Result<Vec<usize>, AssignError> {
    Ok(assign(rows, cols, None)?.expect("no deadline"))
}

/// [`optimal_assignment`], given up once `budget` has passed (`None`). The work depends on the
/// geometry far more than on the size, so a caller with a cheaper fallback (transition mode's
/// pairing by index) bounds it.
pub fn optimal_assignment_within(
    rows: &[[f32; 3]],
    cols: &[[f32; 3]],
    budget: Duration,
) -> Result<Option<Vec<usize>>, AssignError> {
    assign(rows, cols, Some(Instant::now() + budget))
}

fn assign(
    rows: &[[f32; 3]],
    cols: &[[f32; 3]],
    deadline: Option<Instant>,
) -> Result<Option<Vec<usize>>, AssignError> {
    let n = rows.len();
    let m = cols.len();
    if n > m {
        return Err(AssignError::TooFewColumns { rows: n, cols: m });
    }
    for (which, points) in [("drone", rows), ("target", cols)] {
        if let Some(index) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(AssignError::NotFinite { which, index });
        }
    }
    if n == 0 {
        return Ok(Some(Vec::new()));
    }
    let direct = Reduced::new(rows, cols);
    // A square problem can be solved either way round, and the work differs by far: drones
    // packed in a finished shape all want the same few points of a spread-out cloud (a
    // transition's pairing: 19 s at 5000 drones), while the cloud's points each find a
    // different nearest drone (0.45 s). The row reduction's losers count the searches to come.
    // Each row's column, by the columns' original indices.
    let pairs = |(_, place, c): (Vec<f64>, Vec<u32>, Columns)| -> Vec<usize> {
        place.iter().map(|&p| c.id[p as usize] as usize).collect()
    };
    if n == m {
        let transposed = Reduced::new(cols, rows);
        if transposed.waiting.len() < direct.waiting.len() {
            return Ok(transposed.solve(cols, deadline).map(|solved| {
                let mut out = vec![0usize; n];
                for (j, i) in pairs(solved).into_iter().enumerate() {
                    out[i] = j;
                }
                out
            }));
        }
    }
    Ok(direct.solve(rows, deadline).map(pairs))
}

/// The solver: the row duals, each row's column position, and the columns (with their duals in
/// `w`). Inputs are checked by the caller.
#[cfg(test)]
fn solve(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> (Vec<f64>, Vec<u32>, Columns) {
    Reduced::new(rows, cols)
        .solve(rows, None)
        .expect("no deadline")
}

/// The state after the row reduction: duals, the pairs made, and the rows still waiting.
struct Reduced {
    c: Columns,
    /// place[i]: the position of row i's column, or FREE while the row has none.
    place: Vec<u32>,
    u: Vec<f64>,
    waiting: Vec<usize>,
}

impl Reduced {
    fn new(rows: &[[f32; 3]], cols: &[[f32; 3]]) -> Self {
        let n = rows.len();
        let m = cols.len();
        let f = |k: usize| cols.iter().map(move |p| p[k] as f64);
        let mut c = Columns {
            x: f(0).collect(),
            y: f(1).collect(),
            z: f(2).collect(),
            w: cols.iter().map(norm2).collect(),
            dist: vec![f64::INFINITY; m],
            owner: vec![FREE; m],
            id: (0..m as u32).collect(),
        };
        let mut place = vec![FREE; n];
        let mut u = vec![0.0f64; n];
        let mut waiting = Vec::new();
        for (i, a) in rows.iter().enumerate() {
            // The nearest column: a search step from the row with no path behind it.
            c.dist.fill(f64::INFINITY);
            let p = relax(&mut c, a, 0.0, m);
            u[i] = c.dist[p] + norm2(a);
            if c.owner[p] == FREE {
                c.owner[p] = i as u32;
                place[i] = p as u32;
            } else {
                waiting.push(i);
            }
        }
        Self {
            c,
            place,
            u,
            waiting,
        }
    }

    /// The searches: one shortest augmenting path for each waiting row (`None` once past the
    /// deadline).
    fn solve(
        self,
        rows: &[[f32; 3]],
        deadline: Option<Instant>,
    ) -> Option<(Vec<f64>, Vec<u32>, Columns)> {
        let Self {
            mut c,
            mut place,
            mut u,
            waiting,
        } = self;
        let m = c.x.len();
        // The rows a search has reached, in order, each with its `k` (see `relax`).
        let mut scanned: Vec<(usize, f64)> = Vec::new();
        for start in waiting {
            if deadline.is_some_and(|d| Instant::now() > d) {
                return None;
            }
            c.dist.fill(f64::INFINITY);
            let mut open = m; // positions 0..open are not reached yet
            let mut i = start;
            let mut reach = 0.0f64;
            scanned.clear();
            let sink = loop {
                let k = reach + norm2(&rows[i]) - u[i];
                scanned.push((i, k));
                let p = relax(&mut c, &rows[i], k, open);
                reach = c.dist[p];
                open -= 1;
                c.swap(p, open, &mut place);
                if c.owner[open] == FREE {
                    break open;
                }
                i = c.owner[open] as usize;
            };
            // Duals: the rows and columns this search reached move by how far short of `reach`
            // it met them, which keeps every reduced cost ≥ 0 and the new path's pairs tight.
            u[start] += reach;
            for &(r, _) in &scanned[1..] {
                u[r] += reach - c.dist[place[r] as usize];
            }
            // Augment: flip the path from the free column back to the starting row.
            let mut p = sink;
            loop {
                // The column at position p was reached at step m − 1 − p, through the row (of
                // those scanned by then) that gives it its path length.
                let r = predecessor(&c, rows, &scanned[..m - p], p);
                c.owner[p] = r as u32;
                let before = std::mem::replace(&mut place[r], p as u32);
                if r == start {
                    break;
                }
                p = before as usize;
            }
            for p in open..m {
                c.w[p] += reach - c.dist[p];
            }
        }
        Some((u, place, c))
    }
}

fn norm2(p: &[f32; 3]) -> f64 {
    p.iter().map(|&c| (c as f64) * (c as f64)).sum()
}

/// Path length to the column at `p` through a row reached with `k`.
#[inline(always)]
fn through(k: f64, two_a: [f64; 3], w: f64, x: f64, y: f64, z: f64) -> f64 {
    k + w - (two_a[0] * x + two_a[1] * y + two_a[2] * z)
}

fn doubled(a: &[f32; 3]) -> [f64; 3] {
    a.map(|c| 2.0 * c as f64)
}

/// The scanned row through which the column at `p` has its shortest path. Recomputing it here,
/// for the few columns of the augmenting path, keeps the column scan free of predecessor
/// bookkeeping.
fn predecessor(c: &Columns, rows: &[[f32; 3]], scanned: &[(usize, f64)], p: usize) -> usize {
    let mut best = (f64::INFINITY, scanned[0].0);
    for &(r, k) in scanned {
        let d = through(k, doubled(&rows[r]), c.w[p], c.x[p], c.y[p], c.z[p]);
        if d < best.0 {
            best = (d, r);
        }
    }
    best.1
}

/// One step of a search from row `a`: lowers the path length of every open column through the
/// row (its reduced cost plus `k`) and returns the open column with the shortest path (the
/// first such position, whichever kernel runs, so a show's pairing is the same on every CPU).
fn relax(c: &mut Columns, a: &[f32; 3], k: f64, open: usize) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present (checked above).
        return unsafe { relax_avx2(c, a, k, open) };
    }
    relax_portable(c, a, k, open)
}

/// Lowers the path lengths of positions `from..open` and returns the shortest of them, with its
/// position, keeping the first of equal ones. Also the tail of the AVX2 kernel.
fn relax_tail(c: &mut Columns, two_a: [f64; 3], k: f64, from: usize, open: usize) -> (f64, usize) {
    let mut best = (f64::INFINITY, usize::MAX);
    for p in from..open {
        let r = through(k, two_a, c.w[p], c.x[p], c.y[p], c.z[p]);
        let d = if r < c.dist[p] { r } else { c.dist[p] };
        c.dist[p] = d;
        if d < best.0 {
            best = (d, p);
        }
    }
    best
}

/// The smaller of two (length, position) candidates; the first position of equal lengths.
fn first_shortest(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

/// The portable kernel (CPUs without AVX2).
fn relax_portable(c: &mut Columns, a: &[f32; 3], k: f64, open: usize) -> usize {
    relax_tail(c, doubled(a), k, 0, open).1
}

/// The AVX2 kernel: four columns per instruction, eight per step (two independent minima).
/// Multiplies and adds are separate and in `through`'s order (no FMA), so the path lengths are
/// bit for bit the portable kernel's.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn relax_avx2(c: &mut Columns, a: &[f32; 3], k: f64, open: usize) -> usize {
    use std::arch::x86_64::*;
    const STEP: usize = 8;
    let two_a = doubled(a);
    let (ax, ay, az) = (
        _mm256_set1_pd(two_a[0]),
        _mm256_set1_pd(two_a[1]),
        _mm256_set1_pd(two_a[2]),
    );
    let kk = _mm256_set1_pd(k);
    let mut low = [_mm256_set1_pd(f64::INFINITY); 2];
    let mut at = [_mm256_setzero_pd(); 2];
    let mut index = [
        _mm256_setr_pd(0.0, 1.0, 2.0, 3.0),
        _mm256_setr_pd(4.0, 5.0, 6.0, 7.0),
    ];
    let advance = _mm256_set1_pd(STEP as f64);
    let full = open / STEP * STEP;
    let (x, y, z, w, dist) = (
        c.x.as_ptr(),
        c.y.as_ptr(),
        c.z.as_ptr(),
        c.w.as_ptr(),
        c.dist.as_mut_ptr(),
    );
    let mut p = 0;
    while p < full {
        for h in 0..2 {
            let q = p + 4 * h;
            // SAFETY: q + 4 ≤ full ≤ open ≤ the length of every column array.
            unsafe {
                let t = _mm256_add_pd(
                    _mm256_mul_pd(ax, _mm256_loadu_pd(x.add(q))),
                    _mm256_mul_pd(ay, _mm256_loadu_pd(y.add(q))),
                );
                let t = _mm256_add_pd(t, _mm256_mul_pd(az, _mm256_loadu_pd(z.add(q))));
                let r = _mm256_sub_pd(_mm256_add_pd(kk, _mm256_loadu_pd(w.add(q))), t);
                let d = _mm256_min_pd(r, _mm256_loadu_pd(dist.add(q)));
                _mm256_storeu_pd(dist.add(q), d);
                let better = _mm256_cmp_pd::<_CMP_LT_OQ>(d, low[h]);
                low[h] = _mm256_blendv_pd(low[h], d, better);
                at[h] = _mm256_blendv_pd(at[h], index[h], better);
            }
            index[h] = _mm256_add_pd(index[h], advance);
        }
        p += STEP;
    }
    let mut lows = [0.0f64; STEP];
    let mut ats = [0.0f64; STEP];
    for h in 0..2 {
        // SAFETY: each array holds 8 f64, 4 per half.
        unsafe {
            _mm256_storeu_pd(lows.as_mut_ptr().add(4 * h), low[h]);
            _mm256_storeu_pd(ats.as_mut_ptr().add(4 * h), at[h]);
        }
    }
    let mut best = relax_tail(c, two_a, k, full, open);
    for l in 0..STEP {
        best = first_shortest(best, (lows[l], ats[l] as usize));
    }
    best.1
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
            let got = optimal_assignment(&rows, &cols).unwrap();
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
        let got = optimal_assignment(&pts, &pts).unwrap();
        assert_eq!(got, (0..300).collect::<Vec<_>>());
    }
    /// Optimality certified by the duals (LP duality): every reduced cost c − u − v ≥ 0, the
    /// chosen pairs' are 0, v ≤ 0, and v = 0 at every free column.
    #[test]
    fn large_rectangular_cases_satisfy_the_optimality_certificate() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(11);
        for (n, m) in [(700, 700), (500, 640), (1, 50)] {
            let rows = random_points(&mut rng, n);
            // Clustered columns make many rows want the same ones: long searches.
            let cols: Vec<[f32; 3]> = random_points(&mut rng, m)
                .into_iter()
                .map(|p| p.map(|c| 0.2 * c))
                .collect();
            let (u, place, c) = solve(&rows, &cols);
            let v: Vec<f64> = (0..m)
                .map(|p| {
                    let b = [c.x[p], c.y[p], c.z[p]];
                    b.iter().map(|q| q * q).sum::<f64>() - c.w[p]
                })
                .collect();
            let cost = |i: usize, p: usize| {
                let a = rows[i];
                (a[0] as f64 - c.x[p]).powi(2)
                    + (a[1] as f64 - c.y[p]).powi(2)
                    + (a[2] as f64 - c.z[p]).powi(2)
            };
            let tol = 1e-9;
            for i in 0..n {
                for (p, vp) in v.iter().enumerate() {
                    let reduced = cost(i, p) - u[i] - vp;
                    assert!(reduced > -tol, "({n}, {m}): row {i} column {p}: {reduced}");
                }
                let p = place[i] as usize;
                assert_eq!(c.owner[p] as usize, i);
                assert!((cost(i, p) - u[i] - v[p]).abs() < tol);
            }
            for (p, vp) in v.iter().enumerate() {
                assert!(*vp < tol);
                if c.owner[p] == FREE {
                    assert!(vp.abs() < tol, "free column {p} has v = {vp}");
                }
            }
            let got = optimal_assignment(&rows, &cols).unwrap();
            let mut distinct = got.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), n);
        }
    }

    #[test]
    fn too_few_targets_and_non_finite_points_are_errors() {
        let p = [[0.0f32; 3]; 3];
        assert_eq!(
            optimal_assignment(&p, &p[..2]),
            Err(AssignError::TooFewColumns { rows: 3, cols: 2 })
        );
        let mut q = p;
        q[1][2] = f32::NAN;
        assert_eq!(
            optimal_assignment(&p, &q),
            Err(AssignError::NotFinite {
                which: "target",
                index: 1
            })
        );
        assert_eq!(
            optimal_assignment(&q, &p),
            Err(AssignError::NotFinite {
                which: "drone",
                index: 1
            })
        );
        assert!(optimal_assignment(&[], &p).unwrap().is_empty());
    }
    /// The AVX2 kernel's path lengths and choice are bit for bit the portable kernel's, so a
    /// show pairs its drones the same way on every CPU.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_kernel_agrees_with_the_portable_one_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: only the portable kernel runs");
            return;
        }
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
        for open in [1usize, 7, 8, 9, 64, 203] {
            let cols = random_points(&mut rng, 211);
            let mut c = Columns {
                x: cols.iter().map(|p| p[0] as f64).collect(),
                y: cols.iter().map(|p| p[1] as f64).collect(),
                z: cols.iter().map(|p| p[2] as f64).collect(),
                w: cols
                    .iter()
                    .map(|p| norm2(p) + rng.random::<f64>())
                    .collect(),
                dist: (0..211).map(|_| 1.0 + rng.random::<f64>()).collect(),
                owner: vec![FREE; 211],
                id: (0..211).collect(),
            };
            // Equal minima at two positions: both kernels must pick the first.
            c.dist[open / 2] = -100.0;
            c.dist[open - 1] = -100.0;
            for _ in 0..3 {
                let a = random_points(&mut rng, 1)[0];
                let k = rng.random::<f64>() - 2.0;
                let mut d = c.clone();
                let portable = relax_portable(&mut c, &a, k, open);
                // SAFETY: AVX2 checked above.
                let fast = unsafe { relax_avx2(&mut d, &a, k, open) };
                assert_eq!(portable, fast, "open = {open}");
                let bits = |c: &Columns| c.dist.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&c), bits(&d), "open = {open}");
            }
        }
    }
    /// A square problem solved the other way round (drones packed tight, targets spread out)
    /// gives the same optimum as solving it as posed.
    #[test]
    fn a_transposed_square_problem_reaches_the_same_optimum() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(13);
        let packed: Vec<[f32; 3]> = random_points(&mut rng, 400)
            .into_iter()
            .map(|p| p.map(|c| 0.1 * c))
            .collect();
        let spread = random_points(&mut rng, 400);
        let (_, place, c) = solve(&packed, &spread);
        let posed: Vec<usize> = place.iter().map(|&p| c.id[p as usize] as usize).collect();
        assert!(
            Reduced::new(&spread, &packed).waiting.len()
                < Reduced::new(&packed, &spread).waiting.len(),
            "this case takes the transposed path"
        );
        let got = optimal_assignment(&packed, &spread).unwrap();
        let mut distinct = got.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), 400);
        let (a, b) = (
            assignment_cost(&packed, &spread, &got),
            assignment_cost(&packed, &spread, &posed),
        );
        assert!((a - b).abs() < 1e-9 * b, "{a} against {b}");
    }
    /// Past its budget the solver gives up (`None`); within it, it is the unbounded solver.
    #[test]
    fn a_spent_budget_gives_up_and_a_generous_one_does_not() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(17);
        let rows = random_points(&mut rng, 300);
        let cols: Vec<[f32; 3]> = random_points(&mut rng, 330)
            .into_iter()
            .map(|p| p.map(|c| 0.1 * c))
            .collect();
        assert!(
            !Reduced::new(&rows, &cols).waiting.is_empty(),
            "it needs searches"
        );
        assert_eq!(
            optimal_assignment_within(&rows, &cols, Duration::ZERO),
            Ok(None)
        );
        assert_eq!(
            optimal_assignment_within(&rows, &cols, Duration::from_secs(3600)).unwrap(),
            Some(optimal_assignment(&rows, &cols).unwrap())
        );
    }
}
