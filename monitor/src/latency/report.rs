//! `monitor latency RUN.mcap… --out DIR`: where every microsecond of a tick went, from
//! recordings, streaming (one chunk in memory, whatever the file's size): per stage count,
//! p50, p90, p99, p99.9 and max, the control loop's figures, each process's CPU time and
//! memory, several recordings side by side; `latency.md`, `latency.json` and figures.
//!
//! Frames whose stamps are missing or out of order are left out of every stage and listed by
//! frame; the command then exits 1, with the files written.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::gather::gather;
use super::hist::StageStat;
use super::process::ProcessRecord;
use super::stages::STAGES;
use crate::report::reader::ReadError;

/// Errors of `monitor latency`.
#[derive(Debug, thiserror::Error)]
pub enum LatencyError {
    /// A recording cannot be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// A recording holds no stamped frame.
    #[error("{path}: {why}")]
    Unusable {
        /// The recording.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// Writing an output failed.
    #[error("writing {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Drawing a figure failed.
    #[error(transparent)]
    Figure(#[from] genswarms_common::figures::FigureError),
}

impl LatencyError {
    /// Whether the user's input is at fault (exit 2), not the machine.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, LatencyError::Read(_) | LatencyError::Unusable { .. })
    }
}

/// Options of `monitor latency`.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    /// The recordings, side by side in the order given.
    pub recordings: Vec<PathBuf>,
    /// Where `latency.md`, `latency.json` and the figures go.
    pub out: PathBuf,
    /// Whether to draw the figures.
    pub figures: bool,
    /// Whether to show a progress bar.
    pub progress: bool,
}

/// The control loop of a recording.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ControlLoop {
    /// The nominal period (µs; realtime).
    pub period_us: Option<f64>,
    /// State frames recorded.
    pub frames: u64,
    /// Realtime: deadlines missed.
    pub missed_deadlines: u64,
    /// Realtime: ticks without a fresh field.
    pub hover_ticks: u64,
}

/// One recording's latency (`latency.json`'s `recordings[]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecordingLatency {
    /// The file.
    pub path: PathBuf,
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// Drones.
    pub drones: u32,
    /// Every stage with samples, in tick order.
    pub stages: Vec<StageStat>,
    /// The control loop.
    pub control: ControlLoop,
    /// Each process's last usage report.
    pub processes: Vec<ProcessRecord>,
    /// Frames the monitor lost while recording (the largest count its frames carry).
    pub dropped_frames: u64,
    /// Frames whose stamps were missing or out of order (left out of every stage).
    pub broken_frames: u64,
    /// The first of them, by frame.
    pub problems: Vec<String>,
    /// Whether the file was cut short.
    pub truncated: bool,
    /// Realtime: whether the per-tick stages are corrected for coordinated omission.
    pub corrected: bool,
}

/// `latency.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LatencyReport {
    /// The recordings, in the order given.
    pub recordings: Vec<RecordingLatency>,
}

impl LatencyReport {
    /// Frames with bad stamps over every recording.
    pub fn broken_frames(&self) -> u64 {
        self.recordings.iter().map(|r| r.broken_frames).sum()
    }
}

/// Runs `monitor latency`: reads every recording, writes `latency.md`, `latency.json` and the
/// figures into `opts.out`, and returns the report (its [`LatencyReport::broken_frames`] say
/// whether every stamp was in order).
pub fn run(opts: &LatencyOptions) -> Result<LatencyReport, LatencyError> {
    std::fs::create_dir_all(&opts.out).map_err(|source| LatencyError::Output {
        path: opts.out.clone(),
        source,
    })?;
    let total: u64 = opts
        .recordings
        .iter()
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .sum();
    let bar = genswarms_common::progress::bar(opts.progress, total, "reading", "bytes");
    let mut recordings = Vec::new();
    let mut figures = Vec::new();
    for (k, path) in opts.recordings.iter().enumerate() {
        let g = gather(path, &bar)?;
        if opts.figures {
            figures.extend(super::figures::draw(&opts.out, k + 1, &g)?);
        }
        recordings.push(g.latency);
    }
    bar.finish_and_clear();
    let report = LatencyReport { recordings };
    let json = serde_json::to_string_pretty(&report).expect("the report serialises");
    write(&opts.out.join("latency.json"), &json)?;
    write(
        &opts.out.join("latency.md"),
        &markdown(&report, &figures, &opts.out),
    )?;
    Ok(report)
}

