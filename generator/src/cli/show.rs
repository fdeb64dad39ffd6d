//! `generator show` and `generator node`: a whole show through the three processes, or the
//! generator node alone.

use std::path::PathBuf;

use genswarms_common::cli::{ConfigArgs, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_generator::{network, node, show};

/// The flags of `generator show`.
#[derive(Debug, clap::Args)]
pub struct ShowArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/show")]
    pub out: PathBuf,
    /// Print the summary as JSON instead of text
    #[arg(long)]
    pub json: bool,
    /// iceoryx2 root directory (default: iceoryx2's own)
    #[arg(long, value_name = "DIR")]
    pub ipc_root: Option<PathBuf>,
}

/// Runs `generator show`: exit 1 when a check failed.
pub fn run_show(a: ShowArgs) -> anyhow::Result<u8> {
    let config = a.config.resolve()?;
    // Check the field's inputs here, so bad input fails before any process starts.
    network::velocity_field(&config)?;
    let summary = show::run_show(&config, &a.out, a.ipc_root.as_deref(), a.json)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", show::render(&summary));
    }
    Ok(if summary.ok { EXIT_OK } else { EXIT_FAILED })
}

/// The flags of `generator node`.
#[derive(Debug, clap::Args)]
pub struct NodeArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub ipc: IpcArgs,
}

/// Runs the generator node until the navigator ends the run.
pub fn run_node(a: NodeArgs) -> anyhow::Result<u8> {
    let config = a.config.resolve()?;
    let ipc = a.ipc.resolve()?;
    let source = network::velocity_field(&config)?;
    let (report, _stop) = node::run(&ipc, &config, source)?;
    log::info!(
        "generator done: {} episodes, {} fields, {} frames ignored, {} states found by \
         polling, not by their wake-up",
        report.episodes,
        report.fields,
        report.ignored,
        report.lost_wakeups
    );
    Ok(EXIT_OK)
}
