//! A full 2048-drone, 100-step show through the three processes.

use std::sync::OnceLock;
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_generator::target::TargetField;
use genswarms_tests::{TestRun, in_process, python_check, recorded_frames, run};

struct Show {
    run: TestRun,
    summary: serde_json::Value,
    config: ShowConfig,
}

/// One show shared by the tests of this module (it is the expensive part).
fn show() -> &'static Show {
    static SHOW: OnceLock<Show> = OnceLock::new();
    SHOW.get_or_init(|| {
        let t = TestRun::new("full-show");
        let out = t.path("out");
        let ipc_root = t.ipc_root();
        let mut cmd = t.command(
            "generator",
            // Spans of 50 ms: a cut recording (below) keeps part of the episode.
            &[
                "show",
                "--drones",
                "2048",
                "--steps",
                "100",
                "--json",
                "--set",
                "record.span_ms=50",
            ],
            false,
        );
        cmd.arg("--out").arg(&out).arg("--ipc-root").arg(&ipc_root);
        let done = run(&t, "show", cmd, Duration::from_secs(120));
        done.assert_code(0);
        let summary: serde_json::Value =
            serde_json::from_str(&done.stdout).expect("--json prints the summary");
        let config = ShowConfig::load(&out.join("show.toml")).expect("the resolved config");
        Show {
            run: t,
            summary,
            config,
        }
    })
}

#[test]
fn show_summary_reports_every_tick_and_a_safe_final_frame() {
    let s = show();
    assert_eq!(s.summary["ok"], true, "{}", s.summary);
    assert_eq!(s.summary["ticks"], 101);
    assert_eq!(s.summary["ticks_recorded"], 101);
    assert_eq!(s.summary["dropped_frames"], 0);
    assert_eq!(s.summary["fin_pct"], 0.0);
    let children = s.summary["children"].as_array().unwrap();
    assert_eq!(children.len(), 3);
    assert!(children.iter().all(|c| c["code"] == 0), "{children:?}");
}

#[test]
fn recorded_positions_are_bit_identical_to_an_in_process_computation() {
    let s = show();
    let frames = recorded_frames(&s.run.path("out/show.mcap"));
    let ticks: Vec<u64> = frames.iter().map(|f| f.tick).collect();
    assert_eq!(
        ticks,
        (0..=100).collect::<Vec<_>>(),
        "every tick exactly once, in order"
    );
    let mut field = TargetField::from_config(&s.config).unwrap();
    let expected = in_process(&s.config, &mut field);
    assert_eq!(expected.len(), frames.len());
    for (f, e) in frames.iter().zip(&expected) {
        assert_eq!(f.positions.len(), 2048);
        for (i, (a, b)) in f.positions.iter().zip(e).enumerate() {
            let bits = |p: &[f32; 3]| p.map(f32::to_bits);
            assert_eq!(
                bits(a),
                bits(b),
                "tick {} drone {i}: {a:?} vs {b:?}",
                f.tick
            );
        }
    }
}

/// The same show gives the same recording: the SHA-256 of every recorded position (x, y, z as
/// little-endian f32, frame by frame, drone by drone) equals the digest of this show recorded at
/// commit 71b29a9, before the restructure of issue 47 (a sphere flight: CFM to a target with
/// ORCA, whose arithmetic is the same on every x86-64 CPU). A change that moves any drone by one
/// bit fails it; a deliberate one must say so and record the new digest.
#[test]
fn the_recorded_positions_are_those_recorded_before_the_restructure() {
    use sha2::Digest;
    let s = show();
    let mut digest = sha2::Sha256::new();
    for f in recorded_frames(&s.run.path("out/show.mcap")) {
        for p in &f.positions {
            for c in p {
                digest.update(c.to_le_bytes());
            }
        }
    }
    let hex: String = digest
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(
        hex,
        "353ef0bd5a357143d8f1a7d389d36d5941b3e8fae6619c6fcdd5cae166f3a817"
    );
}

