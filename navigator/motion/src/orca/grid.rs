//! A uniform-grid neighbour index: the same neighbour sets as RVO2-3D's k-d tree (the
//! `max_neighbors` nearest within the neighbour distance, nearest first; only exact ties may
//! differ), found faster on this project's swarms.
//!
//! The cell side is the neighbour distance divided by 1–4, chosen from how crowded the
//! neighbour-distance cells are, so sparse swarms scan few cells and dense ones few agents.
//! A query first gathers the 3×3×3 block around the agent's cell. Where cells are as large as
//! the range, that is all; otherwise its k-th nearest bounds the range, and only the cells
//! overlapping the box p ± that distance that the block missed are gathered next. Candidates are collected without branches (16 at a time with AVX-512 where
//! the CPU has it, 0.86–0.96× the scalar step here, the same bits) and the k nearest selected
//! at the end, instead of RVO2-3D's insertion sort deciding per candidate (most are not kept).
//! Agents are stored in cell order, positions copied alongside.

use super::kdtree::Neighbor;
use super::vec3::V3;

/// Largest grid, in cells per agent (the cell side grows if the swarm is spread out).
const MAX_CELLS_PER_AGENT: usize = 32;

/// The crowding (agent-weighted mean count of a neighbour-distance cell) from which cells are
/// made finer than the neighbour distance.
const CROWD_FOR_FINER_CELLS: f64 = 20.0;

/// The grid and its buffers; capacity survives from step to step.
#[derive(Debug, Default, Clone)]
pub struct Grid {
    h: f32,
    inv_h: f32,
    lo: V3,
    dims: [usize; 3],
    cell_start: Vec<u32>,
    cell_of: Vec<u32>,
    order: Vec<u32>,
    pos: Vec<V3>,
    /// The positions again as coordinate arrays, for the AVX-512 gather.
    xyz: [Vec<f32>; 3],
    /// Whether queries gather with AVX-512 (detected at build; same results as scalar).
    avx512: bool,
    /// Fill cursors of the build, kept for their capacity.
    fill: Vec<u32>,
}

impl Grid {
    /// Rebuilds the grid over `positions` for queries within `neighbor_dist`.
    pub fn build(&mut self, positions: &[V3], neighbor_dist: f32) {
        let n = positions.len();
        self.order.clear();
        self.pos.clear();
        self.avx512 = avx512_available();
        if n == 0 {
            self.cell_start.clear();
            return;
        }
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // In f64: two drones at ±3·10³⁸ span more than an f32 holds.
        let ext: [f64; 3] = std::array::from_fn(|k| hi[k] as f64 - lo[k] as f64);
        // Crowding: the agent-weighted mean count of a neighbour-distance cell, Σc²/N.
        let crowd = {
            let volume: f64 = ext.iter().map(|&e| e.max(neighbor_dist as f64)).product();
            let h0 = neighbor_dist.max((volume / (MAX_CELLS_PER_AGENT * n) as f64).cbrt() as f32);
            let (d0, h0) = cells_of(ext, h0, MAX_CELLS_PER_AGENT * n.max(64));
            self.cell_start.clear();
            self.cell_start.resize(d0[0] * d0[1] * d0[2], 0);
            for p in positions {
                let c: [usize; 3] =
                    std::array::from_fn(|k| (((p[k] - lo[k]) / h0) as usize).min(d0[k] - 1));
                self.cell_start[(c[2] * d0[1] + c[1]) * d0[0] + c[0]] += 1;
            }
            self.cell_start
                .iter()
                .map(|&c| (c as f64).powi(2))
                .sum::<f64>()
                / n as f64
        };
        // Cells of the full neighbour distance need no second pass (the block holds the whole
        // range), which keeps them the fastest up to a crowding of about 20 (measured at
        // 10 000 drones: 0.88–0.95× the step of the cube-root rule alone, which split there).
        let split = if crowd < CROWD_FOR_FINER_CELLS {
            1
        } else {
            (crowd / 3.0).cbrt().round().clamp(1.0, 4.0) as usize
        };
        let (dims, h) = cells_of(
            ext,
            neighbor_dist / split as f32,
            MAX_CELLS_PER_AGENT * n.max(64),
        );
        self.h = h;
        self.inv_h = 1.0 / h;
        self.lo = lo;
        self.dims = dims;
        let cells = dims[0] * dims[1] * dims[2];
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        self.cell_of.resize(n, 0);
        for (i, p) in positions.iter().enumerate() {
            let c = self.cell_index(self.coords(*p));
            self.cell_of[i] = c as u32;
            self.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.resize(n, 0);
        self.pos.resize(n, [0.0; 3]);
        // Fill by counting: agents keep their id order within a cell.
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start[..cells]);
        for (i, p) in positions.iter().enumerate() {
            let c = self.cell_of[i] as usize;
            let slot = self.fill[c] as usize;
            self.order[slot] = i as u32;
            self.pos[slot] = *p;
            self.fill[c] += 1;
        }
        // Only the AVX-512 gather reads the coordinate arrays.
        for (k, xs) in self.xyz.iter_mut().enumerate().filter(|_| self.avx512) {
            xs.clear();
            xs.extend(self.pos.iter().map(|p| p[k]));
        }
    }

