//! One agent's new velocity (`Agent::computeNewVelocity` of RVO2-3D): an ORCA half-space per
//! neighbour (docs/method.md §6.3), then the linear programs.
//!
//! The only intended deviations from RVO2-3D are the guards for degenerate input, each counted:
//! - a zero-length w (two agents at the same position with the same velocity, or a cone-side
//!   construction that degenerates) would divide by zero: a reciprocal unit normal is used
//!   instead, pointing away from the other agent, or, for two agents at one point, along the
//!   difference of directions fixed per agent id ([`spread_direction`]), so that a crowd at one
//!   point spreads out (with one fixed ±x for every pair, as before, the constraints of a
//!   middle agent contradicted each other and half of four coincident drones stayed fused);
//! - a cone discriminant b² − ac that rounding makes negative is clamped to 0 (the C++ takes a
//!   square root of it and produces NaN);
//! - a non-finite preferred velocity is replaced by zero (the navigator's intake already does
//!   this; the guard keeps the library safe on its own).
//!
//! Ported from RVO2-3D (Copyright 2008 University of North Carolina at Chapel Hill,
//! Apache-2.0; see NOTICE).

use super::kdtree::Neighbor;
use super::lp::{Plane, linear_program3, linear_program4};
use super::vec3::{V3, abs, abs_sq, add, cross, dot, scale, sub};

/// Agent parameters of a step (all agents share them, as `addAgent` copies the defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentParams {
    /// Simulator time step Δ.
    pub time_step: f32,
    /// Time horizon τ.
    pub time_horizon: f32,
    /// Agent radius (the combined radius is twice this).
    pub radius: f32,
    /// Speed limit.
    pub max_speed: f32,
}

/// Guard hits of one computation (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Guards {
    /// Zero-length normals replaced.
    pub zero_normal: u64,
    /// Negative discriminants clamped.
    pub negative_discriminant: u64,
    /// Non-finite preferred velocities replaced.
    pub nonfinite_pref: u64,
}

impl Guards {
    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &Guards) {
        self.zero_normal += other.zero_normal;
        self.negative_discriminant += other.negative_discriminant;
        self.nonfinite_pref += other.nonfinite_pref;
    }
}

/// A unit direction fixed per agent id, different for different ids: the R2 low-discrepancy
/// sequence mapped onto the sphere, so any crowd of ids points every way.
pub fn spread_direction(id: u32) -> V3 {
    let k = f64::from(id);
    let u = (0.5 + k * 0.754_877_666_246_692_8).fract();
    let v = (0.5 + k * 0.569_840_290_998_053_2).fract();
    let z = 2.0 * u - 1.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let theta = std::f64::consts::TAU * v;
    [(r * theta.cos()) as f32, (r * theta.sin()) as f32, z as f32]
}

#[inline]
fn unit(w: V3, len: f32) -> Option<V3> {
    (len > 0.0 && len.is_finite()).then(|| {
        let inv = 1.0 / len;
        [w[0] * inv, w[1] * inv, w[2] * inv]
    })
}

/// `w` made unit, or, when it has no length, a normal that `other` computes negated: away from
/// the other agent (`relative_position` points to it), or for two at one point along
/// `spread_direction(me) − spread_direction(other)`.
#[inline]
fn unit_or_fallback(
    w: V3,
    len: f32,
    relative_position: V3,
    (me, other): (u32, u32),
    guards: &mut Guards,
) -> V3 {
    if let Some(n) = unit(w, len) {
        return n;
    }
    guards.zero_normal += 1;
    let away = scale(-1.0, relative_position);
    if let Some(n) = unit(away, abs(away)) {
        return n;
    }
    let apart = sub(spread_direction(me), spread_direction(other));
    unit(apart, abs(apart)).unwrap_or(if me < other {
        [1.0, 0.0, 0.0]
    } else {
        [-1.0, 0.0, 0.0]
    })
}

/// Computes agent `me`'s new velocity from its neighbours (nearest first). A neighbour's
/// `.1` indexes `positions` and `velocities`, and `ids` maps it to its agent id (for the
/// reciprocal fallback normal). `planes` and `projected` are scratch buffers.
#[allow(clippy::too_many_arguments)] // mirrors computeNewVelocity's inputs one to one
pub fn new_velocity(
    me: u32,
    position: V3,
    velocity: V3,
    pref: V3,
    neighbors: &[Neighbor],
    positions: &[V3],
    velocities: &[V3],
    ids: &[u32],
    params: &AgentParams,
    planes: &mut Vec<Plane>,
    projected: &mut Vec<Plane>,
    guards: &mut Guards,
) -> V3 {
    planes.clear();
    let inv_time_horizon = 1.0 / params.time_horizon;
    let combined_radius = params.radius + params.radius;
    let combined_radius_sq = combined_radius * combined_radius;
    for &(_, slot) in neighbors {
        let other_pos = positions[slot as usize];
        let other_vel = velocities[slot as usize];
        let j = ids[slot as usize];
        let relative_position = sub(other_pos, position);
        let relative_velocity = sub(velocity, other_vel);
        let dist_sq = abs_sq(relative_position);
        let normal;
        let u;
        if dist_sq > combined_radius_sq {
            // No collision.
            let w = sub(
                relative_velocity,
                scale(inv_time_horizon, relative_position),
            );
            let w_len_sq = abs_sq(w);
            let dot_product = dot(w, relative_position);
            if dot_product < 0.0 && dot_product * dot_product > combined_radius_sq * w_len_sq {
                // Project on the cut-off sphere.
                let w_len = w_len_sq.sqrt();
                normal = unit_or_fallback(w, w_len, relative_position, (me, j), guards);
                u = scale(combined_radius * inv_time_horizon - w_len, normal);
            } else {
                // Project on the cone.
                let a = dist_sq;
                let b = dot(relative_position, relative_velocity);
                let c = abs_sq(relative_velocity)
                    - abs_sq(cross(relative_position, relative_velocity))
                        / (dist_sq - combined_radius_sq);
                let mut disc = b * b - a * c;
                if disc < 0.0 {
                    guards.negative_discriminant += 1;
                    disc = 0.0;
                }
                let t = (b + disc.sqrt()) / a;
                let ww = sub(relative_velocity, scale(t, relative_position));
                let ww_len = abs(ww);
                normal = unit_or_fallback(ww, ww_len, relative_position, (me, j), guards);
                u = scale(combined_radius * t - ww_len, normal);
            }
        } else {
            // Collision: resolve within one time step.
            let inv_time_step = 1.0 / params.time_step;
            let w = sub(relative_velocity, scale(inv_time_step, relative_position));
            let w_len = abs(w);
            normal = unit_or_fallback(w, w_len, relative_position, (me, j), guards);
            u = scale(combined_radius * inv_time_step - w_len, normal);
        }
        planes.push(Plane {
            point: add(velocity, scale(0.5, u)),
            normal,
        });
    }
    let pref = if pref.iter().all(|v| v.is_finite()) {
        pref
    } else {
        guards.nonfinite_pref += 1;
        [0.0; 3]
    };
    let mut result = [0.0f32; 3];
    let fail = linear_program3(planes, params.max_speed, pref, false, &mut result);
    if fail < planes.len() {
        linear_program4(planes, fail, params.max_speed, &mut result, projected);
    }
    result
}
