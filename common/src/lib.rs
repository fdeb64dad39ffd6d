//! Everything the three genswarms processes must agree on: the messages they exchange over
//! iceoryx2 ([`msg`], [`planes`]), where those messages travel ([`topic`], [`ipc`]), how they
//! start an episode and notice a lost peer ([`session`], [`liveness`]), the show configuration
//! every process validates and hashes ([`config`]), the shared episode definition
//! ([`episode`]) and the point files users hand in ([`points`]); the geometry more than one
//! process needs: drone-to-point pairing ([`assign`]), nearest neighbours ([`nearest`]) and the
//! goal-directed velocity ([`approach`]); and what every crate measures and reports alike:
//! the paper's methods ([`method`]), its metrics ([`metrics`]), the report's schema
//! ([`report`]), statistics ([`stats`]), thread counts ([`threads`]), progress lines
//! ([`progress`]) and, with the `figures` feature, the figures' font and colours (`figures`).
//!
//! Only this crate names a service, lays out a payload or defines a default, so a change to the
//! protocol is a change here and nowhere else.
//!
//! ```no_run
//! use genswarms_common::{config::ShowConfig, ipc::IpcSettings, topic::{FrameTopic, Topics}};
//! let config = ShowConfig::default();
//! config.validate().expect("the paper profile is valid");
//! let ipc = IpcSettings::new("demo", None).expect("a valid run id");
//! let node = ipc.create_node("navigator").expect("iceoryx2 node");
//! let topics = Topics::new(&ipc);
//! let state = topics.open_frames(&node, FrameTopic::State, &config.ipc).expect("state service");
//! ```

pub mod approach;
pub mod assign;
pub mod cli;
pub mod clock;
pub mod config;
pub mod cue;
pub mod episode;
pub mod error;
#[cfg(feature = "figures")]
pub mod figures;
pub mod ipc;
pub mod liveness;
pub mod method;
pub mod metrics;
pub mod msg;
pub mod nearest;
pub mod planes;
pub mod points;
pub mod progress;
pub mod refusals;
pub mod report;
pub mod session;
pub mod stats;
pub mod threads;
pub mod topic;
pub mod usage;

pub use error::{Error, Result};
