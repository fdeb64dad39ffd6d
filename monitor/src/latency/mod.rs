//! Where a tick's time goes: the stages of a show (docs/realtime.md, "Latency"), measured
//! from the stamps every frame carries, live (`/swarm/latency`, about once a second) and from
//! recordings (`monitor latency`).
//!
//! - [`stamps`]: the raw stamps of a frame, as recorded in `/swarm/metrics`;
//! - [`stages`]: the stages, and the collector that checks a frame's stamps and turns them into
//!   samples;
//! - [`hist`]: the per-stage histograms and their percentiles;
//! - [`live`]: the monitor's running windows;
//! - [`process`]: each process's CPU time and memory;
//! - [`report`]: `monitor latency`, its tables and figures.

mod figures;
mod gather;
pub mod hist;
pub mod live;
pub mod process;
pub mod report;
pub mod stages;
pub mod stamps;
