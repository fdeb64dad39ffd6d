//! A uniform-grid neighbour index: the same neighbour sets as RVO2-3D's k-d tree (the
//! `max_neighbors` nearest within the neighbour distance, nearest first; only exact ties may
//! differ), found faster on this project's swarms.
//!
//! The cell side is the neighbour distance divided by 1–4, chosen from how crowded the
//! neighbour-distance cells are, so sparse swarms scan few cells and dense ones few agents.
//! A query first gathers the 3×3×3 block around the agent's cell; its k-th nearest bounds the
//! range, and only the cells overlapping the box p ± that distance that the block missed are
//! gathered next. Candidates are collected without branches and the k nearest selected at the
//! end, instead of RVO2-3D's insertion sort deciding per candidate (most are not kept). Agents
//! are stored in cell order, positions copied alongside.

use super::kdtree::Neighbor;
use super::vec3::V3;

/// Largest grid, in cells per agent (the cell side grows if the swarm is spread out).
const MAX_CELLS_PER_AGENT: usize = 32;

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
    /// Fill cursors of the build, kept for their capacity.
    fill: Vec<u32>,
}

impl Grid {
    /// Rebuilds the grid over `positions` for queries within `neighbor_dist`.
    pub fn build(&mut self, positions: &[V3], neighbor_dist: f32) {
        let n = positions.len();
        self.order.clear();
        self.pos.clear();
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
        let ext = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        // Crowding: the agent-weighted mean count of a neighbour-distance cell, Σc²/N.
        let crowd = {
            let volume: f64 = ext.iter().map(|&e| e.max(neighbor_dist) as f64).product();
            let h0 = neighbor_dist.max((volume / (MAX_CELLS_PER_AGENT * n) as f64).cbrt() as f32);
            let d0: [usize; 3] = std::array::from_fn(|k| (ext[k] / h0) as usize + 1);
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
        let split = (crowd / 3.0).cbrt().round().clamp(1.0, 4.0) as usize;
        let mut h = neighbor_dist / split as f32;
        let mut dims: [usize; 3];
        loop {
            dims = std::array::from_fn(|k| (ext[k] / h) as usize + 1);
            if dims[0] * dims[1] * dims[2] <= MAX_CELLS_PER_AGENT * n.max(64) {
                break;
            }
            h *= 1.5;
        }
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
    /// `range_sq` of `p`, other than `me`, to `found[..*n]`. Branch-free: every agent is
    /// written, and `n` only advances past the ones that qualify.
    #[allow(clippy::too_many_arguments)] // the query's state, passed down one level
    #[inline]
    fn gather(
        &self,
        first: usize,
        last: usize,
        me: u32,
        p: V3,
        range_sq: f32,
        found: &mut Vec<Neighbor>,
        n: &mut usize,
    ) {
        let (s, e) = (
            self.cell_start[first] as usize,
            self.cell_start[last + 1] as usize,
        );
        if found.len() < *n + (e - s) {
            found.resize(*n + (e - s), (0.0, 0));
        }
        let mut c = *n;
        for (k, q) in self.pos[s..e].iter().enumerate() {
            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            let dist_sq = dx * dx + dy * dy + dz * dz;
            let slot = (s + k) as u32;
            found[c] = (dist_sq, slot);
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
    /// `range_sq`, nearest first (exact ties by slot), as (squared distance, slot). `out` is
    /// also the candidate buffer, so its capacity grows to the largest candidate count seen.
    ///
    /// Two passes: the block of cells around the agent's own, whose k-th nearest (if it has
    /// k) bounds the range; then the cells overlapping the box p ± √range that the block
    /// missed — every agent within the range lies in them.
    pub fn neighbors_of_slot(
        &self,
        me: u32,
        p: V3,
        range_sq: f32,
        max_neighbors: usize,
        out: &mut Vec<Neighbor>,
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
                self.gather(row + blo[0], row + bhi[0], me, p, range_sq, out, &mut n);
            }
        }
        let mut range_sq = range_sq;
        if n >= max_neighbors {
            n = keep_nearest(&mut out[..n], max_neighbors);
            range_sq = out[..n].iter().fold(0.0f32, |m, x| m.max(x.0));
        }
        // The box, widened by a margin for the rounding of p ± r and of the cell coordinates.
        let r = range_sq.sqrt();
        let margin = |k: usize| r * 1e-4 + 1e-6 * (p[k].abs() + self.lo[k].abs() + self.h);
        let xlo: [usize; 3] = std::array::from_fn(|k| self.coord(p[k] - r - margin(k), k));
        let xhi: [usize; 3] = std::array::from_fn(|k| self.coord(p[k] + r + margin(k), k));
        for cz in xlo[2]..=xhi[2] {
            let z_in_block = (blo[2]..=bhi[2]).contains(&cz);
            for cy in xlo[1]..=xhi[1] {
                let row = self.cell_index([0, cy, cz]);
                if z_in_block && (blo[1]..=bhi[1]).contains(&cy) {
                    // The row crosses the block: only its parts either side.
                    if xlo[0] < blo[0] {
                        let last = row + blo[0] - 1;
                        self.gather(row + xlo[0], last, me, p, range_sq, out, &mut n);
                    }
                    if xhi[0] > bhi[0] {
                        let first = row + bhi[0] + 1;
                        self.gather(first, row + xhi[0], me, p, range_sq, out, &mut n);
                    }
                } else {
                    self.gather(row + xlo[0], row + xhi[0], me, p, range_sq, out, &mut n);
                }
            }
        }
        let kept = keep_nearest(&mut out[..n], max_neighbors);
        out.truncate(kept);
        out.sort_unstable_by_key(nearest_first);
    }
}

/// Nearest first, exact ties by slot, as one integer: gathered distances are finite and
/// non-negative, so their bits order as the floats do (3–7% of a whole step faster than
/// comparing the pair).
#[inline]
fn nearest_first(a: &Neighbor) -> u64 {
    (u64::from(a.0.to_bits()) << 32) | u64::from(a.1)
}

/// Moves the `k` nearest of `found` to its front (unordered) and returns how many that is.
#[inline]
fn keep_nearest(found: &mut [Neighbor], k: usize) -> usize {
    if found.len() > k {
        found.select_nth_unstable_by_key(k - 1, nearest_first);
    }
    found.len().min(k)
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
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for slot in 0..n {
                let id = grid.ids()[slot];
                let p = grid.positions()[slot];
                grid.neighbors_of_slot(slot as u32, p, 25.0, 10, &mut a);
                tree.neighbors(id, p, 25.0, 10, &mut b);
                let ga: Vec<(f32, u32)> = a
                    .iter()
                    .map(|&(d, s)| (d, grid.ids()[s as usize]))
                    .collect();
                assert_eq!(ga, b, "n {n}, agent {id}");
            }
        }
    }
}
