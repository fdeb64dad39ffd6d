//! The paper's metrics, defined once for the live monitor and the offline report
//! (docs/method.md §8): per-frame collisions and speeds ([`frame`]), trajectory smoothness and
//! energy ([`smoothness`]), and set-level shape quality ([`quality`]).

pub mod frame;
pub mod quality;
pub mod smoothness;
