//! The launcher behind `generator show`: it resolves one config, writes it to the output
//! folder, and runs the monitor, the navigator and a generator node as child processes with
//! that config and a fresh run id, then sums up the show from their summary files
//! ([`summary`]).
//!
//! In lockstep a child that fails stops the show. In realtime only the navigator's end ends it:
//! a generator that dies is started again (after 1 s, doubling to at most 8 s, each restart
//! logged and counted), and a monitor that dies leaves the show flying and its recording partial
//! (the launcher does not start another: a monitor started by hand with another `--out` joins
//! the running show and records from there). A live line on stderr says where the show is
//! ([`progress`]).

pub mod progress;
pub mod summary;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use genswarms_common::config::ShowConfig;

pub use summary::{ShowSummary, render};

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
    /// The simulated fleet's report (`--fleet sim`).
    pub sim_fleet_report: PathBuf,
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
            sim_fleet_report: dir.join("sim-fleet.json"),
        }
    }
}

/// A child process of the show.
struct Running {
    role: &'static str,
    child: Option<Child>,
    status: Option<ExitStatus>,
    /// When a dead generator is to be started again (realtime).
    restart_at: Option<Instant>,
}

/// What the supervision saw, for the summary.
#[derive(Debug, Clone, Default)]
pub struct Supervision {
    /// Times the generator was started again after it died (realtime).
    pub generator_restarts: u32,
    /// The monitor died before the show's end (realtime): the recording is partial.
    pub monitor_lost: Option<String>,
}

/// The first delay before a dead generator is started again; it doubles with each restart.
const RESTART_BACKOFF: Duration = Duration::from_secs(1);
/// The longest delay between restarts.
const RESTART_BACKOFF_MAX: Duration = Duration::from_secs(8);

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

