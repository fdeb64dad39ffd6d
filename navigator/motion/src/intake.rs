//! The intake of the field: the single chokepoint where non-finite values are caught.
//!
//! A drone whose desired velocity has a NaN or infinite component gets a zero preferred
//! velocity for that tick (it holds position); the count is flagged in the next state header
//! and reported by the monitor. Nothing non-finite ever reaches the avoidance stage or a
//! position.

use genswarms_common::planes::{Planes, PlanesMut};

/// Copies `field` into `preferred`, replacing every drone with a non-finite component by zero.
/// Returns the number of drones replaced.
pub fn sanitize(field: Planes<'_>, preferred: PlanesMut<'_>) -> u32 {
    debug_assert_eq!(field.len(), preferred.len());
    let mut quarantined = 0;
    for i in 0..field.len() {
        let (x, y, z) = (field.x[i], field.y[i], field.z[i]);
        if x.is_finite() && y.is_finite() && z.is_finite() {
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
}