fn write(path: &Path, text: &str) -> Result<(), LatencyError> {
    std::fs::write(path, text).map_err(|source| LatencyError::Output {
        path: path.to_path_buf(),
        source,
    })
}

fn f(us: f64) -> String {
    if us >= 100.0 {
        format!("{us:.0}")
    } else {
        format!("{us:.1}")
    }
}

/// `latency.md`: the recordings side by side, then each in full.
pub fn markdown(report: &LatencyReport, figures: &[PathBuf], out: &Path) -> String {
    use std::fmt::Write;
    let mut md = String::from("# Latency\n\n");
    md.push_str(
        "Written by `monitor latency` (docs/architecture.md, \"Latency\"). Times in µs, \
         CLOCK_MONOTONIC on one host; percentiles by nearest rank to three significant digits \
         (hdrhistogram), max exact. In a realtime recording the per-tick stages are corrected \
         for coordinated omission against the control period.\n\n",
    );
    md.push_str("| # | recording | mode | drones | frames | period µs | missed deadlines | hover ticks | dropped | broken frames |\n|---:|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for (k, r) in report.recordings.iter().enumerate() {
        let _ = writeln!(
            md,
            "| {} | `{}`{} | {} | {} | {} | {} | {} | {} | {} | {} |",
            k + 1,
            r.path.display(),
            if r.truncated { " (cut short)" } else { "" },
            r.mode,
            r.drones,
            r.control.frames,
            r.control.period_us.map_or("—".into(), f),
            r.control.missed_deadlines,
            r.control.hover_ticks,
            r.dropped_frames,
            r.broken_frames
        );
    }
    md.push_str("\n## Side by side: p50 / p99 / max (µs)\n\n| stage |");
    for k in 0..report.recordings.len() {
        let _ = write!(md, " #{} |", k + 1);
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(report.recordings.len()));
    md.push('\n');
    for d in STAGES.iter() {
        let cells: Vec<String> = report
            .recordings
            .iter()
            .map(|r| {
                r.stages
                    .iter()
                    .find(|s| s.name == d.name)
                    .map_or("—".into(), |s| {
                        format!("{} / {} / {}", f(s.p50_us), f(s.p99_us), f(s.max_us))
                    })
            })
            .collect();
        if cells.iter().all(|c| c == "—") {
            continue;
        }
        let _ = writeln!(md, "| `{}` | {} |", d.name, cells.join(" | "));
    }
    for (k, r) in report.recordings.iter().enumerate() {
        let _ = writeln!(md, "\n## #{}: `{}`\n", k + 1, r.path.display());
        md.push_str("| stage | what | count | p50 | p90 | p99 | p99.9 | max |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
        for s in &r.stages {
            let what = STAGES
                .iter()
                .find(|d| d.name == s.name)
                .map_or("", |d| d.what);
            let _ = writeln!(
                md,
                "| `{}` | {} | {} | {} | {} | {} | {} | {} |",
                s.name,
                what,
                s.count,
                f(s.p50_us),
                f(s.p90_us),
                f(s.p99_us),
                f(s.p999_us),
                f(s.max_us)
            );
        }
        if !r.processes.is_empty() {
            md.push_str("\n| process | pid | CPU user s | CPU system s | CPU % of a core | peak RSS MiB | dropped | report |\n|---|---:|---:|---:|---:|---:|---:|---|\n");
            for p in &r.processes {
                let _ = writeln!(
                    md,
                    "| {} | {} | {:.2} | {:.2} | {:.1} | {:.1} | {} | {} |",
                    p.role,
                    p.pid,
                    p.cpu_user_s,
                    p.cpu_system_s,
                    p.cpu_pct,
                    p.peak_rss_mib,
                    p.dropped,
                    if p.at_end {
                        "at its end"
                    } else {
                        "periodic (no end report)"
                    }
                );
            }
        }
        if r.broken_frames > 0 {
            let _ = writeln!(
                md,
                "\n**{} frames have missing or out-of-order stamps** and are left out of every \
                 stage; the first:\n",
                r.broken_frames
            );
            for p in &r.problems {
                let _ = writeln!(md, "- {p}");
            }
        }
        let mine: Vec<&PathBuf> = figures
            .iter()
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(&format!("latency-{}-", k + 1)))
            })
            .collect();
        if !mine.is_empty() {
            md.push('\n');
            for p in mine {
                let rel = p.strip_prefix(out).unwrap_or(p);
                let _ = writeln!(md, "![{}]({})", rel.display(), rel.display());
            }
        }
    }
    md
}
