//! Integration tests: the real binaries as separate processes over real iceoryx2.
//!
//! - `pipeline`: a full show, bit-identical to an in-process computation, read back by two
//!   independent MCAP readers;
//! - `faults`: bad input, config mismatches, signals and killed processes;
//! - `data`: the dataset and import commands, read back with numpy;
//! - `model`: the bundled Gen-Swarms model driving a show.

mod data;
mod faults;
mod model;
mod pipeline;
