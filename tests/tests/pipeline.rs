//! A full 2048-drone, 100-step show through the three processes.

use std::sync::OnceLock;
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_common::episode::{episode_seed, initial_positions};
use genswarms_common::planes::{Planes, PlanesMut, from_planes};
use genswarms_generator::field::FieldSource;
use genswarms_generator::target::TargetField;
use genswarms_navigator::step::Stepper;
use genswarms_navigator::swarm::Swarm;
use genswarms_tests::{TestRun, python_check, recorded_frames, run};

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

/// The same show computed in this process: same initial cloud, field, intake, avoidance and
/// Euler, no IPC.
fn in_process(config: &ShowConfig) -> Vec<Vec<[f32; 3]>> {
    let m = config.drones as usize;
    let mut swarm = Swarm::new(&initial_positions(config, 0).unwrap());
    let mut field = TargetField::from_config(config).unwrap();
    field
        .begin_episode(config, 0, episode_seed(config.seed, 0), swarm.positions())
        .unwrap();
    let mut stepper = Stepper::new(config);
    stepper.begin_episode(&swarm);
    let mut frames = vec![from_planes(swarm.positions())];
    let mut v = vec![0.0f32; 3 * m];
    for k in 0..config.steps {
        field.field(
            config.t_flow(k),
            swarm.positions(),
            PlanesMut::new(&mut v, m).unwrap(),
        );
        stepper.step(&mut swarm, Planes::new(&v, m).unwrap());
        frames.push(from_planes(swarm.positions()));
    }
    frames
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
    let expected = in_process(&s.config);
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