    #[inline]
    fn coords(&self, p: V3) -> [usize; 3] {
        std::array::from_fn(|k| self.coord(p[k], k))
    }

    #[inline]
    fn cell_index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// The cell coordinate of `x` along axis `k`, clamped to the grid.
    #[inline]
    fn coord(&self, x: f32, k: usize) -> usize {
        (((x - self.lo[k]) * self.inv_h).max(0.0) as usize).min(self.dims[k] - 1)
    }

    /// Appends the agents of cells `first..=last` (consecutive in slot order) that are within
    /// `range_sq` of `p`, other than `me`, to `found[..*n]` as [`key`]s.
    /// Branch-free: every agent is written, and `n` only advances past the ones that qualify.
    #[allow(clippy::too_many_arguments)] // the query's state, passed down one level
    #[inline]
    fn gather(
        &self,
        first: usize,
        last: usize,
        me: u32,
        p: V3,
        range_sq: f32,
        found: &mut Vec<u64>,
        n: &mut usize,
    ) {
        let (s, e) = (
            self.cell_start[first] as usize,
            self.cell_start[last + 1] as usize,
        );
        if found.len() < *n + (e - s) {
            found.resize(*n + (e - s), 0);
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: AVX-512F was detected at build; `found` holds n + (e − s) keys and
            // `xyz` every slot below e.
            *n = unsafe { gather_avx512(&self.xyz, s, e, me, p, range_sq, found, *n) };
            return;
        }
        let mut c = *n;
        for (k, q) in self.pos[s..e].iter().enumerate() {
            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            let dist_sq = dx * dx + dy * dy + dz * dz;
            let slot = (s + k) as u32;
            found[c] = key(dist_sq, slot);
            c += usize::from((dist_sq < range_sq) & (slot != me));
        }
        *n = c;
    }

    /// Agent ids in grid order: slot k holds agent `ids()[k]`.
    pub fn ids(&self) -> &[u32] {
        &self.order
    }

    /// Positions in grid order.
    pub fn positions(&self) -> &[V3] {
        &self.pos
    }

    /// The up to `max_neighbors` nearest agents to the agent in slot `me` (skipped) within
    /// `range_sq`, nearest first (exact ties by slot), as (squared distance, slot).
    /// `found` is the candidate scratch; its capacity grows to the largest candidate count seen.
    ///
    /// Two passes: the block of cells around the agent's own, whose k-th nearest (if it has
    /// k) bounds the range; then the cells overlapping the box p ± √range that the block
    /// missed — every agent within the range lies in them. The second is skipped when the
    /// box for the whole range lies inside the block.
    pub fn neighbors_of_slot(
        &self,
        me: u32,
        p: V3,
        range_sq: f32,
        max_neighbors: usize,
        out: &mut Vec<Neighbor>,
        found: &mut Vec<u64>,
    ) {
        out.clear();
        if self.pos.is_empty() || max_neighbors == 0 {
            return;
        }
        let mut n = 0;
        let home = self.coords(p);
        let blo: [usize; 3] = std::array::from_fn(|k| home[k].saturating_sub(1));
        let bhi: [usize; 3] = std::array::from_fn(|k| (home[k] + 1).min(self.dims[k] - 1));
        for cz in blo[2]..=bhi[2] {
            for cy in blo[1]..=bhi[1] {
                let row = self.cell_index([0, cy, cz]);
                self.gather(row + blo[0], row + bhi[0], me, p, range_sq, found, &mut n);
            }
        }
        // The box p ± r, widened by a margin for the rounding of p ± r and of the cell
        // coordinates.
        let cells_of_box = |r: f32| -> ([usize; 3], [usize; 3]) {
            let margin = |k: usize| r * 1e-4 + 1e-6 * (p[k].abs() + self.lo[k].abs() + self.h);
            (
                std::array::from_fn(|k| self.coord(p[k] - r - margin(k), k)),
                std::array::from_fn(|k| self.coord(p[k] + r + margin(k), k)),
            )
        };
        let (mut xlo, mut xhi) = cells_of_box(range_sq.sqrt());
        let in_block = (0..3).all(|k| xlo[k] >= blo[k] && xhi[k] <= bhi[k]);
        // Unless the block already holds every agent within range (cells as large as it).
        if !in_block {
            let mut range_sq = range_sq;
            if n >= max_neighbors {
                n = keep_nearest(&mut found[..n], max_neighbors);
                let farthest = found[..n].iter().fold(0, |m, &x| m.max(x));
                range_sq = dist_sq_of(farthest);
                (xlo, xhi) = cells_of_box(range_sq.sqrt());
            }
            for cz in xlo[2]..=xhi[2] {
                let z_in_block = (blo[2]..=bhi[2]).contains(&cz);
                for cy in xlo[1]..=xhi[1] {
                    let row = self.cell_index([0, cy, cz]);
                    if z_in_block && (blo[1]..=bhi[1]).contains(&cy) {
                        // The row crosses the block: only its parts either side.
                        if xlo[0] < blo[0] {
                            let last = row + blo[0] - 1;
                            self.gather(row + xlo[0], last, me, p, range_sq, found, &mut n);
                        }
                        if xhi[0] > bhi[0] {
                            let first = row + bhi[0] + 1;
                            self.gather(first, row + xhi[0], me, p, range_sq, found, &mut n);
                        }
                    } else {
                        self.gather(row + xlo[0], row + xhi[0], me, p, range_sq, found, &mut n);
                    }
                }
            }
        }
        let kept = keep_nearest(&mut found[..n], max_neighbors);
        found[..kept].sort_unstable();
        out.extend(found[..kept].iter().map(|&k| (dist_sq_of(k), k as u32)));
    }
}