/// Speed is one definition for the live monitor and the report: the displacement between
/// consecutive recorded frames, here recomputed from the recorded positions alone.
#[test]
fn live_speeds_are_the_displacement_between_recorded_frames() {
    let s = show();
    let frames = recorded_frames(&s.run.path("out/show.mcap"));
    assert_eq!(frames[0].speeds, (0.0, 0.0), "X_T has no frame before it");
    for w in frames.windows(2) {
        let d: Vec<f64> = w[0]
            .positions
            .iter()
            .zip(&w[1].positions)
            .map(|(a, b)| {
                (0..3)
                    .map(|k| f64::from(b[k] - a[k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let max = d.iter().copied().fold(0.0, f64::max);
        let (live_mean, live_max) = w[1].speeds;
        // serde_json reads a number back to within an ulp, not always to the bit.
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-9);
        assert!(
            near(live_mean, mean) && near(live_max, max),
            "tick {}: live ({live_mean}, {live_max}) against ({mean}, {max})",
            w[1].tick
        );
    }
}

#[test]
fn python_mcap_reader_validates_crcs_and_every_message_against_its_schema() {
    let s = show();
    let (report, ok) = python_check(&s.run.path("out/show.mcap"), false);
    assert!(ok, "{report:#}");
    assert_eq!(report["complete"], true);
    assert_eq!(report["schema_errors"].as_array().unwrap().len(), 0);
    assert_eq!(report["messages"]["/swarm/points"], 101);
    assert_eq!(report["messages"]["/swarm/metrics"], 101);
    assert_eq!(report["messages"]["/swarm/field"], 100);
    assert_eq!(report["messages"]["/swarm/episode"], 2);
    let ticks: Vec<u64> = report["ticks"]["0"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    assert_eq!(ticks, (0..=100).collect::<Vec<_>>());
    let meta = &report["metadata"]["genswarms"];
    assert_eq!(meta["config_hash"], format!("{:016x}", s.config.hash()));
    assert!(
        meta["config_toml"]
            .as_str()
            .unwrap()
            .contains("drones = 2048")
    );
    assert!(meta["git_revision"].is_string());
}

#[test]
fn monitor_report_reads_the_recording_and_agrees_with_the_live_summary() {
    let s = show();
    let rec = s.run.path("out/show.mcap");
    // References: the recorded final frame itself (model units), and a shifted copy.
    let frames = recorded_frames(&rec);
    let last = &frames.last().unwrap().positions;
    let scale = s.config.metrics.scale_m;
    let mut flat = Vec::new();
    for shift in [0.0f32, 5.0] {
        for p in last {
            let m = genswarms_common::episode::show_to_model(*p, scale);
            flat.extend([m[0] + shift, m[1], m[2] * (1.0 + shift)]);
        }
    }
    let reference = s.run.path("reference.npy");
    genswarms_common::points::write_npy_f32(&reference, &[2, last.len() as u64, 3], &flat).unwrap();
    let out = s.run.path("report");
    let mut cmd = s
        .run
        .command("monitor", &["report", "--json", "--out"], false);
    cmd.arg(&out).arg("--reference").arg(&reference).arg(&rec);
    let done = run(&s.run, "report", cmd, Duration::from_secs(120));
    done.assert_code(0);
    let rows: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON rows");
    let row = &rows[0];
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s.run.path("out/monitor.json")).unwrap())
            .unwrap();
    let ep = &live["episodes"][0];
    let close = |a: &serde_json::Value, b: &serde_json::Value, what: &str| {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-6 * b.abs().max(1e-9),
            "{what}: report {a} vs live {b}"
        );
    };
    close(&row["traj"]["mean"], &ep["traj_pct"], "TRAJ");
    close(&row["fin"]["mean"], &ep["fin_pct"], "FIN");
    for k in ["acc", "jerk", "dir", "dist"] {
        close(&row[k]["mean"], &ep["smoothness"][k], k);
    }
    assert_eq!(row["episodes"], 1);
    assert_eq!(row["method"], "CFM-to-target+ORCA");
    // The final shape is one of the references: it covers one of two, at distance zero.
    assert_eq!(row["cov"], 0.5);
    assert!(row["mmd"].as_f64().unwrap() > 0.0);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| COV ↑ | MMD ↓ | TRAJ % ↓ | FIN % ↓ | ACC ↓ | JERK ↓ | DIR ↓ | DIST |"));
    for fig in ["final", "xyz", "trajectories", "timeline"] {
        let png = std::fs::read(out.join(format!("show-{fig}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{fig} is a PNG");
    }
}

/// Runs the independent Python check of an export (PyPI `mcap` for the recording, the standard
/// library for the archives) and returns its report.
fn python_export_check(s: &Show, out: &std::path::Path) -> serde_json::Value {
    let (report, ok) = genswarms_tests::python_checker(
        "check_skyc.py",
        [
            out.join("show.skyc").as_os_str(),
            out.join("blender.zip").as_os_str(),
            s.run.path("out/show.mcap").as_os_str(),
            out.join("export.json").as_os_str(),
            "--crazyswarm".as_ref(),
            out.join("crazyswarm.zip").as_os_str(),
        ],
    );
    assert!(ok, "{report}");
    report
}

#[test]
fn monitor_export_writes_show_files_that_an_independent_reader_measures_within_the_limits() {
    let s = show();
    let rec = s.run.path("out/show.mcap");
    let export = |name: &str, extra: &[&str]| {
        let out = s.run.path(name);
        let mut cmd = s.run.command("monitor", &["export", "--json"], false);
        cmd.args(extra).arg("--out").arg(&out).arg(&rec);
        (run(&s.run, name, cmd, Duration::from_secs(120)), out)
    };

    // At a 20 m scale the show stays under 150 m; the shortest timing keeps every speed limit.
    let (done, out) = export("export", &["--scale", "20"]);
    let summary: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
    let ok = summary["ok"].as_bool().unwrap();
    done.assert_code(if ok { 0 } else { 1 });
    assert_eq!(summary["drones"], 2048);
    assert_eq!(summary["keypoints"], 101);
    assert_eq!(summary["auto_timed"], true);
    let check = |summary: &serde_json::Value, name: &str| {
        let checks = summary["checks"].as_array().unwrap();
        checks.iter().find(|c| c["name"] == name).unwrap().clone()
    };
    let limits = [
        "altitude",
        "lowest altitude ≥ ground",
        "horizontal speed",
        "climbing speed",
        "descending speed",
        "acceleration",
    ];
    for name in limits {
        let c = check(&summary, name);
        assert_eq!(c["ok"], true, "{name}: {c}");
    }
    // Only X_T (frame 0) may hold pairs closer than κ: ORCA separates them from tick 1 on.
    let kappa = check(&summary, "min distance ≥ κ");
    assert_eq!(kappa["ok"], ok);
    if !ok {
        let detail = kappa["detail"].as_str().unwrap();
        assert!(
            detail.starts_with("1 frame(s): 0; frame 0 is X_T"),
            "{kappa}"
        );
    }
    assert!((summary["altitude_range_m"][0].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert!(summary["takeoff"].is_null() && summary["landing"].is_null());
    assert_eq!(summary["lights"], "white");
    assert_eq!(summary["phases"].as_array().unwrap().len(), 1);
    assert_eq!(
        summary["profile"]["segments"].as_array().unwrap().len(),
        100
    );
    let png = std::fs::read(out.join("export.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");

    // With a take-off from the ground and a landing back on it every check holds (3 m is
    // only a warning at this scale, whose κ is 1.2 m), and the independent reader measures the
    // same.
    let (done, out) = export(
        "export-takeoff",
        &[
            "--scale",
            "20",
            "--takeoff",
            "--landing",
            "--crazyswarm",
            "--lights",
            "height",
        ],
    );
    done.assert_code(0);
    let summary: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
    assert_eq!(summary["ok"], true);
    for name in limits.into_iter().chain(["min distance ≥ κ"]) {
        let c = check(&summary, name);
        assert_eq!(c["ok"], true, "{name}: {c}");
    }
    let takeoff = &summary["takeoff"];
    let lead = takeoff["keypoints"].as_u64().unwrap() - 1;
    let first = takeoff["replaced_frames"].as_u64().unwrap();
    assert!(lead > 20, "{takeoff}");
    let landing = &summary["landing"];
    let tail = landing["keypoints"].as_u64().unwrap() - 1;
    let last = 100 - landing["replaced_frames"].as_u64().unwrap();
    assert!(tail > 20, "{landing}");
    assert_eq!(
        summary["keypoints"].as_u64().unwrap(),
        lead + (last - first + 1) + tail
    );
    assert_eq!(summary["altitude_range_m"][0], 0.0);
    // Three phases, end to end: the flights step as fast as the limits allow, the recorded
    // show at one period, `period_ms`.
    let phases = summary["phases"].as_array().unwrap();
    let names: Vec<&str> = phases.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["takeoff", "show", "landing"]);
    let mut end = (0, 0.0);
    for p in phases {
        assert_eq!(p["keypoints"][0].as_u64().unwrap(), end.0, "{p}");
        assert!((p["start_s"].as_f64().unwrap() - end.1).abs() < 1e-6, "{p}");
        end = (
            p["keypoints"][1].as_u64().unwrap(),
            end.1 + p["duration_s"].as_f64().unwrap(),
        );
    }
    assert_eq!(end.0 + 1, summary["keypoints"].as_u64().unwrap());
    assert!((end.1 - summary["duration_s"].as_f64().unwrap()).abs() < 1e-3);
    assert_eq!(phases[1]["pace"], "even");
    assert_eq!(phases[1]["segment_ms"][0], summary["period_ms"]);
    assert_eq!(phases[1]["segment_ms"][1], summary["period_ms"]);
    for p in [&phases[0], &phases[2]] {
        assert_eq!(p["pace"], "free", "{p}");
        assert!(
            p["segment_ms"][0].as_u64() <= p["segment_ms"][1].as_u64(),
            "{p}"
        );
    }
    assert!(takeoff["hover_m"].as_f64().unwrap() >= 5.0, "{takeoff}");
    let py = python_export_check(s, &out);
    assert_eq!(py["drones"], 2048);
    assert_eq!(py["keypoints"], summary["keypoints"]);
    // Lit by height: white, then a fade to the drone's colour over the show and back to white
    // over the landing; the Blender CSV's colours follow the same programs, and the final
    // formation shows many colours.
    assert_eq!(summary["lights"], "height");
    assert_eq!(py["light_ops"], 4);
    assert!(py["max_light_error"].as_f64().unwrap() <= 3.0, "{py}");
    assert!(py["colours"].as_u64().unwrap() > 100, "{py}");
    assert!(
        (py["ground_spacing_m"].as_f64().unwrap() - 3.0).abs() < 1e-3,
        "{py}"
    );
    assert!(py["max_position_error_m"].as_f64().unwrap() < 1e-3, "{py}");
    // The export's extremes cover both the Bézier curves and the Crazyswarm pieces, which
    // the Python check samples at 256 points a segment.
    let cs = &py["crazyswarm"];
    assert!(cs["error_m"].as_f64().unwrap() < 1e-3, "{cs}");
    for (key, limit) in [
        ("speed_xy", 10.0),
        ("speed_z_up", 2.0),
        ("speed_z_down", 2.0),
        ("accel", 4.0),
    ] {
        let bezier = py[key].as_f64().unwrap();
        let pieces = cs[key].as_f64().unwrap();
        let ours = summary["curve"][key].as_f64().unwrap();
        for v in [bezier, pieces] {
            assert!(v <= limit * 1.001, "{key}: {v} > {limit}");
            assert!(v <= ours * 1.01, "{key}: {v} above the export's {ours}");
        }
        assert!(
            bezier.max(pieces) >= ours * 0.95,
            "{key}: {bezier}, {pieces} vs {ours}"
        );
    }

    // A hold: the drones brake along their recorded paths onto the last formation without
    // pairs closer than κ and stay there, still and lit, for 6 s.
    let (done, out) = export(
        "export-hold",
        &[
            "--scale",
            "20",
            "--hold",
            "6",
            "--lights",
            "height",
            "--crazyswarm",
        ],
    );
    let held: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
    done.assert_code(if held["ok"] == true { 0 } else { 1 });
    let phases = held["phases"].as_array().unwrap();
    let names: Vec<&str> = phases.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["show", "hold"]);
    assert_eq!(phases[1]["pace"], "hold");
    let hold = &held["hold"];
    assert_eq!(hold["still_s"], 6.0, "{hold}");
    assert_eq!(hold["braking_segments"], 5, "{hold}");
    // The braking stretch's steps are timed on their own, then the still segment.
    let segment_ms: Vec<u64> = held["profile"]["segment_ms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h.as_u64().unwrap())
        .collect();
    let braking = &segment_ms[segment_ms.len() - 6..segment_ms.len() - 1];
    assert!(
        (hold["braking_s"].as_f64().unwrap() - braking.iter().sum::<u64>() as f64 / 1000.0).abs()
            < 1e-9,
        "{hold}"
    );
    assert_eq!(*segment_ms.last().unwrap(), 6000);
    assert_eq!(
        held["keypoints"].as_u64().unwrap(),
        101 - hold["replaced_frames"].as_u64().unwrap() + 1
    );
    for name in limits {
        let c = check(&held, name);
        assert_eq!(c["ok"], true, "{name}: {c}");
    }
    let py = python_export_check(s, &out);
    assert_eq!(py["keypoints"], held["keypoints"]);
    assert!(py["hold_still_m"].as_f64().unwrap() < 1e-3, "{py}");
    assert!(py["colours"].as_u64().unwrap() > 100, "{py}");
    assert!(py["max_light_error"].as_f64().unwrap() <= 3.0, "{py}");
    // A show of two shapes (here the same recording twice): each held, and a transition from
    // the first to the second, whose drones are paired with the physical ones; the Python
    // check reads each part against its recording in that order.
    let (done, out) = export(
        "export-two",
        &[
            "--scale",
            "20",
            "--hold",
            "4",
            "--lights",
            "height",
            "--crazyswarm",
            rec.to_str().unwrap(),
        ],
    );
    let two: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
    done.assert_code(if two["ok"] == true { 0 } else { 1 });
    let labels: Vec<&str> = two["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        ["show 1", "hold 1", "transition 1", "show 2", "hold 2"]
    );
    assert_eq!(two["parts"].as_array().unwrap().len(), 2);
    assert!(two["parts"][0]["order"].is_null());
    let order: Vec<u64> = two["parts"][1]["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i.as_u64().unwrap())
        .collect();
    let mut sorted = order.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..2048).collect::<Vec<u64>>());
    assert!(order.iter().enumerate().any(|(i, &j)| i as u64 != j));
    assert_eq!(two["transitions"].as_array().unwrap().len(), 1);
    for name in limits {
        let c = check(&two, name);
        assert_eq!(c["ok"], true, "{name}: {c}");
    }
    let py = python_export_check(s, &out);
    assert_eq!(py["keypoints"], two["keypoints"]);
    assert!(py["max_position_error_m"].as_f64().unwrap() < 1e-3, "{py}");
    assert!(py["hold_still_m"].as_f64().unwrap() < 1e-3, "{py}");
    // White, the first shape's colours, white over the transition, the second's.
    assert_eq!(py["light_ops"], 6, "{py}");

    let (done, _) = export("export-hold-duration", &["--hold", "5", "--duration", "60"]);
    done.assert_code(2);
    assert!(
        done.stderr
            .contains("--hold = 5: cannot be combined with --duration"),
        "{}",
        done.stderr
    );

    // Ten seconds is too fast for these limits: reported, exit 1, files still written.
    let (done, out) = export("export-fast", &["--scale", "20", "--duration", "10"]);
    done.assert_code(1);
    let fast: serde_json::Value = serde_json::from_str(&done.stdout).unwrap();
    assert_eq!(fast["period_ms"], 100);
    assert_eq!(fast["ok"], false);
    assert!(
        fast["checks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["name"] == "climbing speed" && c["ok"] == false)
    );
    assert!(out.join("show.skyc").is_file());

    // Bad input exits 2 naming what is wrong.
    let (done, _) = export("export-episode", &["--episode", "7"]);
    done.assert_code(2);
    assert!(
        done.stderr.contains("no episode 7 (it holds 0)"),
        "{}",
        done.stderr
    );
    let (done, _) = export("export-scale", &["--scale=0"]);
    done.assert_code(2);
    assert!(
        done.stderr
            .contains("--scale = 0: must be a finite number > 0"),
        "{}",
        done.stderr
    );
    let (done, _) = export("export-lights", &["--lights", "orange"]);
    done.assert_code(2);
    assert!(
        done.stderr
            .contains("expected white, height or a colour RRGGBB"),
        "{}",
        done.stderr
    );
    let (done, _) = export("export-hover", &["--landing", "--hover-height=-1"]);
    done.assert_code(2);
    assert!(
        done.stderr
            .contains("--hover-height = -1: must be a finite number ≥ 0"),
        "{}",
        done.stderr
    );
    let cut = s.run.path("cut.mcap");
    let bytes = std::fs::read(&rec).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut cmd = s.run.command("monitor", &["export", "--out"], false);
    cmd.arg(s.run.path("export-cut")).arg(&cut);
    let done = run(&s.run, "export-cut", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(done.stderr.contains("of its 101 frames"), "{}", done.stderr);
}
