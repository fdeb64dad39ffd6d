//! The summary of a show: what the navigator and the monitor say in their summary files,
//! checked against each other and the config, and its one-screen text.

use std::path::{Path, PathBuf};

use genswarms_common::config::ShowConfig;
use serde::Serialize;

use super::{ShowPaths, Supervision};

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
    /// The realtime loop's figures (realtime shows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeSummary>,
    /// The main latency stages over the whole show, as the monitor measured them
    /// (`monitor latency` on the recording gives every stage).
    pub latency: Vec<LatencyLine>,
    /// Each process's CPU time and peak memory, from its last report.
    pub processes: Vec<ProcessLine>,
    /// Every live cue and its answer, as the monitor recorded them (docs/formats.md §2.4).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub cues: Vec<serde_json::Value>,
    /// What the live view served: its address and the messages handed to clients.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<serde_json::Value>,
    /// What the simulated fleet did (`--fleet sim`): drones, setpoints, reports, the largest
    /// tracking error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sim_fleet: Option<serde_json::Value>,
    /// The child processes.
    pub children: Vec<ChildOutcome>,
    /// The recording.
    pub mcap: PathBuf,
    /// The resolved config.
    pub config: PathBuf,
}

/// One latency stage of the show (µs).
#[derive(Debug, Clone, serde::Serialize)]
pub struct LatencyLine {
    /// The stage (`generator.field`, `sense_to_act`, …).
    pub name: String,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

/// One process's cost.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProcessLine {
    /// `generator`, `navigator` or `monitor`.
    pub role: String,
    /// CPU time as a share of one core over its life (%).
    pub cpu_pct: f64,
    /// CPU time, user and kernel (s).
    pub cpu_s: f64,
    /// Peak resident memory (MiB).
    pub peak_rss_mib: f64,
}

/// The monitor summary's main latency stages and process reports.
fn costs(mon: &Option<serde_json::Value>) -> (Vec<LatencyLine>, Vec<ProcessLine>) {
    let Some(m) = mon else {
        return (Vec::new(), Vec::new());
    };
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(0.0);
    let latency = m["latency"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|s| s["main"].as_bool() == Some(true))
                .map(|s| LatencyLine {
                    name: s["name"].as_str().unwrap_or("?").to_string(),
                    p50_us: f(s, "p50_us"),
                    p99_us: f(s, "p99_us"),
                    max_us: f(s, "max_us"),
                })
                .collect()
        })
        .unwrap_or_default();
    let processes = m["processes"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|p| ProcessLine {
                    role: p["role"].as_str().unwrap_or("?").to_string(),
                    cpu_pct: f(p, "cpu_pct"),
                    cpu_s: f(p, "cpu_user_s") + f(p, "cpu_system_s"),
                    peak_rss_mib: f(p, "peak_rss_mib"),
                })
                .collect()
        })
        .unwrap_or_default();
    (latency, processes)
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

