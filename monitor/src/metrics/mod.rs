//! The live monitor's per-tick record ([`tick`]). The metrics themselves are defined once, in
//! `genswarms_common::metrics`, for the live monitor and `monitor report` alike.

pub mod tick;

pub use genswarms_common::nearest::NearestNeighbours;
pub use tick::{TickMetrics, frame_metrics};
