//! `monitor` without a subcommand: the monitor node of a show, recording to MCAP.

use std::path::PathBuf;

use genswarms_common::cli::{ConfigArgs, EXIT_OK, IpcArgs, LiveArgs};
use genswarms_monitor::node::{MonitorOptions, run as run_monitor};

/// The flags of the monitor node.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub ipc: IpcArgs,
    /// The MCAP file to write
    #[arg(long, value_name = "FILE", default_value = "out/show.mcap")]
    pub out: PathBuf,
    /// Show time between ticks on the recording's timeline (ms)
    #[arg(long, value_name = "MS", default_value_t = 100)]
    pub frame_period_ms: u64,
    /// Write the run's summary (JSON) to this file
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Runs the monitor node until the navigator ends the run.
pub fn run(a: RecordArgs) -> anyhow::Result<u8> {
    let config = a.config.resolve()?;
    let ipc = a.ipc.resolve()?;
    let opts = MonitorOptions {
        mcap: a.out.clone(),
        frame_period_ns: a.frame_period_ms.max(1) * 1_000_000,
        summary: a.summary.clone(),
        live: a.live.resolve(&config),
    };
    let summary = run_monitor(&ipc, &config, &opts)?;
    log::info!(
        "monitor done: {} episodes recorded to {}",
        summary.episodes.len(),
        summary.mcap.display()
    );
    Ok(EXIT_OK)
}
