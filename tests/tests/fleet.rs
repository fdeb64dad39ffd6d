//! The fleet link through the real processes, heard by an independent receiver
//! (`tests/python/mavlink_receiver.py`, PyPI `pymavlink`): every drone gets its setpoints at the
//! control rate, in local NED, equal to the recorded positions, with the specified type mask,
//! frame and ids, and a hold where it is when the show ends.

use genswarms_generator::show::free_udp_ports as free_ports;
use std::process::Command;
use std::time::Duration;

use genswarms_tests::{
    Proc, REALTIME_ONE_AT_A_TIME, TestRun, python, recorded_frames, run, workspace,
};

const LONG: Duration = Duration::from_secs(180);

#[test]
fn every_drone_receives_its_setpoints_in_ned_as_recorded_and_a_hold_at_the_end() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("fleet-setpoints");
    // 300 drones: two ports (250 system ids each), 5 s at 50 Hz, the origin 10 m east.
    let cfg = t.write(
        "show.toml",
        "drones = 300\n[realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = 5.0\n\
         priority = 50\nmax_accel = 1600.0\n[fleet]\norigin_m = [10.0, 0.0, 0.0]\n",
    );
    let port = free_ports(2).expect("two free ports");
    let out = t.path("received.json");
    let mut rx = Command::new(python());
    rx.arg(workspace().join("tests/python/mavlink_receiver.py"))
        .args(["--port", &port.to_string(), "--ports", "2", "--out"])
        .arg(&out);
    let receiver = Proc::spawn(&t, "receiver", rx);
    std::thread::sleep(Duration::from_millis(500)); // its sockets bound
    let mut show = t.show_command(&cfg);
    show.arg("--fleet").arg(format!("udpout:127.0.0.1:{port}"));
    let done = run(&t, "show", show, LONG);
    let s = done.passed_show();
    receiver.wait(LONG).assert_code(0);
    let fleet = &s["realtime"]["fleet"];
    assert_eq!(fleet["ports"], 2, "{s:#}");
    assert_eq!(fleet["send_errors"], 0, "{s:#}");

    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(got["bad_bytes"], 0, "{}", got["bad_bytes"]);
    assert_eq!(
        got["frames"],
        serde_json::json!([1]),
        "MAV_FRAME_LOCAL_NED only"
    );
    assert_eq!(
        got["components"],
        serde_json::json!([1]),
        "the autopilot only"
    );
    for beats in got["heartbeats"].as_array().unwrap() {
        assert!(beats.as_u64().unwrap() >= 5, "1 Hz heartbeats: {beats}");
    }
    let frames = recorded_frames(&t.path("out/show.mcap"));
    let drones = got["drones"].as_object().unwrap();
    assert_eq!(drones.len(), 300);
    for (i, sent) in drones {
        let i: usize = i.parse().unwrap();
        let sent = sent.as_array().unwrap();
        let (stream, holds): (Vec<_>, Vec<_>) = sent
            .iter()
            .map(|v| {
                let v: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
                v
            })
            .partition(|v| v[6] as u16 == 3520);
        // ≥ 95 % of rate × duration, and three holds (position only) at the end.
        assert!(stream.len() >= 238, "drone {i}: {} setpoints", stream.len());
        assert_eq!(holds.len(), 3, "drone {i}");
        assert!(
            holds
                .iter()
                .all(|h| h[6] as u16 == 3576 && h[3..6] == [0.0; 3])
        );
        // In order, each setpoint is the recorded position of drone i in a later frame, in
        // NED about the origin, within 1 mm.
        let mut next = 0;
        for sp in &stream {
            let show = [sp[1] + 10.0, sp[0], -sp[2]];
            let at = frames[next..]
                .iter()
                .position(|f| {
                    let p = f.positions[i];
                    (0..3).all(|d| (f64::from(p[d]) - show[d]).abs() <= 1e-3)
                })
                .unwrap_or_else(|| {
                    panic!("drone {i}: setpoint {sp:?} is no later recorded position")
                });
            next += at + 1;
        }
        let last = frames.last().unwrap().positions[i];
        let hold = &holds[0];
        let held = [hold[1] + 10.0, hold[0], -hold[2]];
        assert!(
            (0..3).all(|d| (f64::from(last[d]) - held[d]).abs() <= 1e-3),
            "drone {i} held at {held:?}, last {last:?}"
        );
    }
}

#[test]
fn a_bad_fleet_link_exits_2_naming_the_key() {
    let t = TestRun::new("fleet-bad");
    for (args, key) in [
        (vec!["--realtime", "--fleet", "tcp:1.2.3.4:5"], "fleet.link"),
        (
            vec![
                "--realtime",
                "--fleet",
                "udpout:127.0.0.1:1",
                "--set",
                "fleet.system_id_base=0",
            ],
            "fleet.system_id_base",
        ),
        (
            vec!["--set", "fleet.link=udpout:127.0.0.1:14550"],
            "realtime show only",
        ),
    ] {
        let mut all = vec!["show", "--drones", "64"];
        all.extend(args.iter().copied());
        let done = run(&t, "show", t.command("generator", &all, false), LONG);
        done.assert_code(2);
        done.assert_stderr_has(key);
    }
}

