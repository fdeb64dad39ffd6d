//! The monitor process: it watches the swarm without ever slowing it, computes live safety
//! metrics and records everything to an MCAP file that Foxglove opens.
//!
//! - [`node`]: the iceoryx2 side (copy frames out of shared memory, count losses);
//! - [`worker`]: the worker thread (metrics, recording, episode summaries);
//! - [`metrics`]: nearest-neighbour distances, collision share, speeds;
//! - [`record`]: the MCAP writer and its embedded schemas;
//! - [`report`]: `monitor report`, the paper's metrics and figures from recordings;
//! - [`view`]: the live view, the recording's channels over the Foxglove WebSocket protocol;
//! - [`latency`]: where a tick's time goes, live (`/swarm/latency`) and `monitor latency`;
//! - [`export`]: `monitor export`, a recorded episode as a Skybrush `.skyc` show and a
//!   Blender CSV archive, timed to and checked against real-show limits;
//!
//! ```no_run
//! use genswarms_common::{config::ShowConfig, ipc::IpcSettings};
//! use genswarms_monitor::node::{MonitorOptions, run};
//! let opts = MonitorOptions {
//!     mcap: "out/show.mcap".into(),
//!     frame_period_ns: 100_000_000,
//!     summary: None,
//!     live: None,
//! };
//! let ipc = IpcSettings::new("demo", None).expect("a valid run id");
//! let summary = run(&ipc, &ShowConfig::default(), &opts).expect("the run was recorded");
//! println!("{} episodes", summary.episodes.len());
//! ```

pub mod export;
pub mod latency;
pub mod metrics;
pub mod node;
pub mod record;
pub mod report;
pub mod view;
pub mod worker;

/// Errors of the monitor library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Writing the recording failed.
    #[error(transparent)]
    Record(#[from] record::mcap_sink::RecordError),
    /// The worker thread panicked.
    #[error("the monitor's worker thread panicked")]
    WorkerPanicked,
    /// A shared-crate error.
    #[error(transparent)]
    Common(#[from] genswarms_common::Error),
    /// A handshake error.
    #[error(transparent)]
    Session(#[from] genswarms_common::session::SessionError),
    /// `monitor report` failed (a recording, the reference set, a figure, an output file).
    #[error(transparent)]
    Report(#[from] report::ReportError),
    /// `monitor export` failed (a recording, an option, a flight, an output file).
    #[error(transparent)]
    Export(#[from] export::ExportError),
    /// The live view could not start (its address is taken).
    #[error(transparent)]
    View(#[from] view::ViewError),
    /// `monitor latency` failed (a recording, a figure, an output file).
    #[error(transparent)]
    Latency(#[from] latency::report::LatencyError),
}

impl genswarms_common::cli::Classify for Error {
    fn is_bad_input(&self) -> bool {
        match self {
            Error::Common(e) => e.is_bad_input(),
            Error::Session(e) => e.is_bad_input(),
            Error::Report(e) => matches!(
                e,
                report::ReportError::Read(_) | report::ReportError::Reference(_)
            ),
            Error::Latency(e) => e.is_bad_input(),
            Error::View(_) => true,
            Error::Export(e) => !matches!(
                e,
                export::ExportError::Output { .. }
                    | export::ExportError::Figure(_)
                    | export::ExportError::Flight { .. }
            ),
            _ => false,
        }
    }
}

/// Result alias of the monitor library.
pub type Result<T> = std::result::Result<T, Error>;
