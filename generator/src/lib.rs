//! The generator process: it turns the swarm state it receives into a velocity field, and its
//! binary also launches whole shows.
//!
//! - [`field`]: the [`field::VelocityField`] trait, the one place a new field plugs in;
//! - [`network`]: the Gen-Swarms field, the trained network [`model`] (fitted by [`train`]);
//! - [`target`]: the conditional flow-matching field toward a known formation;
//! - [`shapes`]: the built-in formations (drone-to-target pairing is `genswarms_common::assign`);
//! - [`node`]: the iceoryx2 loop (state in, field out, lockstep);
//! - [`show`]: the launcher that runs monitor, navigator and generator as child processes;
//! - [`tables`]: `generator tables`, the paper's tables through that launcher.
//!
//! ```no_run
//! use genswarms_common::{config::ShowConfig, ipc::IpcSettings};
//! use genswarms_generator::{node, target::TargetField};
//! let config = ShowConfig::default();
//! let source = TargetField::from_config(&config).expect("a valid target");
//! let ipc = IpcSettings::new("demo", None).expect("a valid run id");
//! node::run(&ipc, &config, Box::new(source)).expect("the show ran");
//! ```

pub mod data;
pub mod evaluate;
pub mod field;
pub mod model;
pub mod network;
pub mod node;
pub mod shapes;
pub mod show;
pub mod tables;
pub mod target;
pub mod train;

/// Errors of the generator library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A shared-crate error (config, files, iceoryx2).
    #[error(transparent)]
    Common(#[from] genswarms_common::Error),
    /// A handshake error.
    #[error(transparent)]
    Session(#[from] genswarms_common::session::SessionError),
    /// A model file.
    #[error(transparent)]
    Weights(#[from] model::weights::WeightsError),
    /// A training run.
    #[error(transparent)]
    Train(#[from] train::TrainError),
    /// A category the loaded model does not serve; lists the ones it does.
    #[error("field.category = {name}: not a category this model serves (it serves: {served})")]
    Category {
        /// The name asked for.
        name: String,
        /// The model's categories, comma-separated.
        served: String,
    },
    /// The live view's address is taken or not an address.
    #[error(
        "the live view cannot listen on {addr} ({why}); --live HOST:PORT for another address, \
         --no-live for none"
    )]
    LiveAddress {
        /// The address.
        addr: String,
        /// Why not.
        why: String,
    },
    /// A live cue was refused, or not answered.
    #[error("{0}")]
    Cue(String),
    /// An output file could not be written.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        message: String,
    },
}

impl genswarms_common::cli::Classify for Error {
    fn is_bad_input(&self) -> bool {
        match self {
            Error::Common(e) => e.is_bad_input(),
            Error::Session(e) => e.is_bad_input(),
            Error::Weights(_) => true,
            Error::Train(e) => !matches!(e, train::TrainError::Io { .. }),
            Error::Category { .. } | Error::LiveAddress { .. } => true,
            Error::Cue(_) | Error::Output { .. } => false,
        }
    }
}

/// Result alias of the generator library.
pub type Result<T> = std::result::Result<T, Error>;
