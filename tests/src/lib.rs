//! Harness for the multi-process tests (after ripgrep's `tests/util.rs`).
//!
//! - finds the real binaries in `target/<profile>/` (or `GENSWARMS_BIN_DIR`);
//! - gives each test its own folder, run id and iceoryx2 root, so tests never cross;
//! - spawns processes under a watchdog that kills them on drop or timeout;
//! - on failure, prints the command, the exit status and the tail of stderr.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace")
        .to_path_buf()
}

/// Path of a workspace binary (`generator`, `navigator`, `monitor`).
pub fn bin(name: &str) -> PathBuf {
    let dir = match std::env::var_os("GENSWARMS_BIN_DIR") {
        Some(d) => PathBuf::from(d),
        None => {
            let exe = std::env::current_exe().expect("test binary path");
            // target/<profile>/deps/integration-… → target/<profile>
            exe.parent()
                .and_then(Path::parent)
                .expect("test binaries live in target/<profile>/deps")
                .to_path_buf()
        }
    };
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is missing: build the binaries first (cargo build --workspace --bins), \
         or set GENSWARMS_BIN_DIR",
        path.display()
    );
    path
}

/// The Python with the `mcap` and `jsonschema` packages (`GENSWARMS_PYTHON`, else the
/// workspace's `.venv`, which `.ci/test` creates).
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("GENSWARMS_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = workspace().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "{} is missing: run `bash .ci/test` once (it creates the venv with mcap and jsonschema) \
         or set GENSWARMS_PYTHON",
        venv.display()
    );
    venv
}

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// One realtime show at a time, across the test modules: two would share the two cores'
/// time between their control loops.
pub static REALTIME_ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A test's own folder, run id and iceoryx2 root.
#[derive(Debug)]
pub struct TestRun {
    /// The folder (removed on success).
    pub dir: PathBuf,
    /// The run id.
    pub run_id: String,
}

impl TestRun {
    /// A fresh run named after the test.
    pub fn new(name: &str) -> Self {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        // Short: iceoryx2's socket paths are limited (see `IpcSettings::new`).
        let run_id = format!("t{}-{n}", std::process::id());
        let dir = workspace()
            .join("target/test-runs")
            .join(format!("{run_id}-{name}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create test folder");
        Self { dir, run_id }
    }

    /// The iceoryx2 root of this run (short, under /tmp, for iceoryx2's socket paths).
    pub fn ipc_root(&self) -> PathBuf {
        std::env::temp_dir().join("gs-ipc").join(&self.run_id)
    }

    /// A path inside the run's folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// A command for `binary` with this run's `--run-id` and `--ipc-root` added when `ipc`.
    pub fn command(&self, binary: &str, args: &[&str], ipc: bool) -> Command {
        let mut cmd = Command::new(bin(binary));
        cmd.args(args);
        if ipc {
            cmd.arg("--run-id")
                .arg(&self.run_id)
                .arg("--ipc-root")
                .arg(self.ipc_root());
        }
        cmd
    }

    /// `generator show --json --config <config>`, recording into this run's `out/` folder on
    /// this run's IPC root.
    pub fn show_command(&self, config: &Path) -> Command {
        let mut cmd = self.command("generator", &["show", "--json", "--config"], false);
        cmd.arg(config)
            .arg("--out")
            .arg(self.path("out"))
            .arg("--ipc-root")
            .arg(self.ipc_root());
        cmd
    }

    /// `monitor --config <config> --out <mcap> --summary <summary>` on this run, started on its
    /// own (not by a launcher).
    pub fn monitor_command(&self, config: &str, mcap: &Path, summary: &Path) -> Command {
        let mut cmd = self.command("monitor", &["--config", config], true);
        cmd.arg("--out").arg(mcap).arg("--summary").arg(summary);
        cmd
    }

    /// Writes a file into the run's folder and returns its path.
    pub fn write(&self, name: &str, contents: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, contents).expect("write test file");
        p
    }
}

