//! `monitor latency` and the live latency, through the real binaries: a synthetic recording
//! with known stamps gives the exact percentiles, bad stamps are reported by frame with exit
//! 1, and a generator stopped for 300 ms shows where the stall happened, in lockstep and in
//! realtime, and nowhere else.

use std::path::Path;
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_monitor::latency::stamps::Stamps;
use genswarms_monitor::metrics::TickMetrics;
use genswarms_monitor::record::Recorder;
use genswarms_tests::{Proc, REALTIME_ONE_AT_A_TIME, TestRun, child_with_arg, run, wait_until};
use rand::{RngExt, SeedableRng};

const LONG: Duration = Duration::from_secs(180);

/// Writes a lockstep recording of `frames` state frames (tick 0 is X_T) whose stage `k` of
/// frame `i` lasts `durations(i)[k]` ns, each stage starting where the one before ended;
/// `edit` may then spoil a frame's stamps.
fn synthetic(
    path: &Path,
    frames: u32,
    mut durations: impl FnMut(u32) -> [u64; 11],
    mut edit: impl FnMut(u32, &mut Stamps),
) {
    let config = ShowConfig {
        drones: 4,
        steps: frames - 1,
        ..ShowConfig::default()
    };
    let mut rec = Recorder::create(path, 100_000_000).expect("recorder");
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("config_toml".to_string(), config.to_toml());
    rec.metadata("genswarms", meta).expect("metadata");
    let mut published = 1_000_000_000u64;
    for i in 0..frames {
        let mut m = TickMetrics {
            episode: 0,
            tick: i,
            drones: 4,
            seq: u64::from(i),
            final_frame: i + 1 == frames,
            ..TickMetrics::default()
        };
        let d = durations(i);
        if i == 0 {
            m.stamps_ns = Stamps {
                state_published: published,
                monitor_received: published + d[8],
                monitor_dequeued: published + d[8] + d[9],
                monitor_measured: published + d[8] + d[9] + d[10],
                ..Stamps::default()
            };
        } else {
            let src = published;
            let mut t = src;
            let mut next = |k: usize| {
                t += d[k];
                t
            };
            let s = Stamps {
                source_published: src,
                state_received: next(0),
                field_computed: next(1),
                field_published: next(2),
                field_received: next(3),
                intake_done: next(4),
                avoidance_done: next(5),
                integrated: next(6),
                state_published: next(7),
                monitor_received: next(8),
                monitor_dequeued: next(9),
                monitor_measured: next(10),
                ..Stamps::default()
            };
            published = s.state_published;
            m.source_seq = Some(u64::from(i - 1));
            m.stamps_ns = s;
        }
        edit(i, &mut m.stamps_ns);
        rec.metrics(u64::from(i), &m).expect("metrics");
    }
    rec.finish().expect("finish");
}

fn latency_json(t: &TestRun, mcap: &Path, code: i32) -> serde_json::Value {
    let out = t.path("latency");
    let mut cmd = t.command("monitor", &["latency", "--out"], false);
    cmd.arg(&out).arg(mcap);
    run(t, "latency", cmd, LONG).assert_code(code);
    let text = std::fs::read_to_string(out.join("latency.json")).expect("latency.json");
    assert!(out.join("latency.md").is_file());
    serde_json::from_str(&text).expect("JSON")
}

fn stage<'a>(rec: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    rec["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == name)
        .unwrap_or_else(|| panic!("no stage {name}: {rec:#}"))
}

fn max_ms(rec: &serde_json::Value, name: &str) -> f64 {
    stage(rec, name)["max_us"].as_f64().unwrap() / 1e3
}

/// Nearest rank of sorted `v` at `q`, in µs.
fn rank_us(v: &[u64], q: f64) -> f64 {
    let r = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[r - 1] as f64 / 1e3
}

