//! `navigator`: integrates the swarm under the generator's field, tick by tick.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};

/// Runs the navigator of a genswarms show: it owns the drones, publishes their state, applies
/// the avoidance stage to the generator's field and integrates, in lockstep with the generator.
/// Start it with the same config and run id as the generator and the monitor (`generator show`
/// does all three for you).
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP)]
struct Args {
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    ipc: IpcArgs,
    /// Write the run's summary (JSON) to this file
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

fn run(args: Args) -> anyhow::Result<u8> {
    let config = args.config.resolve()?;
    let ipc = args.ipc.resolve()?;
    let report = genswarms_navigator::node::run(&ipc, &config)?;
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(path) = &args.summary {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    log::info!(
        "navigator done: {} episodes, {} ticks in {:.2} s",
        report.episodes,
        report.ticks,
        report.wall_s
    );
    Ok(if report.interrupted {
        EXIT_FAILED
    } else {
        EXIT_OK
    })
}

fn main() -> ExitCode {
    cli::init_logging();
    let result = run(Args::parse());
    if let Err(e) = &result {
        cli::report("navigator", e);
    }
    ExitCode::from(cli::exit_code::<genswarms_navigator::Error>(&result))
}