/// p50, p99 and max of a realtime figure.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// A realtime show's control loop, from the navigator's summary and the launcher's
/// supervision.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RealtimeSummary {
    /// The control rate (Hz).
    pub control_hz: f64,
    /// Control ticks run.
    pub control_ticks: u64,
    /// Deadlines missed (ticks skipped after an overrun).
    pub missed_deadlines: u64,
    /// Fields taken into use.
    pub field_updates: u64,
    /// Field updates per second of show.
    pub field_hz: f64,
    /// Age of the field each tick applied (ms).
    pub field_age_ms: Spread,
    /// |actual − nominal period| (µs).
    pub period_jitter_us: Spread,
    /// How late the loop woke (µs).
    pub wake_lateness_us: Spread,
    /// Ticks without a fresh field.
    pub hover_ticks: u64,
    /// Times the generator was started again after it died.
    pub generator_restarts: u32,
    /// Whether the monitor died during the show, so its recording stops early.
    pub recording_partial: bool,
    /// Seconds of show, first state to last.
    pub show_s: f64,
    /// What the scheduling settings could not do.
    pub scheduling_warnings: Vec<String>,
    /// What the fleet link sent (the navigator's report), when the show had one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fleet: Option<serde_json::Value>,
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Sums a show up from the processes' summary files and the supervision.
pub(super) fn summarise(
    config: &ShowConfig,
    paths: &ShowPaths,
    children: &[ChildOutcome],
    seen: &Supervision,
    wall_s: f64,
    interrupted: bool,
) -> anyhow::Result<ShowSummary> {
    let nav = read_json(&paths.navigator_summary);
    let mon = read_json(&paths.monitor_summary);
    let mut failed = Vec::new();
    if interrupted {
        failed.push("the show was interrupted".to_string());
    }
    let realtime = realtime_summary(config, &nav, seen);
    for c in children {
        // In realtime a dead generator was started again, and a dead monitor is a partial
        // recording, said below.
        let tolerated = realtime.is_some() && c.role != "navigator";
        if c.code != Some(0) && !tolerated {
            failed.push(format!(
                "the {} exited with {}",
                c.role,
                c.code
                    .map_or("a signal".to_string(), |code| format!("exit code {code}"))
            ));
        }
    }
    if let Some(why) = &seen.monitor_lost {
        failed.push(format!(
            "the monitor exited during the show ({why}): the recording is partial, readable up \
             to its last chunk"
        ));
    }
    let u = |v: &Option<serde_json::Value>, k: &str| {
        v.as_ref().and_then(|v| v[k].as_u64()).unwrap_or(0)
    };
    let f = |v: &Option<serde_json::Value>, k: &str| {
        v.as_ref().and_then(|v| v[k].as_f64()).unwrap_or(0.0)
    };
    let episodes = u(&nav, "episodes");
    let ticks = u(&nav, "ticks");
    // Lockstep: K + 1 frames an episode. Realtime: as many as the navigator published (hovers
    // lengthen an episode), and every one of them recorded.
    let expected = if realtime.is_some() {
        ticks
    } else {
        config.episodes as u64 * (config.steps as u64 + 1)
    };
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
    if config.ipc.require_monitor && recorded != expected && seen.monitor_lost.is_none() {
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
                // A live cue's episode names its own field.
                subject: match e["field"].as_str() {
                    Some(f) if f != genswarms_common::cue::describe(&config.field) => {
                        f.trim_start_matches("category ").to_string()
                    }
                    _ => config
                        .field
                        .category_of(episode)
                        .unwrap_or("target flight")
                        .to_string(),
                },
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
    let (latency, processes) = costs(&mon);
    let held_frames = config.transition.enabled.then(|| HeldFrames {
        published: u(&nav, "hold_frames"),
        recorded: eps.iter().filter_map(|e| e["hold_frames"].as_u64()).sum(),
    });
    if let Some(h) = held_frames {
        let asked = episodes * config.transition.hold as u64;
        // Realtime holds are ticks, and a show's last episode holds only when cued.
        if h.published != asked && failed.is_empty() && realtime.is_none() {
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
        realtime,
        latency,
        processes,
        cues: mon
            .as_ref()
            .and_then(|m| m["cues"].as_array().cloned())
            .unwrap_or_default(),
        live: mon
            .as_ref()
            .map(|m| m["live"].clone())
            .filter(|l| !l.is_null()),
        sim_fleet: read_json(&paths.sim_fleet_report),
        children: children.to_vec(),
        mcap: paths.mcap.clone(),
        config: paths.config.clone(),
    })
}

/// The realtime figures, for a realtime show.
fn realtime_summary(
    config: &ShowConfig,
    nav: &Option<serde_json::Value>,
    seen: &Supervision,
) -> Option<RealtimeSummary> {
    if !config.realtime.enabled {
        return None;
    }
    let r = nav.as_ref().map(|n| &n["realtime"]);
    let f = |k: &str| r.and_then(|r| r[k].as_f64()).unwrap_or(0.0);
    let u = |k: &str| r.and_then(|r| r[k].as_u64()).unwrap_or(0);
    let spread = |k: &str| Spread {
        p50: r.and_then(|r| r[k]["p50"].as_f64()).unwrap_or(0.0),
        p99: r.and_then(|r| r[k]["p99"].as_f64()).unwrap_or(0.0),
        max: r.and_then(|r| r[k]["max"].as_f64()).unwrap_or(0.0),
    };
    Some(RealtimeSummary {
        control_hz: f64::from(config.realtime.control_hz),
        control_ticks: u("control_ticks"),
        missed_deadlines: u("missed_deadlines"),
        field_updates: u("field_updates"),
        field_hz: f("field_hz"),
        field_age_ms: spread("field_age_ms"),
        period_jitter_us: spread("period_jitter_us"),
        wake_lateness_us: spread("wake_lateness_us"),
        hover_ticks: u("hover_ticks"),
        generator_restarts: seen.generator_restarts,
        recording_partial: seen.monitor_lost.is_some(),
        show_s: f("show_s"),
        scheduling_warnings: r
            .and_then(|r| r["scheduling"]["warnings"].as_array())
            .map(|w| {
                w.iter()
                    .filter_map(|s| s.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default(),
        fleet: r.map(|r| r["fleet"].clone()).filter(|v| !v.is_null()),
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
    if let Some(r) = &s.realtime {
        out.push_str(&format!(
            "  realtime    {:.1} s at {} Hz: {} ticks, {} missed deadlines, {} hover ticks, {} field \
             updates ({:.1} Hz)\n",
            r.show_s,
            r.control_hz,
            r.control_ticks,
            r.missed_deadlines,
            r.hover_ticks,
            r.field_updates,
            r.field_hz
        ));
        out.push_str(&format!(
            "  field age   p50 {:.1} ms  p99 {:.1} ms  max {:.1} ms;  wake-up late p50 {:.0} µs  p99 \
             {:.0} µs  max {:.0} µs\n",
            r.field_age_ms.p50,
            r.field_age_ms.p99,
            r.field_age_ms.max,
            r.wake_lateness_us.p50,
            r.wake_lateness_us.p99,
            r.wake_lateness_us.max
        ));
        if r.generator_restarts > 0 {
            out.push_str(&format!(
                "  restarts    the generator was started again {} time(s)\n",
                r.generator_restarts
            ));
        }
        for w in &r.scheduling_warnings {
            out.push_str(&format!("  scheduling  {w}\n"));
        }
        if let Some(f) = &r.fleet {
            let us = |k: usize| f["send_us"][k].as_f64().unwrap_or(0.0);
            out.push_str(&format!(
                "  fleet       {}: {} setpoints in {} datagrams on {} port(s), {} send errors; a \
                 tick's send p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs\n",
                f["link"].as_str().unwrap_or("?"),
                f["setpoints"],
                f["datagrams"],
                f["ports"],
                f["send_errors"],
                us(0),
                us(1),
                us(2)
            ));
        }
    }
    if !s.latency.is_empty() {
        let t = |us: f64| {
            if us >= 1e4 {
                format!("{:.1} ms", us / 1e3)
            } else if us >= 100.0 {
                format!("{us:.0} µs")
            } else {
                format!("{us:.1} µs")
            }
        };
        out.push_str("  latency     p50 / p99 / max (monitor latency RUN.mcap: every stage)\n");
        for l in &s.latency {
            out.push_str(&format!(
                "    {:<24}{:>10} {:>10} {:>10}\n",
                l.name,
                t(l.p50_us),
                t(l.p99_us),
                t(l.max_us)
            ));
        }
    }
    if !s.processes.is_empty() {
        let line: Vec<String> = s
            .processes
            .iter()
            .map(|p| {
                format!(
                    "{} {:.0} % CPU ({:.1} s), {:.0} MiB peak",
                    p.role, p.cpu_pct, p.cpu_s, p.peak_rss_mib
                )
            })
            .collect();
        out.push_str(&format!("  processes   {}\n", line.join(" · ")));
    }
    if let Some(live) = &s.live {
        out.push_str(&format!(
            "  live view   ws://{}: {} messages handed to clients\n",
            live["addr"].as_str().unwrap_or("?"),
            live["messages_offered"]
        ));
    }
    if let Some(f) = &s.sim_fleet {
        out.push_str(&format!(
            "  sim fleet   {} drones, {} setpoints taken, {} reports sent, largest tracking error \
             {:.2} m\n",
            f["drones"],
            f["setpoints"],
            f["reports"],
            f["max_tracking_error_m"].as_f64().unwrap_or(0.0)
        ));
    }
    for c in &s.cues {
        out.push_str(&format!(
            "  cue         {} from {}: {}\n",
            if c["accepted"] == true {
                "accepted"
            } else {
                "refused"
            },
            c["sender"].as_str().unwrap_or("?"),
            c["message"].as_str().unwrap_or("")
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