/// A spawned process that is killed when dropped.
#[derive(Debug)]
pub struct Proc {
    /// What was run, for messages.
    pub label: String,
    child: Option<Child>,
    stderr: PathBuf,
    stdout: PathBuf,
}

/// A finished process.
#[derive(Debug)]
pub struct Finished {
    /// What was run.
    pub label: String,
    /// Its exit status.
    pub status: ExitStatus,
    /// Its stdout.
    pub stdout: String,
    /// Its stderr.
    pub stderr: String,
}

impl Finished {
    /// The exit code (`None` when killed by a signal).
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }

    /// Asserts the exit code, printing everything useful if it differs.
    pub fn assert_code(&self, expected: i32) -> &Self {
        assert_eq!(
            self.code(),
            Some(expected),
            "{} exited with {} (expected {expected})\n--- stdout\n{}\n--- stderr (tail)\n{}",
            self.label,
            self.status,
            tail(&self.stdout, 40),
            tail(&self.stderr, 40)
        );
        self
    }

    /// The `--json` summary of a `generator show` that exited 0 with every check passed.
    pub fn passed_show(&self) -> serde_json::Value {
        self.assert_code(0);
        let summary: serde_json::Value =
            serde_json::from_str(&self.stdout).expect("--json prints the summary");
        assert_eq!(summary["ok"], true, "{summary:#}");
        summary
    }

    /// Asserts that stderr has `text`, printing stderr if not.
    pub fn assert_stderr_has(&self, text: &str) -> &Self {
        assert!(
            self.stderr.contains(text),
            "no {text:?} in\n{}",
            self.stderr
        );
        self
    }
}

