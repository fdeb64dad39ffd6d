//! `monitor`: records a genswarms show to MCAP and measures it live; its subcommands work on
//! recordings (`cli`).

mod cli;

use std::process::ExitCode;

use clap::Parser;
use genswarms_common::cli as common_cli;

fn main() -> ExitCode {
    common_cli::init_process();
    let result = cli::run(cli::Args::parse());
    if let Err(e) = &result {
        common_cli::report("monitor", e);
    }
    ExitCode::from(common_cli::exit_code::<genswarms_monitor::Error>(&result))
}
