//! ORCA-3D: a faithful, parallel port of RVO2-3D (docs/method.md §6).
//!
//! [`Orca`] owns the spatial index, its worker threads and every scratch buffer, sized once and
//! reused from step to step. A step builds the index over the current positions, then computes
//! each agent's new velocity from the previous step's positions and velocities only, so agents
//! are independent: they are split into fixed chunks of [`CHUNK`] agents that the calling
//! thread and the workers take in turn, and the result is bit-identical for any thread count.
//!
//! The workers are a rayon pool kept for the stage's life: starting a thread every step cost
//! 0.09–0.11 ms on this machine (an empty scope with one spawn), while waking a parked worker
//! costs the caller a signal (the worker still starts 0.06–0.14 ms late); the pool measured
//! 0.85–0.93× the step time at 2048 drones.
//!
//! Units are whatever the caller uses consistently; the navigator works in model units and flow
//! time, as the method does (parameters of `[orca]` in the config).
//!
//! Ported from RVO2-3D, <https://github.com/snape/RVO2-3D> (Copyright 2008 University of North
//! Carolina at Chapel Hill, Apache-2.0; see NOTICE).

pub mod agent;
pub mod grid;
pub mod kdtree;
pub mod lp;
pub mod vec3;

use std::sync::Mutex;

use genswarms_common::config::OrcaConfig;
use genswarms_common::planes::{Planes, PlanesMut};

pub use agent::{AgentParams, Guards};
use grid::Grid;
use kdtree::{KdTree, Neighbor};
use lp::Plane;
use vec3::V3;

/// Agents per work unit. Fixed (never derived from the thread count) so the split, and with it
/// every result, is the same for 1 or N threads.
pub const CHUNK: usize = 128;

/// The spatial index of the neighbour search. Both give the same neighbour sets (the
/// `max_neighbors` nearest within `neighbor_dist`, nearest first); they may order exact ties
/// differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighborIndex {
    /// A uniform grid (faster here; see `benches/orca_step.rs`).
    #[default]
    Grid,
    /// RVO2-3D's k-d tree, for bit-for-bit agreement with the C++ library.
    KdTree,
}

/// Validated ORCA parameters of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrcaParams {
    /// Simulator time step Δ.
    pub time_step: f32,
    /// Neighbour search radius.
    pub neighbor_dist: f32,
    /// Neighbours considered per agent.
    pub max_neighbors: usize,
    /// Time horizon τ.
    pub time_horizon: f32,
    /// Agent radius.
    pub radius: f32,
    /// Speed limit.
    pub max_speed: f32,
    /// Spatial index of the neighbour search.
    pub index: NeighborIndex,
}

impl OrcaParams {
    /// The `[orca]` section of a config, with time step `dt` (1/K in the pipeline); the
    /// search radius is [`OrcaConfig::search_dist`].
    pub fn from_config(orca: &OrcaConfig, dt: f32) -> Self {
        Self {
            time_step: dt,
            neighbor_dist: orca.search_dist(dt),
            max_neighbors: orca.max_neighbors as usize,
            time_horizon: orca.time_horizon,
            radius: orca.radius,
            max_speed: orca.max_speed,
            index: match orca.index {
                genswarms_common::config::NeighborIndexKind::Grid => NeighborIndex::Grid,
                genswarms_common::config::NeighborIndexKind::KdTree => NeighborIndex::KdTree,
            },
        }
    }

    fn agent(&self) -> AgentParams {
        AgentParams {
            time_step: self.time_step,
            time_horizon: self.time_horizon,
            radius: self.radius,
            max_speed: self.max_speed,
        }
    }
}

#[derive(Debug, Default, Clone)]
struct Scratch {
    neighbors: Vec<Neighbor>,
    /// The grid query's candidate keys.
    candidates: Vec<u64>,
    planes: Vec<Plane>,
    projected: Vec<Plane>,
    guards: Guards,
}

/// The ORCA-3D stage: the index, the workers, scratch per thread, and guard counters.
#[derive(Debug)]
pub struct Orca {
    params: OrcaParams,
    /// The `threads - 1` workers beside the calling thread (none for one thread).
    workers: Option<rayon::ThreadPool>,
    tree: KdTree,
    grid: Grid,
    scratch: Vec<Scratch>,
    guards: Guards,
    /// Velocities, preferred velocities and results in tree order.
    vel_t: Vec<V3>,
    pref_t: Vec<V3>,
    out_t: Vec<V3>,
    /// Positions converted from planes ([`Orca::new_velocities_planes`]).
    pos_in: Vec<V3>,
}