#[test]
fn a_show_closes_its_loop_on_an_independent_simulated_fleet_that_loses_a_drone() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("fleet-telemetry");
    // 64 drones for 12 s at a scale of 4 m a unit: ORCA's speed limit is 6 · 4 / 12 = 2 m/s,
    // within the simulated drones' limits, so they can follow with their 0.3 s lag.
    let port = free_ports(1).expect("a free port");
    let cfg = t.write(
        "show.toml",
        &format!(
            "drones = 64\n[realtime]\nenabled = true\ncontrol_hz = 50.0\nformation_s = 12.0\n\
             priority = 50\n[metrics]\nscale_m = 4.0\n[fleet]\nlink = \
             \"udpout:127.0.0.1:{port}\"\npositions = \"telemetry\"\n"
        ),
    );
    // 1 % of setpoints and reports lost; drone 5 falls silent 3 s in; hostile bytes and a
    // stranger's report one second in.
    let out = t.path("sim.json");
    let mut sim = Command::new(python());
    sim.arg(workspace().join("tests/python/mavlink_sim_fleet.py"))
        .args([
            "--port",
            &port.to_string(),
            "--loss",
            "0.01",
            "--tau",
            "0.3",
        ])
        .args([
            "--silence",
            "5",
            "--silence-after",
            "3",
            "--hostile",
            "--out",
        ])
        .arg(&out);
    let fleet = Proc::spawn(&t, "sim-fleet", sim);
    std::thread::sleep(Duration::from_millis(500));
    let done = run(&t, "show", t.show_command(&cfg), LONG);
    let s = done.passed_show();
    fleet.wait(LONG).assert_code(0);
    // FIN on the reported positions (the states are where the drones said they were).
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");
    let f = &s["realtime"]["fleet"];
    assert_eq!(f["silent_drones"], serde_json::json!([5]), "{f:#}");
    assert_eq!(f["max_silent"], 1, "{f:#}");
    assert!(f["malformed_datagrams"].as_u64().unwrap() >= 1, "{f:#}");
    assert!(f["foreign_messages"].as_u64().unwrap() >= 1, "{f:#}");
    assert!(f["reports"].as_u64().unwrap() > 30_000, "{f:#}");
    // The silent drone stayed where it last reported, and the others kept clear of it.
    let frames = recorded_frames(&t.path("out/show.mcap"));
    let last = frames.last().unwrap();
    let tail: Vec<_> = frames.iter().rev().take(100).collect();
    assert!(tail.iter().all(|f| f.positions[5] == last.positions[5]));
    let kappa = 0.06 * 4.0;
    for (i, p) in last.positions.iter().enumerate().filter(|(i, _)| *i != 5) {
        let d: f32 = (0..3)
            .map(|k| (p[k] - last.positions[5][k]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert!(d >= kappa, "drone {i} is {d} m from the silent drone");
    }
    // The drones tracked their setpoints within what the lag allows.
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let worst = sim["drones"]
        .as_object()
        .unwrap()
        .values()
        .map(|d| d["max_error_m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(worst < 1.0, "largest tracking error {worst} m");
}

#[test]
fn fleet_sim_flies_a_show_against_the_simulated_fleet_started_beside_it() {
    let _one = REALTIME_ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let t = TestRun::new("fleet-sim");
    let out = t.path("out");
    // 64 drones for 6 s at 2 m a unit: ORCA's speed limit 6 · 2 / 6 = 2 m/s.
    let cmd = t.command(
        "generator",
        &[
            "show",
            "--json",
            "--drones",
            "64",
            "--realtime",
            "--duration",
            "6",
            "--set",
            "metrics.scale_m=2.0",
            "--fleet",
            "sim",
            "--no-live",
            "--out",
            out.to_str().unwrap(),
            "--ipc-root",
            t.ipc_root().to_str().unwrap(),
        ],
        false,
    );
    let s = run(&t, "show", cmd, LONG).passed_show();
    assert_eq!(s["fin_pct"], 0.0, "{s:#}");
    let sim = &s["sim_fleet"];
    assert_eq!(sim["drones"], 64, "{s:#}");
    assert!(sim["reports"].as_u64().unwrap() > 64 * 250, "{s:#}");
    assert!(sim["max_tracking_error_m"].as_f64().unwrap() < 1.0, "{s:#}");
    let f = &s["realtime"]["fleet"];
    assert!(f["reports"].as_u64().unwrap() > 64 * 250, "{f:#}");
    assert_eq!(f["silent_drones"], serde_json::json!([]), "{f:#}");
    assert!(
        s["children"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["role"] == "sim-fleet" && c["code"] == 0),
        "{s:#}"
    );
}
