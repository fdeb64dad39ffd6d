//! Exact nearest-neighbour distance of every drone, with a uniform grid.
//!
//! Points are counting-sorted into cells of side h (about one point per cell); each point then
//! searches shells of cells at growing Chebyshev distance r and stops once its best distance is
//! at most r·h, the least distance to anything outside the shells searched. The whole frame
//! costs O(M) for evenly spread swarms, and the buffers survive from frame to frame.

use crate::planes::Planes;

/// Reusable grid and buffers for nearest-neighbour queries.
#[derive(Debug, Default, Clone)]
pub struct NearestNeighbours {
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    order: Vec<u32>,
}

impl NearestNeighbours {
    /// Writes into `out[i]` the distance from drone i to its nearest other drone (by subscript,
    /// so coincident drones give 0; docs/method.md §8.4), or `f32::INFINITY` for a lone drone.
    pub fn distances(&mut self, p: Planes<'_>, out: &mut [f32]) {
        let n = p.len();
        debug_assert_eq!(out.len(), n);
        if n < 2 {
            out.fill(f32::INFINITY);
            return;
        }
        let axes = [p.x, p.y, p.z];
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for (k, a) in axes.iter().enumerate() {
            for &v in a.iter() {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        let extent = (0..3).fold(0.0f32, |m, k| m.max(hi[k] - lo[k]));
        let per_axis = (n as f64).cbrt().ceil().max(1.0) as f32;
        let h = if extent > 0.0 { extent / per_axis } else { 1.0 };
        let dims: [usize; 3] =
            std::array::from_fn(|k| (((hi[k] - lo[k]) / h) as usize + 1).min(1 << 10));
        let cell_index = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
        let coord = |i: usize, k: usize| -> usize {
            (((axes[k][i] - lo[k]) / h) as usize).min(dims[k] - 1)
        };
        let cells = dims[0] * dims[1] * dims[2];
        self.cell_of.resize(n, 0);
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for i in 0..n {
            let c = cell_index([coord(i, 0), coord(i, 1), coord(i, 2)]);
            self.cell_of[i] = c as u32;
            self.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let max_r = dims.iter().copied().max().unwrap_or(1);
        for (i, out_i) in out.iter_mut().enumerate() {
            let home = [coord(i, 0), coord(i, 1), coord(i, 2)];
            let (px, py, pz) = (p.x[i], p.y[i], p.z[i]);
            let mut best = f32::INFINITY;
            for r in 0..=max_r {
                let lo_c: [usize; 3] = std::array::from_fn(|k| home[k].saturating_sub(r));
                let hi_c: [usize; 3] = std::array::from_fn(|k| (home[k] + r).min(dims[k] - 1));
                for cz in lo_c[2]..=hi_c[2] {
                    for cy in lo_c[1]..=hi_c[1] {
                        for cx in lo_c[0]..=hi_c[0] {
                            let on_shell = cx.abs_diff(home[0]) == r
                                || cy.abs_diff(home[1]) == r
                                || cz.abs_diff(home[2]) == r;
                            if !on_shell {
                                continue;
                            }
                            let c = cell_index([cx, cy, cz]);
                            let (s, e) =
                                (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                            for &j in &self.order[s..e] {
                                let j = j as usize;
                                if j == i {
                                    continue;
                                }
                                let dx = p.x[j] - px;
                                let dy = p.y[j] - py;
                                let dz = p.z[j] - pz;
                                best = best.min(dx * dx + dy * dy + dz * dz);
                            }
                        }
                    }
                }
                let reach = r as f32 * h;
                if best <= reach * reach {
                    break;
                }
            }
            *out_i = best.sqrt();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn brute(p: Planes<'_>) -> Vec<f32> {
        (0..p.len())
            .map(|i| {
                (0..p.len())
                    .filter(|&j| j != i)
                    .map(|j| {
                        let a = p.point(i);
                        let b = p.point(j);
                        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                            .sqrt()
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    #[test]
    fn grid_agrees_with_brute_force_on_spread_clustered_and_flat_clouds() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(11);
        let mut nn = NearestNeighbours::default();
        for (case, n) in [2usize, 3, 50, 500, 1500].into_iter().enumerate() {
            let mut data = vec![0.0f32; 3 * n];
            for v in data.iter_mut() {
                *v = rng.random::<f32>() * 100.0;
            }
            if case == 3 {
                // a tight cluster plus one far outlier
                for v in data.iter_mut() {
                    *v *= 0.01;
                }
                data[0] = 1e4;
            }
            if case == 4 {
                // a flat sheet (z = 0)
                for v in data[2 * n..].iter_mut() {
                    *v = 0.0;
                }
            }
            let p = Planes::new(&data, n).unwrap();
            let mut out = vec![0.0; n];
            nn.distances(p, &mut out);
            assert_eq!(out, brute(p), "case {case}");
        }
    }

    #[test]
    fn coincident_drones_are_at_distance_zero_and_a_lone_drone_at_infinity() {
        let mut nn = NearestNeighbours::default();
        let data = [1.0, 1.0, 5.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0];
        let mut out = vec![0.0; 3];
        nn.distances(Planes::new(&data, 3).unwrap(), &mut out);
        assert_eq!(out, vec![0.0, 0.0, 4.0]);
        let mut one = vec![0.0; 1];
        nn.distances(Planes::new(&[0.0, 0.0, 0.0], 1).unwrap(), &mut one);
        assert_eq!(one[0], f32::INFINITY);
    }
}
