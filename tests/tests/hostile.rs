//! Hostile and broken peers on the shared memory (docs/architecture.md, "Hostile peers"): a
//! real process (`hostile-peer`) joins a run's services and publishes what no genswarms process
//! would; the receivers refuse it, count it and log it once per kind, and the show completes
//! with every drone apart and every position finite.

use std::time::Duration;

use genswarms_tests::{Proc, TestRun, python_check, recorded_frames};

const LONG: Duration = Duration::from_secs(120);

fn json_file(path: &std::path::Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).expect("a JSON summary")
}

/// How often `text` appears in `log`.
fn times(log: &str, text: &str) -> usize {
    log.matches(text).count()
}

#[test]
fn an_impostor_generator_s_hostile_fields_are_refused_by_kind_and_its_poison_never_flies() {
    let t = TestRun::new("impostor");
    let mcap = t.path("show.mcap");
    let (nav_summary, mon_summary) = (t.path("navigator.json"), t.path("monitor.json"));
    let steps = 40u64;
    let cfg = t.write(
        "show.toml",
        &format!("drones = 64\nsteps = {steps}\n[ipc]\nstartup_timeout_ms = 60000\n"),
    );
    let cfg = cfg.to_str().expect("UTF-8 test path");
    let monitor = Proc::spawn(&t, "monitor", t.monitor_command(cfg, &mcap, &mon_summary));
    let hostile = Proc::spawn(
        &t,
        "hostile-peer",
        t.command("hostile-peer", &["generator", "--config", cfg], true),
    );
    let mut nav_cmd = t.command("navigator", &["--config", cfg], true);
    nav_cmd.arg("--summary").arg(&nav_summary);
    let nav = Proc::spawn(&t, "navigator", nav_cmd);

    let nav = nav.wait(LONG);
    nav.assert_code(0);
    let hostile = hostile.wait(LONG);
    hostile.assert_code(0);
    monitor.wait(LONG).assert_code(0);
    let sent: serde_json::Value = serde_json::from_str(hostile.stdout.trim()).expect("JSON");

    // iceoryx2 refused the impostor a state and a control port while the navigator ran.
    for port in ["state_publisher", "control_publisher"] {
        let said = sent[port].as_str().expect(port);
        assert!(said.starts_with("refused"), "{port}: {said}");
    }
    // Every kind refused by the navigator, logged once however many arrived.
    assert_eq!(sent["bursts"], steps, "{sent}");
    let report = json_file(&nav_summary);
    let refused = &report["refused"];
    for kind in [
        "malformed",
        "wrong_size",
        "wrong_config",
        "wrong_episode",
        "stale",
        "unknown_event",
    ] {
        let n = refused[kind].as_u64().unwrap_or(0);
        assert!(n >= 1, "no {kind} refused: {report:#}");
        let logged = times(&nav.stderr, &format!("({kind})"));
        assert_eq!(logged, 1, "{kind} logged {logged} times:\n{}", nav.stderr);
    }
    // Each refused once, the last perhaps not read: it follows the last field.
    assert!(
        refused["unknown_event"].as_u64() <= sent["unknown_events"].as_u64(),
        "{report:#}"
    );
    // The well-formed field is flown (nothing tells it from a genuine one), but its NaN, ∞ and
    // 1e30 are quarantined, each poisoned drone once per tick.
    assert_eq!(report["quarantined"], sent["poisoned_drones"], "{report:#}");
    assert!(sent["poisoned_drones"].as_u64().unwrap() > 0);

    // Nothing non-finite or absurd reached a position; ORCA kept every drone apart.
    let frames = recorded_frames(&mcap);
    assert_eq!(frames.len() as u64, steps + 1);
    let extent = |f: &genswarms_tests::RecordedFrame| {
        f.positions.iter().flatten().fold(0.0f32, |m, v| {
            if v.is_finite() {
                m.max(v.abs())
            } else {
                f32::INFINITY
            }
        })
    };
    let start = extent(&frames[0]);
    for f in &frames {
        assert!(
            extent(f) <= start * 1.01,
            "tick {}: extent {} (start {start})",
            f.tick,
            extent(f)
        );
        assert_eq!(f.collisions, 0, "tick {}: drones within κ", f.tick);
    }
    // The impostor's contraction flew: the swarm is smaller at the end.
    let spread = |f: &genswarms_tests::RecordedFrame| {
        let n = f.positions.len() as f32;
        let c: [f32; 3] =
            std::array::from_fn(|a| f.positions.iter().map(|p| p[a]).sum::<f32>() / n);
        f.positions
            .iter()
            .map(|p| (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f32>())
            .sum::<f32>()
            / n
    };
    assert!(spread(&frames[steps as usize]) < spread(&frames[0]));
    let summary = json_file(&mon_summary);
    assert!(
        summary["refused"]["malformed"].as_u64().unwrap_or(0) >= 1,
        "{summary:#}"
    );
    assert_eq!(summary["dropped_frames"], 0, "{summary:#}");
    let (check, ok) = python_check(&mcap, false);
    assert!(ok, "{check:#}");
}

#[test]
fn control_messages_and_cues_no_navigator_sends_are_refused_and_the_show_still_flies() {
    let t = TestRun::new("hostile-control");
    let mcap = t.path("show.mcap");
    let mon_summary = t.path("monitor.json");
    let cfg = t.write(
        "show.toml",
        "drones = 32\nsteps = 10\n[ipc]\nstartup_timeout_ms = 60000\n",
    );
    let cfg = cfg.to_str().expect("UTF-8 test path");
    let monitor = Proc::spawn(&t, "monitor", t.monitor_command(cfg, &mcap, &mon_summary));
    let generator = Proc::spawn(
        &t,
        "generator",
        t.command("generator", &["node", "--config", cfg], true),
    );
    // Let both subscribe before the hostile messages go out.
    std::thread::sleep(Duration::from_secs(1));
    let hostile = t.command("hostile-peer", &["control", "--config", cfg], true);
    let hostile = Proc::spawn(&t, "hostile-peer", hostile).wait(LONG);
    hostile.assert_code(0);
    let sent: serde_json::Value = serde_json::from_str(hostile.stdout.trim()).expect("JSON");
    // Its control port is gone: a navigator can start the run, and the show flies.
    let nav = Proc::spawn(
        &t,
        "navigator",
        t.command("navigator", &["--config", cfg], true),
    );
    nav.wait(LONG).assert_code(0);
    let generator = generator.wait(LONG);
    generator.assert_code(0);
    monitor.wait(LONG).assert_code(0);

    let summary = json_file(&mon_summary);
    assert_eq!(
        summary["refused"]["bad_control"], sent["control_messages"],
        "{summary:#}"
    );
    assert_eq!(
        times(&generator.stderr, "(bad_control)"),
        1,
        "{}",
        generator.stderr
    );
    assert_eq!(
        times(&generator.stderr, "(bad_cue)"),
        1,
        "{}",
        generator.stderr
    );
    let expected = format!(
        "refused: bad_control {}, bad_cue {}",
        sent["control_messages"], sent["cues"]
    );
    generator.assert_stderr_has(&expected);
    let (check, ok) = python_check(&mcap, false);
    assert!(ok, "{check:#}");
    assert_eq!(check["messages"]["/swarm/points"], 11);
}