#[test]
fn a_synthetic_recording_gives_the_exact_percentiles_of_its_stamps() {
    let t = TestRun::new("lat-synthetic");
    let mcap = t.path("synthetic.mcap");
    // Durations below 2048 ns, which the histograms hold exactly: the percentiles must equal
    // a sort's nearest rank to the nanosecond.
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
    let mut drawn: Vec<[u64; 11]> = Vec::new();
    synthetic(
        &mcap,
        2001,
        |_| {
            let d: [u64; 11] = std::array::from_fn(|_| rng.random_range(1..2048));
            drawn.push(d);
            d
        },
        |_, _| {},
    );
    let report = latency_json(&t, &mcap, 0);
    let rec = &report["recordings"][0];
    assert_eq!(rec["mode"], "lockstep");
    assert_eq!(rec["broken_frames"], 0, "{rec:#}");
    let ticks = &drawn[1..]; // X_T has monitor stamps only
    let column = |k: usize| {
        let mut v: Vec<u64> = ticks.iter().map(|d| d[k]).collect();
        v.sort_unstable();
        v
    };
    for (name, k) in [
        ("ipc.state_to_generator", 0),
        ("generator.field", 1),
        ("generator.publish", 2),
        ("ipc.field_to_navigator", 3),
        ("navigator.intake", 4),
        ("navigator.orca", 5),
        ("navigator.integrate", 6),
        ("navigator.publish", 7),
    ] {
        let v = column(k);
        let s = stage(rec, name);
        assert_eq!(s["count"], v.len() as u64, "{name}");
        for (key, q) in [
            ("p50_us", 0.5),
            ("p90_us", 0.9),
            ("p99_us", 0.99),
            ("p999_us", 0.999),
        ] {
            assert_eq!(s[key].as_f64().unwrap(), rank_us(&v, q), "{name} {key}");
        }
        assert_eq!(
            s["max_us"].as_f64().unwrap(),
            rank_us(&v, 1.0),
            "{name} max"
        );
    }
    // sense to act is the sum of the first four stages; the monitor's include X_T.
    let mut s2a: Vec<u64> = ticks.iter().map(|d| d[0] + d[1] + d[2] + d[3]).collect();
    s2a.sort_unstable();
    let s = stage(rec, "sense_to_act");
    assert_eq!(s["max_us"].as_f64().unwrap(), rank_us(&s2a, 1.0));
    let mut ipc_mon: Vec<u64> = drawn.iter().map(|d| d[8]).collect();
    ipc_mon.sort_unstable();
    let s = stage(rec, "ipc.state_to_monitor");
    assert_eq!(s["count"], 2001);
    assert_eq!(s["p50_us"].as_f64().unwrap(), rank_us(&ipc_mon, 0.5));
}

#[test]
fn stamps_out_of_order_or_missing_are_reported_by_frame_with_exit_1() {
    let t = TestRun::new("lat-bad");
    let mcap = t.path("bad.mcap");
    // Frame 7's field received 5 µs before it was published; frame 20 without the
    // generator's receipt.
    synthetic(
        &mcap,
        50,
        |_| [1000; 11],
        |i, s| match i {
            7 => s.field_received = s.field_published - 5000,
            20 => s.state_received = 0,
            _ => {}
        },
    );
    let out = t.path("latency");
    let mut cmd = t.command("monitor", &["latency", "--no-figures", "--out"], false);
    cmd.arg(&out).arg(&mcap);
    let done = run(&t, "latency", cmd, LONG);
    done.assert_code(1);
    done.assert_stderr_has("2 frames have missing or out-of-order stamps");
    done.assert_stderr_has("episode 0 tick 7");
    done.assert_stderr_has(
        "ipc.field_to_navigator: field_received is 5.0 µs before field_published",
    );
    done.assert_stderr_has("episode 0 tick 20");
    done.assert_stderr_has("lacks state_received");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("latency.json")).unwrap()).unwrap();
    let rec = &report["recordings"][0];
    assert_eq!(rec["broken_frames"], 2);
    // The other frames still count, and nothing nonsensical entered: every stage is 1 µs.
    assert_eq!(stage(rec, "navigator.orca")["count"], 47);
    assert_eq!(stage(rec, "ipc.field_to_navigator")["max_us"], 1.0);
    // A file that is no recording at all is bad input.
    let junk = t.write("junk.mcap", "not an mcap file");
    let mut cmd = t.command("monitor", &["latency", "--out"], false);
    cmd.arg(&out).arg(&junk);
    run(&t, "latency-junk", cmd, LONG)
        .assert_code(2)
        .assert_stderr_has("not an MCAP file");
}

/// Stops the show's generator for 300 ms once `bytes` of recording exist.
fn stall_generator(t: &TestRun, show: &Proc, bytes: u64) {
    let mcap = t.path("out/show.mcap");
    wait_until("the show under way", LONG, || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > bytes)
    });
    let generator = child_with_arg(show.pid(), "node").expect("the generator node");
    // SAFETY: kill(2) on our own descendant.
    unsafe { libc::kill(generator, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(300));
    unsafe { libc::kill(generator, libc::SIGCONT) };
}

