//! `navigator`: integrates the swarm under the generator's field, tick by tick; `navigator fly`
//! flies a formation transition with ORCA-3D alone.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_common::config::{
    Assignment, NeighborIndexKind, OrcaConfig, check_optimal_assignment_size,
};
use genswarms_common::points;
use genswarms_motion::fly::{FlyOptions, fly, write_trajectory};
use genswarms_motion::orca::OrcaParams;

/// Runs the navigator of a genswarms show: it owns the drones, publishes their state, applies
/// the avoidance stage (ORCA-3D by default) to the generator's field and integrates, in
/// lockstep with the generator. Start it with the same config and run id as the generator and
/// the monitor (`generator show` does all three for you).
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    ipc: IpcArgs,
    /// Write the run's summary (JSON) to this file
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Fly drones from START to GOALS with goal-directed ORCA-3D (metres, seconds).
    ///
    /// Each step drone i prefers (goal_i − x_i), scaled down to --max-speed when longer.
    /// Writes the trajectory as float32 .npy [steps+1, N, 3].
    Fly(FlyArgs),
    /// Simulate the drones of a show's [fleet] link, so a realtime show runs its whole loop
    /// without drones (docs/realtime.md, "Fleet link").
    ///
    /// Each drone appears at its first setpoint, tracks its setpoints with a first-order lag
    /// within the real-show limits (10 m/s horizontal, 2 m/s vertical, 4 m/s²) and reports
    /// LOCAL_POSITION_NED at --report-hz. Runs until SIGTERM, or 5 s after the last setpoint;
    /// prints what it did as JSON. `generator show --realtime --fleet sim` starts it for you.
    SimFleet(SimFleetArgs),
}

#[derive(Debug, clap::Args)]
struct SimFleetArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Lag of the position tracking (s)
    #[arg(long, default_value_t = 0.3)]
    tau: f32,
    /// Share of setpoints and of reports lost (0 to 1)
    #[arg(long, default_value_t = 0.0)]
    loss: f32,
    /// Standard deviation of the reported positions' noise (m)
    #[arg(long, default_value_t = 0.0)]
    noise_m: f32,
    /// Steps and reports per second
    #[arg(long, value_name = "HZ", default_value_t = 50.0)]
    report_hz: f32,
    /// Seed of the loss and the noise
    #[arg(long, default_value_t = 1)]
    sim_seed: u64,
}

fn run_sim_fleet(a: SimFleetArgs) -> anyhow::Result<u8> {
    let config = a.config.resolve()?;
    let bad =
        |what: &'static str, v: f32, expected: &'static str| genswarms_common::Error::Config {
            field: what,
            value: v.to_string(),
            expected,
        };
    if !(a.tau.is_finite() && a.tau > 0.0) {
        return Err(bad("--tau", a.tau, "a lag > 0 s").into());
    }
    if !(0.0..1.0).contains(&a.loss) {
        return Err(bad("--loss", a.loss, "a share in 0..1").into());
    }
    if !(a.noise_m.is_finite() && a.noise_m >= 0.0) {
        return Err(bad("--noise-m", a.noise_m, "a deviation ≥ 0 m").into());
    }
    if !(a.report_hz.is_finite() && a.report_hz > 0.0 && a.report_hz <= 1000.0) {
        return Err(bad("--report-hz", a.report_hz, "a rate in (0, 1000] Hz").into());
    }
    if !config.fleet.enabled() {
        return Err(bad(
            "fleet.link",
            0.0,
            "a link to simulate (udpout:HOST:PORT; the fleet binds its ports)",
        )
        .into());
    }
    let opts = genswarms_navigator::simfleet::SimOptions {
        tau: a.tau,
        loss: a.loss,
        noise_m: a.noise_m,
        rate_hz: a.report_hz,
        seed: a.sim_seed,
        quiet: std::time::Duration::from_secs(5),
    };
    let report = genswarms_navigator::simfleet::run(
        &config.fleet,
        config.drones as usize,
        &opts,
        genswarms_common::ipc::termination_requested,
    )?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(EXIT_OK)
}

