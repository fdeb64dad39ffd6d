//! `generator`: the velocity-field node of a genswarms show, and the show launcher.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_generator::{node, show, target::TargetField};

/// genswarms turns a target into a safe, smooth drone show: a conditional flow-matching field
/// drives the drones from a random cloud to the shape, tick by tick, through three processes
/// (generator, navigator, monitor) that share the swarm state over iceoryx2.
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP)]
struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run a whole show: monitor, navigator and generator as child processes, then a summary.
    ///
    /// Outputs go to --out: show.mcap (open it in Foxglove), show.toml (the resolved config),
    /// monitor.json and navigator.json (the processes' summaries).
    Show {
        #[command(flatten)]
        config: ConfigArgs,
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "out/show")]
        out: PathBuf,
        /// Print the summary as JSON instead of text
        #[arg(long)]
        json: bool,
        /// iceoryx2 root directory (default: iceoryx2's own)
        #[arg(long, value_name = "DIR")]
        ipc_root: Option<PathBuf>,
    },
    /// Run only the generator node (for deployments that start the processes themselves).
    Node {
        #[command(flatten)]
        config: ConfigArgs,
        #[command(flatten)]
        ipc: IpcArgs,
    },
}

fn run(args: Args) -> anyhow::Result<u8> {
    match args.command {
        Cmd::Show {
            config,
            out,
            json,
            ipc_root,
        } => {
            let config = config.resolve()?;
            // Check the field's inputs here, so bad input fails before any process starts.
            TargetField::from_config(&config)?;
            let summary = show::run_show(&config, &out, ipc_root.as_deref(), json)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{}", show::render(&summary));
            }
            Ok(if summary.ok { EXIT_OK } else { EXIT_FAILED })
        }
        Cmd::Node { config, ipc } => {
            let config = config.resolve()?;
            let ipc = ipc.resolve()?;
            let source = TargetField::from_config(&config)?;
            let (report, _stop) = node::run(&ipc, &config, Box::new(source))?;
            log::info!(
                "generator done: {} episodes, {} fields, {} frames ignored",
                report.episodes,
                report.fields,
                report.ignored
            );
            Ok(EXIT_OK)
        }
    }
}

fn main() -> ExitCode {
    cli::init_logging();
    let result = run(Args::parse());
    if let Err(e) = &result {
        cli::report("generator", e);
    }
    ExitCode::from(cli::exit_code::<genswarms_generator::Error>(&result))
}