impl Orca {
    /// A stage computing on `threads` threads (at least 1): the caller's and `threads - 1`
    /// workers. If the system refuses the workers, the stage warns and computes on the
    /// caller's thread alone, with the same results.
    pub fn new(params: OrcaParams, threads: usize) -> Self {
        let workers = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .thread_name(|i| format!("orca-{i}"))
                    .build()
                    .map_err(|e| log::warn!("ORCA runs on one thread: no worker threads ({e})"))
                    .ok()
            })
            .flatten();
        let threads = workers.as_ref().map_or(1, |w| w.current_num_threads() + 1);
        let scratch = (0..threads)
            .map(|_| Scratch {
                neighbors: Vec::with_capacity(params.max_neighbors),
                candidates: Vec::new(),
                planes: Vec::with_capacity(params.max_neighbors),
                projected: Vec::with_capacity(params.max_neighbors),
                guards: Guards::default(),
            })
            .collect();
        Self {
            params,
            workers,
            tree: KdTree::default(),
            grid: Grid::default(),
            scratch,
            guards: Guards::default(),
            vel_t: Vec::new(),
            pref_t: Vec::new(),
            out_t: Vec::new(),
            pos_in: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &OrcaParams {
        &self.params
    }

    /// Guard hits since the stage was created.
    pub fn guards(&self) -> Guards {
        self.guards
    }

    /// Computes every agent's new velocity into `out` from positions, (previous) velocities and
    /// preferred velocities, all of one length.
    ///
    /// Agents are processed in the index's order, with their inputs gathered into that order, so
    /// consecutive queries touch neighbouring memory; each result is scattered back to its
    /// agent. The order of processing does not change any result.
    pub fn new_velocities(
        &mut self,
        positions: &[V3],
        velocities: &[V3],
        pref: &[V3],
        out: &mut [V3],
    ) {
        let n = positions.len();
        assert!(
            velocities.len() == n && pref.len() == n && out.len() == n,
            "ORCA inputs and output have one entry per agent"
        );
        self.solve(positions, |i| velocities[i], |i| pref[i], |i, v| out[i] = v);
    }

    /// [`new_velocities`](Self::new_velocities) on the planes a frame travels in, in the
    /// caller's units: positions are multiplied by `to_orca.0` and velocities by `to_orca.1`
    /// on their way into the tree-order gather, and results by `from_orca` on their way out,
    /// so the swarm's planes reach ORCA and come back without a copy of their own (the
    /// navigator's metres to model units and back, docs/method.md §5.4). The results are bit
    /// for bit those of converting first.
    pub fn new_velocities_planes(
        &mut self,
        positions: Planes<'_>,
        velocities: Planes<'_>,
        pref: Planes<'_>,
        to_orca: (f32, f32),
        out: PlanesMut<'_>,
        from_orca: f32,
    ) {
        let n = positions.len();
        assert!(
            velocities.len() == n && pref.len() == n && out.len() == n,
            "ORCA inputs and output have one entry per agent"
        );
        let scaled = |p: Planes<'_>, i: usize, f: f32| [p.x[i] * f, p.y[i] * f, p.z[i] * f];
        let (pos_in, vel_in) = to_orca;
        let mut pos = std::mem::take(&mut self.pos_in);
        pos.clear();
        pos.extend((0..n).map(|i| scaled(positions, i, pos_in)));
        let PlanesMut { x, y, z } = out;
        self.solve(
            &pos,
            |i| scaled(velocities, i, vel_in),
            |i| scaled(pref, i, vel_in),
            |i, v| {
                x[i] = v[0] * from_orca;
                y[i] = v[1] * from_orca;
                z[i] = v[2] * from_orca;
            },
        );
        self.pos_in = pos;
    }

    /// The step behind both entry points: index, tree-order gather of `velocity(i)` and
    /// `pref(i)`, the agents in chunks, and `write(i, v)` of every result.
    fn solve(
        &mut self,
        positions: &[V3],
        velocity: impl Fn(usize) -> V3,
        preferred: impl Fn(usize) -> V3,
        mut write: impl FnMut(usize, V3),
    ) {
        let n = positions.len();
        let params = self.params;
        let range_sq = params.neighbor_dist * params.neighbor_dist;
        let (tree, grid) = (&mut self.tree, &mut self.grid);
        match params.index {
            NeighborIndex::Grid => grid.build(positions, params.neighbor_dist),
            NeighborIndex::KdTree => tree.build(positions),
        }
        let (tree, grid) = (&*tree, &*grid);
        let (ids, pos_t) = match params.index {
            NeighborIndex::Grid => (grid.ids(), grid.positions()),
            NeighborIndex::KdTree => (tree.ids(), tree.positions()),
        };
        let query = |slot: usize, s: &mut Scratch| match params.index {
            NeighborIndex::Grid => grid.neighbors_of_slot(
                slot as u32,
                pos_t[slot],
                range_sq,
                params.max_neighbors,
                &mut s.neighbors,
                &mut s.candidates,
            ),
            NeighborIndex::KdTree => tree.neighbors_of_slot(
                slot as u32,
                pos_t[slot],
                range_sq,
                params.max_neighbors,
                &mut s.neighbors,
            ),
        };
        self.vel_t.clear();
        self.vel_t.extend(ids.iter().map(|&i| velocity(i as usize)));
        self.pref_t.clear();
        self.pref_t
            .extend(ids.iter().map(|&i| preferred(i as usize)));
        self.out_t.resize(n, [0.0; 3]);
        let agent = params.agent();
        let (vel_t, pref_t) = (&self.vel_t, &self.pref_t);
        let work = |first: usize, chunk: &mut [V3], s: &mut Scratch| {
            for (k, o) in chunk.iter_mut().enumerate() {
                let slot = first + k;
                query(slot, s);
                *o = agent::new_velocity(
                    ids[slot],
                    pos_t[slot],
                    vel_t[slot],
                    pref_t[slot],
                    &s.neighbors,
                    pos_t,
                    vel_t,
                    ids,
                    &agent,
                    &mut s.planes,
                    &mut s.projected,
                    &mut s.guards,
                );
            }
        };
        let out_t = &mut self.out_t;
        match &self.workers {
            Some(workers) if n > CHUNK => {
                let queue = Mutex::new(out_t.chunks_mut(CHUNK).enumerate());
                let next = || {
                    queue
                        .lock()
                        .expect("no worker panics while holding the queue")
                        .next()
                };
                let (mine, theirs) = self.scratch.split_at_mut(1);
                // In place: the calling thread works too instead of waiting for the pool.
                workers.in_place_scope(|scope| {
                    for s in theirs.iter_mut() {
                        scope.spawn(|_| {
                            while let Some((c, chunk)) = next() {
                                work(c * CHUNK, chunk, s);
                            }
                        });
                    }
                    while let Some((c, chunk)) = next() {
                        work(c * CHUNK, chunk, &mut mine[0]);
                    }
                });
            }
            _ => {
                let s = &mut self.scratch[0];
                for (c, chunk) in out_t.chunks_mut(CHUNK).enumerate() {
                    work(c * CHUNK, chunk, s);
                }
            }
        }
        for (&id, v) in ids.iter().zip(self.out_t.iter()) {
            write(id as usize, *v);
        }
        for s in &mut self.scratch {
            self.guards.add(&s.guards);
            s.guards = Guards::default();
        }
    }
}

