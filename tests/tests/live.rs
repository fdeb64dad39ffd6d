//! The live view and live cues through the real processes, watched by an independent client
//! (`tests/python/foxglove_client.py`, written from the Foxglove WebSocket protocol's
//! specification with the PyPI `websockets` package): the frames it receives are the
//! recording's, a client that never reads does not touch the show, a cue changes the shape the
//! swarm forms, a bad one is refused and recorded, and a taken port is refused by name.

use std::net::TcpListener;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use genswarms_tests::{
    Proc, REALTIME_ONE_AT_A_TIME, TestRun, python, python_check, recorded_frames, run, wait_until,
    workspace,
};

const LONG: Duration = Duration::from_secs(180);

/// A port no one listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// The independent client on `port`, writing what it received to `out`.
fn client(t: &TestRun, name: &str, port: u16, out: &Path, extra: &[&str]) -> Proc {
    let mut cmd = Command::new(python());
    cmd.arg(workspace().join("tests/python/foxglove_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .arg("--out")
        .arg(out)
        .arg("--seconds")
        .arg("150")
        .args(extra);
    Proc::spawn(t, name, cmd)
}

fn read_json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).expect("the client's JSON")
}

/// `generator show` of `config`, live on `port`.
fn live_show(t: &TestRun, config: &Path, port: u16) -> Command {
    let mut cmd = t.show_command(config);
    cmd.arg("--live").arg(format!("127.0.0.1:{port}"));
    cmd
}

#[test]
fn a_client_receives_the_recorded_frames_and_a_stuck_one_does_not_touch_the_show() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("live-frames");
    // 2048 drones to the built-in sphere for 5 s. The timeline is 20× shorter than a show's
    // 100 s, so the acceleration limit is 20² × larger for the same flight.
    let cfg = t.write(
        "show.toml",
        "drones = 2048\n[realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = 5.0\n\
         priority = 50\nmax_accel = 1600.0\n",
    );
    let port = free_port();
    let reader = client(&t, "reader", port, &t.path("reader.json"), &[]);
    let stuck = client(&t, "stuck", port, &t.path("stuck.json"), &["--stall"]);
    let done = run(&t, "show", live_show(&t, &cfg, port), LONG);
    let s = done.passed_show();
    reader.wait(LONG).assert_code(0);
    stuck.signal(libc::SIGTERM);

    // The show kept its clock and recorded every frame, a stuck client beside it.
    let r = &s["realtime"];
    let (ticks, missed) = (
        r["control_ticks"].as_u64().unwrap(),
        r["missed_deadlines"].as_u64().unwrap(),
    );
    assert!((ticks + missed).abs_diff(251) <= 1, "{s:#}");
    assert!(missed <= 5, "{missed} deadlines missed: {s:#}");
    assert_eq!(s["ticks_recorded"], s["ticks"], "{s:#}");
    assert_eq!(s["dropped_frames"], 0, "{s:#}");
    let (report, ok) = python_check(&t.path("out/show.mcap"), false);
    assert!(ok, "{report:#}");
    // The reader subscribed to the clouds within the show's first second.
    assert!(
        s["live"]["messages_offered"].as_u64().unwrap() * 10 >= ticks * 8,
        "{s:#}"
    );

    // The reader saw the recording's channels, names and schemas, and ≥ 90 % of its frames,
    // each one equal to the recorded frame of the same log time.
    let got = read_json(&t.path("reader.json"));
    for (topic, schema) in [
        ("/swarm/points", "foxglove.PointCloud"),
        ("/swarm/metrics", "genswarms.TickMetrics"),
        ("/swarm/episode", "genswarms.EpisodeEvent"),
        ("/swarm/latency", "genswarms.LatencyWindow"),
    ] {
        assert_eq!(
            got["channels"][topic]["schemaName"], schema,
            "{topic}: {:#}",
            got["channels"]
        );
    }
    let recorded = recorded_frames(&t.path("out/show.mcap"));
    let frames = got["frames"].as_object().unwrap();
    assert!(
        frames.len() * 10 >= recorded.len() * 9,
        "{} of {} frames received",
        frames.len(),
        recorded.len()
    );
    for (log_time, positions) in frames {
        let log_time: u64 = log_time.parse().unwrap();
        let frame = recorded
            .iter()
            .find(|f| f.times.0 == log_time)
            .unwrap_or_else(|| panic!("no recorded frame at log time {log_time}"));
        let live: Vec<[f32; 3]> = serde_json::from_value(positions.clone()).unwrap();
        assert_eq!(live, frame.positions, "log time {log_time}");
    }
}

