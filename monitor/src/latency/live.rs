//! The monitor's live latency: every recorded frame's samples go into the whole run's
//! histograms and a window's; about once a second the window becomes a `/swarm/latency`
//! message (running p50/p99/max per stage, for a Foxglove Plot panel) and starts again.

use serde::Serialize;

use super::hist::{StageSet, StageStat};
use super::stages::{Collector, Mode};
use super::stamps::FrameTiming;

/// Wall time a window covers (ns).
pub const WINDOW_NS: u64 = 1_000_000_000;

/// One `/swarm/latency` message (`genswarms.LatencyWindow`).
#[derive(Debug, Clone, Serialize)]
pub struct LatencyWindow {
    /// `lockstep` or `realtime`.
    pub mode: &'static str,
    /// Seconds of wall time the window covers.
    pub window_s: f64,
    /// State frames in the window.
    pub frames: u64,
    /// Realtime: deadlines missed in the window.
    pub missed_deadlines: u64,
    /// Realtime: ticks without a fresh field in the window.
    pub hover_ticks: u64,
    /// Frames whose stamps were missing or out of order in the window.
    pub broken_frames: u64,
    /// The stages with samples in the window (a Foxglove path picks one by name:
    /// `/swarm/latency.stages[:]{name=="sense_to_act"}.p99_us`).
    pub stages: Vec<StageStat>,
}

/// Latency of a show as it runs.
#[derive(Debug)]
pub struct LiveLatency {
    collector: Collector,
    run: StageSet,
    window: StageSet,
    window_start_ns: Option<u64>,
    at_window_start: (u64, u64, u64, u64),
}

impl LiveLatency {
    /// Live latency of a show of `mode`.
    pub fn new(mode: Mode) -> Self {
        Self {
            collector: Collector::new(mode),
            run: StageSet::new(mode),
            window: StageSet::new(mode),
            window_start_ns: None,
            at_window_start: (0, 0, 0, 0),
        }
    }

    /// Takes one frame; at `now_ns` a second after the window began, returns the window's
    /// message and starts the next.
    pub fn frame(&mut self, f: &FrameTiming, now_ns: u64) -> Option<LatencyWindow> {
        let (run, window) = (&mut self.run, &mut self.window);
        self.collector.frame(f, |id, ns| {
            run.record(id, ns);
            window.record(id, ns);
        });
        let start = *self.window_start_ns.get_or_insert(now_ns);
        if now_ns < start + WINDOW_NS {
            return None;
        }
        let c = &self.collector;
        let (frames, missed, hover, broken) = self.at_window_start;
        let message = LatencyWindow {
            mode: c.mode().name(),
            window_s: (now_ns - start) as f64 / 1e9,
            frames: c.frames - frames,
            missed_deadlines: c.missed_deadlines - missed,
            hover_ticks: c.hover_ticks - hover,
            broken_frames: c.broken_frames - broken,
            stages: self.window.stats(),
        };
        self.at_window_start = (c.frames, c.missed_deadlines, c.hover_ticks, c.broken_frames);
        self.window.reset();
        self.window_start_ns = Some(now_ns);
        Some(message)
    }

    /// The whole run's figures so far.
    pub fn run_stats(&self) -> Vec<StageStat> {
        self.run.stats()
    }

    /// The collector (counts and problems so far).
    pub fn collector(&self) -> &Collector {
        &self.collector
    }
}
