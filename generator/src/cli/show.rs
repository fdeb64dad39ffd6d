//! `generator show` and `generator node`: a whole show through the three processes, or the
//! generator node alone.

use std::path::PathBuf;

use genswarms_common::cli::{ConfigArgs, EXIT_FAILED, EXIT_OK, IpcArgs, LiveArgs};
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
    /// Run id (default: show-<pid>-<n>, printed at the start): `generator cue --run-id`
    /// names the show by it
    #[arg(long, value_name = "ID")]
    pub run_id: Option<String>,
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Runs `generator show`: exit 1 when a check failed.
pub fn run_show(a: ShowArgs) -> anyhow::Result<u8> {
    // `--fleet sim`: a simulated fleet on free local ports, flown on its telemetry.
    let sim_fleet = a.config.fleet.as_deref() == Some("sim");
    let config = if sim_fleet {
        let mut args = a.config.clone();
        args.fleet = None;
        let mut config = args.resolve()?;
        let ports = config
            .drones
            .div_ceil(u32::from(config.fleet.drones_per_port.max(1)));
        config.fleet.link = format!("udpout:127.0.0.1:{}", show::free_udp_ports(ports)?);
        config.fleet.positions = genswarms_common::config::fleet::FleetPositions::Telemetry;
        config.validate()?;
        config
    } else {
        a.config.resolve()?
    };
    // Check the field's inputs here, so bad input fails before any process starts.
    network::velocity_field(&config)?;
    let launch = show::Launch {
        ipc_root: a.ipc_root.clone(),
        run_id: a.run_id.clone(),
        live: a.live.resolve(&config),
        quiet: a.json,
        sim_fleet,
    };
    let summary = show::run_show(&config, &a.out, &launch)?;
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
        "generator done: {} episodes, {} fields, refused: {}, {} states found by polling, not \
         by their wake-up",
        report.episodes,
        report.fields,
        report.refused.line(),
        report.lost_wakeups
    );
    Ok(EXIT_OK)
}