/// Chamfer distances of `positions` to chair and airplane references, from the independent
/// NumPy script.
fn nearest_shape(t: &TestRun, positions: &[[f32; 3]], scale_m: f32) -> serde_json::Value {
    let frame = t.write("last.json", &serde_json::to_string(positions).unwrap());
    let mut refs = Vec::new();
    for category in ["chair", "airplane"] {
        let npy = t.path(&format!("{category}.npy"));
        let mut cmd = t.command(
            "generator",
            &[
                "dataset",
                "--category",
                category,
                "--split",
                "val",
                "--count",
                "5",
            ],
            false,
        );
        cmd.arg("--out").arg(&npy);
        run(t, "dataset", cmd, LONG).assert_code(0);
        refs.push(format!("{category}={}", npy.display()));
    }
    let out = Command::new(python())
        .arg(workspace().join("tests/python/nearest_shape.py"))
        .arg(&frame)
        .arg(scale_m.to_string())
        .args(&refs)
        .output()
        .expect("running nearest_shape.py");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("its JSON")
}

#[test]
fn a_cue_flies_the_swarm_to_the_cued_shape_and_a_bad_one_is_refused() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("live-cue");
    // 512 drones to the model's airplane, formations of 8 s (12.5× shorter than a show's,
    // so 12.5² × the acceleration limit).
    let cfg = t.write(
        "show.toml",
        "drones = 512\n[field]\nsource = \"category\"\ncategory = \"airplane\"\n\
         [realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = 8.0\npriority = 50\n\
         max_accel = 625.0\n",
    );
    let port = free_port();
    // A Foxglove client cues a unicorn one second into the show: refused.
    let fox = client(
        &t,
        "fox",
        port,
        &t.path("fox.json"),
        &["--cue", r#"{"category": "unicorn"}"#, "--cue-after", "1"],
    );
    let mut cmd = live_show(&t, &cfg, port);
    cmd.arg("--run-id").arg("cue-test");
    let show = Proc::spawn(&t, "show", cmd);
    let mcap = t.path("out/show.mcap");
    // Three seconds in (150 frames of 512 drones are about 4 MB), cue a chair.
    wait_until("three seconds of show", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 4_000_000)
    });
    let mut cue = t.command("generator", &["cue", "--run-id", "cue-test"], false);
    cue.arg("--ipc-root")
        .arg(t.ipc_root())
        .args(["--category", "chair"]);
    let answer = run(&t, "cue", cue, LONG);
    answer.assert_code(0);
    let done = show.wait(LONG);
    let s = done.passed_show();
    fox.wait(LONG).assert_code(0);
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");

    // Both cues are in the summary and the recording, with their answers.
    let cues = s["cues"].as_array().expect("the summary's cues");
    assert_eq!(cues.len(), 2, "{s:#}");
    assert_eq!(cues[0]["accepted"], false, "{s:#}");
    assert!(
        cues[0]["message"].as_str().unwrap().contains("unicorn"),
        "{s:#}"
    );
    assert_eq!(cues[1]["accepted"], true, "{s:#}");
    let (report, ok) = python_check(&mcap, false);
    assert!(ok, "{report:#}");
    assert_eq!(report["messages"]["/swarm/cue"], 2, "{report:#}");
    // The Foxglove client was told why.
    let fox = read_json(&t.path("fox.json"));
    assert!(
        fox["statuses"]
            .as_array()
            .unwrap()
            .iter()
            .any(|st| st["level"] == 2 && st["message"].as_str().unwrap().contains("unicorn")),
        "{fox:#}"
    );

    // The swarm formed the chair: its last frame is nearer to chairs than to airplanes.
    let frames = recorded_frames(&mcap);
    let last = frames.last().expect("frames");
    let nearest = nearest_shape(&t, &last.positions, 33.333_332);
    assert_eq!(nearest["nearest"], "chair", "{nearest:#}");
    assert_eq!(last.collisions, 0);
}

#[test]
fn a_taken_live_port_exits_2_naming_the_address() {
    let t = TestRun::new("live-port");
    let taken = TcpListener::bind("127.0.0.1:0").expect("a port");
    let addr = taken.local_addr().unwrap().to_string();
    let out = t.path("out");
    let cmd = t.command(
        "generator",
        &[
            "show",
            "--realtime",
            "--drones",
            "64",
            "--live",
            &addr,
            "--out",
            out.to_str().unwrap(),
        ],
        false,
    );
    // An earlier show's recording in the folder is left as it was.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("show.mcap"), b"an earlier show").unwrap();
    let done = run(&t, "show", cmd, LONG);
    done.assert_code(2);
    done.assert_stderr_has(&addr);
    assert_eq!(
        std::fs::read(out.join("show.mcap")).unwrap(),
        b"an earlier show"
    );
    // The monitor alone says the same, and leaves the file it was to write alone.
    let mcap = out.join("show.mcap");
    let cmd = t.command(
        "monitor",
        &[
            "--drones",
            "64",
            "--live",
            &addr,
            "--out",
            mcap.to_str().unwrap(),
        ],
        true,
    );
    let done = run(&t, "monitor", cmd, LONG);
    done.assert_code(2);
    done.assert_stderr_has(&addr);
    assert_eq!(std::fs::read(&mcap).unwrap(), b"an earlier show");
}