fn tail(s: &str, lines: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

impl Proc {
    /// Spawns `cmd`, capturing stdout and stderr to files in `run`'s folder.
    pub fn spawn(run: &TestRun, name: &str, mut cmd: Command) -> Self {
        let stdout = run.path(&format!("{name}.stdout"));
        let stderr = run.path(&format!("{name}.stderr"));
        cmd.stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).expect("stdout file"))
            .stderr(std::fs::File::create(&stderr).expect("stderr file"));
        let label = format!("{name}: {cmd:?}");
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {label}: {e}"));
        Self {
            label,
            child: Some(child),
            stderr,
            stdout,
        }
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().expect("running").id() as i32
    }

    /// Sends `sig` to the process.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid has no memory-safety preconditions.
        unsafe {
            libc::kill(self.pid(), sig);
        }
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Waits for the process to exit; kills it and panics after `timeout`.
    pub fn wait(mut self, timeout: Duration) -> Finished {
        let mut child = self.child.take().expect("running");
        let start = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                let err = std::fs::read_to_string(&self.stderr).unwrap_or_default();
                panic!(
                    "{} did not finish within {timeout:?}\n--- stderr (tail)\n{}",
                    self.label,
                    tail(&err, 40)
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        Finished {
            label: self.label.clone(),
            status,
            stdout: std::fs::read_to_string(&self.stdout).unwrap_or_default(),
            stderr: std::fs::read_to_string(&self.stderr).unwrap_or_default(),
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Runs `cmd` to completion (with a timeout).
pub fn run(run: &TestRun, name: &str, cmd: Command, timeout: Duration) -> Finished {
    Proc::spawn(run, name, cmd).wait(timeout)
}

/// Waits until `cond` holds, checking every 10 ms, or panics after `timeout` naming `what`.
pub fn wait_until(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < timeout,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A recorded state frame: its tick and the drones' positions (show frame, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedFrame {
    /// Episode.
    pub episode: u64,
    /// Tick (the step, from 1, of a transition frame).
    pub tick: u64,
    /// Whether the frame is a step of transition mode's flight into the episode.
    pub transition: bool,
    /// Whether the frame is a copy of the episode's final frame, held after it.
    pub hold: bool,
    /// Positions, one `[x, y, z]` per drone.
    pub positions: Vec<[f32; 3]>,
    /// The live monitor's mean and largest speed of the frame (m per tick).
    pub speeds: (f64, f64),
    /// Drones closer than κ to their nearest neighbour, as the live monitor counted them.
    pub collisions: u64,
    /// Whether the frame was flown without a fresh field (realtime's hover).
    pub hover: bool,
    /// The message's log time (ns on the show's timeline) and publish time (ns, wall clock).
    pub times: (u64, u64),
}

/// Frames a recording holds whole so far (it may be still being written, or cut): its file's
/// size says nothing of it, as a chunk is written out while it is built.
pub fn frames_recorded_so_far(path: &Path) -> usize {
    let mut n = 0;
    let read = genswarms_monitor::report::reader::read_episodes(path, |_, ep| {
        n += ep.frames.len() + ep.transition.len();
        Ok::<_, genswarms_monitor::report::reader::ReadError>(())
    });
    if read.is_ok() { n } else { 0 }
}

/// Reads every `/swarm/points` message of a recording (with the `mcap` crate), in order.
/// `episode` and `tick` come from the matching `/swarm/metrics` messages.
pub fn recorded_frames(path: &Path) -> Vec<RecordedFrame> {
    use base64::Engine;
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut clouds = Vec::new();
    let mut ticks = Vec::new();
    let mut times = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).expect("a valid MCAP") {
        let msg = msg.expect("a valid message");
        let doc: serde_json::Value = serde_json::from_slice(&msg.data).expect("JSON message");
        match msg.channel.topic.as_str() {
            "/swarm/points" => {
                times.push((msg.log_time, msg.publish_time));
                let stride = doc["point_stride"].as_u64().expect("stride") as usize;
                let data = base64::engine::general_purpose::STANDARD
                    .decode(doc["data"].as_str().expect("data"))
                    .expect("base64");
                let f = |b: &[u8]| f32::from_le_bytes(b.try_into().expect("4 bytes"));
                let positions = data
                    .chunks_exact(stride)
                    .map(|p| [f(&p[0..4]), f(&p[4..8]), f(&p[8..12])])
                    .collect();
                clouds.push(positions);
            }
            "/swarm/metrics" => ticks.push((
                doc["episode"].as_u64().expect("episode"),
                doc["tick"].as_u64().expect("tick"),
                doc["transition"].as_bool().expect("transition"),
                doc["hold"].as_bool().expect("hold"),
                (
                    doc["mean_speed_m_per_tick"].as_f64().expect("mean speed"),
                    doc["max_speed_m_per_tick"].as_f64().expect("max speed"),
                ),
                doc["collisions"].as_u64().expect("collisions"),
                doc["hover"].as_bool().expect("hover"),
            )),
            _ => {}
        }
    }
    assert_eq!(
        clouds.len(),
        ticks.len(),
        "one metrics message per point cloud"
    );
    clouds
        .into_iter()
        .zip(ticks)
        .zip(times)
        .map(
            |((positions, (episode, tick, transition, hold, speeds, collisions, hover)), times)| {
                RecordedFrame {
                    episode,
                    tick,
                    transition,
                    hold,
                    positions,
                    speeds,
                    collisions,
                    hover,
                    times,
                }
            },
        )
        .collect()
}

/// The child of `parent` whose command line has `arg` (from `/proc`): how a test finds the
/// generator (`node`) or the monitor (`--out`) that `generator show` started.
pub fn child_with_arg(parent: i32, arg: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
        // pid (comm) state ppid …: the command name may hold spaces, so split after it.
        let ppid: i32 = stat
            .rsplit_once(')')?
            .1
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()?;
        let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
        let has_arg = cmdline.split(|&b| b == 0).any(|a| a == arg.as_bytes());
        (ppid == parent && has_arg).then_some(pid)
    })
}