/// A complete ORCA simulation (the RVO2-3D simulator's API, all agents at once): positions and
/// velocities persist between steps.
#[derive(Debug)]
pub struct Simulator {
    orca: Orca,
    positions: Vec<V3>,
    velocities: Vec<V3>,
    pref: Vec<V3>,
    next: Vec<V3>,
}

impl Simulator {
    /// Agents at `positions`, all with `initial_velocity`.
    pub fn new(params: OrcaParams, threads: usize, positions: &[V3], initial_velocity: V3) -> Self {
        let n = positions.len();
        Self {
            orca: Orca::new(params, threads),
            positions: positions.to_vec(),
            velocities: vec![initial_velocity; n],
            pref: vec![[0.0; 3]; n],
            next: vec![[0.0; 3]; n],
        }
    }

    /// Number of agents.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Current positions.
    pub fn positions(&self) -> &[V3] {
        &self.positions
    }

    /// Current velocities.
    pub fn velocities(&self) -> &[V3] {
        &self.velocities
    }

    /// Current velocities, to set before a step (a flight that goes on from another).
    pub fn velocities_mut(&mut self) -> &mut [V3] {
        &mut self.velocities
    }

    /// Preferred velocities, to set before a step.
    pub fn pref_velocities_mut(&mut self) -> &mut [V3] {
        &mut self.pref
    }

    /// Guard hits so far.
    pub fn guards(&self) -> Guards {
        self.orca.guards()
    }

    /// One step: new velocities, then v ← v_new, p ← p + Δ·v (`RVOSimulator::doStep`).
    pub fn step(&mut self) {
        self.orca.new_velocities(
            &self.positions,
            &self.velocities,
            &self.pref,
            &mut self.next,
        );
        let dt = self.orca.params.time_step;
        for ((p, v), nv) in self
            .positions
            .iter_mut()
            .zip(&mut self.velocities)
            .zip(&self.next)
        {
            *v = *nv;
            p[0] += v[0] * dt;
            p[1] += v[1] * dt;
            p[2] += v[2] * dt;
        }
    }
}

#[cfg(test)]
mod tests;
