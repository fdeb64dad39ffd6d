//! `monitor`: records a genswarms show to MCAP and measures it live.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_OK, IpcArgs};
use genswarms_monitor::node::{MonitorOptions, run as run_monitor};

/// Runs the monitor of a genswarms show: it subscribes to the swarm state and the velocity
/// field, computes collision and speed metrics per tick and records everything to an MCAP file
/// (open it in Foxglove: File → Open local file). It never slows the show: a monitor that falls
/// behind drops frames and counts them. Start it with the same config and run id as the other
/// two processes (`generator show` does all three for you).
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP)]
struct Args {
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    ipc: IpcArgs,
    /// The MCAP file to write
    #[arg(long, value_name = "FILE", default_value = "out/show.mcap")]
    out: PathBuf,
    /// Show time between ticks on the recording's timeline (ms)
    #[arg(long, value_name = "MS", default_value_t = 100)]
    frame_period_ms: u64,
    /// Write the run's summary (JSON) to this file
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

fn run(args: Args) -> anyhow::Result<u8> {
    let config = args.config.resolve()?;
    let ipc = args.ipc.resolve()?;
    let opts = MonitorOptions {
        mcap: args.out.clone(),
        frame_period_ns: args.frame_period_ms.max(1) * 1_000_000,
        summary: args.summary.clone(),
    };
    let summary = run_monitor(&ipc, &config, &opts)?;
    log::info!(
        "monitor done: {} episodes recorded to {}",
        summary.episodes.len(),
        summary.mcap.display()
    );
    Ok(EXIT_OK)
}

fn main() -> ExitCode {
    cli::init_logging();
    let result = run(Args::parse());
    if let Err(e) = &result {
        cli::report("monitor", e);
    }
    ExitCode::from(cli::exit_code::<genswarms_monitor::Error>(&result))
}
