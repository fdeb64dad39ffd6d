//! Realtime shows through the real processes: the control loop keeps its clock, a killed or
//! stalled generator brakes the swarm to a hover and the show goes on, a killed monitor leaves
//! the show flying and its recording partial, and bad settings are refused by name.
//!
//! The shows run one at a time (a lock), at SCHED_FIFO priority 50 (CI runs as root; without
//! the privilege the navigator warns and runs on the default scheduler), and their timing
//! checks hold a loaded 2-core machine: a missed deadline skips a tick, so tick counts are
//! checked together with the deadlines missed.

use std::time::Duration;

use genswarms_tests::{
    Finished, Proc, REALTIME_ONE_AT_A_TIME, RecordedFrame, TestRun, child_with_arg, python_check,
    recorded_frames, run, wait_until,
};

const LONG: Duration = Duration::from_secs(120);

/// A realtime config: 256 drones to the built-in sphere (the CFM field toward a target), a
/// formation of `seconds` at 50 Hz, `extra` TOML after it.
fn config(t: &TestRun, seconds: f32, extra: &str) -> std::path::PathBuf {
    t.write(
        "show.toml",
        &format!(
            "drones = 256\n[realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = \
             {seconds}\npriority = 50\n{extra}"
        ),
    )
}

/// The recorded frames of the show's one episode, formation only.
fn formation(t: &TestRun) -> Vec<RecordedFrame> {
    recorded_frames(&t.path("out/show.mcap"))
        .into_iter()
        .filter(|f| !f.transition && !f.hold)
        .collect()
}

fn realtime(summary: &serde_json::Value) -> &serde_json::Value {
    &summary["realtime"]
}

#[test]
fn a_realtime_show_keeps_its_clock_and_records_every_frame() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("rt-clock");
    let cfg = config(&t, 5.0, "");
    let done = run(&t, "show", t.show_command(&cfg), LONG);
    let s = done.passed_show();
    let r = realtime(&s);
    let (ticks, missed) = (
        r["control_ticks"].as_u64().unwrap(),
        r["missed_deadlines"].as_u64().unwrap(),
    );
    // X_T, then one tick a period for 5 s: 250 steps. A missed deadline skips its tick.
    assert!(
        (ticks + missed).abs_diff(251) <= 1,
        "{ticks} ticks, {missed} missed: {s:#}"
    );
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");
    assert_eq!(
        s["ticks_recorded"], s["ticks"],
        "every state frame recorded: {s:#}"
    );
    assert_eq!(s["dropped_frames"], 0, "{s:#}");
    let frames = formation(&t);
    assert_eq!(frames.len() as u64, ticks);
    // First to last state within 2 % of 5 s of wall clock (the recording's publish times).
    let wall_s = (frames.last().unwrap().times.1 - frames[0].times.1) as f64 / 1e9;
    assert!(
        (wall_s - 5.0).abs() <= 0.1,
        "first to last state {wall_s:.3} s"
    );
    // On the recording's timeline the frames are one period apart (skipped ticks aside).
    let period = 20_000_000u64;
    for w in frames.windows(2) {
        let gap = w[1].times.0 - w[0].times.0;
        assert!(
            gap % period == 0 && gap / period == w[1].tick - w[0].tick,
            "ticks {} → {}: {gap} ns apart",
            w[0].tick,
            w[1].tick
        );
    }
    assert!(
        r["field_hz"].as_f64().unwrap() > 20.0,
        "fields at ≥ 20 Hz: {r:#}"
    );
}

/// The largest speed (m/s) of a frame, from the live monitor's displacement per tick.
fn top_speed(f: &RecordedFrame) -> f64 {
    f.speeds.1 / 0.02
}

#[test]
fn a_killed_generator_brakes_the_swarm_to_a_hover_and_is_started_again() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("rt-kill-gen");
    // ORCA's speed limit 0.3 units per unit of flow time, at 33.3 m a unit over 10 s: 1 m/s, so
    // the swarm brakes to a hover (≤ 0.25 s at 4 m/s², after the field's 0.5 s of age) well
    // before the restarted generator's first field (1 s of backoff, then its start).
    let cfg = config(&t, 10.0, "[orca]\nmax_speed = 0.3\n");
    let show = Proc::spawn(&t, "show", t.show_command(&cfg));
    let mcap = t.path("out/show.mcap");
    wait_until("two seconds of show", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 2_500_000)
    });
    let generator = child_with_arg(show.pid(), "node").expect("the generator node");
    // SAFETY: kill(2) on our own descendant.
    unsafe { libc::kill(generator, libc::SIGKILL) };
    let done: Finished = show.wait(LONG);
    let s = done.passed_show();
    assert_eq!(realtime(&s)["generator_restarts"], 1, "{s:#}");
    assert!(realtime(&s)["hover_ticks"].as_u64().unwrap() > 0, "{s:#}");
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");
    done.assert_stderr_has("starting the generator again");
    let frames = formation(&t);
    // After the first second (X_T's own close pairs are apart by then) no pair is closer
    // than κ in any frame, hover or not.
    for f in frames.iter().filter(|f| f.tick >= 50) {
        assert_eq!(f.collisions, 0, "tick {}: drones closer than κ", f.tick);
    }
    // The hover: from its first frame, the top speed falls to near zero within
    // speed / max_accel (plus two ticks of slack for the field that was in flight).
    let first = frames
        .windows(2)
        .position(|w| w[1].tick > 1 && hovering(&w[1]) && !hovering(&w[0]))
        .map(|i| i + 1)
        .expect("a hover after the kill");
    let v = top_speed(&frames[first - 1]);
    let within = ((v / 4.0) / 0.02).ceil() as usize + 2;
    let settled = &frames[(first + within).min(frames.len() - 1)];
    assert!(
        top_speed(settled) < 0.05 * v.max(0.2) || top_speed(settled) < 0.01,
        "{:.3} m/s at tick {}, {within} ticks after the hover began at {v:.3} m/s",
        top_speed(settled),
        settled.tick
    );
}

