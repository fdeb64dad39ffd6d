//! The launcher behind `generator show`: it resolves one config, writes it to the output
//! folder, and runs the monitor, the navigator and a generator node as three child processes
//! with that config and a fresh run id. It waits for them, kills them all on Ctrl-C or when one
//! fails, and sums up the show from their summary files.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use genswarms_common::config::ShowConfig;
use serde::Serialize;

/// Where a show's outputs go.
#[derive(Debug, Clone)]
pub struct ShowPaths {
    /// The output folder.
    pub dir: PathBuf,
    /// The resolved config every process reads.
    pub config: PathBuf,
    /// The recording.
    pub mcap: PathBuf,
    /// The monitor's summary.
    pub monitor_summary: PathBuf,
    /// The navigator's summary.
    pub navigator_summary: PathBuf,
}

impl ShowPaths {
    /// The standard layout under `dir`.
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            config: dir.join("show.toml"),
            mcap: dir.join("show.mcap"),
            monitor_summary: dir.join("monitor.json"),
            navigator_summary: dir.join("navigator.json"),
        }
    }
}

/// One child's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct ChildOutcome {
    /// Role name.
    pub role: &'static str,
    /// Exit code (`None` if killed by a signal).
    pub code: Option<i32>,
}

/// What `generator show` reports.
#[derive(Debug, Clone, Serialize)]
pub struct ShowSummary {
    /// Whether every check passed.
    pub ok: bool,
    /// Checks that failed, in words.
    pub failed_checks: Vec<String>,
    /// Drones.
    pub drones: u32,
    /// Steps per episode.
    pub steps: u32,
    /// Episodes flown.
    pub episodes: u64,
    /// State frames published by the navigator.
    pub ticks: u64,
    /// State frames recorded by the monitor.
    pub ticks_recorded: u64,
    /// Frames the monitor lost.
    pub dropped_frames: u64,
    /// Wall time of the show (s), launch to exit.
    pub wall_s: f64,
    /// Median generator + IPC time per tick (µs).
    pub median_field_wait_us: f64,
    /// Median navigator step (avoidance + integration) per tick (µs).
    pub median_step_us: f64,
    /// The longest wait for an episode's first field (ms): the generator's per-episode setup
    /// (for a target flight, mostly the drone-to-target assignment).
    pub max_setup_ms: f64,
    /// Mean collision share over all frames of the last episode (%).
    pub traj_pct: Option<f64>,
    /// Collision share of the last frame (%).
    pub fin_pct: Option<f64>,
    /// Smallest distance between two drones over the show (m).
    pub min_distance_m: Option<f32>,
    /// Drones quarantined for non-finite field values.
    pub quarantined: u64,
    /// Times the navigator's wait for a field passed `ipc.field_deadline_ms` (the drones held
    /// position until it came).
    pub late_fields: u64,
    /// `ipc.field_deadline_ms` of the show.
    pub field_deadline_ms: u64,
    /// Each episode's safety figures, in recording order.
    pub per_episode: Vec<EpisodeOutcome>,
    /// Transition mode's flights (docs/method.md §5.5), one per episode after the first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub transitions: Vec<TransitionOutcome>,
    /// Transition mode's held copies of the episodes' final frames: published by the
    /// navigator and recorded by the monitor (not in `ticks`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_frames: Option<HeldFrames>,
    /// The child processes.
    pub children: Vec<ChildOutcome>,
    /// The recording.
    pub mcap: PathBuf,
    /// The resolved config.
    pub config: PathBuf,
}

/// Frames held after the episodes (transition mode's copies of each final frame).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct HeldFrames {
    /// Published by the navigator.
    pub published: u64,
    /// Recorded by the monitor.
    pub recorded: u64,
}

/// One episode's safety figures, from the monitor's summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeOutcome {
    /// The episode.
    pub episode: u64,
    /// What it flew: its category, or the target flight.
    pub subject: String,
    /// Mean collision share over its frames (%, X_T included).
    pub traj_pct: Option<f64>,
    /// Collision share of its final frame (%).
    pub fin_pct: Option<f64>,
    /// Smallest distance between two drones in the episode (m).
    pub min_distance_m: Option<f32>,
}