/// Runs the independent Python checker `tests/python/{script}` with `args` and returns the JSON
/// report it prints and whether it passed (exit 0).
pub fn python_checker<S: AsRef<std::ffi::OsStr>>(
    script: &str,
    args: impl IntoIterator<Item = S>,
) -> (serde_json::Value, bool) {
    let out = Command::new(python())
        .arg(workspace().join("tests/python").join(script))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running {script}: {e}"));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{script} printed no JSON ({e})\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (report, out.status.success())
}

/// Runs the independent Python reader on a recording and returns its JSON report and whether
/// it passed.
pub fn python_check(path: &Path, truncated: bool) -> (serde_json::Value, bool) {
    let mut args = vec![path.as_os_str()];
    if truncated {
        args.push("--truncated".as_ref());
    }
    python_checker("check_mcap.py", args)
}

/// Sends SIGTERM to a running `generator show --json`, checks that it stops as interrupted
/// (exit 1) with its recording finalised, and returns the Python reader's report of that file.
pub fn interrupt_show(show: Proc, mcap: &Path) -> serde_json::Value {
    show.signal(libc::SIGTERM);
    let done = show.wait(Duration::from_secs(60));
    done.assert_code(1); // the show did not complete
    let summary: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
    assert!(
        summary["failed_checks"].to_string().contains("interrupted"),
        "{summary:#}"
    );
    let (report, ok) = python_check(mcap, false);
    assert!(ok, "the interrupted recording is finalised: {report:#}");
    assert_eq!(report["complete"], true);
    // The summary counts the frames of the episode cut by the stop (it said 0 recorded).
    let recorded = summary["ticks_recorded"].as_u64().unwrap_or(0);
    let ticks: u64 = report["ticks"].as_object().map_or(0, |eps| {
        eps.values()
            .map(|t| t.as_array().map_or(0, |a| a.len() as u64))
            .sum()
    });
    assert_eq!(recorded, ticks, "{summary:#}");
    assert!(recorded > 0, "{summary:#}");
    report
}

/// The show of `config` (episode 0) computed in this process with `field`: same initial cloud,
/// intake, avoidance and Euler as the navigator, no IPC. Returns every frame's positions.
pub fn in_process(
    config: &genswarms_common::config::ShowConfig,
    field: &mut dyn genswarms_generator::field::VelocityField,
) -> Vec<Vec<[f32; 3]>> {
    let start = genswarms_common::episode::initial_positions(config, 0).expect("initial cloud");
    in_process_episode(config, field, 0, &start)
}

/// Episode `episode` of `config` computed in this process from `start` (3·M show-frame planes,
/// metres; at rest), as [`in_process`] does for episode 0.
pub fn in_process_episode(
    config: &genswarms_common::config::ShowConfig,
    field: &mut dyn genswarms_generator::field::VelocityField,
    episode: u64,
    start: &[f32],
) -> Vec<Vec<[f32; 3]>> {
    use genswarms_common::episode::episode_seed;
    use genswarms_common::planes::{Planes, PlanesMut, from_planes};
    use genswarms_motion::{step::Stepper, swarm::Swarm};
    let m = config.drones as usize;
    let mut swarm = Swarm::new(start);
    field
        .begin_episode(
            config,
            episode,
            episode_seed(config.seed, episode),
            swarm.positions(),
        )
        .expect("episode starts");
    let mut stepper = Stepper::new(config);
    stepper.begin_episode(&swarm);
    let mut frames = vec![from_planes(swarm.positions())];
    let mut v = vec![0.0f32; 3 * m];
    for k in 0..config.steps {
        field.field(
            config.t_flow(k),
            swarm.positions(),
            PlanesMut::new(&mut v, m).expect("planes"),
        );
        stepper.step(&mut swarm, Planes::new(&v, m).expect("planes"));
        frames.push(from_planes(swarm.positions()));
    }
    frames
}
