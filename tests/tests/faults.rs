//! Bad input, mismatched configs, signals and killed processes.

use std::time::{Duration, Instant};

use genswarms_tests::{
    Proc, TestRun, child_with_arg, interrupt_show, python_check, run, wait_until,
};

const LONG: Duration = Duration::from_secs(60);

#[test]
fn a_bad_config_exits_2_naming_the_field_in_every_binary() {
    let t = TestRun::new("bad-config");
    let bad = t.write("bad.toml", "[orca]\nradius = -1.0\n");
    let cases: [(&str, &[&str]); 4] = [
        ("generator", &["show", "--config"]),
        ("generator", &["node", "--config"]),
        ("navigator", &["--config"]),
        ("monitor", &["--config"]),
    ];
    for (binary, args) in cases {
        let mut cmd = t.command(binary, args, false);
        cmd.arg(&bad);
        let done = run(&t, binary, cmd, LONG);
        done.assert_code(2);
        assert!(
            done.stderr.contains("orca.radius = -1"),
            "{}: {}",
            binary,
            done.stderr
        );
    }
    let typo = t.write("typo.toml", "dronez = 5\n");
    let mut cmd = t.command("navigator", &["--config"], false);
    cmd.arg(&typo);
    let done = run(&t, "typo", cmd, LONG);
    done.assert_code(2);
    assert!(
        done.stderr.contains("dronez") && done.stderr.contains("typo.toml"),
        "{}",
        done.stderr
    );
}

#[test]
fn bad_flags_and_bad_target_files_exit_2() {
    let t = TestRun::new("bad-input");
    let done = run(
        &t,
        "flag",
        t.command("generator", &["show", "--steps", "zero"], false),
        LONG,
    );
    done.assert_code(2);
    let short = t.write("short.csv", "0,0,0\n1,1,1\n");
    let mut cmd = t.command("generator", &["show", "--drones", "16", "--target"], false);
    cmd.arg(&short);
    let done = run(&t, "target", cmd, LONG);
    done.assert_code(2);
    assert!(
        done.stderr.contains("short.csv") && done.stderr.contains("16 drones"),
        "{}",
        done.stderr
    );
    let nan = t.write("nan.csv", "0,0,nan\n");
    let mut cmd = t.command("generator", &["show", "--drones", "1", "--target"], false);
    cmd.arg(&nan);
    run(&t, "nan", cmd, LONG).assert_code(2);
}

#[test]
fn a_missing_or_forbidden_path_is_bad_input_in_every_command() {
    // Found by trying as a hostile user would: these exited 1, a failed run, where a path the
    // user named is bad input (2). Each names the path.
    let t = TestRun::new("bad-paths");
    let missing = t.path("missing");
    let m = missing.to_str().unwrap();
    let csv = format!("{m}.csv");
    let mcap = format!("{m}.mcap");
    let toml = format!("{m}.toml");
    let traj = t.path("traj.npy").to_str().unwrap().to_string();
    let out = t.path("out");
    let out = out.to_str().unwrap();
    let cases: Vec<(&str, Vec<&str>, &str)> = vec![
        ("generator", vec!["show", "--config", &toml], &toml),
        (
            "generator",
            vec!["show", "--drones", "8", "--target", &csv],
            &csv,
        ),
        ("monitor", vec!["report", &mcap, "--out", out], &mcap),
        ("monitor", vec!["latency", &mcap, "--out", out], &mcap),
        ("monitor", vec!["export", &mcap, "--out", out], &mcap),
        (
            "navigator",
            vec!["fly", "--from", &csv, "--to", &csv, "--out", &traj],
            &csv,
        ),
        // An output folder inside /proc cannot be made.
        (
            "generator",
            vec![
                "dataset",
                "--category",
                "chair",
                "--split",
                "val",
                "--count",
                "1",
                "--out",
                "/proc/genswarms/x.npy",
            ],
            "/proc/genswarms",
        ),
    ];
    for (binary, args, named) in cases {
        let done = run(&t, binary, t.command(binary, &args, false), LONG);
        done.assert_code(2);
        done.assert_stderr_has(named);
    }
    // A flag that needs another is refused, not ignored; a flight too long to hold is
    // refused before it is allocated.
    let pts = t.write("pts.csv", "0,0,0\n5,0,0\n");
    let pts = pts.to_str().unwrap();
    for (binary, args, named) in [
        ("monitor", vec!["report", &mcap, "--nna"], "--reference"),
        (
            "navigator",
            vec![
                "fly",
                "--from",
                pts,
                "--to",
                pts,
                "--out",
                &traj,
                "--steps",
                "4000000000",
            ],
            "--steps",
        ),
    ] {
        let done = run(&t, binary, t.command(binary, &args, false), LONG);
        done.assert_code(2);
        done.assert_stderr_has(named);
    }
}

