//! `monitor export`: a recorded show for real show tools (docs/formats.md §3–5).

use std::path::PathBuf;

use genswarms_common::cli::{EXIT_FAILED, EXIT_OK};
use genswarms_monitor::export::{self, Episodes, ExportOptions, Limits, TransitionSource};

/// The flags of `monitor export` (its help is on the subcommand, in `cli/mod.rs`).
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The recording (show.mcap); several recordings make one show of several shapes, in
    /// the order given: after each shape the swarm flies to the next with ORCA-3D, each
    /// drone paired with a drone of the next shape by the least total squared distance
    #[arg(value_name = "RUN.mcap", required = true)]
    pub runs: Vec<PathBuf>,
    /// Episodes to export from each recording, one shape each, in order: N, a list N,M,…
    /// or all (a show flown with --transition, say); default: each recording's first
    #[arg(long, value_name = "N|N,M,…|all")]
    pub episode: Option<Episodes>,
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
    pub transitions: TransitionSource,
    /// Metres per model unit (default: the recording's metrics.scale_m, 33.3 in the paper
    /// profile)
    #[arg(long, value_name = "M")]
    pub scale: Option<f64>,
    /// Altitude of the lowest drone over the whole show (m)
    #[arg(long, value_name = "M", default_value_t = 2.0)]
    pub min_altitude: f64,
    /// Show duration (s), take-off and landing included, all at one period; default: the
    /// shortest timing that keeps the limits
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Highest altitude allowed (m)
    #[arg(long, value_name = "M", default_value_t = Limits::default().max_altitude_m)]
    pub max_altitude: f64,
    /// Horizontal speed limit (m/s)
    #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_xy)]
    pub max_speed_xy: f64,
    /// Climbing speed limit (m/s)
    #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_z_up)]
    pub max_speed_z_up: f64,
    /// Descending speed limit (m/s)
    #[arg(long, value_name = "M/S", default_value_t = Limits::default().max_speed_z_down)]
    pub max_speed_z_down: f64,
    /// Acceleration limit (m/s²)
    #[arg(long, value_name = "M/S2", default_value_t = Limits::default().max_accel)]
    pub max_accel: f64,
    /// Distance below which a pair is a warning (m; below the recording's κ it is an
    /// error)
    #[arg(long, value_name = "M", default_value_t = Limits::default().warn_distance_m)]
    pub warn_distance: f64,
    /// Also write Crazyswarm2 polynomial trajectories (crazyswarm.zip: one CSV per drone
    /// in the 7th-degree format, one quintic piece per frame interval, position, velocity
    /// and acceleration continuous); for indoor Crazyflies, use a small --scale
    #[arg(long)]
    pub crazyswarm: bool,
    /// Start the show on the ground: a square grid of drones at altitude 0 takes off with
    /// ORCA-3D (drones kept at least κ apart, braking to a stop) to the first recorded frame
    /// without pairs closer than κ, where the recorded show goes on
    #[arg(long)]
    pub takeoff: bool,
    /// End the show on the ground: from the last recorded frame without pairs closer than
    /// κ, the swarm lands with ORCA-3D (drones kept at least κ apart, touching down at
    /// rest) on a square grid at altitude 0, the take-off's grid with --takeoff. Landing
    /// straight down from a 3D formation would bring drones onto the ones below them
    #[arg(long)]
    pub landing: bool,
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
    pub hold: Vec<f64>,
    /// Spacing of the ground grid of --takeoff and --landing (m)
    #[arg(
        long,
        value_name = "M",
        default_value_t = 3.0,
        alias = "takeoff-spacing"
    )]
    pub ground_spacing: f64,
    /// Height above the ground at which --takeoff and --landing line the drones up on the
    /// grid (m): they climb and descend straight between it and the ground, so that no
    /// avoidance manoeuvre reaches the ground. A flight whose avoidance still comes within
    /// 1 m of the ground is planned again from a higher grid (export.json says how high)
    #[arg(long, value_name = "M", default_value_t = 5.0)]
    pub hover_height: f64,
    /// How the drones are lit: white; height (each drone coloured by its altitude in the
    /// final formation, blue at the bottom to red at the top, faded in from white over the
    /// recorded show, kept through --hold and back to white over the landing); or one
    /// colour for the whole
    /// show, RRGGBB in hexadecimal (e.g. ff8800)
    #[arg(long, value_name = "DESIGN", default_value = "white")]
    pub lights: export::lights::LightDesign,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/export")]
    pub out: PathBuf,
    /// Print the summary as JSON
    #[arg(long)]
    pub json: bool,
}

/// Runs `monitor export`: exit 1 when an error-level check fails.
pub fn run(a: ExportArgs) -> anyhow::Result<u8> {
    let options = ExportOptions {
        episodes: a.episode.unwrap_or_default(),
        transitions: a.transitions,
        scale_m: a.scale,
        min_altitude_m: a.min_altitude,
        duration_s: a.duration,
        limits: Limits {
            max_altitude_m: a.max_altitude,
            max_speed_xy: a.max_speed_xy,
            max_speed_z_up: a.max_speed_z_up,
            max_speed_z_down: a.max_speed_z_down,
            max_accel: a.max_accel,
            warn_distance_m: a.warn_distance,
        },
        crazyswarm: a.crazyswarm,
        takeoff: a.takeoff,
        landing: a.landing,
        hold_s: a.hold,
        ground_spacing_m: a.ground_spacing,
        hover_m: a.hover_height,
        lights: a.lights,
        out: a.out,
        progress: !a.json,
    };
    let summary = export::export(&a.runs, &options).map_err(genswarms_monitor::Error::from)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", export::render(&summary));
    }
    Ok(if summary.ok { EXIT_OK } else { EXIT_FAILED })
}