/// A candidate as one integer that orders nearest first, exact ties by slot: kept distances
/// are finite and non-negative, so their bits order as the floats do (3–7% of a whole step
/// faster than comparing the pair).
#[inline]
/// The grid's cells along each axis for extents `ext` and a cell side of at least `h`, and that
/// side: `h` grows by half until the cells number at most `cap`. Counted in f64, so a swarm
/// spread over 10²⁰ m gets a coarse grid instead of an overflowing cell count (before, it
/// panicked: `ext / h as usize` saturated and the + 1 wrapped).
fn cells_of(ext: [f64; 3], mut h: f32, cap: usize) -> ([usize; 3], f32) {
    loop {
        let along: [f64; 3] = std::array::from_fn(|k| (ext[k] / h as f64).floor() + 1.0);
        if along.iter().product::<f64>() <= cap as f64 {
            return (std::array::from_fn(|k| along[k] as usize), h);
        }
        h *= 1.5;
    }
}

fn key(dist_sq: f32, slot: u32) -> u64 {
    (u64::from(dist_sq.to_bits()) << 32) | u64::from(slot)
}

/// The squared distance a [`key`] holds.
#[inline]
fn dist_sq_of(key: u64) -> f32 {
    f32::from_bits((key >> 32) as u32)
}

/// Moves the `k` nearest of `found` to its front (unordered) and returns how many that is.
#[inline]
fn keep_nearest(found: &mut [u64], k: usize) -> usize {
    if found.len() > k {
        found.select_nth_unstable(k - 1);
    }
    found.len().min(k)
}

