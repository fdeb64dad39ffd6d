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
#[command(version, after_help = EXIT_CODES_HELP, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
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

#[derive(Debug, clap::Subcommand)]
enum Cmd {
    /// Measure recorded shows: the paper's table (COV, MMD, TRAJ, FIN, ACC, JERK, DIR, DIST)
    /// as report.md and report.json, and figures per run (final shape with collisions in red,
    /// x/y/z over time, trajectories coloured by time, collisions and speed over time).
    ///
    /// Reads only the files; runs are rows, labelled by file name.
    Report {
        /// Recordings (show.mcap files)
        #[arg(required = true, value_name = "RUN.mcap")]
        runs: Vec<PathBuf>,
        /// Reference shapes for COV/MMD: .npy [K, N, 3] in model units (`generator dataset`)
        #[arg(long, value_name = "FILE")]
        reference: Option<PathBuf>,
        /// Also compute 1-NNA (needs --reference)
        #[arg(long)]
        nna: bool,
        /// Metric profile: paper (fixed show scale, X_T in TRAJ) or release (every frame
        /// re-normalised to a 200 m box, X_T dropped, κ 2 m); default: each recording's own
        #[arg(long, value_enum)]
        metrics_profile: Option<genswarms_common::config::Profile>,
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "out/report")]
        out: PathBuf,
        /// Skip the figures
        #[arg(long)]
        no_figures: bool,
        /// Print the rows as JSON
        #[arg(long)]
        json: bool,
    },
}

fn run(args: Args) -> anyhow::Result<u8> {
    if let Some(Cmd::Report {
        runs,
        reference,
        nna,
        metrics_profile,
        out,
        no_figures,
        json,
    }) = args.command
    {
        use genswarms_monitor::report;
        let options = report::ReportOptions {
            profile: metrics_profile,
            reference,
            nna,
            out: out.clone(),
            figures: !no_figures,
        };
        let rows = report::report(&runs, &options).map_err(genswarms_monitor::Error::from)?;
        if json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            print!(
                "{}",
                report::markdown(&rows)
                    .split("\n### ")
                    .next()
                    .unwrap_or_default()
            );
            println!("written to {}", out.join("report.md").display());
        }
        return Ok(EXIT_OK);
    }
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
