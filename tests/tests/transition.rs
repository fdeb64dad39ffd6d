//! Transition mode (docs/method.md §5.5) through the three processes: each episode after the
//! first starts where the one before it ended, and the recorded flight to its X_T is the
//! navigator's own, bit for bit.

use std::sync::OnceLock;
use std::time::Duration;

use genswarms_common::config::ShowConfig;
use genswarms_common::episode::initial_positions;
use genswarms_common::planes::to_planes;
use genswarms_generator::target::TargetField;
use genswarms_motion::transition;
use genswarms_tests::{
    Proc, TestRun, in_process_episode, interrupt_show, python_check, python_checker,
    recorded_frames, run, wait_until,
};

fn show(t: &TestRun, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["show", "--shape", "sphere", "--json"];
    args.extend(extra);
    let mut cmd = t.command("generator", &args, false);
    cmd.arg("--out")
        .arg(t.path("out"))
        .arg("--ipc-root")
        .arg(t.ipc_root());
    let done = run(t, "show", cmd, Duration::from_secs(120));
    done.assert_code(0);
    serde_json::from_str(&done.stdout).expect("--json prints the summary")
}

fn bits(frame: &[[f32; 3]]) -> Vec<[u32; 3]> {
    frame.iter().map(|p| p.map(f32::to_bits)).collect()
}

fn positions(state: &[f32], m: usize) -> Vec<[f32; 3]> {
    (0..m)
        .map(|i| [state[i], state[m + i], state[2 * m + i]])
        .collect()
}

/// A three-episode transition-mode show shared by the tests of this module.
fn transition_show() -> &'static (TestRun, serde_json::Value) {
    static SHOW: OnceLock<(TestRun, serde_json::Value)> = OnceLock::new();
    SHOW.get_or_init(|| {
        let t = TestRun::new("transition");
        let summary = show(&t, &["--drones", "256", "--episodes", "3", "--transition"]);
        (t, summary)
    })
}

