//! The generator's one extension point: a source of velocity fields.
//!
//! The node hands every received state to a [`VelocityField`] and publishes what it writes.
//! Positions and velocities are in the show frame (metres, Z up; velocities in metres per unit
//! of flow time), whatever space the source computes in.

use genswarms_common::config::ShowConfig;
use genswarms_common::planes::{Planes, PlanesMut};

use crate::Result;

/// A velocity field over the swarm, evaluated tick by tick (closed loop: always at the
/// positions the navigator actually reached).
pub trait VelocityField {
    /// Short name for logs and summaries.
    fn name(&self) -> &'static str;

    /// Prepares episode `episode` (seeded by `seed`) from the drones' initial positions.
    fn begin_episode(
        &mut self,
        config: &ShowConfig,
        episode: u64,
        seed: u64,
        initial: Planes<'_>,
    ) -> Result<()>;

    /// Writes the desired velocity of every drone at flow time `t` for `positions` into `out`.
    fn field(&mut self, t: f32, positions: Planes<'_>, out: PlanesMut<'_>);
}
