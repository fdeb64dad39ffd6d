//! `monitor latency`: where every microsecond of a tick went, from recordings.

use std::path::PathBuf;

use genswarms_common::cli::{EXIT_FAILED, EXIT_OK};
use genswarms_monitor::latency::report::{self, LatencyOptions};

/// The flags of `monitor latency` (its help is on the subcommand, in `cli/mod.rs`).
#[derive(Debug, clap::Args)]
pub struct LatencyArgs {
    /// Recordings (show.mcap files), side by side in this order
    #[arg(required = true, value_name = "RUN.mcap")]
    pub runs: Vec<PathBuf>,
    /// Output folder (latency.md, latency.json, figures)
    #[arg(long, value_name = "DIR", default_value = "out/latency")]
    pub out: PathBuf,
    /// Skip the figures
    #[arg(long)]
    pub no_figures: bool,
    /// Print latency.json to stdout instead of the side-by-side table
    #[arg(long)]
    pub json: bool,
}

/// Runs `monitor latency`.
pub fn run(a: LatencyArgs) -> anyhow::Result<u8> {
    let options = LatencyOptions {
        recordings: a.runs,
        out: a.out.clone(),
        figures: !a.no_figures,
        progress: !a.json,
    };
    let r = report::run(&options).map_err(genswarms_monitor::Error::from)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        let md = report::markdown(&r, &[], &a.out);
        print!("{}", md.split("\n## #").next().unwrap_or_default());
        println!("\nwritten to {}", a.out.join("latency.md").display());
    }
    let broken = r.broken_frames();
    if broken > 0 {
        for rec in r.recordings.iter().filter(|x| x.broken_frames > 0) {
            eprintln!(
                "error: {}: {} frames have missing or out-of-order stamps (left out of every stage):",
                rec.path.display(),
                rec.broken_frames
            );
            for p in &rec.problems {
                eprintln!("  {p}");
            }
        }
        return Ok(EXIT_FAILED);
    }
    Ok(EXIT_OK)
}