#[test]
fn each_episode_flies_from_the_last_one_end_and_the_flight_is_recorded_bit_for_bit() {
    let (t, summary) = transition_show();
    assert_eq!(summary["ok"], true, "{summary}");
    let config = ShowConfig::load(&t.path("out/show.toml")).expect("the resolved config");
    assert!(config.transition.enabled);
    let m = config.drones as usize;
    let scale = config.metrics.scale_m;

    let frames = recorded_frames(&t.path("out/show.mcap"));
    let flights = summary["transitions"].as_array().expect("transitions");
    assert_eq!(flights.len(), 2, "{summary}");
    let mut field = TargetField::from_config(&config).unwrap();
    let mut at = 0usize;
    let mut last_end: Option<Vec<[f32; 3]>> = None;
    for episode in 0..3u64 {
        let start = match &last_end {
            None => initial_positions(&config, episode).unwrap(),
            Some(end) => {
                // The navigator's flight, recomputed here from the recorded end of the last
                // episode to this episode's own X_T draw.
                let goal = initial_positions(&config, episode).unwrap();
                let (states, end_of_flight) = transition::fly(&config, &to_planes(end), goal);
                assert!(end_of_flight.reached, "{end_of_flight:?}");
                let flight = &flights[episode as usize - 1];
                assert_eq!(flight["episode"], episode);
                assert_eq!(flight["steps"], end_of_flight.steps as u64);
                assert_eq!(flight["reached"], true);
                assert_eq!(flight["frames_recorded"], end_of_flight.steps as u64 - 1);
                assert_eq!(flight["frames_with_collisions"], 0);
                assert!(
                    flight["min_distance_m"].as_f64().unwrap() >= 2.0,
                    "{flight}"
                );
                for (j, state) in states[..states.len() - 1].iter().enumerate() {
                    let f = &frames[at];
                    assert!(f.transition && f.episode == episode, "frame {at}");
                    assert_eq!(f.tick, j as u64 + 1);
                    assert_eq!(bits(&f.positions), bits(&positions(state, m)), "step {j}");
                    at += 1;
                }
                states.last().unwrap()[..3 * m].to_vec()
            }
        };
        // The episode starts where the flight ended (or at X_T), at rest, and flies as the
        // navigator would from there.
        let expected = in_process_episode(&config, &mut field, episode, &start);
        for (k, e) in expected.iter().enumerate() {
            let f = &frames[at];
            assert!(!f.transition && f.episode == episode && f.tick == k as u64);
            assert_eq!(bits(&f.positions), bits(e), "episode {episode} tick {k}");
            at += 1;
        }
        if episode > 0 {
            // ‖g − X_T‖_F ≤ 5 in model units (docs/method.md §5.5).
            let goal = initial_positions(&config, episode).unwrap();
            let d: f64 = to_planes(&expected[0])
                .iter()
                .zip(&goal)
                .map(|(a, b)| ((a - b) as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d / scale as f64 <= 5.0, "{}", d / scale as f64);
        }
        // Then the final frame, held (docs/method.md §5.5's copies of it), at rest after it.
        let last = expected.last().unwrap();
        for copy in 1..=config.transition.hold as u64 {
            let f = &frames[at];
            assert!(
                f.hold && !f.transition && f.episode == episode,
                "frame {at}"
            );
            assert_eq!(f.tick, config.steps as u64 + copy);
            assert_eq!(
                bits(&f.positions),
                bits(last),
                "episode {episode} copy {copy}"
            );
            at += 1;
        }
        last_end = Some(last.clone());
    }
    assert_eq!(at, frames.len(), "nothing else was recorded");
    assert_eq!(config.transition.hold, 20, "the spec's 20 copies");

    // The episodes' own figures leave the flights out.
    assert_eq!(summary["ticks"], 303);
    assert_eq!(summary["ticks_recorded"], 303);
    let (report, ok) = python_check(&t.path("out/show.mcap"), false);
    assert!(ok, "{report:#}");
    for episode in ["1", "2"] {
        let steps: Vec<u64> = report["transition_ticks"][episode]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(steps, (1..=steps.len() as u64).collect::<Vec<_>>());
        assert_eq!(report["ticks"][episode].as_array().unwrap().len(), 101);
    }
    assert!(report["transition_ticks"].get("0").is_none());
    for episode in ["0", "1", "2"] {
        assert_eq!(
            report["hold_ticks"][episode],
            serde_json::json!((101..=120).collect::<Vec<_>>())
        );
    }

    // `monitor report` keeps the flights out of the episodes' frames and draws the first one.
    let out = t.path("report");
    let mut cmd = t.command("monitor", &["report", "--json", "--out"], false);
    cmd.arg(&out).arg(t.path("out/show.mcap"));
    let done = run(t, "report", cmd, Duration::from_secs(120));
    done.assert_code(0);
    let rows: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON rows");
    assert_eq!(rows[0]["episodes"], 3);
    let png = std::fs::read(out.join("show-transition.png")).expect("the transition figure");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// Exports the shared transition show's recording with `args`, checks the files with the
/// independent checker, and returns export.json.
fn export_transition_show(t: &TestRun, name: &str, args: &[&str]) -> serde_json::Value {
    let rec = t.path("out/show.mcap");
    let out = t.path(name);
    let mut cmd = t.command("monitor", &["export", "--json", "--scale", "20"], false);
    cmd.args(args).arg("--out").arg(&out).arg(&rec);
    let done = run(t, name, cmd, Duration::from_secs(300));
    done.assert_code(0);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("export.json")).unwrap()).unwrap();
    let (report, ok) = python_checker(
        "check_skyc.py",
        [
            out.join("show.skyc").as_os_str(),
            out.join("blender.zip").as_os_str(),
            rec.as_os_str(),
            out.join("export.json").as_os_str(),
        ],
    );
    assert!(ok, "{report}");
    assert!(
        report["max_position_error_m"].as_f64().unwrap() < 1e-3,
        "{report}"
    );
    summary
}

/// Each transition's source and why the export flew it.
fn sources(summary: &serde_json::Value) -> Vec<(String, Option<String>)> {
    summary["transitions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["source"].as_str().unwrap().to_string(),
                t["flown_because"].as_str().map(str::to_string),
            )
        })
        .collect()
}

