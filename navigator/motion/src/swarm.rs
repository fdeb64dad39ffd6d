//! The swarm state, struct of arrays, in the layout of a state frame: six planes
//! `x, y, z, vx, vy, vz` of M values (metres; metres per unit flow time), so publishing is a
//! single copy into shared memory.

use genswarms_common::planes::{Planes, PlanesMut};

/// Positions and velocities of all drones.
#[derive(Debug, Clone, PartialEq)]
pub struct Swarm {
    m: usize,
    data: Vec<f32>,
}

impl Swarm {
    /// A swarm at `positions` (3·M planes) with zero velocity (docs/method.md §5.4).
    pub fn new(positions: &[f32]) -> Self {
        debug_assert_eq!(positions.len() % 3, 0);
        let m = positions.len() / 3;
        let mut data = vec![0.0; 6 * m];
        data[..3 * m].copy_from_slice(positions);
        Self { m, data }
    }

    /// Number of drones.
    pub fn len(&self) -> usize {
        self.m
    }

    /// Whether the swarm is empty.
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// All six planes, as published.
    pub fn frame(&self) -> &[f32] {
        &self.data
    }

    /// All six planes, for a fix from outside (the positions the drones report).
    pub fn frame_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Position planes.
    pub fn positions(&self) -> Planes<'_> {
        Planes::new(&self.data[..3 * self.m], self.m).expect("3·M position values")
    }

    /// Velocity planes (the velocities of the last step).
    pub fn velocities(&self) -> Planes<'_> {
        Planes::new(&self.data[3 * self.m..], self.m).expect("3·M velocity values")
    }

    /// Sets the velocities to `velocity` and moves every drone by `dt · velocity` (explicit
    /// Euler, docs/method.md §5.3–5.4).
    pub fn integrate(&mut self, dt: f32, velocity: Planes<'_>) {
        debug_assert_eq!(velocity.len(), self.m);
        let m = self.m;
        let (pos, vel) = self.data.split_at_mut(3 * m);
        let v = PlanesMut::new(vel, m).expect("3·M velocity values");
        v.x.copy_from_slice(velocity.x);
        v.y.copy_from_slice(velocity.y);
        v.z.copy_from_slice(velocity.z);
        for (p, v) in pos
            .chunks_exact_mut(m)
            .zip([velocity.x, velocity.y, velocity.z])
        {
            for (pi, vi) in p.iter_mut().zip(v) {
                *pi += dt * vi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_step_moves_by_dt_times_velocity_and_keeps_it() {
        let mut s = Swarm::new(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let v = [1.0, -1.0, 0.5, 0.0, 2.0, 4.0];
        s.integrate(0.5, Planes::new(&v, 2).unwrap());
        assert_eq!(s.positions().x, &[0.5, 0.5]);
        assert_eq!(s.positions().y, &[2.25, 3.0]);
        assert_eq!(s.positions().z, &[5.0, 7.0]);
        assert_eq!(s.velocities().z, &[2.0, 4.0]);
        assert_eq!(s.frame().len(), 12);
    }
}
