//! What each process costs the machine: CPU time and peak resident memory, from `getrusage`,
//! published about once a second and once more at the process's end on the `usage` service,
//! so the monitor records every process's figures (`/swarm/process`, docs/formats.md §2.4) and
//! `monitor latency` reports them beside the stage latencies.
//!
//! Reporting is off the critical path: a report is a syscall and a 56-byte sample, sent after
//! the process's work of a tick, never before it.

use std::time::Instant;

use iceoryx2::prelude::ZeroCopySend;

use crate::clock::monotonic_ns;
use crate::msg::Role;

/// How often a running process reports (ns).
pub const REPORT_INTERVAL_NS: u64 = 1_000_000_000;

/// One process's usage so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("genswarms.ProcessUsage")]
#[repr(C)]
pub struct ProcessUsage {
    /// [`Role`] code: 0 generator, 1 navigator, 2 monitor.
    pub role: u32,
    /// The process id.
    pub pid: u32,
    /// 1 in the report sent at the process's end, 0 in the periodic ones.
    pub at_end: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// When it was measured (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Since the process started reporting (ns of wall time).
    pub alive_ns: u64,
    /// CPU time in user mode, all threads (ns).
    pub cpu_user_ns: u64,
    /// CPU time in the kernel, all threads (ns).
    pub cpu_system_ns: u64,
    /// Peak resident set size (bytes).
    pub peak_rss_bytes: u64,
    /// Frames the process dropped so far: the generator's superseded states, the navigator's
    /// superseded fields, the monitor's lost frames.
    pub dropped: u64,
}

const _: () = assert!(core::mem::size_of::<ProcessUsage>() == 64);

/// The role codes of [`ProcessUsage::role`], by name.
pub fn role_code(role: Role) -> u32 {
    match role {
        Role::Generator => 0,
        Role::Navigator => 1,
        Role::Monitor => 2,
    }
}

/// The role a [`ProcessUsage::role`] code names, `None` for an unknown one.
pub fn role_of(code: u32) -> Option<Role> {
    match code {
        0 => Some(Role::Generator),
        1 => Some(Role::Navigator),
        2 => Some(Role::Monitor),
        _ => None,
    }
}

fn timeval_ns(t: libc::timeval) -> u64 {
    (t.tv_sec.max(0) as u64) * 1_000_000_000 + (t.tv_usec.max(0) as u64) * 1000
}

impl ProcessUsage {
    /// This process's usage now (zeros where `getrusage` fails, which it does not on Linux).
    pub fn measure(role: Role, started: Instant, dropped: u64, at_end: bool) -> Self {
        // SAFETY: getrusage writes a plain C struct we own.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } == 0;
        Self {
            role: role_code(role),
            pid: std::process::id(),
            at_end: u32::from(at_end),
            _pad: 0,
            stamp_ns: monotonic_ns(),
            alive_ns: started.elapsed().as_nanos() as u64,
            cpu_user_ns: if ok { timeval_ns(ru.ru_utime) } else { 0 },
            cpu_system_ns: if ok { timeval_ns(ru.ru_stime) } else { 0 },
            // Linux reports ru_maxrss in KiB.
            peak_rss_bytes: if ok {
                (ru.ru_maxrss.max(0) as u64) * 1024
            } else {
                0
            },
            dropped,
        }
    }
}

/// Publishes a process's usage about once a second and at its end.
pub struct UsageReporter {
    role: Role,
    started: Instant,
    publisher: crate::topic::UsagePublisher,
    next_ns: u64,
}

impl UsageReporter {
    /// A reporter for `role` on `publisher`; it reports at once, so the monitor knows the
    /// process from its start.
    pub fn new(role: Role, publisher: crate::topic::UsagePublisher) -> Self {
        let mut r = Self {
            role,
            started: Instant::now(),
            publisher,
            next_ns: 0,
        };
        r.maybe(0);
        r
    }

    /// Reports if a second has passed since the last report.
    pub fn maybe(&mut self, dropped: u64) {
        let now = monotonic_ns();
        if now < self.next_ns {
            return;
        }
        self.next_ns = now + REPORT_INTERVAL_NS;
        self.send(dropped, false);
    }

    /// The report at the process's end.
    pub fn finish(&mut self, dropped: u64) {
        self.send(dropped, true);
    }

    fn send(&self, dropped: u64, at_end: bool) {
        let usage = ProcessUsage::measure(self.role, self.started, dropped, at_end);
        if let Err(e) = self.publisher.publish(usage) {
            log::debug!("usage report not sent: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usage_grows_with_work_and_names_its_process() {
        let started = Instant::now();
        let a = ProcessUsage::measure(Role::Navigator, started, 3, false);
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let _buf = std::hint::black_box(vec![1u8; 32 << 20]);
        let b = ProcessUsage::measure(Role::Navigator, started, 3, true);
        assert_eq!(role_of(a.role), Some(Role::Navigator));
        assert_eq!(a.pid, std::process::id());
        assert!(b.cpu_user_ns + b.cpu_system_ns > a.cpu_user_ns + a.cpu_system_ns);
        assert!(
            b.peak_rss_bytes >= 32 << 20,
            "32 MiB touched: {}",
            b.peak_rss_bytes
        );
        assert_eq!((a.at_end, b.at_end), (0, 1));
        assert!(b.stamp_ns > a.stamp_ns && b.alive_ns >= a.alive_ns);
    }
}
