//! The monitor's command line: one module per command family, each with its flags and its
//! `run`; this file only dispatches.

mod export;
mod latency;
mod record;
mod recordings;
mod report;

use clap::Parser;
use genswarms_common::cli::EXIT_CODES_HELP;

/// Runs the monitor of a genswarms show: it subscribes to the swarm state and the velocity
/// field, computes collision and speed metrics per tick and records everything to an MCAP file
/// (open it in Foxglove: File → Open local file). It never slows the show: a monitor that falls
/// behind drops frames and counts them. Start it with the same config and run id as the other
/// two processes (`generator show` does all three for you). The subcommands work on
/// recordings.
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP, args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    record: record::RecordArgs,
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
    Report(report::ReportArgs),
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
    Export(export::ExportArgs),
    /// Where every microsecond of a tick went, from recorded shows (lockstep or realtime):
    /// per stage (IPC, the generator's field, the navigator's intake, ORCA and integration,
    /// the monitor's queue, metrics and write, sense to act, the realtime field age, period and
    /// wake-up lateness) count, p50, p90, p99, p99.9 and max, the control loop's missed
    /// deadlines and hovers, each process's CPU time and peak memory; latency.md,
    /// latency.json and figures per recording (a CDF per stage, the p99 over show time, the
    /// period's histogram). Several recordings are compared side by side.
    ///
    /// Reads the files streaming (one chunk in memory, however large). Frames whose stamps
    /// are missing or out of order are left out and listed by frame: the command then exits 1
    /// (the files are still written). docs/realtime.md, "Latency", defines every stage.
    Latency(latency::LatencyArgs),
    /// Join the recordings of one run made in parts into one recording, message for message
    /// (what `generator tables` does with its resumable parts).
    Join(recordings::JoinArgs),
    /// Write recorded frames as a point file (float32 .npy [F, N, 3], show metres): every
    /// frame of an episode, chosen ticks, or each episode's final shape (--episode all --ticks
    /// last).
    Frames(recordings::FramesArgs),
}

/// Runs the command `args` names; the exit code on success.
pub fn run(args: Args) -> anyhow::Result<u8> {
    if args.command.is_some() {
        genswarms_common::cli::quiet_broken_pipe();
    }
    match args.command {
        None => record::run(args.record),
        Some(Cmd::Report(a)) => report::run(a),
        Some(Cmd::Export(a)) => export::run(a),
        Some(Cmd::Latency(a)) => latency::run(a),
        Some(Cmd::Join(a)) => recordings::join(a),
        Some(Cmd::Frames(a)) => recordings::frames(a),
    }
}