#[test]
fn a_generator_with_a_different_config_is_refused_by_both_sides() {
    let t = TestRun::new("hash-mismatch");
    let nav = Proc::spawn(
        &t,
        "navigator",
        t.command(
            "navigator",
            &["--no-monitor", "--drones", "64", "--steps", "10"],
            true,
        ),
    );
    let generator = Proc::spawn(
        &t,
        "generator",
        t.command(
            "generator",
            &["node", "--no-monitor", "--drones", "64", "--steps", "11"],
            true,
        ),
    );
    let g = generator.wait(LONG);
    let n = nav.wait(LONG);
    g.assert_code(2);
    assert!(
        g.stderr.contains("config hash mismatch") && g.stderr.contains("steps"),
        "{}",
        g.stderr
    );
    n.assert_code(2);
    assert!(n.stderr.contains("refused"), "{}", n.stderr);
}

#[test]
fn processes_started_on_their_own_in_any_order_fly_the_show() {
    let t = TestRun::new("standalone");
    let mcap = t.path("own.mcap");
    let args = ["--drones", "128", "--steps", "20", "--shape", "torus"];
    let nav = Proc::spawn(&t, "navigator", t.command("navigator", &args, true));
    let generator = {
        let mut a = vec!["node"];
        a.extend(args);
        Proc::spawn(&t, "generator", t.command("generator", &a, true))
    };
    let mut mon_cmd = t.command("monitor", &args, true);
    mon_cmd.arg("--out").arg(&mcap);
    let monitor = Proc::spawn(&t, "monitor", mon_cmd);
    nav.wait(LONG).assert_code(0);
    generator.wait(LONG).assert_code(0);
    monitor.wait(LONG).assert_code(0);
    let (report, ok) = python_check(&mcap, false);
    assert!(ok, "{report:#}");
    assert_eq!(report["messages"]["/swarm/points"], 21);
}

#[test]
fn a_generator_or_monitor_started_with_no_navigator_gives_up_naming_the_run() {
    // They waited forever; now ipc.startup_timeout_ms bounds it, as for the navigator.
    let t = TestRun::new("no-navigator");
    let args = ["--drones", "8", "--set", "ipc.startup_timeout_ms=1500"];
    let mcap = t.path("alone.mcap");
    let mut mon_cmd = t.command("monitor", &args, true);
    mon_cmd.arg("--out").arg(&mcap);
    let monitor = Proc::spawn(&t, "monitor", mon_cmd);
    let mut gen_args = vec!["node"];
    gen_args.extend(args);
    let generator = Proc::spawn(&t, "generator", t.command("generator", &gen_args, true));
    let started = Instant::now();
    for done in [generator.wait(LONG), monitor.wait(LONG)] {
        done.assert_code(1);
        done.assert_stderr_has("no navigator answered within 1.5s");
        done.assert_stderr_has(&t.run_id);
    }
    assert!(started.elapsed() < Duration::from_secs(20));
}

#[test]
fn sigterm_stops_all_three_cleanly_and_finalises_the_recording() {
    let t = TestRun::new("sigterm");
    let out = t.path("out");
    let mut cmd = t.command(
        "generator",
        &["show", "--drones", "16", "--steps", "100000", "--json"],
        false,
    );
    cmd.arg("--out")
        .arg(&out)
        .arg("--ipc-root")
        .arg(t.ipc_root());
    let show = Proc::spawn(&t, "show", cmd);
    let mcap = out.join("show.mcap");
    wait_until("the recording to grow", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 200_000)
    });
    interrupt_show(show, &mcap);
}