/// Whether a frame was flown without a fresh field, as the monitor recorded it.
fn hovering(f: &RecordedFrame) -> bool {
    f.hover
}

#[test]
fn a_stalled_generator_hovers_the_swarm_without_a_missed_deadline() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("rt-stop-gen");
    let cfg = config(&t, 6.0, "[record]\nspan_ms = 50\n");
    let show = Proc::spawn(&t, "show", t.show_command(&cfg));
    let mcap = t.path("out/show.mcap");
    wait_until("two seconds of show", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 2_500_000)
    });
    let generator = child_with_arg(show.pid(), "node").expect("the generator node");
    // SAFETY: kill(2) on our own descendant.
    unsafe { libc::kill(generator, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_secs(1));
    unsafe { libc::kill(generator, libc::SIGCONT) };
    let done = show.wait(LONG);
    let s = done.passed_show();
    let r = realtime(&s);
    assert_eq!(r["missed_deadlines"], 0, "{r:#}");
    assert_eq!(
        r["generator_restarts"], 0,
        "a stopped generator is not dead: {r:#}"
    );
    // Stalled 1 s, stale after 0.5 s: about 25 ticks hover.
    let hover = r["hover_ticks"].as_u64().unwrap();
    assert!((10..=60).contains(&hover), "{hover} hover ticks: {r:#}");
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");
    assert_eq!(s["ticks_recorded"], s["ticks"], "{s:#}");
}

#[test]
fn a_killed_monitor_leaves_the_show_flying_and_its_recording_partial() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("rt-kill-mon");
    // Spans of 50 ms: the file's growth follows the show (the default holds 4 s).
    let cfg = config(&t, 5.0, "[record]\nspan_ms = 50\n");
    let show = Proc::spawn(&t, "show", t.show_command(&cfg));
    let mcap = t.path("out/show.mcap");
    wait_until("two seconds of show", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 2_500_000)
    });
    let monitor = child_with_arg(show.pid(), "--out").expect("the monitor");
    // SAFETY: kill(2) on our own descendant.
    unsafe { libc::kill(monitor, libc::SIGKILL) };
    let done = show.wait(LONG);
    done.assert_code(1);
    let s: serde_json::Value = serde_json::from_str(&done.stdout).expect("--json summary");
    assert_eq!(realtime(&s)["recording_partial"], true, "{s:#}");
    let partial = s["failed_checks"].as_array().unwrap();
    assert!(
        partial
            .iter()
            .any(|c| c.as_str().unwrap().contains("the recording is partial")),
        "{s:#}"
    );
    // The show flew on to its end: every control tick ran.
    let ticks = realtime(&s)["control_ticks"].as_u64().unwrap()
        + realtime(&s)["missed_deadlines"].as_u64().unwrap();
    assert!(ticks.abs_diff(251) <= 1, "{s:#}");
    assert!(
        s["children"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["role"] == "navigator" && c["code"] == 1),
        "the navigator flew to the end and says the recording is incomplete: {s:#}"
    );
    let (report, ok) = python_check(&mcap, true);
    assert!(ok, "{report:#}");
    assert_eq!(report["complete"], false, "no footer was written");
    assert!(report["messages"]["/swarm/points"].as_u64().unwrap() > 50);
}

#[test]
fn bad_realtime_settings_exit_2_naming_the_key() {
    let t = TestRun::new("rt-bad");
    for (args, key) in [
        (vec!["--realtime", "--rate", "0"], "realtime.control_hz = 0"),
        (
            vec!["--realtime", "--duration", "-1"],
            "realtime.formation_s = -1",
        ),
        (
            vec!["--realtime", "--set", "realtime.max_field_age_ms=10"],
            "realtime.max_field_age_ms = 10",
        ),
        (
            vec!["--realtime", "--episodes", "2"],
            "needs transition.enabled",
        ),
    ] {
        let mut all = vec!["show", "--drones", "64"];
        all.extend(args.iter().copied());
        let cmd = t.command("generator", &all, false);
        let done = run(&t, "show", cmd, LONG);
        done.assert_code(2);
        done.assert_stderr_has(key);
    }
}
