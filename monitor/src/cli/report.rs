//! `monitor report`: the paper's metrics and figures from recordings.

use std::path::PathBuf;

use genswarms_common::cli::EXIT_OK;
use genswarms_monitor::report;

/// The flags of `monitor report` (its help is on the subcommand, in `cli/mod.rs`).
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Recordings (show.mcap files)
    #[arg(required = true, value_name = "RUN.mcap")]
    pub runs: Vec<PathBuf>,
    /// Reference shapes for COV/MMD: .npy [K, N, 3] in model units (`generator dataset`)
    #[arg(long, value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Also compute 1-NNA (needs --reference)
    #[arg(long, requires = "reference")]
    pub nna: bool,
    /// Metric profile: paper (fixed show scale, X_T in TRAJ) or release (every frame
    /// re-normalised to a 200 m box, X_T dropped, κ 2 m); default: each recording's own
    #[arg(long, value_enum)]
    pub metrics_profile: Option<genswarms_common::config::Profile>,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/report")]
    pub out: PathBuf,
    /// Skip the figures
    #[arg(long)]
    pub no_figures: bool,
    /// Print the rows as JSON
    #[arg(long)]
    pub json: bool,
}

/// Runs `monitor report`.
pub fn run(a: ReportArgs) -> anyhow::Result<u8> {
    let options = report::ReportOptions {
        profile: a.metrics_profile,
        reference: a.reference,
        nna: a.nna,
        out: a.out.clone(),
        figures: !a.no_figures,
        progress: !a.json,
    };
    let rows = report::report(&a.runs, &options).map_err(genswarms_monitor::Error::from)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!(
            "{}",
            report::markdown(&rows)
                .split("\n### ")
                .next()
                .unwrap_or_default()
        );
        println!("written to {}", a.out.join("report.md").display());
    }
    Ok(EXIT_OK)
}