/// One transition flight: how the navigator flew it and what the monitor measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TransitionOutcome {
    /// The episode it led into.
    pub episode: u64,
    /// Steps flown (the last state is the episode's X_T).
    pub steps: u64,
    /// ‖g − X‖_F at the end (model units).
    pub distance: f64,
    /// Whether it reached `transition.tolerance` (false: the step cap or the patience
    /// ended it).
    pub reached: bool,
    /// Whether it ended jammed, after `transition.patience` steps without progress.
    pub stalled: bool,
    /// The navigator's wall time for the flight, publication included (ms).
    pub wall_ms: f64,
    /// Transition frames the monitor recorded (`steps − 1` when none was lost).
    pub frames_recorded: u64,
    /// Recorded frames with a drone closer than κ to its nearest neighbour.
    pub frames_with_collisions: u64,
    /// Smallest distance between two drones over the flight (m).
    pub min_distance_m: Option<f32>,
}

struct Running {
    role: &'static str,
    child: Child,
    status: Option<ExitStatus>,
}

fn sibling_binary(name: &str) -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe().context("locating the generator binary")?;
    let dir = me.parent().context("the generator binary has no folder")?;
    // Test binaries live in target/<profile>/deps; the process binaries one level up.
    for candidate in [dir.join(name), dir.join("..").join(name)] {
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    bail!(
        "cannot find the `{name}` binary next to {}: build the workspace (cargo build --release --bins)",
        me.display()
    )
}

/// Runs one of the monitor's offline commands (`monitor report`, `join`, `frames`: the
/// recording format is the monitor's, so the generator reads recordings only through it) and
/// returns its standard output; a failure carries the command and the tail of its stderr.
pub fn monitor_tool<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> anyhow::Result<String> {
    let bin = sibling_binary("monitor")?;
    let out = Command::new(&bin)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("starting {}", bin.display()))?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(8).collect();
        let shown: Vec<String> = args
            .iter()
            .map(|a| a.as_ref().to_string_lossy().into_owned())
            .collect();
        bail!(
            "`monitor {}` exited with {}: {}",
            shown.join(" "),
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        );
    }
    String::from_utf8(out.stdout).context("monitor printed non-UTF-8 output")
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid has no memory-safety preconditions.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

/// Runs a show: spawns the three processes and waits for them.
pub fn run_show(
    config: &ShowConfig,
    dir: &Path,
    ipc_root: Option<&Path>,
    quiet_children: bool,
) -> anyhow::Result<ShowSummary> {
    let paths = ShowPaths::new(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for stale in [
        &paths.mcap,
        &paths.monitor_summary,
        &paths.navigator_summary,
    ] {
        let _ = std::fs::remove_file(stale);
    }
    config.save(&paths.config)?;
    let run_id = format!(
        "show-{}-{}",
        std::process::id(),
        genswarms_common::clock::monotonic_ns() % 1_000_000
    );
    let common = |cmd: &mut Command| {
        cmd.arg("--config")
            .arg(&paths.config)
            .arg("--run-id")
            .arg(&run_id);
        if let Some(root) = ipc_root {
            cmd.arg("--ipc-root").arg(root);
        }
        if quiet_children {
            cmd.stdout(Stdio::null());
        }
    };

    let interrupted = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupted))
        .context("installing the SIGINT handler")?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&interrupted))
        .context("installing the SIGTERM handler")?;

    let started = Instant::now();
    let mut children: Vec<Running> = Vec::new();
    let spawn = |role: &'static str, mut cmd: Command| -> anyhow::Result<Running> {
        let child = cmd
            .spawn()
            .with_context(|| format!("starting the {role} ({cmd:?})"))?;
        Ok(Running {
            role,
            child,
            status: None,
        })
    };
    let mut monitor = Command::new(sibling_binary("monitor")?);
    common(&mut monitor);
    monitor
        .arg("--out")
        .arg(&paths.mcap)
        .arg("--summary")
        .arg(&paths.monitor_summary);
    let mut generator = Command::new(std::env::current_exe()?);
    generator.arg("node");
    common(&mut generator);
    let mut navigator = Command::new(sibling_binary("navigator")?);
    common(&mut navigator);
    navigator.arg("--summary").arg(&paths.navigator_summary);

    let launch = || -> anyhow::Result<Vec<Running>> {
        let mut v = Vec::new();
        if config.ipc.require_monitor {
            v.push(spawn("monitor", monitor)?);
        }
        v.push(spawn("generator", generator)?);
        v.push(spawn("navigator", navigator)?);
        Ok(v)
    };
    match launch() {
        Ok(v) => children = v,
        Err(e) => {
            for c in &mut children {
                let _ = c.child.kill();
            }
            return Err(e);
        }
    }

    // Wait; on a failure or a signal, stop the others (SIGTERM, then SIGKILL after a grace).
    let mut stopping: Option<Instant> = None;
    let grace = Duration::from_secs(5);
    loop {
        for c in children.iter_mut().filter(|c| c.status.is_none()) {
            if let Some(s) = c.child.try_wait()? {
                c.status = Some(s);
                if !s.success() && stopping.is_none() {
                    log::error!("the {} failed ({s}); stopping the show", c.role);
                    stopping = Some(Instant::now());
                }
            }
        }
        if children.iter().all(|c| c.status.is_some()) {
            break;
        }
        if interrupted.load(Ordering::Relaxed) && stopping.is_none() {
            log::warn!("interrupted: stopping the show");
            stopping = Some(Instant::now());
        }
        if let Some(since) = stopping {
            for c in children.iter().filter(|c| c.status.is_none()) {
                signal(
                    &c.child,
                    if since.elapsed() < grace {
                        libc::SIGTERM
                    } else {
                        libc::SIGKILL
                    },
                );
            }
        }
        // Reaping children: a short sleep is the portable way without a SIGCHLD handler; it
        // does not touch the show's lockstep loop, which runs in the children.
        std::thread::sleep(Duration::from_millis(20));
    }
    let wall_s = started.elapsed().as_secs_f64();
    summarise(
        config,
        &paths,
        &children,
        wall_s,
        interrupted.load(Ordering::Relaxed),
    )
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