/// The stall is in the generator's wait or computation, and in sense to act; the navigator's
/// step and the monitor's stages stay far below it. A generator stopped while idle sees the
/// stall from the next state's publication, up to a period (realtime's 20 ms; a lockstep
/// step) after the stop: 300 ms less 25 ms is the least it can show.
fn assert_stall_localised(rec: &serde_json::Value) {
    const SEEN_MS: f64 = 275.0;
    let generator = max_ms(rec, "generator.state_wait").max(max_ms(rec, "generator.field"));
    assert!(
        generator >= SEEN_MS,
        "the generator's stages: {generator} ms: {rec:#}"
    );
    assert!(max_ms(rec, "sense_to_act") >= SEEN_MS, "{rec:#}");
    // Not a stall-sized delay anywhere off the generator's path (the machine's own hiccups
    // under load are far shorter).
    for name in [
        "navigator.step",
        "navigator.orca",
        "monitor.queue",
        "monitor.measure",
        "monitor.write",
        "ipc.state_to_monitor",
    ] {
        assert!(
            max_ms(rec, name) < SEEN_MS,
            "{name}: {} ms: {rec:#}",
            max_ms(rec, name)
        );
    }
    let procs = rec["processes"].as_array().unwrap();
    for role in ["generator", "navigator", "monitor"] {
        let p = procs
            .iter()
            .find(|p| p["role"] == role)
            .unwrap_or_else(|| panic!("no {role} usage: {rec:#}"));
        assert_eq!(p["at_end"], true, "{role}: {p:#}");
        let cpu = p["cpu_user_s"].as_f64().unwrap() + p["cpu_system_s"].as_f64().unwrap();
        assert!(cpu > 0.0, "{role}: {p:#}");
        assert!(p["peak_rss_mib"].as_f64().unwrap() > 1.0, "{role}: {p:#}");
    }
}

#[test]
fn a_stalled_generator_shows_in_its_own_stages_and_sense_to_act_in_lockstep() {
    // Alone on the machine, as the realtime shows: a show beside it would share the cores.
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("lat-stall-lockstep");
    // The README's airplane, 300 ticks of about 10 ms (a target flight's ticks are shorter
    // than the monitor's work on a frame, so its queue, not the show, would set the pace).
    let cfg = t.write(
        "show.toml",
        "drones = 2048\nsteps = 300\n[field]\nsource = \"category\"\ncategory = \"airplane\"\n[record]\nspan_ms = 50\n",
    );
    let show = Proc::spawn(&t, "show", t.show_command(&cfg));
    stall_generator(&t, &show, 8_000_000);
    let s = show.wait(LONG).passed_show();
    let summary_stages: Vec<&str> = s["latency"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert!(summary_stages.contains(&"sense_to_act"), "{s:#}");
    let report = latency_json(&t, &t.path("out/show.mcap"), 0);
    let rec = &report["recordings"][0];
    assert_eq!(rec["broken_frames"], 0, "{rec:#}");
    assert_stall_localised(rec);
    for f in [
        "latency-1-cdf.png",
        "latency-1-time.png",
        "latency-1-period.png",
    ] {
        assert!(t.path("latency").join(f).is_file(), "{f}");
    }
}

#[test]
fn a_stalled_generator_shows_in_the_field_age_in_realtime() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("lat-stall-realtime");
    let cfg = t.write(
        "show.toml",
        "drones = 256\n[realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = 5.0\npriority = 50\n[record]\nspan_ms = 50\n",
    );
    let show = Proc::spawn(&t, "show", t.show_command(&cfg));
    stall_generator(&t, &show, 2_500_000);
    show.wait(LONG).passed_show();
    let report = latency_json(&t, &t.path("out/show.mcap"), 0);
    let rec = &report["recordings"][0];
    assert_eq!(rec["mode"], "realtime");
    assert_eq!(rec["broken_frames"], 0, "{rec:#}");
    assert_stall_localised(rec);
    // The age is sampled at the ticks: the last tick with the old field is within a period
    // (20 ms) of the stall's end.
    assert!(max_ms(rec, "navigator.field_age") >= 280.0, "{rec:#}");
    assert!(max_ms(rec, "navigator.wake_late") < 150.0, "{rec:#}");
}