/// Fails, naming the address, when the live view could not listen on `addr` (a port of 0 is
/// always free).
fn check_live_address(addr: &str) -> crate::Result<()> {
    let taken = |why: String| crate::Error::LiveAddress {
        addr: addr.to_string(),
        why,
    };
    let sock: std::net::SocketAddr = std::net::ToSocketAddrs::to_socket_addrs(addr)
        .map_err(|e| taken(e.to_string()))?
        .next()
        .ok_or_else(|| taken("no such address".into()))?;
    std::net::TcpListener::bind(sock).map_err(|e| taken(e.to_string()))?;
    Ok(())
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid has no memory-safety preconditions.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

/// How a show is launched, beyond its config.
#[derive(Debug, Clone, Default)]
pub struct Launch {
    /// The iceoryx2 root (default: iceoryx2's own).
    pub ipc_root: Option<PathBuf>,
    /// The run id (default: `show-<pid>-<n>`); `generator cue --run-id` names it.
    pub run_id: Option<String>,
    /// Serve the show live on this `HOST:PORT` (the monitor's Foxglove WebSocket server).
    pub live: Option<String>,
    /// Keep the children's stdout quiet and print no live line (`--json`, the tables).
    pub quiet: bool,
    /// Start `navigator sim-fleet` on the config's fleet link beside the three processes
    /// (`--fleet sim`); its report goes to `sim-fleet.json`.
    pub sim_fleet: bool,
}

impl Launch {
    /// A quiet launch on `ipc_root`, no live view (the tables' episodes).
    pub fn quiet(ipc_root: Option<&Path>) -> Self {
        Self {
            ipc_root: ipc_root.map(Path::to_path_buf),
            quiet: true,
            ..Self::default()
        }
    }
}

/// The first of `n` consecutive UDP ports free on 127.0.0.1 now (for `--fleet sim`).
pub fn free_udp_ports(n: u32) -> anyhow::Result<u16> {
    for _ in 0..100 {
        let first = std::net::UdpSocket::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        if u32::from(first) + n > 65_535 {
            continue;
        }
        let all: Vec<_> = (0..n as u16)
            .map(|k| std::net::UdpSocket::bind(("127.0.0.1", first + k)))
            .collect();
        if all.iter().all(Result::is_ok) {
            return Ok(first);
        }
    }
    anyhow::bail!("no {n} consecutive free UDP ports on 127.0.0.1 for the simulated fleet")
}

/// Runs a show: spawns the processes, supervises them, and sums the show up.
pub fn run_show(config: &ShowConfig, dir: &Path, launch: &Launch) -> anyhow::Result<ShowSummary> {
    let ipc_root = launch.ipc_root.as_deref();
    let quiet_children = launch.quiet;
    let run_id = launch.run_id.clone().unwrap_or_else(|| {
        format!(
            "show-{}-{}",
            std::process::id(),
            genswarms_common::clock::monotonic_ns() % 1_000_000
        )
    });
    // Checked first, so a bad id or a taken address fails before any process starts or an
    // earlier show's files in `dir` are touched.
    genswarms_common::ipc::IpcSettings::new(&run_id, ipc_root.map(Path::to_path_buf))
        .map_err(crate::Error::from)?;
    if let Some(addr) = &launch.live {
        check_live_address(addr)?;
    }
    let paths = ShowPaths::new(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for stale in [
        &paths.mcap,
        &paths.monitor_summary,
        &paths.navigator_summary,
        &paths.sim_fleet_report,
    ] {
        let _ = std::fs::remove_file(stale);
    }
    config.save(&paths.config)?;
    log::info!(
        "run id {run_id}{}",
        launch
            .live
            .as_ref()
            .map_or(String::new(), |a| format!(", live view on ws://{a}"))
    );
    let command = |role: &str| -> anyhow::Result<Command> {
        let mut cmd = match role {
            "generator" => {
                let mut c = Command::new(std::env::current_exe()?);
                c.arg("node");
                c
            }
            other => Command::new(sibling_binary(other)?),
        };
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
        match role {
            "monitor" => {
                cmd.arg("--out")
                    .arg(&paths.mcap)
                    .arg("--summary")
                    .arg(&paths.monitor_summary);
                match &launch.live {
                    Some(addr) => cmd.arg("--live").arg(addr),
                    None => cmd.arg("--no-live"),
                };
            }
            "navigator" => {
                cmd.arg("--summary").arg(&paths.navigator_summary);
            }
            _ => {}
        }
        Ok(cmd)
    };
    let spawn = |role: &'static str| -> anyhow::Result<Child> {
        let mut cmd = command(role)?;
        cmd.spawn()
            .with_context(|| format!("starting the {role} ({cmd:?})"))
    };

    let interrupted = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupted))
        .context("installing the SIGINT handler")?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&interrupted))
        .context("installing the SIGTERM handler")?;

    let mut children: Vec<Running> = Vec::new();
    // The simulated fleet first, so its ports are bound before the first setpoint.
    if launch.sim_fleet {
        let report = &paths.sim_fleet_report;
        let out = std::fs::File::create(report)
            .with_context(|| format!("creating {}", report.display()))?;
        let mut cmd = Command::new(sibling_binary("navigator")?);
        cmd.arg("sim-fleet")
            .arg("--config")
            .arg(&paths.config)
            .arg("--loss")
            .arg("0.01")
            .stdout(out);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting the simulated fleet ({cmd:?})"))?;
        children.push(Running {
            role: "sim-fleet",
            child: Some(child),
            status: None,
            restart_at: None,
        });
    }
    let started = Instant::now();
    let mut roles = Vec::new();
    if config.ipc.require_monitor {
        roles.push("monitor");
    }
    roles.extend(["generator", "navigator"]);
    for role in roles {
        match spawn(role) {
            Ok(child) => children.push(Running {
                role,
                child: Some(child),
                status: None,
                restart_at: None,
            }),
            Err(e) => {
                for c in &mut children {
                    if let Some(child) = c.child.as_mut() {
                        let _ = child.kill();
                    }
                }
                return Err(e);
            }
        }
    }
    let line = progress::Line::start(config, &run_id, ipc_root, !quiet_children);
    let realtime = config.realtime.enabled;
    let mut seen = Supervision::default();

    // Wait; on a failure or a signal, stop the others (SIGTERM, then SIGKILL after a grace).
    let mut stopping: Option<Instant> = None;
    let grace = Duration::from_secs(5);
    loop {
        let navigator_done = children
            .iter()
            .any(|c| c.role == "navigator" && c.status.is_some());
        for c in children.iter_mut() {
            if let (Some(at), None) = (c.restart_at, stopping)
                && Instant::now() >= at
                && !navigator_done
            {
                seen.generator_restarts += 1;
                log::warn!(
                    "starting the generator again (restart {})",
                    seen.generator_restarts
                );
                c.child = Some(spawn(c.role)?);
                c.status = None;
                c.restart_at = None;
            }
            let Some(child) = c.child.as_mut() else {
                continue;
            };
            let Some(s) = child.try_wait()? else {
                continue;
            };
            c.child = None;
            c.status = Some(s);
            // A peer exits 0 when the navigator ends the run; one that dies mid-show does not.
            match (realtime && !s.success(), c.role, stopping) {
                (true, "generator", None) if !navigator_done => {
                    let backoff = RESTART_BACKOFF
                        .saturating_mul(1 << seen.generator_restarts.min(5))
                        .min(RESTART_BACKOFF_MAX);
                    log::error!(
                        "the generator exited ({s}); the drones hover; starting it again in {:.1} s",
                        backoff.as_secs_f64()
                    );
                    c.restart_at = Some(Instant::now() + backoff);
                }
                (true, "monitor", None) if !navigator_done => {
                    log::error!(
                        "the monitor exited ({s}); the show flies on, its recording is partial"
                    );
                    seen.monitor_lost = Some(s.to_string());
                }
                _ if !s.success() && stopping.is_none() => {
                    log::error!("the {} failed ({s}); stopping the show", c.role);
                    stopping = Some(Instant::now());
                }
                _ => {}
            }
        }
        // The simulated fleet flies until the navigator is done (it has sent its holds).
        if navigator_done {
            for c in children.iter_mut().filter(|c| c.role == "sim-fleet") {
                if let Some(child) = c.child.as_ref()
                    && c.restart_at.is_none()
                {
                    signal(child, libc::SIGTERM);
                    c.restart_at = Some(Instant::now()); // asked once
                }
            }
        }
        if children.iter().all(|c| {
            c.status.is_some()
                && (c.restart_at.is_none() || navigator_done || c.role == "sim-fleet")
        }) {
            break;
        }
        if interrupted.load(Ordering::Relaxed) && stopping.is_none() {
            log::warn!("interrupted: stopping the show");
            stopping = Some(Instant::now());
        }
        if let Some(since) = stopping {
            for c in children.iter() {
                if let Some(child) = c.child.as_ref() {
                    signal(
                        child,
                        if since.elapsed() < grace {
                            libc::SIGTERM
                        } else {
                            libc::SIGKILL
                        },
                    );
                }
            }
        }
        // Reaping children: a short sleep is the portable way without a SIGCHLD handler; it
        // does not touch the show's loops, which run in the children.
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(line);
    let wall_s = started.elapsed().as_secs_f64();
    let outcomes: Vec<summary::ChildOutcome> = children
        .iter()
        .map(|c| summary::ChildOutcome {
            role: c.role,
            code: c.status.and_then(|s| s.code()),
        })
        .collect();
    summary::summarise(
        config,
        &paths,
        &outcomes,
        &seen,
        wall_s,
        interrupted.load(Ordering::Relaxed),
    )
}