fn summarise(
    config: &ShowConfig,
    paths: &ShowPaths,
    children: &[Running],
    wall_s: f64,
    interrupted: bool,
) -> anyhow::Result<ShowSummary> {
    let nav = read_json(&paths.navigator_summary);
    let mon = read_json(&paths.monitor_summary);
    let mut failed = Vec::new();
    if interrupted {
        failed.push("the show was interrupted".to_string());
    }
    for c in children {
        if !c.status.is_some_and(|s| s.success()) {
            failed.push(format!(
                "the {} exited with {}",
                c.role,
                c.status.map_or("no status".into(), |s| s.to_string())
            ));
        }
    }
    let u = |v: &Option<serde_json::Value>, k: &str| {
        v.as_ref().and_then(|v| v[k].as_u64()).unwrap_or(0)
    };
    let f = |v: &Option<serde_json::Value>, k: &str| {
        v.as_ref().and_then(|v| v[k].as_f64()).unwrap_or(0.0)
    };
    let episodes = u(&nav, "episodes");
    let ticks = u(&nav, "ticks");
    let expected = config.episodes as u64 * (config.steps as u64 + 1);
    if ticks != expected && failed.is_empty() {
        failed.push(format!(
            "the navigator published {ticks} of {expected} frames"
        ));
    }
    let eps = mon
        .as_ref()
        .and_then(|m| m["episodes"].as_array().cloned())
        .unwrap_or_default();
    let recorded: u64 = eps
        .iter()
        .filter_map(|e| e["ticks_recorded"].as_u64())
        .sum();
    let dropped = u(&mon, "dropped_frames");
    if config.ipc.require_monitor && recorded != expected {
        failed.push(format!(
            "the monitor recorded {recorded} of {expected} frames ({dropped} dropped)"
        ));
    }
    let last = eps.last();
    let fin = last.and_then(|e| e["fin_pct"].as_f64());
    let per_episode: Vec<EpisodeOutcome> = eps
        .iter()
        .map(|e| {
            let episode = e["episode"].as_u64().unwrap_or(0);
            EpisodeOutcome {
                episode,
                subject: config
                    .field
                    .category_of(episode)
                    .unwrap_or("target flight")
                    .to_string(),
                traj_pct: e["traj_pct"].as_f64(),
                fin_pct: e["fin_pct"].as_f64(),
                min_distance_m: e["min_distance_m"].as_f64().map(|d| d as f32),
            }
        })
        .collect();
    // Every episode's final frame is checked, not only the last one's.
    let unsafe_ends: Vec<&EpisodeOutcome> = per_episode
        .iter()
        .filter(|e| e.fin_pct.is_some_and(|f| f > 0.0))
        .collect();
    match unsafe_ends.as_slice() {
        [] => {}
        [one] if per_episode.len() == 1 => failed.push(format!(
            "{:.3}% of the drones are closer than κ at the final frame",
            one.fin_pct.unwrap_or(0.0)
        )),
        some => {
            let listed: Vec<String> = some.iter().take(8).map(|e| e.episode.to_string()).collect();
            failed.push(format!(
                "{} of {} episodes end with drones closer than κ at the final frame (episode {}{})",
                some.len(),
                per_episode.len(),
                listed.join(", "),
                if some.len() > 8 { ", …" } else { "" }
            ));
        }
    }
    let min_distance_m = eps
        .iter()
        .filter_map(|e| e["min_distance_m"].as_f64())
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |x| x.min(d))))
        .map(|d| d as f32);
    let transitions = transition_outcomes(&nav, &eps);
    for t in &transitions {
        if t.frames_with_collisions > 0 {
            failed.push(format!(
                "the transition into episode {} had {} frames with drones closer than κ",
                t.episode, t.frames_with_collisions
            ));
        }
        if config.ipc.require_monitor && t.frames_recorded + 1 != t.steps.max(1) {
            failed.push(format!(
                "the monitor recorded {} of the {} frames of the transition into episode {}",
                t.frames_recorded,
                t.steps.saturating_sub(1),
                t.episode
            ));
        }
    }
    let held_frames = config.transition.enabled.then(|| HeldFrames {
        published: u(&nav, "hold_frames"),
        recorded: eps.iter().filter_map(|e| e["hold_frames"].as_u64()).sum(),
    });
    if let Some(h) = held_frames {
        let asked = episodes * config.transition.hold as u64;
        if h.published != asked && failed.is_empty() {
            failed.push(format!(
                "the navigator held {} of {asked} copies of the episodes' final frames",
                h.published
            ));
        }
        if config.ipc.require_monitor && h.recorded != h.published {
            failed.push(format!(
                "the monitor recorded {} of the {} held copies of the episodes' final frames",
                h.recorded, h.published
            ));
        }
    }
    Ok(ShowSummary {
        ok: failed.is_empty(),
        failed_checks: failed,
        drones: config.drones,
        steps: config.steps,
        episodes,
        ticks,
        ticks_recorded: recorded,
        dropped_frames: dropped,
        wall_s,
        median_field_wait_us: f(&nav, "median_field_wait_us"),
        median_step_us: f(&nav, "median_step_us"),
        max_setup_ms: f(&nav, "max_setup_ms"),
        traj_pct: last.and_then(|e| e["traj_pct"].as_f64()),
        fin_pct: fin,
        min_distance_m,
        quarantined: u(&nav, "quarantined"),
        late_fields: u(&nav, "held"),
        field_deadline_ms: config.ipc.field_deadline_ms,
        per_episode,
        transitions,
        held_frames,
        children: children
            .iter()
            .map(|c| ChildOutcome {
                role: c.role,
                code: c.status.and_then(|s| s.code()),
            })
            .collect(),
        mcap: paths.mcap.clone(),
        config: paths.config.clone(),
    })
}

