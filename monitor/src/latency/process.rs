//! A process's CPU time and memory as recorded on `/swarm/process` (`genswarms.ProcessUsage`).

use genswarms_common::usage::{ProcessUsage, role_of};
use serde::{Deserialize, Serialize};

/// One usage report, in readable units.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessRecord {
    /// `generator`, `navigator` or `monitor`.
    pub role: String,
    /// Its process id.
    pub pid: u32,
    /// Whether it is the report of the process's end (else a periodic one).
    pub at_end: bool,
    /// Seconds since it started reporting.
    pub alive_s: f64,
    /// CPU time in user mode, all threads (s).
    pub cpu_user_s: f64,
    /// CPU time in the kernel (s).
    pub cpu_system_s: f64,
    /// CPU time as a share of one core over its life (%).
    pub cpu_pct: f64,
    /// Peak resident set size (MiB).
    pub peak_rss_mib: f64,
    /// Frames it dropped (generator: superseded states; navigator: superseded fields;
    /// monitor: lost frames).
    pub dropped: u64,
}

impl ProcessRecord {
    /// The record of `u`.
    pub fn of(u: &ProcessUsage) -> Self {
        let cpu = (u.cpu_user_ns + u.cpu_system_ns) as f64;
        Self {
            role: role_of(u.role).map_or("unknown", |r| r.name()).to_string(),
            pid: u.pid,
            at_end: u.at_end != 0,
            alive_s: u.alive_ns as f64 / 1e9,
            cpu_user_s: u.cpu_user_ns as f64 / 1e9,
            cpu_system_s: u.cpu_system_ns as f64 / 1e9,
            cpu_pct: if u.alive_ns > 0 {
                100.0 * cpu / u.alive_ns as f64
            } else {
                0.0
            },
            peak_rss_mib: u.peak_rss_bytes as f64 / (1024.0 * 1024.0),
            dropped: u.dropped,
        }
    }
}

/// The latest report of each process (by role and pid: a restarted generator is another
/// process), in the order they first reported.
#[derive(Debug, Clone, Default)]
pub struct Processes {
    latest: Vec<ProcessRecord>,
}

impl Processes {
    /// Keeps `r` as its process's latest report (an end report is never replaced by a
    /// periodic one that arrived late).
    pub fn update(&mut self, r: ProcessRecord) {
        match self
            .latest
            .iter_mut()
            .find(|p| p.role == r.role && p.pid == r.pid)
        {
            Some(p) if p.at_end && !r.at_end => {}
            Some(p) => *p = r,
            None => self.latest.push(r),
        }
    }

    /// The latest reports.
    pub fn all(&self) -> &[ProcessRecord] {
        &self.latest
    }
}