fn avx512_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`Grid::gather`] on slots `s..e`, 16 at a time: the same squared distances (the same
/// operations in the same order, no fused multiply-add), the qualifying keys compress-stored
/// to `found[n..]`. Returns the new count.
///
/// # Safety
/// AVX-512F must be available, `xyz[k].len() ≥ e`, and `found.len() ≥ n + (e − s)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)] // Grid::gather's state
unsafe fn gather_avx512(
    xyz: &[Vec<f32>; 3],
    s: usize,
    e: usize,
    me: u32,
    p: V3,
    range_sq: f32,
    found: &mut [u64],
    mut n: usize,
) -> usize {
    use std::arch::x86_64::*;
    debug_assert!(xyz.iter().all(|c| c.len() >= e) && found.len() >= n + (e - s));
    let (px, py, pz) = (
        _mm512_set1_ps(p[0]),
        _mm512_set1_ps(p[1]),
        _mm512_set1_ps(p[2]),
    );
    let r2 = _mm512_set1_ps(range_sq);
    let me = _mm512_set1_epi32(me as i32);
    let lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut j = s;
    while j < e {
        let left = e - j;
        let valid: __mmask16 = if left >= 16 { 0xFFFF } else { (1 << left) - 1 };
        // SAFETY: only the valid lanes, slots j.. below e, are read.
        let (x, y, z) = unsafe {
            (
                _mm512_maskz_loadu_ps(valid, xyz[0].as_ptr().add(j)),
                _mm512_maskz_loadu_ps(valid, xyz[1].as_ptr().add(j)),
                _mm512_maskz_loadu_ps(valid, xyz[2].as_ptr().add(j)),
            )
        };
        let (dx, dy, dz) = (
            _mm512_sub_ps(px, x),
            _mm512_sub_ps(py, y),
            _mm512_sub_ps(pz, z),
        );
        let dist_sq = _mm512_add_ps(
            _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
            _mm512_mul_ps(dz, dz),
        );
        let slots = _mm512_add_epi32(_mm512_set1_epi32(j as i32), lane);
        let keep = valid
            & _mm512_cmp_ps_mask::<_CMP_LT_OQ>(dist_sq, r2)
            & _mm512_cmpneq_epi32_mask(slots, me);
        let bits = _mm512_castps_si512(dist_sq);
        for half in 0..2 {
            let (d, sl) = if half == 0 {
                (_mm512_castsi512_si256(bits), _mm512_castsi512_si256(slots))
            } else {
                (
                    _mm512_extracti64x4_epi64::<1>(bits),
                    _mm512_extracti64x4_epi64::<1>(slots),
                )
            };
            let keys = _mm512_or_si512(
                _mm512_slli_epi64::<32>(_mm512_cvtepu32_epi64(d)),
                _mm512_cvtepu32_epi64(sl),
            );
            let m = (keep >> (8 * half)) as u8;
            // SAFETY: at most (e − s) keys are stored in all, within found[n..n + (e − s)].
            unsafe { _mm512_mask_compressstoreu_epi64(found.as_mut_ptr().add(n).cast(), m, keys) };
            n += m.count_ones() as usize;
        }
        j += 16;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orca::kdtree::KdTree;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn grid_finds_the_same_neighbours_as_the_k_d_tree() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(21);
        // Dense, sparse, and far from the origin (where the box bounds round the most).
        for (n, spread, offset) in [
            (300usize, 30.0f32, 0.0f32),
            (2000, 15.0, 0.0),
            (1500, 300.0, 0.0),
            (1000, 20.0, 5000.0),
        ] {
            let pts: Vec<V3> = (0..n)
                .map(|_| {
                    [
                        offset + rng.random::<f32>() * spread,
                        -offset + rng.random::<f32>() * spread,
                        rng.random::<f32>() * spread * 0.3,
                    ]
                })
                .collect();
            let mut tree = KdTree::default();
            tree.build(&pts);
            let mut grid = Grid::default();
            grid.build(&pts, 5.0);
            let simd = grid.avx512;
            let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
            let mut candidates = Vec::new();
            for slot in 0..n {
                let id = grid.ids()[slot];
                let p = grid.positions()[slot];
                grid.neighbors_of_slot(slot as u32, p, 25.0, 10, &mut a, &mut candidates);
                tree.neighbors(id, p, 25.0, 10, &mut b);
                let ga: Vec<(f32, u32)> = a
                    .iter()
                    .map(|&(d, s)| (d, grid.ids()[s as usize]))
                    .collect();
                assert_eq!(ga, b, "n {n}, agent {id}");
                // The scalar gather gives the same bits as the AVX-512 one (where it ran).
                grid.avx512 = false;
                grid.neighbors_of_slot(slot as u32, p, 25.0, 10, &mut c, &mut candidates);
                grid.avx512 = simd;
                assert_eq!(a, c, "n {n}, agent {id}: scalar and AVX-512 gathers");
            }
        }
    }

    #[test]
    fn a_swarm_spread_to_the_ends_of_f32_gets_a_coarse_grid_and_still_finds_its_pairs() {
        // Two close pairs at ±10²⁰ and one lone drone at f32's end: the extent overflowed the
        // cell count (a panic in debug builds, a wrapped index in release).
        for far in [1e20f32, 1e30, f32::MAX] {
            let pts: Vec<V3> = vec![
                [far, 0.0, 0.0],
                [far, 0.5, 0.0],
                [-far, 0.0, 0.0],
                [-far, 0.0, 0.5],
                [0.0, 0.0, far],
            ];
            let mut grid = Grid::default();
            grid.build(&pts, 5.0);
            let (mut found, mut candidates) = (Vec::new(), Vec::new());
            let mut pairs = Vec::new();
            for slot in 0..pts.len() {
                let p = grid.positions()[slot];
                grid.neighbors_of_slot(slot as u32, p, 25.0, 10, &mut found, &mut candidates);
                let id = grid.ids()[slot];
                for &(_, s) in &found {
                    pairs.push((
                        id.min(grid.ids()[s as usize]),
                        id.max(grid.ids()[s as usize]),
                    ));
                }
            }
            pairs.sort();
            pairs.dedup();
            assert_eq!(pairs, vec![(0, 1), (2, 3)], "at {far}");
        }
    }
}