#[test]
fn a_killed_monitor_leaves_a_recording_readable_up_to_its_last_chunk() {
    let t = TestRun::new("kill-monitor");
    let mcap = t.path("killed.mcap");
    // Spans of 50 ms, so the kill lands after some were written (the default holds 4 s).
    let args = [
        "--drones",
        "64",
        "--steps",
        "100000",
        "--set",
        "record.span_ms=50",
    ];
    let mut mon_cmd = t.command("monitor", &args, true);
    mon_cmd.arg("--out").arg(&mcap);
    let monitor = Proc::spawn(&t, "monitor", mon_cmd);
    let nav = Proc::spawn(&t, "navigator", t.command("navigator", &args, true));
    let mut gen_args = vec!["node"];
    gen_args.extend(args);
    let generator = Proc::spawn(&t, "generator", t.command("generator", &gen_args, true));
    wait_until("frames in the recording", LONG, || {
        genswarms_tests::frames_recorded_so_far(&mcap) > 0
    });
    monitor.signal(libc::SIGKILL);
    let m = monitor.wait(LONG);
    assert_eq!(m.code(), None, "killed by a signal");
    // The show goes on without its monitor, but the navigator, which requires it, does not
    // call the run a success (it exited 0); the generator did all its part.
    let nav = nav.wait(LONG);
    nav.assert_code(1);
    nav.assert_stderr_has("its recording is incomplete");
    generator.wait(LONG).assert_code(0);
    let (report, ok) = python_check(&mcap, true);
    assert!(ok, "{report:#}");
    assert_eq!(report["complete"], false, "no footer was written");
    let points = report["messages"]["/swarm/points"].as_u64().unwrap();
    assert!(points > 0, "{report:#}");
    // `monitor report` on the cut recording: the episode has no end, so it is said to be cut,
    // not reported as a whole episode with a FIN measured mid-flight.
    let mut cmd = t.command("monitor", &["report", "--json", "--out"], false);
    cmd.arg(t.path("report")).arg(&mcap);
    let done = genswarms_tests::run(&t, "report", cmd, LONG);
    done.assert_code(0);
    done.assert_stderr_has("without their end (cut");
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.path("report/report.json")).unwrap())
            .unwrap();
    assert_eq!(rows[0]["cut_episodes"], serde_json::json!([0]), "{rows:#}");
    let md = std::fs::read_to_string(t.path("report/report.md")).unwrap();
    assert!(md.contains("cut mid-flight"), "{md}");
}

#[test]
fn a_killed_generator_makes_the_navigator_fail_at_once_with_a_clear_message() {
    let t = TestRun::new("kill-generator");
    // A field timeout far longer than the test waits: the kill must be noticed from
    // iceoryx2's node registry, not by the timeout.
    let cfg = t.write(
        "show.toml",
        "drones = 64\nsteps = 100000\n[ipc]\nrequire_monitor = false\nfield_deadline_ms = 200\npeer_timeout_ms = 120000\n",
    );
    let cfg = cfg.to_str().expect("UTF-8 test path");
    let mut nav = Proc::spawn(
        &t,
        "navigator",
        t.command("navigator", &["--config", cfg], true),
    );
    // The generator logs the episode's start (at debug level) only after it has accepted it,
    // so the kill lands in the lockstep loop, not in the handshake.
    let mut gen_cmd = t.command("generator", &["node", "--config", cfg], true);
    gen_cmd.env("RUST_LOG", "warn,genswarms=debug");
    let generator = Proc::spawn(&t, "generator", gen_cmd);
    let stderr = t.path("generator.stderr");
    wait_until("the show to start", LONG, || {
        std::fs::read_to_string(&stderr).is_ok_and(|s| s.contains("episode 0 starts"))
    });
    assert!(nav.running());
    generator.signal(libc::SIGKILL);
    let killed = Instant::now();
    let n = nav.wait(LONG);
    let noticed = killed.elapsed();
    n.assert_code(1);
    assert!(
        n.stderr.contains(
            "the generator died (its process was killed or crashed) while the navigator waited \
             for its field of tick"
        ),
        "{}",
        n.stderr
    );
    // README: noticed in under a second (0.43 s by hand on this VM); 3 s of slack for a loaded
    // CI machine, far below the 120 s timeout that would otherwise end it.
    assert!(
        noticed < Duration::from_secs(3),
        "noticed after {noticed:?}"
    );
}

/// A show stopped and continued (SIGSTOP, then SIGCONT to its process group: Ctrl-Z and `fg`
/// in a terminal) flies on to the end: Linux interrupts the processes' waits on SIGCONT, which
/// iceoryx2 reports like SIGINT, and none of them may take it for one. Then the generator
/// alone stalls past `ipc.field_deadline_ms`: the navigator holds position, counts each
/// deadline missed, and the show reports them. The monitor, which falls behind a show this
/// fast, still records every frame: its queue is bounded by bytes, not by a frame count.
#[test]
fn a_show_stopped_and_continued_flies_on_and_reports_the_late_fields() {
    use std::os::unix::process::CommandExt;
    let t = TestRun::new("stop-continue");
    let out = t.path("out");
    let cfg = t.write(
        "show.toml",
        // Spans of 50 ms: the file's growth follows the show (the default holds 4 s, and a
        // show this fast could end before its first span is written).
        "drones = 64\nsteps = 30000\n[ipc]\nfield_deadline_ms = 100\npeer_timeout_ms = 60000\n[record]\nspan_ms = 50\n",
    );
    let mut cmd = t.show_command(&cfg);
    cmd.process_group(0);
    let show = Proc::spawn(&t, "show", cmd);
    let mcap = out.join("show.mcap");
    // Well into the lockstep loop (tick 0 waits up to ipc.peer_timeout_ms, not the deadline).
    wait_until("the recording to grow", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 200_000)
    });
    let stop_for = |pid: i32, ms: u64| {
        // SAFETY: kill(2) on our own descendants has no memory-safety preconditions.
        unsafe { libc::kill(pid, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(ms));
        unsafe { libc::kill(pid, libc::SIGCONT) };
    };
    stop_for(-show.pid(), 300);
    let generator = child_with_arg(show.pid(), "node").expect("the generator node");
    stop_for(generator, 800);
    let done = show.wait(LONG);
    let summary = done.passed_show();
    assert_eq!(summary["ticks"], 30001, "{summary:#}");
    assert_eq!(summary["ticks_recorded"], 30001, "{summary:#}");
    done.assert_stderr_has("holding position (ipc.field_deadline_ms = 100)");
    // 800 ms stalled against a 100 ms deadline: about eight deadlines missed.
    let late = summary["late_fields"].as_u64().unwrap();
    assert!((4..=20).contains(&late), "{summary:#}");
    assert_eq!(summary["field_deadline_ms"], 100);
}

