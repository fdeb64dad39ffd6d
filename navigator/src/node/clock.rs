//! The control loop's clock: absolute deadlines on `CLOCK_MONOTONIC`, tick k due at
//! start + k·period, slept to with `clock_nanosleep(TIMER_ABSTIME)` so that no tick's lateness
//! carries into the next (a relative sleep drifts by every wake-up's lateness).

use genswarms_common::clock::monotonic_ns;

/// Deadlines of one control loop.
#[derive(Debug, Clone, Copy)]
pub(super) struct Deadlines {
    start_ns: u64,
    period_ns: u64,
}

impl Deadlines {
    /// Deadlines every `period_ns` from now (tick 0 is due now).
    pub(super) fn start(period_ns: u64) -> Self {
        Self {
            start_ns: monotonic_ns(),
            period_ns: period_ns.max(1),
        }
    }

    /// When tick `k` is due (monotonic ns).
    pub(super) fn due(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// The last tick due at or before `ns`.
    pub(super) fn tick_at(&self, ns: u64) -> u64 {
        ns.saturating_sub(self.start_ns) / self.period_ns
    }

    /// The period (ns).
    pub(super) fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

/// Sleeps until the monotonic time `deadline_ns` (returning at once when it has passed) and
/// returns when it woke. A signal's interruption sleeps again: the loop looks for SIGINT and
/// SIGTERM itself, every tick.
pub(super) fn sleep_until(deadline_ns: u64) -> u64 {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return monotonic_ns();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_never_drift_and_a_late_wake_names_the_tick_it_is_in() {
        let d = Deadlines::start(5_000_000);
        assert_eq!(d.due(3) - d.due(0), 15_000_000);
        assert_eq!(d.tick_at(d.due(7) + 4_999_999), 7);
        let woke = sleep_until(d.due(2));
        assert!(woke >= d.due(2), "an absolute sleep never wakes early");
        // A deadline in the past returns at once.
        let past = sleep_until(d.due(0));
        assert!(past >= woke);
    }
}