/// The navigator's transition reports joined with the monitor's transition summaries.
fn transition_outcomes(
    nav: &Option<serde_json::Value>,
    eps: &[serde_json::Value],
) -> Vec<TransitionOutcome> {
    let flights = nav
        .as_ref()
        .and_then(|n| n["transitions"].as_array().cloned())
        .unwrap_or_default();
    flights
        .iter()
        .map(|t| {
            let episode = t["episode"].as_u64().unwrap_or(0);
            let recorded = eps
                .iter()
                .find(|e| e["episode"].as_u64() == Some(episode))
                .map(|e| &e["transition"]);
            let r = |k: &str| recorded.and_then(|v| v[k].as_u64()).unwrap_or(0);
            TransitionOutcome {
                episode,
                steps: t["steps"].as_u64().unwrap_or(0),
                distance: t["distance"].as_f64().unwrap_or(f64::NAN),
                reached: t["reached"].as_bool().unwrap_or(false),
                stalled: t["stalled"].as_bool().unwrap_or(false),
                wall_ms: t["wall_ms"].as_f64().unwrap_or(0.0),
                frames_recorded: r("frames"),
                frames_with_collisions: r("frames_with_collisions"),
                min_distance_m: recorded
                    .and_then(|v| v["min_distance_m"].as_f64())
                    .map(|d| d as f32),
            }
        })
        .collect()
}

