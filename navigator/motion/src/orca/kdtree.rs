//! The agent k-d tree of RVO2-3D (`src/KdTree.cc`), rebuilt every step.
//!
//! Nodes live in one array of 2n − 1 entries; a node with more than [`MAX_LEAF_SIZE`] agents
//! splits at the midpoint of its box along its widest axis (ties favour the later axis), the
//! agent array being partitioned in place with two pointers. The query visits the nearer child
//! first (the right one on a tie) and keeps the `max_neighbors` nearest agents within the
//! neighbour distance, nearest first, ties in insertion order (docs/method.md §6.2).
//!
//! Differences from the C++ that do not change results: agents are referenced by index, and
//! their positions are copied into tree order so a query reads memory sequentially.
//!
//! Ported from RVO2-3D (Copyright 2008 University of North Carolina at Chapel Hill,
//! Apache-2.0; see NOTICE).

use super::vec3::V3;

/// Largest number of agents in a leaf.
pub const MAX_LEAF_SIZE: usize = 10;

#[derive(Debug, Clone, Copy, Default)]
struct Node {
    begin: u32,
    end: u32,
    left: u32,
    right: u32,
    min: V3,
    max: V3,
}

/// The tree and its buffers; capacity survives from step to step.
#[derive(Debug, Default, Clone)]
pub struct KdTree {
    nodes: Vec<Node>,
    /// Agent ids in tree order.
    order: Vec<u32>,
    /// Positions in tree order (a copy, for locality).
    pos: Vec<V3>,
    /// Tree slot of each agent id (the inverse of `order`).
    slot_of: Vec<u32>,
}

/// A neighbour found by a query: squared distance and its tree slot (see [`KdTree::ids`]).
pub type Neighbor = (f32, u32);

impl KdTree {
    /// Rebuilds the tree over `positions` (agent i at `positions[i]`).
    pub fn build(&mut self, positions: &[V3]) {
        let n = positions.len();
        self.order.clear();
        self.order.extend(0..n as u32);
        self.pos.clear();
        self.pos.extend_from_slice(positions);
        self.nodes.clear();
        if n == 0 {
            return;
        }
        self.nodes.resize(2 * n - 1, Node::default());
        self.build_node(0, n, 0);
        self.slot_of.resize(n, 0);
        for (slot, &id) in self.order.iter().enumerate() {
            self.slot_of[id as usize] = slot as u32;
        }
    }

    /// Agent ids in tree order: slot k holds agent `ids()[k]`.
    pub fn ids(&self) -> &[u32] {
        &self.order
    }

    /// Positions in tree order.
    pub fn positions(&self) -> &[V3] {
        &self.pos
    }

    fn build_node(&mut self, begin: usize, end: usize, node: usize) {
        let mut min = self.pos[begin];
        let mut max = self.pos[begin];
        for p in &self.pos[begin + 1..end] {
            for ((lo, hi), v) in min.iter_mut().zip(max.iter_mut()).zip(p) {
                *hi = hi.max(*v);
                *lo = lo.min(*v);
            }
        }
        self.nodes[node].begin = begin as u32;
        self.nodes[node].end = end as u32;
        self.nodes[node].min = min;
        self.nodes[node].max = max;
        if end - begin <= MAX_LEAF_SIZE {
            return;
        }
        let ext = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
        let coord = if ext[0] > ext[1] && ext[0] > ext[2] {
            0
        } else if ext[1] > ext[2] {
            1
        } else {
            2
        };
        let split = 0.5 * (max[coord] + min[coord]);
        let (mut left, mut right) = (begin, end);
        while left < right {
            while left < right && self.pos[left][coord] < split {
                left += 1;
            }
            while right > left && self.pos[right - 1][coord] >= split {
                right -= 1;
            }
            if left < right {
                self.pos.swap(left, right - 1);
                self.order.swap(left, right - 1);
                left += 1;
                right -= 1;
            }
        }
        let mut left_size = left - begin;
        if left_size == 0 {
            left_size += 1;
            left += 1;
        }
        let l = node + 1;
        let r = node + 2 * left_size;
        self.nodes[node].left = l as u32;
        self.nodes[node].right = r as u32;
        self.build_node(begin, left, l);
        self.build_node(left, end, r);
    }

    /// Fills `out` with the up to `max_neighbors` nearest agents to agent `me` (at `p`) whose
    /// squared distance is below `range_sq`, nearest first, as (squared distance, agent id).
    pub fn neighbors(
        &self,
        me: u32,
        p: V3,
        range_sq: f32,
        max_neighbors: usize,
        out: &mut Vec<Neighbor>,
    ) {
        let slot = self.slot_of.get(me as usize).copied().unwrap_or(u32::MAX);
        self.neighbors_of_slot(slot, p, range_sq, max_neighbors, out);
        for n in out.iter_mut() {
            n.1 = self.order[n.1 as usize];
        }
    }

