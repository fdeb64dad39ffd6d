//! `monitor`: records a genswarms show to MCAP and measures it live.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_monitor::export::{self, Episodes, ExportOptions, Limits, TransitionSource};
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
    /// x/y/z over time, trajectories coloured by time, collisions and speed over time; and
    /// transition mode's first flight between episodes, when the show has one).
    ///
    /// Reads only the files, one episode at a time (memory holds one episode, however long
    /// the recording); runs are rows, labelled by file name, with as many of its folders in
    /// front as it takes to tell runs apart (out/a/show.mcap and out/b/show.mcap: a-show,
    /// b-show), which also name their figures. A line on stderr names the recording and
    /// episode being read (not with --json).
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
    /// Export a recorded episode, or several as one show of several shapes, for real show
    /// tools: a Skybrush compiled show (show.skyc) and a Skybrush Studio for Blender animation
    /// archive (blender.zip, one CSV per drone), with export.json (every value measured) and
    /// export.png (closest pair, speeds and altitude over show time, against the limits).
    ///
    /// The swarm is lifted so that its lowest drone is at --min-altitude and timed so that the
    /// smooth trajectory between the recorded frames keeps the speed and acceleration limits
    /// (the shortest such show, unless --duration is given). Distances (κ, and the warning
    /// distance) and the altitude limit are checked and reported, never fixed silently: a
    /// smaller --scale lowers the show and shrinks κ with it. Exits 1 when an error-level check
    /// fails (the files are still written, for inspection). Frame 0 is the generator's random
    /// cloud in the air, with pairs closer than κ: --takeoff starts the show on the ground
    /// instead, --hold holds each formation at rest, and --landing ends the show on the
    /// ground. The recorded frames play at one period; a take-off, hold, transition or landing
    /// steps as fast as the limits allow, each step on its own. A line on stderr names the
    /// stage the export is in (not with --json).
    Export {
        /// The recording (show.mcap); several recordings make one show of several shapes, in
        /// the order given: after each shape the swarm flies to the next with ORCA-3D, each
        /// drone paired with a drone of the next shape by the least total squared distance
        #[arg(value_name = "RUN.mcap", required = true)]
        runs: Vec<PathBuf>,
        /// Episodes to export from each recording, one shape each, in order: N, a list N,M,…
        /// or all (a show flown with --transition, say); default: each recording's first
        #[arg(long, value_name = "N|N,M,…|all")]
        episode: Option<Episodes>,
        /// Where the flights between shapes come from. flown: the export flies each one
        /// itself, from the last frame without pairs closer than κ to the next shape's first,
        /// each drone paired with a drone of the next shape by the least total squared
        /// distance, with ORCA-3D at the speed limits and wider margins (15 % beyond κ, or
        /// the warning distance). recorded: between two episodes that follow each other in a
        /// recording flown with --transition, the navigator's own flight as recorded (what the
        /// monitor measured live), drone for drone, so the export is the live show; every
        /// other transition (shapes from different recordings, episodes out of order, a
        /// recorded flight with a pair closer than κ) is flown, and export.json says why. A
        /// live flight paired by index (the default of --transition-assignment) crosses the
        /// swarm and lasts several times longer than the export's own
        #[arg(long, value_name = "flown|recorded", default_value = "flown")]
        transitions: TransitionSource,
        /// Metres per model unit (default: the recording's metrics.scale_m, 33.3 in the paper
        /// profile)
        #[arg(long, value_name = "M")]
        scale: Option<f64>,
        /// Altitude of the lowest drone over the whole show (m)
        #[arg(long, value_name = "M", default_value_t = 2.0)]
        min_altitude: f64,
        /// Show duration (s), take-off and landing included, all at one period; default: the
        /// shortest timing that keeps the limits
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
        /// Highest altitude allowed (m)
        #[arg(long, value_name = "M", default_value_t = Limits::default().max_altitude_m)]
        max_altitude: f64,
        /// Horizontal speed limit (m/s)
        #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_xy)]
        max_speed_xy: f64,
        /// Climbing speed limit (m/s)
        #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_z_up)]
        max_speed_z_up: f64,
        /// Descending speed limit (m/s)
        #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_z_down)]
        max_speed_z_down: f64,
        /// Acceleration limit (m/s²)
        #[arg(long, value_name = "M/S2", default_value_t = Limits::default().max_accel)]
        max_accel: f64,
        /// Distance below which a pair is a warning (m; below the recording's κ it is an
        /// error)
        #[arg(long, value_name = "M", default_value_t = Limits::default().warn_distance_m)]
        warn_distance: f64,
        /// Also write Crazyswarm2 polynomial trajectories (crazyswarm.zip: one CSV per drone
        /// in the 7th-degree format, one quintic piece per frame interval, position, velocity
        /// and acceleration continuous); for indoor Crazyflies, use a small --scale
        #[arg(long)]
        crazyswarm: bool,
        /// Start the show on the ground: a square grid of drones at altitude 0 takes off with
        /// ORCA-3D (drones kept at least κ apart, braking to a stop) to the first recorded frame
        /// without pairs closer than κ, where the recorded show goes on
        #[arg(long)]
        takeoff: bool,
        /// End the show on the ground: from the last recorded frame without pairs closer than
        /// κ, the swarm lands with ORCA-3D (drones kept at least κ apart, touching down at
        /// rest) on a square grid at altitude 0, the take-off's grid with --takeoff. Landing
        /// straight down from a 3D formation would bring drones onto the ones below them
        #[arg(long)]
        landing: bool,
        /// Hold each shape for this many seconds: the drones brake along their recorded paths
        /// (the last 5 recorded segments slowed) onto the last recorded frame without pairs
        /// closer than κ, and stay still there, lit, before the next shape, the landing or the end. One
        /// value for every shape, or one per shape (8,4,12). 0: no hold, the show goes on as
        /// the recording arrives
        #[arg(
            long,
            value_name = "S[,S…]",
            value_delimiter = ',',
            default_value = "0"
        )]
        hold: Vec<f64>,
        /// Spacing of the ground grid of --takeoff and --landing (m)
        #[arg(
            long,
            value_name = "M",
            default_value_t = 3.0,
            alias = "takeoff-spacing"
        )]
        ground_spacing: f64,
        /// Height above the ground at which --takeoff and --landing line the drones up on the
        /// grid (m): they climb and descend straight between it and the ground, so that no
        /// avoidance manoeuvre reaches the ground. A flight whose avoidance still comes within
        /// 1 m of the ground is planned again from a higher grid (export.json says how high)
        #[arg(long, value_name = "M", default_value_t = 5.0)]
        hover_height: f64,
        /// How the drones are lit: white; height (each drone coloured by its altitude in the
        /// final formation, blue at the bottom to red at the top, faded in from white over the
        /// recorded show, kept through --hold and back to white over the landing); or one
        /// colour for the whole
        /// show, RRGGBB in hexadecimal (e.g. ff8800)
        #[arg(long, value_name = "DESIGN", default_value = "white")]
        lights: export::lights::LightDesign,
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "out/export")]
        out: PathBuf,
        /// Print the summary as JSON
        #[arg(long)]
        json: bool,
    },
}

