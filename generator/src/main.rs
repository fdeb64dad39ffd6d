//! `generator`: the velocity-field node of a genswarms show, the show launcher, and the tools
//! around the model and the paper's tables (`cli`).

mod cli;

use std::process::ExitCode;

use clap::Parser;
use genswarms_common::cli as common_cli;

fn main() -> ExitCode {
    common_cli::init_process();
    let result = cli::run(cli::Args::parse());
    if let Err(e) = &result {
        common_cli::report("generator", e);
    }
    ExitCode::from(common_cli::exit_code::<genswarms_generator::Error>(&result))
}
