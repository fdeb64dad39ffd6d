//! Recording to MCAP: the embedded schemas and the writer that turns frames into Foxglove
//! messages.

pub mod concat;
pub mod mcap_sink;
pub mod schemas;

pub use mcap_sink::{Recorder, Topic};
