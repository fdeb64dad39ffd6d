//! Live safety metrics of one frame: nearest-neighbour distances, the collision share at κ,
//! and speed statistics (method-spec §8.4).

pub mod tick;

pub use genswarms_common::nearest::NearestNeighbours;
pub use tick::{TickMetrics, frame_metrics};
