//! The navigator process: it owns the drones. Each tick it publishes the swarm state, takes the
//! generator's field for exactly that state as the preferred velocities, passes them through
//! the avoidance stage and integrates. The maths of a tick is `genswarms_motion`; this crate
//! is the node that drives episodes over iceoryx2 ([`node`]).
//!
//! ```no_run
//! use genswarms_common::{config::ShowConfig, ipc::IpcSettings};
//! let config = ShowConfig::default();
//! let ipc = IpcSettings::new("demo", None).expect("a valid run id");
//! let report = genswarms_navigator::node::run(&ipc, &config).expect("the show ran");
//! println!("{} ticks", report.ticks);
//! ```

pub mod fleet;
pub mod node;
pub mod simfleet;

/// Errors of the navigator library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The generator stopped sending fields.
    #[error(
        "no field from the generator for tick {tick} of episode {episode} for {waited_ms} ms \
         (ipc.peer_timeout_ms): it stopped or died"
    )]
    GeneratorSilent {
        /// Episode.
        episode: u64,
        /// Tick.
        tick: u32,
        /// How long we waited.
        waited_ms: u64,
    },
    /// The generator said goodbye in the middle of an episode.
    #[error("the generator left during tick {tick} of episode {episode}")]
    GeneratorLeft {
        /// Episode.
        episode: u64,
        /// Tick.
        tick: u32,
    },
    /// A shared-crate error (config, files, iceoryx2).
    #[error(transparent)]
    Common(#[from] genswarms_common::Error),
    /// A handshake error.
    #[error(transparent)]
    Session(#[from] genswarms_common::session::SessionError),
}

impl genswarms_common::cli::Classify for Error {
    fn is_bad_input(&self) -> bool {
        match self {
            Error::Common(e) => e.is_bad_input(),
            Error::Session(e) => e.is_bad_input(),
            _ => false,
        }
    }
}

/// Result alias of the navigator library.
pub type Result<T> = std::result::Result<T, Error>;
