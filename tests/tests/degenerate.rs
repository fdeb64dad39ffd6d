//! Degenerate swarms and settings (docs/architecture.md, "Degenerate swarms"): the smallest
//! swarms and shows fly, report and export; drones at one point spread apart; a coordinate or a
//! setting that means nothing is refused naming it.

use std::time::{Duration, Instant};

use genswarms_tests::{TestRun, python_check, run};

const LONG: Duration = Duration::from_secs(120);

#[test]
fn one_and_two_drones_and_a_one_step_show_fly_report_and_export() {
    let t = TestRun::new("smallest");
    for (name, drones, steps) in [("one", "1", "10"), ("two", "2", "10"), ("step", "16", "1")] {
        let out = t.path(name);
        let mut cmd = t.command(
            "generator",
            &[
                "show", "--json", "--shape", "sphere", "--drones", drones, "--steps", steps,
            ],
            false,
        );
        cmd.arg("--out")
            .arg(&out)
            .arg("--ipc-root")
            .arg(t.ipc_root());
        let summary = run(&t, name, cmd, LONG).passed_show();
        let mcap = out.join("show.mcap");
        let (check, ok) = python_check(&mcap, false);
        assert!(ok, "{name}: {check:#}");
        let frames = steps.parse::<u64>().unwrap() + 1;
        assert_eq!(
            check["messages"]["/swarm/points"], frames,
            "{name}: {summary:#}"
        );
        // The export of a one-drone show hung (an infinite closest-pair bound in its figure).
        let started = Instant::now();
        let mut export = t.command("monitor", &["export", "--json"], false);
        export.arg(&mcap).arg("--out").arg(out.join("export"));
        let done = run(&t, &format!("{name}-export"), export, LONG);
        done.assert_code(0);
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "{name}: export took {:?}",
            started.elapsed()
        );
        for file in ["show.skyc", "export.png", "export.json"] {
            assert!(out.join("export").join(file).is_file(), "{name}: no {file}");
        }
        let mut report = t.command("monitor", &["report", "--json"], false);
        report.arg(&mcap);
        run(&t, &format!("{name}-report"), report, LONG).assert_code(0);
    }
}

fn write_points(t: &TestRun, name: &str, pts: &[[f32; 3]]) -> String {
    let text: String = pts
        .iter()
        .map(|p| format!("{},{},{}\n", p[0], p[1], p[2]))
        .collect();
    t.write(name, &text)
        .to_str()
        .expect("UTF-8 path")
        .to_string()
}

#[test]
fn drones_at_one_point_spread_apart_and_far_or_meaningless_inputs_are_refused() {
    let t = TestRun::new("one-point");
    let n = 50;
    let same = write_points(&t, "same.csv", &vec![[0.0; 3]; n]);
    let goals: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let a = i as f32;
            [8.0 * a.cos(), 8.0 * a.sin(), 0.5 * a]
        })
        .collect();
    let goals = write_points(&t, "goals.csv", &goals);
    let fly = |name: &str, extra: &[&str]| {
        let out = t.path(&format!("{name}.npy"));
        let mut args = vec!["fly", "--json", "--from", &same, "--to", &goals];
        args.extend(extra);
        let mut cmd = t.command("navigator", &args, false);
        cmd.arg("--out").arg(out);
        run(&t, name, cmd, LONG)
    };
    // All at one point: ORCA's fallback normal spreads them (half of four stayed fused before).
    for (name, extra) in [
        ("default", &[][..]),
        ("huge-search", &["--neighbor-dist", "1e6"][..]),
    ] {
        let done = fly(name, extra);
        done.assert_code(0);
        let s: serde_json::Value = serde_json::from_str(&done.stdout).expect("JSON summary");
        let closest = s["final_min_distance_m"].as_f64().expect("a closest pair");
        assert!(
            closest >= 0.99 * 2.0,
            "{name}: closest pair {closest} m: {s:#}"
        );
        assert_eq!(s["final_pct_within_2r"], 0.0, "{name}: {s:#}");
    }
    // Meaningless settings: refused, naming the flag.
    for (flag, value) in [
        ("--radius", "0"),
        ("--max-neighbors", "0"),
        ("--time-horizon", "0"),
        ("--steps", "0"),
    ] {
        let done = fly(flag, &[flag, value]);
        done.assert_code(2);
        done.assert_stderr_has(flag);
    }
    // Drones far beyond any show volume: refused naming the file and the point.
    for far in ["1e20", "-3e38"] {
        let path = t.write("far.csv", &format!("0,0,0\n{far},0,0\n"));
        let mut cmd = t.command("navigator", &["fly", "--to", &goals, "--from"], false);
        cmd.arg(&path).arg("--out").arg(t.path("far.npy"));
        let done = run(&t, "far", cmd, LONG);
        done.assert_code(2);
        done.assert_stderr_has("far.csv: point 1");
    }
}

#[test]
fn shows_with_meaningless_settings_are_refused_and_extreme_legal_ones_fly() {
    let t = TestRun::new("settings");
    for (key, value) in [
        ("drones", "0"),
        ("steps", "0"),
        ("orca.radius", "0"),
        ("orca.max_neighbors", "0"),
        ("orca.time_horizon", "0"),
        ("orca.neighbor_dist", "1e9"),
    ] {
        let set = format!("{key}={value}");
        let cmd = t.command("generator", &["show", "--set", &set, "--out"], false);
        let mut cmd = cmd;
        cmd.arg(t.path("refused"));
        let done = run(&t, key, cmd, LONG);
        done.assert_code(2);
        done.assert_stderr_has(key);
    }
    // A target with fewer points than drones is refused; one with far more is sampled.
    let few = write_points(&t, "few.csv", &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    let many: Vec<[f32; 3]> = (0..5000)
        .map(|i| {
            let a = i as f32 * 0.01;
            [a.cos(), a.sin(), a / 50.0]
        })
        .collect();
    let many = write_points(&t, "many.csv", &many);
    let show = |name: &str, extra: &[&str]| {
        let mut args = vec!["show", "--json", "--drones", "32", "--steps", "20"];
        args.extend(extra);
        let mut cmd = t.command("generator", &args, false);
        cmd.arg("--out")
            .arg(t.path(name))
            .arg("--ipc-root")
            .arg(t.ipc_root());
        run(&t, name, cmd, LONG)
    };
    let done = show("few", &["--target", &few]);
    done.assert_code(2);
    done.assert_stderr_has("few.csv");
    show("many", &["--target", &many]).passed_show();
    // The largest legal ORCA search and neighbour count, the smallest radius.
    show(
        "extreme",
        &[
            "--shape",
            "sphere",
            "--set",
            "orca.neighbor_dist=10000",
            "--set",
            "orca.max_neighbors=10000",
            "--set",
            "orca.radius=0.0001",
        ],
    )
    .passed_show();
}
