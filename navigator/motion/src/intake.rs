//! The intake of the field: the single chokepoint where values no velocity field can produce
//! are caught.
//!
//! A drone whose desired velocity has a NaN, infinite or absurdly large component (beyond
//! [`MAX_FIELD_SPEED`]) gets a zero preferred velocity for that tick (it holds position); the
//! count is flagged in the next state header and reported by the monitor. Nothing non-finite
//! or absurd ever reaches the avoidance stage or a position, whatever a peer publishes.

use genswarms_common::planes::{Planes, PlanesMut};

/// The largest field component the intake takes (metres per unit of flow time). A flow
/// crosses the show volume, tens of metres, in one unit of flow time, so a million is far
/// beyond any field a model computes, and what lies beyond it (1e30 from a corrupted or
/// hostile frame) would throw a drone out of the show in one step without avoidance, or
/// overflow ORCA's arithmetic with it.
pub const MAX_FIELD_SPEED: f32 = 1.0e6;

fn usable(v: f32) -> bool {
    v.abs() <= MAX_FIELD_SPEED // false for NaN
}

/// Copies `field` into `preferred`, replacing every drone with a component that is not
/// finite or beyond [`MAX_FIELD_SPEED`] by zero. Returns the number of drones replaced.
pub fn sanitize(field: Planes<'_>, preferred: PlanesMut<'_>) -> u32 {
    debug_assert_eq!(field.len(), preferred.len());
    let mut quarantined = 0;
    for i in 0..field.len() {
        let (x, y, z) = (field.x[i], field.y[i], field.z[i]);
        if usable(x) && usable(y) && usable(z) {
            preferred.x[i] = x;
            preferred.y[i] = y;
            preferred.z[i] = z;
        } else {
            preferred.x[i] = 0.0;
            preferred.y[i] = 0.0;
            preferred.z[i] = 0.0;
            quarantined += 1;
        }
    }
    quarantined
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_components_zero_the_whole_drone_and_are_counted() {
        let field = [1.0, f32::NAN, 3.0, 4.0, 5.0, f32::INFINITY, 7.0, 8.0, 9.0];
        let mut out = [9.9f32; 9];
        let q = sanitize(
            Planes::new(&field, 3).unwrap(),
            PlanesMut::new(&mut out, 3).unwrap(),
        );
        assert_eq!(q, 2);
        assert_eq!(out, [1.0, 0.0, 0.0, 4.0, 0.0, 0.0, 7.0, 0.0, 0.0]);
        assert!(out.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn absurd_components_are_quarantined_and_the_bound_itself_is_taken() {
        let field = [
            1e30,
            MAX_FIELD_SPEED,
            -2e6,
            0.0,
            -MAX_FIELD_SPEED,
            0.0,
            0.0,
            0.0,
            0.0,
        ];
        let mut out = [9.9f32; 9];
        let q = sanitize(
            Planes::new(&field, 3).unwrap(),
            PlanesMut::new(&mut out, 3).unwrap(),
        );
        assert_eq!(q, 2);
        assert_eq!(
            out,
            [
                0.0,
                MAX_FIELD_SPEED,
                0.0,
                0.0,
                -MAX_FIELD_SPEED,
                0.0,
                0.0,
                0.0,
                0.0
            ]
        );
    }
}