/// A tick-0 wait at least this long (ms) gets its own line in the text summary.
const SETUP_LINE_MS: f64 = 500.0;

/// The one-screen text summary.
pub fn render(s: &ShowSummary) -> String {
    let opt = |v: Option<f64>, unit: &str| v.map_or("n/a".to_string(), |v| format!("{v:.3}{unit}"));
    let mut out = String::new();
    out.push_str(&format!(
        "genswarms show: {} drones, {} steps, {} episode(s) — {}\n",
        s.drones,
        s.steps,
        s.episodes,
        if s.ok { "OK" } else { "FAILED" }
    ));
    out.push_str(&format!(
        "  frames      {} published, {} recorded, {} dropped\n",
        s.ticks, s.ticks_recorded, s.dropped_frames
    ));
    out.push_str(&format!(
        "  time        {:.2} s wall, {:.0} µs median generator+IPC per tick\n",
        s.wall_s, s.median_field_wait_us
    ));
    if s.max_setup_ms >= SETUP_LINE_MS {
        out.push_str(&format!(
            "  setup       {:.2} s before the first field{} (the generator's episode setup)\n",
            s.max_setup_ms / 1e3,
            if s.episodes > 1 {
                " of the slowest episode"
            } else {
                ""
            }
        ));
    }
    out.push_str(&format!(
        "  collisions  TRAJ {}  FIN {}  min distance {}{}\n",
        opt(s.traj_pct, " %"),
        opt(s.fin_pct, " %"),
        opt(s.min_distance_m.map(f64::from), " m"),
        if s.per_episode.len() > 1 {
            "  (TRAJ, FIN: the last episode)"
        } else {
            ""
        }
    ));
    // A few episodes get a line each; an evaluation's hundreds do not.
    if (2..=12).contains(&s.per_episode.len()) {
        for e in &s.per_episode {
            out.push_str(&format!(
                "  episode {:<3} {:<13} TRAJ {}  FIN {}  min distance {}\n",
                e.episode,
                e.subject,
                opt(e.traj_pct, " %"),
                opt(e.fin_pct, " %"),
                opt(e.min_distance_m.map(f64::from), " m")
            ));
        }
    }
    if !s.transitions.is_empty() {
        let steps: u64 = s.transitions.iter().map(|t| t.steps).sum();
        let wall_s: f64 = s.transitions.iter().map(|t| t.wall_ms).sum::<f64>() / 1e3;
        let min = s
            .transitions
            .iter()
            .filter_map(|t| t.min_distance_m)
            .fold(None, |m: Option<f32>, d| Some(m.map_or(d, |x| x.min(d))));
        out.push_str(&format!(
            "  transitions {} flights, {} steps in {:.2} s, min distance {}\n",
            s.transitions.len(),
            steps,
            wall_s,
            opt(min.map(f64::from), " m")
        ));
        for t in s.transitions.iter().filter(|t| !t.reached) {
            let why = if t.stalled {
                "jammed (no progress)"
            } else {
                "at the step cap"
            };
            out.push_str(&format!(
                "  transition  into episode {} stopped {why} after {} steps, ‖g − X‖ = {:.2}\n",
                t.episode, t.steps, t.distance
            ));
        }
    }
    if let Some(h) = s.held_frames.filter(|h| h.published > 0) {
        out.push_str(&format!(
            "  held        {} copies of the episodes' final frames ({} recorded)\n",
            h.published, h.recorded
        ));
    }
    if s.late_fields > 0 {
        out.push_str(&format!(
            "  late fields {} waits past ipc.field_deadline_ms = {} ms (the drones held position \
             until the field came)\n",
            s.late_fields, s.field_deadline_ms
        ));
    }
    if s.quarantined > 0 {
        out.push_str(&format!(
            "  quarantined {} drone-ticks (non-finite field)\n",
            s.quarantined
        ));
    }
    out.push_str(&format!("  recording   {}\n", s.mcap.display()));
    out.push_str(&format!("  config      {}\n", s.config.display()));
    for f in &s.failed_checks {
        out.push_str(&format!("  check failed: {f}\n"));
    }
    out
}