fn run(args: Args) -> anyhow::Result<u8> {
    if let Some(Cmd::Export {
        runs,
        episode,
        transitions,
        scale,
        min_altitude,
        duration,
        max_altitude,
        max_speed_xy,
        max_speed_z_up,
        max_speed_z_down,
        max_accel,
        warn_distance,
        crazyswarm,
        takeoff,
        landing,
        hold,
        ground_spacing,
        hover_height,
        lights,
        out,
        json,
    }) = args.command
    {
        let options = ExportOptions {
            episodes: episode.unwrap_or_default(),
            transitions,
            scale_m: scale,
            min_altitude_m: min_altitude,
            duration_s: duration,
            limits: Limits {
                max_altitude_m: max_altitude,
                max_speed_xy,
                max_speed_z_up,
                max_speed_z_down,
                max_accel,
                warn_distance_m: warn_distance,
            },
            crazyswarm,
            takeoff,
            landing,
            hold_s: hold,
            ground_spacing_m: ground_spacing,
            hover_m: hover_height,
            lights,
            out,
            progress: !json,
        };
        let summary = export::export(&runs, &options).map_err(genswarms_monitor::Error::from)?;
        if json {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            print!("{}", export::render(&summary));
        }
        return Ok(if summary.ok { EXIT_OK } else { EXIT_FAILED });
    }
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
            progress: !json,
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