#[derive(Debug, clap::Args)]
struct FlyArgs {
    /// Start positions (.npy float32 N×3 or CSV x,y,z; metres)
    #[arg(long, value_name = "START")]
    from: PathBuf,
    /// Goals (.npy or CSV; metres): one per drone, in the same order, or with --assignment
    /// optimal any number ≥ the drones
    #[arg(long, value_name = "GOALS")]
    to: PathBuf,
    /// How drones are paired with goals: index (drone i flies to goal i) or optimal (each drone
    /// to a distinct goal, by the least total squared distance, so paths cross as little as
    /// they can; up to 30000 drones)
    #[arg(long, value_enum, default_value = "index")]
    assignment: Assignment,
    /// Steps to fly
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Time step (s)
    #[arg(long, default_value_t = 0.1)]
    dt: f32,
    /// Drone radius (m); ORCA keeps centres 2·radius apart
    #[arg(long, default_value_t = 1.0)]
    radius: f32,
    /// Speed limit (m/s)
    #[arg(long, default_value_t = 10.0)]
    max_speed: f32,
    /// Neighbour search radius (m); widened to the one-step reach 2·radius + 2·max-speed·dt
    /// when shorter (see --exact-search)
    #[arg(long, default_value_t = 10.0)]
    neighbor_dist: f32,
    /// Search exactly --neighbor-dist, as RVO2-3D does, even below the one-step reach (a
    /// drone beyond the search can then collide before the next step sees it)
    #[arg(long)]
    exact_search: bool,
    /// Neighbours considered per drone
    #[arg(long, default_value_t = 10)]
    max_neighbors: usize,
    /// Time horizon of the avoidance (s)
    #[arg(long, default_value_t = 2.0)]
    time_horizon: f32,
    /// Worker threads (0 = one per core); results do not depend on it
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Spatial index of the neighbour search (same neighbours; kdtree matches RVO2-3D's tie
    /// order)
    #[arg(long, value_enum, default_value = "grid")]
    index: NeighborIndexKind,
    /// Trajectory output (.npy)
    #[arg(long, value_name = "TRAJ")]
    out: PathBuf,
    /// Print the summary as JSON
    #[arg(long)]
    json: bool,
}

fn bad(
    field: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> anyhow::Error {
    genswarms_common::Error::Config {
        field,
        value: value.to_string(),
        expected,
    }
    .into()
}

/// The most trajectory `navigator fly` holds in memory.
const FLY_MEMORY_LIMIT: u128 = 8 << 30;

fn run_fly(a: FlyArgs) -> anyhow::Result<u8> {
    for (field, v) in [
        ("--dt", a.dt),
        ("--radius", a.radius),
        ("--max-speed", a.max_speed),
        ("--neighbor-dist", a.neighbor_dist),
        ("--time-horizon", a.time_horizon),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(field, v, "must be a finite number > 0"));
        }
    }
    if a.max_neighbors == 0 {
        return Err(bad("--max-neighbors", 0, "must be ≥ 1"));
    }
    let from = points::read_points(&a.from)?;
    let to = points::read_points(&a.to)?;
    let to = match a.assignment {
        Assignment::Index if from.len() != to.len() => {
            return Err(genswarms_common::Error::Points {
                path: a.to.clone(),
                message: format!(
                    "holds {} goals for {} drones in {} (--assignment optimal picks {} of \
                     more goals)",
                    to.len(),
                    from.len(),
                    a.from.display(),
                    from.len()
                ),
            }
            .into());
        }
        Assignment::Index => to,
        Assignment::Optimal => {
            check_optimal_assignment_size("--assignment", from.len())?;
            let pairs =
                genswarms_common::assign::optimal_assignment(&from, &to).map_err(|source| {
                    genswarms_common::Error::Assign {
                        origin: a.to.display().to_string(),
                        source,
                    }
                })?;
            pairs.iter().map(|&j| to[j]).collect()
        }
    };
    let threads = genswarms_common::threads::resolve(a.threads);
    let orca = OrcaConfig {
        neighbor_dist: a.neighbor_dist,
        max_neighbors: u32::try_from(a.max_neighbors).unwrap_or(u32::MAX),
        time_horizon: a.time_horizon,
        radius: a.radius,
        max_speed: a.max_speed,
        index: a.index,
        safe_reach: !a.exact_search,
    };
    let params = OrcaParams::from_config(&orca, a.dt);
    let n = from.len();
    // The trajectory is held in memory (steps + 1 frames of n points): refuse what would not
    // fit, before allocating it (`--steps 4000000000` asked for 768 GB and aborted).
    let bytes = (a.steps as u128 + 1) * n as u128 * 12;
    if a.steps == 0 || bytes > FLY_MEMORY_LIMIT {
        return Err(genswarms_common::Error::Config {
            field: "--steps",
            value: a.steps.to_string(),
            expected: "1 or more, with (steps + 1) × drones × 12 bytes of trajectory within 8 GiB",
        }
        .into());
    }
    let (traj, mut summary) = fly(&FlyOptions {
        from,
        to,
        steps: a.steps,
        params,
        threads,
    });
    write_trajectory(&a.out, &traj, n).with_context(|| format!("writing {}", a.out.display()))?;
    summary.trajectory = Some(a.out.clone());
    summary.assignment = a.assignment;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "flew {} drones {} steps{}: final {:.3}% within 2r, min distance {:.3} m, mean {:.3} m from goal, {:.3} ms/step\ntrajectory {}",
            summary.drones,
            summary.steps,
            match a.assignment {
                Assignment::Index => "",
                Assignment::Optimal => " (goals paired by the optimal assignment)",
            },
            summary.final_pct_within_2r,
            summary.min_distance_m.unwrap_or(f32::NAN),
            summary.mean_distance_to_goal_m,
            summary.median_step_ms,
            a.out.display()
        );
    }
    Ok(EXIT_OK)
}

fn run(args: Args) -> anyhow::Result<u8> {
    match args.command {
        Some(Cmd::Fly(a)) => return run_fly(a),
        Some(Cmd::SimFleet(a)) => return run_sim_fleet(a),
        None => {}
    }
    let config = args.config.resolve()?;
    let ipc = args.ipc.resolve()?;
    let report = genswarms_navigator::node::run(&ipc, &config)?;
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(path) = &args.summary {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    log::info!(
        "navigator done: {} episodes, {} ticks in {:.2} s, refused: {}",
        report.episodes,
        report.ticks,
        report.wall_s,
        report.refused.line()
    );
    if report.recording_incomplete {
        log::error!(
            "the monitor this show requires (ipc.require_monitor) was lost or did not confirm \
             the end of an episode: the show flew on, but its recording is incomplete"
        );
    }
    Ok(if report.interrupted || report.recording_incomplete {
        EXIT_FAILED
    } else {
        EXIT_OK
    })
}

fn main() -> ExitCode {
    cli::init_process();
    let result = run(Args::parse());
    if let Err(e) = &result {
        cli::report("navigator", e);
    }
    ExitCode::from(cli::exit_code::<genswarms_navigator::Error>(&result))
}
