//! A uniform-grid neighbour index: the same neighbour sets as RVO2-3D's k-d tree (the
//! `max_neighbors` nearest within the neighbour distance, nearest first; only ties may order
//! differently), found faster on this project's swarms.
//!
//! The cell side is the neighbour distance divided by 1–4, chosen from how crowded the
//! neighbour-distance cells are, so sparse swarms scan few cells and dense ones few agents.
//! A query scans rings of cells at growing Chebyshev distance r around the agent's cell and stops
//! as soon as its k-th nearest is within r cell sides (nothing farther can beat it) or the rings
//! cover the neighbour distance. Agents are stored in cell order, positions copied alongside.

use super::kdtree::{Neighbor, offer};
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
    reach: usize,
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
        self.reach = (neighbor_dist / h).ceil() as usize;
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
        std::array::from_fn(|k| {
            (((p[k] - self.lo[k]) * self.inv_h).max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    #[inline]
    fn cell_index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Offers the agents of cells `first..=last` (consecutive in slot order) to `out`.
    #[allow(clippy::too_many_arguments)] // the query's state, passed down one level
    #[inline]
    fn scan(
        &self,
        first: usize,
        last: usize,
        me: u32,
        p: V3,
        max_neighbors: usize,
        range_sq: &mut f32,
        out: &mut Vec<Neighbor>,
    ) {
        let (s, e) = (
            self.cell_start[first] as usize,
            self.cell_start[last + 1] as usize,
        );
        offer(&self.pos[s..e], s, me, p, max_neighbors, range_sq, out);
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
    /// `range_sq`, nearest first, as (squared distance, slot).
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
        let mut range_sq = range_sq;
        let home = self.coords(p);
        for r in 0..=self.reach {
            let lo: [usize; 3] = std::array::from_fn(|k| home[k].saturating_sub(r));
            let hi: [usize; 3] = std::array::from_fn(|k| (home[k] + r).min(self.dims[k] - 1));
            for cz in lo[2]..=hi[2] {
                let on_z = cz.abs_diff(home[2]) == r;
                for cy in lo[1]..=hi[1] {
                    let row = (cz * self.dims[1] + cy) * self.dims[0];
                    if on_z || cy.abs_diff(home[1]) == r {
                        // The whole row is on the ring: its cells' agents are one slot range.
                        self.scan(
                            row + lo[0],
                            row + hi[0],
                            me,
                            p,
                            max_neighbors,
                            &mut range_sq,
                            out,
                        );
                    } else {
                        // Only the row's two end cells are on the ring.
                        if home[0] >= r {
                            let c = row + home[0] - r;
                            self.scan(c, c, me, p, max_neighbors, &mut range_sq, out);
                        }
                        if r > 0 && home[0] + r < self.dims[0] {
                            let c = row + home[0] + r;
                            self.scan(c, c, me, p, max_neighbors, &mut range_sq, out);
                        }
                    }
                }
            }
            // Everything beyond ring r is at least r cell sides away.
            let reach = r as f32 * self.h;
            if out.len() == max_neighbors && range_sq <= reach * reach {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orca::kdtree::KdTree;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn grid_finds_the_same_neighbours_as_the_k_d_tree() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(21);
        for (n, spread) in [(300usize, 30.0f32), (2000, 15.0), (1500, 300.0)] {
            let pts: Vec<V3> = (0..n)
                .map(|_| {
                    [
                        rng.random::<f32>() * spread,
                        rng.random::<f32>() * spread,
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