    /// As [`Self::neighbors`] for the agent in tree slot `me` (skipped), returning tree slots.
    pub fn neighbors_of_slot(
        &self,
        me: u32,
        p: V3,
        range_sq: f32,
        max_neighbors: usize,
        out: &mut Vec<Neighbor>,
    ) {
        out.clear();
        if self.nodes.is_empty() || max_neighbors == 0 {
            return;
        }
        let mut range_sq = range_sq;
        self.query(me, p, &mut range_sq, max_neighbors, out, 0);
    }

    #[inline]
    fn box_dist_sq(&self, node: usize, p: V3) -> f32 {
        let n = &self.nodes[node];
        let below = |k: usize| (n.min[k] - p[k]).max(0.0);
        let above = |k: usize| (p[k] - n.max[k]).max(0.0);
        let (x0, x1, y0, y1, z0, z1) = (below(0), above(0), below(1), above(1), below(2), above(2));
        // Same terms, same order as KdTree.cc (min side, then max side, per axis).
        x0 * x0 + x1 * x1 + y0 * y0 + y1 * y1 + z0 * z0 + z1 * z1
    }

    fn query(
        &self,
        me: u32,
        p: V3,
        range_sq: &mut f32,
        max_neighbors: usize,
        out: &mut Vec<Neighbor>,
        node: usize,
    ) {
        let n = self.nodes[node];
        if (n.end - n.begin) as usize <= MAX_LEAF_SIZE {
            let (b, e) = (n.begin as usize, n.end as usize);
            offer(&self.pos[b..e], b, me, p, max_neighbors, range_sq, out);
            return;
        }
        let (l, r) = (n.left as usize, n.right as usize);
        let dl = self.box_dist_sq(l, p);
        let dr = self.box_dist_sq(r, p);
        if dl < dr {
            if dl < *range_sq {
                self.query(me, p, range_sq, max_neighbors, out, l);
                if dr < *range_sq {
                    self.query(me, p, range_sq, max_neighbors, out, r);
                }
            }
        } else if dr < *range_sq {
            self.query(me, p, range_sq, max_neighbors, out, r);
            if dl < *range_sq {
                self.query(me, p, range_sq, max_neighbors, out, l);
            }
        }
    }
}

/// Offers the agents in slots `start..start + pos.len()` (positions `pos`) to the neighbour list
/// of the agent in slot `me` at `p` (`Agent::insertAgentNeighbor` for each, in slot order).
#[inline]
pub(crate) fn offer(
    pos: &[V3],
    start: usize,
    me: u32,
    p: V3,
    max_neighbors: usize,
    range_sq: &mut f32,
    out: &mut Vec<Neighbor>,
) {
    for (k, q) in pos.iter().enumerate() {
        let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
        let dist_sq = dx * dx + dy * dy + dz * dz;
        let slot = (start + k) as u32;
        if dist_sq < *range_sq && slot != me {
            insert_neighbor(out, max_neighbors, (dist_sq, slot), range_sq);
        }
    }
}

/// `Agent::insertAgentNeighbor`: append while not full, insertion-sort toward the front while
/// strictly nearer, and shrink the range to the farthest kept once full.
#[inline]
fn insert_neighbor(out: &mut Vec<Neighbor>, max: usize, item: Neighbor, range_sq: &mut f32) {
    if out.len() < max {
        out.push(item);
    }
    let mut i = out.len() - 1;
    while i != 0 && item.0 < out[i - 1].0 {
        out[i] = out[i - 1];
        i -= 1;
    }
    out[i] = item;
    if out.len() == max {
        *range_sq = out[out.len() - 1].0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn queries_return_the_exact_k_nearest_within_range_nearest_first() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
        let pts: Vec<V3> = (0..700)
            .map(|_| {
                [
                    rng.random::<f32>() * 10.0,
                    rng.random::<f32>() * 10.0,
                    rng.random::<f32>() * 2.0,
                ]
            })
            .collect();
        let mut tree = KdTree::default();
        tree.build(&pts);
        let mut out = Vec::new();
        for (i, &p) in pts.iter().enumerate() {
            tree.neighbors(i as u32, p, 1.5 * 1.5, 7, &mut out);
            let mut brute: Vec<Neighbor> = pts
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(j, q)| {
                    let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2], j as u32)
                })
                .filter(|&(d, _)| d < 1.5 * 1.5)
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0));
            brute.truncate(7);
            let got: Vec<f32> = out.iter().map(|n| n.0).collect();
            let want: Vec<f32> = brute.iter().map(|n| n.0).collect();
            assert_eq!(got, want, "agent {i}");
        }
    }

    #[test]
    fn identical_positions_and_tiny_swarms_build() {
        let mut tree = KdTree::default();
        tree.build(&[[1.0, 1.0, 1.0]; 40]);
        let mut out = Vec::new();
        tree.neighbors(3, [1.0, 1.0, 1.0], 1.0, 5, &mut out);
        assert_eq!(out.len(), 5);
        assert!(out.iter().all(|n| n.0 == 0.0 && n.1 != 3));
        tree.build(&[]);
        tree.neighbors(0, [0.0; 3], 1.0, 5, &mut out);
        assert!(out.is_empty());
    }
}
