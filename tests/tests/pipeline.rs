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
            &["show", "--drones", "2048", "--steps", "100", "--json"],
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
