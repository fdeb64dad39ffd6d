//! Scheduling for the realtime control thread: a SCHED_FIFO priority, CPU affinity and locked
//! memory, as `[realtime]` asks. Each needs a privilege a show PC's service grants
//! (`LimitRTPRIO`, `LimitMEMLOCK`, or CAP_SYS_NICE and CAP_IPC_LOCK); without it the show still
//! runs, and one warning names what is missing.

use genswarms_common::config::RealtimeConfig;

/// What was applied, and what could not be.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Scheduling {
    /// The SCHED_FIFO priority in force (0: the default scheduler).
    pub priority: u8,
    /// The CPUs the control thread is pinned to (empty: any).
    pub cpus: Vec<u16>,
    /// Whether the process's memory is locked.
    pub memory_locked: bool,
    /// What could not be applied, in words.
    pub warnings: Vec<String>,
}

fn os_error() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Applies `rt`'s settings to the calling thread (and, for the memory lock, the process).
pub(super) fn apply(rt: &RealtimeConfig) -> Scheduling {
    let mut s = Scheduling::default();
    // A timer slack of 1 ns: the kernel otherwise lets a normal thread's timed sleep run up to
    // 50 µs late, to batch wake-ups (prctl(2); SCHED_FIFO threads have none). No privilege.
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and affects the calling thread only.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
    if rt.priority > 0 {
        let param = libc::sched_param {
            sched_priority: i32::from(rt.priority),
        };
        // SAFETY: setting the calling thread's own policy; `param` is a valid sched_param.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            s.priority = rt.priority;
        } else {
            s.warnings.push(format!(
                "realtime.priority = {}: SCHED_FIFO refused ({}); needs CAP_SYS_NICE or an \
                 RLIMIT_RTPRIO of at least {} (systemd: LimitRTPRIO=); the control thread \
                 runs on the default scheduler",
                rt.priority,
                std::io::Error::from_raw_os_error(rc),
                rt.priority
            ));
        }
    }
    if !rt.cpus.is_empty() {
        // SAFETY: a zeroed cpu_set_t is an empty set; CPU_SET writes within it for cpu < 1024.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &cpu in &rt.cpus {
                if usize::from(cpu) < 8 * std::mem::size_of::<libc::cpu_set_t>() {
                    libc::CPU_SET(usize::from(cpu), &mut set);
                }
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            s.cpus = rt.cpus.clone();
        } else {
            s.warnings.push(format!(
                "realtime.cpus = {:?}: sched_setaffinity refused ({}); the control thread runs \
                 on any CPU",
                rt.cpus,
                os_error()
            ));
        }
    }
    if rt.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            s.memory_locked = true;
        } else {
            s.warnings.push(format!(
                "realtime.lock_memory: mlockall refused ({}); needs CAP_IPC_LOCK or a larger \
                 RLIMIT_MEMLOCK (systemd: LimitMEMLOCK=infinity); pages may fault in a tick",
                os_error()
            ));
        }
    }
    for w in &s.warnings {
        log::warn!("{w}");
    }
    s
}