/// A generator whose setup at tick 0 outlasts `ipc.peer_timeout_ms` (here the optimal
/// assignment of 8000 drones, about 2 s, against 500 ms) says it is working, and the navigator
/// waits for it instead of calling it silent. The wait is not a late field.
#[test]
fn a_generator_busy_with_its_setup_past_the_peer_timeout_is_waited_for() {
    let t = TestRun::new("long-setup");
    let cfg = t.write(
        "show.toml",
        "drones = 8000\nsteps = 20\n[field]\nsource = \"shape\"\nassignment = \"optimal\"\n[ipc]\nfield_deadline_ms = 100\npeer_timeout_ms = 500\n",
    );
    let done = run(&t, "show", t.show_command(&cfg), LONG);
    let summary = done.passed_show();
    assert_eq!(summary["ticks_recorded"], 21, "{summary:#}");
    assert_eq!(summary["late_fields"], 0, "{summary:#}");
    // The setup outlasted the peer timeout, and the summary says how long it took.
    let setup = summary["max_setup_ms"].as_f64().expect("max_setup_ms");
    assert!(setup > 500.0, "{summary:#}");
    done.assert_stderr_has("episode 0: the generator is still preparing the episode");
}

#[test]
fn a_killed_navigator_stops_its_peers_and_the_recording_is_finalised() {
    let t = TestRun::new("kill-navigator");
    let mcap = t.path("show.mcap");
    let summary = t.path("monitor.json");
    // Many episodes of 10 steps, so the 100 KB of recording the kill waits for spans several
    // that ended (5–12 in runs here; with 50 steps the kill could fall in the first).
    let cfg = t.write(
        "show.toml",
        "drones = 64\nsteps = 10\nepisodes = 100000\n[ipc]\nstartup_timeout_ms = 120000\n",
    );
    let cfg = cfg.to_str().expect("UTF-8 test path");
    let monitor = Proc::spawn(&t, "monitor", t.monitor_command(cfg, &mcap, &summary));
    let generator = Proc::spawn(
        &t,
        "generator",
        t.command("generator", &["node", "--config", cfg], true),
    );
    let nav = Proc::spawn(
        &t,
        "navigator",
        t.command("navigator", &["--config", cfg], true),
    );
    wait_until("the recording to grow", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 100_000)
    });
    nav.signal(libc::SIGKILL);
    assert_eq!(nav.wait(LONG).code(), None, "killed by a signal");
    // The first peer to notice sees the navigator dead; once it has gone, iceoryx2 has cleaned
    // up after the dead node and the other sees it gone.
    for (role, peer) in [
        ("generator", generator.wait(LONG)),
        ("monitor", monitor.wait(LONG)),
    ] {
        peer.assert_code(1);
        let died = "the navigator died (its process was killed or crashed)";
        let gone = "the navigator is gone without saying goodbye";
        assert!(
            (peer.stderr.contains(died) || peer.stderr.contains(gone))
                && peer.stderr.contains(&format!("; this {role} stops too")),
            "{}",
            peer.stderr
        );
    }
    let (report, ok) = python_check(&mcap, false);
    assert!(ok, "the recording is readable: {report:#}");
    assert_eq!(report["complete"], true, "the monitor wrote the footer");
    assert!(report["messages"]["/swarm/points"].as_u64().unwrap() > 0);
    // The monitor's summary keeps every episode that ended before the kill.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).expect("monitor summary"))
            .expect("JSON summary");
    assert_eq!(summary["finalised"], true, "{summary:#}");
    let ended = summary["episodes"].as_array().expect("episodes").len();
    assert!(ended > 0, "{summary:#}");
}
