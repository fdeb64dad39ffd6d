//! Integration tests: the real binaries as separate processes over real iceoryx2.
//!
//! - `pipeline`: a full show, bit-identical to an in-process computation, read back by two
//!   independent MCAP readers;
//! - `faults`: bad input, config mismatches, signals and killed processes;
//! - `data`: the dataset and import commands, read back with numpy;
//! - `degenerate`: the smallest swarms and shows, drones at one point, meaningless settings;
//! - `model`: the bundled Gen-Swarms and diffusion models driving shows;
//! - `eval`: `generator tables`, the paper's tables through the pipeline, and its resumption;
//! - `transition`: transition mode's flights between episodes, recorded bit for bit;
//! - `latency`: `monitor latency` on synthetic stamps and on shows with a stalled generator;
//! - `realtime`: realtime shows: the clock, a killed or stalled generator, a killed monitor;
//! - `soak`: CI's 60-second run of `scripts/soak.sh`;
//! - `live`: the live view watched by an independent Foxglove client, and live cues;
//! - `fleet`: the MAVLink fleet link heard by an independent pymavlink receiver;
//! - `hostile`: a hostile peer on a run's shared memory, refused by kind.

mod data;
mod degenerate;
mod eval;
mod faults;
mod fleet;
mod hostile;
mod latency;
mod live;
mod model;
mod pipeline;
mod realtime;
mod soak;
mod transition;
