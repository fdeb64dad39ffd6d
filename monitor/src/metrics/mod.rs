//! The paper's metrics (method-spec §8): per-frame collisions and speeds ([`tick`]), trajectory
//! smoothness and energy ([`smoothness`]), and set-level shape quality ([`quality`]).

pub mod quality;
pub mod smoothness;
pub mod tick;

pub use genswarms_common::nearest::NearestNeighbours;
pub use tick::{TickMetrics, frame_metrics};