/// `monitor export --episode all` makes the whole continuous show one exported show: every
/// episode a shape, joined by the export's own ORCA flights, or with `--transitions recorded`
/// by the navigator's recorded flights drone for drone (the checker compares every keypoint of
/// them with the recording); episodes out of order then get the export's own flight, and say
/// why.
#[test]
fn monitor_export_flies_every_episode_of_a_transition_show_as_one_show() {
    let (t, _) = transition_show();
    let rec = t.path("out/show.mcap");
    let summary = export_transition_show(
        t,
        "export-all",
        &[
            "--episode",
            "all",
            "--hold",
            "2,0,3",
            "--transitions",
            "recorded",
        ],
    );
    let episodes: Vec<u64> = summary["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(episodes, [0, 1, 2]);
    assert_eq!(
        sources(&summary),
        [
            ("recorded".to_string(), None),
            ("recorded".to_string(), None)
        ]
    );
    // One hold per part: the second part flies on without one.
    let still: Vec<Option<f64>> = summary["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["hold"]["still_s"].as_f64())
        .collect();
    assert_eq!(still, [Some(2.0), None, Some(3.0)]);
    // Every recorded frame is flown, by the drones that flew it: the flights join each
    // episode's last frame to the next one's first.
    for (p, part) in summary["parts"].as_array().unwrap().iter().enumerate() {
        assert_eq!(part["frames"], serde_json::json!([0, 100]), "{part}");
        assert!(part["order"].is_null(), "part {p}: {part}");
    }
    // The recorded flights are the navigator's steps: as many keypoints as it took, with both
    // formations.
    let flights = &transition_show().1["transitions"];
    for (exported, flown) in summary["transitions"]
        .as_array()
        .unwrap()
        .iter()
        .zip(flights.as_array().unwrap())
    {
        assert_eq!(
            exported["keypoints"].as_u64().unwrap(),
            flown["frames_recorded"].as_u64().unwrap() + 2,
            "{exported} {flown}"
        );
    }

    // The export's own flights (the default): from the last clear frame, each drone paired
    // with the next shape's by the least total squared distance.
    let own = export_transition_show(t, "export-flown", &["--episode", "all"]);
    assert_eq!(
        sources(&own),
        [("flown".to_string(), None), ("flown".to_string(), None)]
    );
    for part in &own["parts"].as_array().unwrap()[1..] {
        // In transition mode each later episode's X_T is already clear of pairs closer than
        // κ, so the show flies all of it.
        assert_eq!(part["frames"][0], 0, "{part}");
        assert!(part["order"].is_array(), "{part}");
    }
    // Episode 2 does not follow episode 0, nor episode 0 episode 2: those flights are the
    // export's, and say why. Episode 1 follows episode 0: its recorded flight is played, by
    // the physical drones that the export's flight before it paired with episode 0's.
    let skipping = export_transition_show(
        t,
        "export-skip",
        &["--episode", "0,2,0,1", "--transitions", "recorded"],
    );
    let why = sources(&skipping);
    assert_eq!(why.len(), 3);
    for ((source, because), (after, episode)) in why[..2].iter().zip([(0, 2), (2, 0)]) {
        assert_eq!(source, "flown");
        let because = because.as_deref().expect("the reason");
        assert!(
            because.contains(&format!(
                "episode {episode} does not follow episode {after}"
            )),
            "{because}"
        );
    }
    assert_eq!(why[2], ("recorded".to_string(), None));
    let parts = skipping["parts"].as_array().unwrap();
    assert!(parts[2]["order"].is_array(), "{}", parts[2]);
    assert_eq!(parts[3]["order"], parts[2]["order"]);
    assert!(
        skipping["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().contains("does not follow")),
        "{skipping}"
    );
    // An episode the recording lacks, a malformed list or a hold count that fits no part is bad
    // input naming it.
    let bad: [(&[&str], &str); 3] = [
        (&["--episode", "0,7"], "no episode 7"),
        (&["--episode", "0,x"], "not an episode number"),
        (
            &["--episode", "all", "--hold", "2,3"],
            "2 holds for a show of 3 parts",
        ),
    ];
    for (args, says) in bad {
        let mut cmd = t.command("monitor", &["export"], false);
        cmd.args(args);
        cmd.arg("--out").arg(t.path("export-bad")).arg(&rec);
        let done = run(t, "export-bad", cmd, Duration::from_secs(60));
        done.assert_code(2);
        assert!(done.stderr.contains(says), "{}", done.stderr);
    }
}

#[test]
fn a_transition_at_its_step_cap_starts_the_episode_where_it_stopped_and_says_so() {
    let t = TestRun::new("transition-cap");
    let mut config = ShowConfig {
        drones: 256,
        episodes: 2,
        ..ShowConfig::default()
    };
    config.transition.enabled = true;
    config.transition.max_steps = 5;
    config.transition.hold = 3;
    let path = t.write("show.toml", &config.to_toml());
    let p = path.to_str().unwrap();
    let summary = show(&t, &["--config", p]);
    assert_eq!(summary["ok"], true, "{summary}");
    // Three held copies of each episode's final frame, all recorded.
    assert_eq!(
        summary["held_frames"],
        serde_json::json!({"published": 6, "recorded": 6})
    );
    let held: Vec<u64> = recorded_frames(&t.path("out/show.mcap"))
        .iter()
        .filter(|f| f.hold)
        .map(|f| f.tick)
        .collect();
    assert_eq!(held, [101, 102, 103, 101, 102, 103]);
    let flight = &summary["transitions"][0];
    assert_eq!(flight["steps"], 5);
    assert_eq!(flight["reached"], false);
    assert_eq!(
        flight["stalled"], false,
        "the cap ended it, not the patience"
    );
    assert!(flight["distance"].as_f64().unwrap() > 5.0, "{flight}");
    assert_eq!(flight["frames_recorded"], 4);
    // Without --json the summary names the stop.
    let mut cmd = t.command(
        "generator",
        &["show", "--shape", "sphere", "--config", p],
        false,
    );
    cmd.arg("--out")
        .arg(t.path("out-text"))
        .arg("--ipc-root")
        .arg(t.ipc_root());
    let done = run(&t, "show-text", cmd, Duration::from_secs(120));
    done.assert_code(0);
    assert!(
        done.stdout
            .contains("transition  into episode 1 stopped at the step cap")
            && done.stdout.contains("held        6 copies"),
        "{}",
        done.stdout
    );
}

#[test]
fn transition_mode_is_refused_by_the_tables_and_a_bad_tolerance_by_every_show() {
    let t = TestRun::new("transition-bad");
    let on = t.write("on.toml", "[transition]\nenabled = true\n");
    let mut cmd = t.command(
        "generator",
        &["tables", "--samples", "2", "--config"],
        false,
    );
    cmd.arg(&on).arg("--out").arg(t.path("eval"));
    let done = run(&t, "eval", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(
        done.stderr.contains("transition.enabled = true") && done.stderr.contains("§5.5"),
        "{}",
        done.stderr
    );
    let bad = t.write(
        "bad.toml",
        "[transition]\nenabled = true\ntolerance = -1.0\n",
    );
    let mut cmd = t.command("generator", &["show", "--config"], false);
    cmd.arg(&bad);
    let done = run(&t, "show", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(
        done.stderr.contains("transition.tolerance = -1"),
        "{}",
        done.stderr
    );
}

/// Nothing waits during a flight, so the navigator looks for SIGINT/SIGTERM at every step: a
/// flight that cannot arrive still stops cleanly, with its frames so far recorded.
#[test]
fn sigterm_stops_a_transition_cleanly_and_finalises_the_recording() {
    let t = TestRun::new("transition-sigterm");
    let mut config = ShowConfig {
        drones: 64,
        steps: 10,
        episodes: 2,
        ..ShowConfig::default()
    };
    config.transition.enabled = true;
    config.transition.tolerance = 1e-9; // never reached
    config.transition.max_steps = u32::MAX;
    let path = t.write("show.toml", &config.to_toml());
    let out = t.path("out");
    let show = Proc::spawn(&t, "show", t.show_command(&path));
    let mcap = out.join("show.mcap");
    wait_until("the flight to be recorded", Duration::from_secs(60), || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 300_000)
    });
    let report = interrupt_show(show, &mcap);
    assert!(
        !report["transition_ticks"]["1"]
            .as_array()
            .unwrap()
            .is_empty()
    );
}

/// `navigator fly` pairs drone i with goal i by default, and with `--assignment optimal` each
/// drone with a distinct goal by the least total squared distance, picking among more goals
/// than drones. Four drones on a line, their goals the same line reversed plus a far point.
#[test]
fn navigator_fly_pairs_drones_with_goals_by_index_or_by_the_optimal_assignment() {
    let t = TestRun::new("fly-assignment");
    let from = t.write("from.csv", "0,0,0\n10,0,0\n20,0,0\n30,0,0\n");
    let reversed = t.write("reversed.csv", "30,0,0\n20,0,0\n10,0,0\n0,0,0\n");
    let more = t.write("more.csv", "500,0,0\n30,0,0\n20,0,0\n10,0,0\n0,0,0\n");
    let fly = |name: &str, to: &std::path::Path, extra: &[&str]| {
        let mut cmd = t.command("navigator", &["fly", "--steps", "1", "--json"], false);
        cmd.arg("--from")
            .arg(&from)
            .arg("--to")
            .arg(to)
            .arg("--out")
            .arg(t.path(&format!("{name}.npy")))
            .args(extra);
        run(&t, name, cmd, Duration::from_secs(60))
    };
    let summary = |done: &genswarms_tests::Finished| -> serde_json::Value {
        done.assert_code(0);
        serde_json::from_str(&done.stdout).expect("--json prints the summary")
    };
    // By index, every drone has to cross the line: one step of 0.1 s leaves it far from its goal.
    let by_index = summary(&fly("index", &reversed, &[]));
    assert_eq!(by_index["assignment"], "index", "{by_index:#}");
    assert!(
        by_index["mean_distance_to_goal_m"].as_f64().unwrap() > 5.0,
        "{by_index:#}"
    );
    // Optimally, each drone is already at a goal, and the far one is left out.
    for (name, to) in [("optimal", &reversed), ("optimal-more", &more)] {
        let s = summary(&fly(name, to, &["--assignment", "optimal"]));
        assert_eq!(s["assignment"], "optimal", "{s:#}");
        assert!(
            s["mean_distance_to_goal_m"].as_f64().unwrap() < 1e-6,
            "{s:#}"
        );
    }
    // By index, the counts must match, and the error says what to do.
    fly("index-more", &more, &[])
        .assert_code(2)
        .assert_stderr_has("--assignment optimal");
}
