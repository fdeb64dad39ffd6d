//! The linear programs of RVO2-3D (`src/Agent.cc`: linearProgram1–4): find the velocity closest
//! to the preferred one that satisfies every ORCA half-space and the speed limit, or, when none
//! does, the one that least violates the worst of them (docs/method.md §6.4).
//!
//! Ported from RVO2-3D (Copyright 2008 University of North Carolina at Chapel Hill,
//! Apache-2.0; see NOTICE).

use super::vec3::{V3, abs_sq, add, cross, dot, normalize, scale, sub};

/// ε of RVO2-3D, compared against squared quantities.
pub const EPSILON: f32 = 0.00001;

/// A half-space of allowed velocities: `(v − point) · normal ≥ 0`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Plane {
    /// A point on the boundary.
    pub point: V3,
    /// Unit normal, pointing into the allowed side.
    pub normal: V3,
}

#[derive(Debug, Clone, Copy)]
struct Line {
    direction: V3,
    point: V3,
}

fn linear_program1(
    planes: &[Plane],
    plane_no: usize,
    line: &Line,
    radius: f32,
    opt: V3,
    direction_opt: bool,
    result: &mut V3,
) -> bool {
    let dot_product = dot(line.point, line.direction);
    let discriminant = dot_product * dot_product + radius * radius - abs_sq(line.point);
    if discriminant < 0.0 {
        // The speed sphere fully invalidates the line.
        return false;
    }
    let sqrt_disc = discriminant.sqrt();
    let mut t_left = -dot_product - sqrt_disc;
    let mut t_right = -dot_product + sqrt_disc;
    for plane in &planes[..plane_no] {
        let numerator = dot(sub(plane.point, line.point), plane.normal);
        let denominator = dot(line.direction, plane.normal);
        if denominator * denominator <= EPSILON {
            // The line is (almost) parallel to this plane.
            if numerator > 0.0 {
                return false;
            }
            continue;
        }
        let t = numerator / denominator;
        if denominator >= 0.0 {
            t_left = t_left.max(t);
        } else {
            t_right = t_right.min(t);
        }
        if t_left > t_right {
            return false;
        }
    }
    if direction_opt {
        if dot(opt, line.direction) > 0.0 {
            *result = add(line.point, scale(t_right, line.direction));
        } else {
            *result = add(line.point, scale(t_left, line.direction));
        }
    } else {
        let t = dot(line.direction, sub(opt, line.point));
        *result = if t < t_left {
            add(line.point, scale(t_left, line.direction))
        } else if t > t_right {
            add(line.point, scale(t_right, line.direction))
        } else {
            add(line.point, scale(t, line.direction))
        };
    }
    true
}

fn linear_program2(
    planes: &[Plane],
    plane_no: usize,
    radius: f32,
    opt: V3,
    direction_opt: bool,
    result: &mut V3,
) -> bool {
    let plane = planes[plane_no];
    let plane_dist = dot(plane.point, plane.normal);
    let plane_dist_sq = plane_dist * plane_dist;
    let radius_sq = radius * radius;
    if plane_dist_sq > radius_sq {
        // The speed sphere fully invalidates this plane.
        return false;
    }
    let plane_radius_sq = radius_sq - plane_dist_sq;
    let plane_center = scale(plane_dist, plane.normal);
    if direction_opt {
        let plane_opt = sub(opt, scale(dot(opt, plane.normal), plane.normal));
        let plane_opt_len_sq = abs_sq(plane_opt);
        if plane_opt_len_sq <= EPSILON {
            *result = plane_center;
        } else {
            *result = add(
                plane_center,
                scale((plane_radius_sq / plane_opt_len_sq).sqrt(), plane_opt),
            );
        }
    } else {
        *result = add(
            opt,
            scale(dot(sub(plane.point, opt), plane.normal), plane.normal),
        );
        if abs_sq(*result) > radius_sq {
            let plane_result = sub(*result, plane_center);
            let plane_result_len_sq = abs_sq(plane_result);
            *result = add(
                plane_center,
                scale((plane_radius_sq / plane_result_len_sq).sqrt(), plane_result),
            );
        }
    }
    for i in 0..plane_no {
        let pi = planes[i];
        if dot(pi.normal, sub(pi.point, *result)) > 0.0 {
            // The result violates plane i: solve on the line where planes i and plane_no meet.
            let cross_product = cross(pi.normal, plane.normal);
            if abs_sq(cross_product) <= EPSILON {
                // (Almost) parallel: plane i fully invalidates plane_no.
                return false;
            }
            let direction = normalize(cross_product);
            let line_normal = cross(direction, plane.normal);
            let point = add(
                plane.point,
                scale(
                    dot(sub(pi.point, plane.point), pi.normal) / dot(line_normal, pi.normal),
                    line_normal,
                ),
            );
            let line = Line { direction, point };
            if !linear_program1(planes, i, &line, radius, opt, direction_opt, result) {
                return false;
            }
        }
    }
    true
}

/// Solves the 3-D program; returns the index of the plane it failed on, or the number of
/// planes on success.
pub fn linear_program3(
    planes: &[Plane],
    radius: f32,
    opt: V3,
    direction_opt: bool,
    result: &mut V3,
) -> usize {
    if direction_opt {
        // `opt` is a unit direction here.
        *result = scale(radius, opt);
    } else if abs_sq(opt) > radius * radius {
        *result = scale(radius, normalize(opt));
    } else {
        *result = opt;
    }
    for i in 0..planes.len() {
        let p = planes[i];
        if dot(p.normal, sub(p.point, *result)) > 0.0 {
            let saved = *result;
            if !linear_program2(planes, i, radius, opt, direction_opt, result) {
                *result = saved;
                return i;
            }
        }
    }
    planes.len()
}

/// The infeasible case: minimise the largest penetration of planes `begin..` (LP4).
/// `projected` is scratch, reused between calls.
pub fn linear_program4(
    planes: &[Plane],
    begin: usize,
    radius: f32,
    result: &mut V3,
    projected: &mut Vec<Plane>,
) {
    let mut distance = 0.0f32;
    for i in begin..planes.len() {
        let pi = planes[i];
        if dot(pi.normal, sub(pi.point, *result)) > distance {
            projected.clear();
            for pj in &planes[..i] {
                let cross_product = cross(pj.normal, pi.normal);
                let point = if abs_sq(cross_product) <= EPSILON {
                    // Planes i and j are (almost) parallel.
                    if dot(pi.normal, pj.normal) > 0.0 {
                        continue; // same direction
                    }
                    scale(0.5, add(pi.point, pj.point))
                } else {
                    let line_normal = cross(cross_product, pi.normal);
                    add(
                        pi.point,
                        scale(
                            dot(sub(pj.point, pi.point), pj.normal) / dot(line_normal, pj.normal),
                            line_normal,
                        ),
                    )
                };
                projected.push(Plane {
                    point,
                    normal: normalize(sub(pj.normal, pi.normal)),
                });
            }
            let saved = *result;
            if linear_program3(projected, radius, pi.normal, true, result) < projected.len() {
                // In principle impossible (the result is feasible by construction): a rounding
                // failure, so keep the previous result.
                *result = saved;
            }
            distance = dot(pi.normal, sub(pi.point, *result));
        }
    }
}
