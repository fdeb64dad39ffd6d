//! The Gen-Swarms network in the pipeline: the bundled model drives a real three-process show.

use std::time::Duration;

use genswarms_common::config::{Avoidance, Objective, ShowConfig};
use genswarms_generator::network::NetworkField;
use genswarms_tests::{TestRun, in_process, recorded_frames, run, workspace};

fn model_show(t: &TestRun, extra: &[&str], code: i32) -> (serde_json::Value, ShowConfig) {
    let out = t.path("out");
    let mut args = vec![
        "show",
        "--category",
        "airplane",
        "--drones",
        "512",
        "--json",
    ];
    if !extra.contains(&"--steps") {
        args.extend(["--steps", "30"]);
    }
    args.extend(extra);
    let mut cmd = t.command("generator", &args, false);
    cmd.arg("--out")
        .arg(&out)
        .arg("--ipc-root")
        .arg(t.ipc_root());
    let done = run(t, "show", cmd, Duration::from_secs(180));
    done.assert_code(code);
    let summary = serde_json::from_str(&done.stdout).expect("--json prints the summary");
    let config = ShowConfig::load(&out.join("show.toml")).expect("the resolved config");
    (summary, config)
}

fn max_gap(recorded: &[Vec<[f32; 3]>], expected: &[Vec<[f32; 3]>]) -> f32 {
    let mut gap = 0f32;
    for (f, e) in recorded.iter().zip(expected) {
        for (a, b) in f.iter().zip(e) {
            for k in 0..3 {
                gap = gap.max((a[k] - b[k]).abs());
            }
        }
    }
    gap
}

#[test]
fn the_bundled_model_flies_a_closed_loop_show_equal_to_an_in_process_run() {
    let t = TestRun::new("model-show");
    let (summary, config) = model_show(&t, &[], 0);
    assert_eq!(summary["ok"], true, "{summary}");
    assert_eq!(summary["ticks_recorded"], 31);
    assert_eq!(
        summary["fin_pct"], 0.0,
        "ORCA in the loop leaves no final collision"
    );
    assert_eq!(config.field.category_of(0), Some("airplane"));
    assert_eq!(config.navigator.avoidance, Avoidance::Orca);
    let frames = recorded_frames(&t.path("out/show.mcap"));
    let recorded: Vec<Vec<[f32; 3]>> = frames.into_iter().map(|f| f.positions).collect();
    let mut field = NetworkField::from_config(&config).expect("the bundled model");
    let expected = in_process(&config, &mut field);
    assert_eq!(recorded.len(), expected.len());
    // Same model, seed and code: the same show (to float rounding of the matrix kernels).
    let gap = max_gap(&recorded, &expected);
    assert!(
        gap < 1e-3,
        "recorded and in-process shows differ by {gap} m"
    );
    // The drones moved from the noise toward a shape: the cloud is no longer the start.
    let spread = |f: &[[f32; 3]]| {
        let n = f.len() as f32;
        let mean: [f32; 3] = [0, 1, 2].map(|k| f.iter().map(|p| p[k]).sum::<f32>() / n);
        f.iter()
            .map(|p| (0..3).map(|k| (p[k] - mean[k]).powi(2)).sum::<f32>())
            .sum::<f32>()
            / n
    };
    assert!((spread(&recorded[0]) - spread(&recorded[30])).abs() > 1.0);
}

#[test]
fn method_cfm_flies_open_loop_collides_and_is_deterministic() {
    let a = TestRun::new("model-cfm-a");
    // Open loop, nothing keeps the drones apart: the show fails its final-frame check (exit 1)
    // and says why, which is the CFM baseline's known weakness.
    let (sa, ca) = model_show(&a, &["--method", "cfm"], 1);
    assert_eq!(ca.navigator.avoidance, Avoidance::None);
    assert_eq!(sa["ok"], false, "{sa}");
    assert!(sa["fin_pct"].as_f64().unwrap() > 0.0, "{sa}");
    assert!(
        sa["failed_checks"][0]
            .as_str()
            .unwrap()
            .contains("closer than κ"),
        "{sa}"
    );
    let b = TestRun::new("model-cfm-b");
    model_show(&b, &["--method", "cfm"], 1);
    let fa = recorded_frames(&a.path("out/show.mcap"));
    let fb = recorded_frames(&b.path("out/show.mcap"));
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(
            x.positions, y.positions,
            "tick {}: same seed, same show",
            x.tick
        );
    }
}

#[test]
fn the_bundled_diffusion_model_flies_dpms_sampler_through_the_pipeline() {
    let t = TestRun::new("model-diffusion");
    // Open loop like CFM: the final-frame check fails (exit 1), which the baseline is for.
    let (summary, config) = model_show(&t, &["--method", "diffusion", "--steps", "100"], 1);
    assert_eq!(config.field.objective(), Objective::Diffusion);
    assert_eq!(config.navigator.avoidance, Avoidance::None);
    assert_eq!(summary["ticks_recorded"], 101);
    let frames = recorded_frames(&t.path("out/show.mcap"));
    let recorded: Vec<Vec<[f32; 3]>> = frames.into_iter().map(|f| f.positions).collect();
    let mut field = NetworkField::from_config(&config).expect("the bundled diffusion model");
    let expected = in_process(&config, &mut field);
    // The navigator's Euler step reproduces DPM's update, noise ξ included (from the seed).
    let gap = max_gap(&recorded, &expected);
    assert!(
        gap < 1e-2,
        "recorded and in-process shows differ by {gap} m"
    );
    // DDPM's per-step noise: the mean displacement per tick is metres, not centimetres.
    let step: f32 = recorded[1]
        .iter()
        .zip(&recorded[2])
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt())
        .sum::<f32>()
        / recorded[1].len() as f32;
    assert!(step > 1.0, "mean step {step} m");

    // One tick per DDPM step: any other step count is refused before the show starts.
    let cmd = t.command(
        "generator",
        &[
            "show",
            "--category",
            "airplane",
            "--method",
            "diffusion",
            "--steps",
            "30",
        ],
        false,
    );
    let done = run(&t, "diffusion-steps", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(done.stderr.contains("steps = 30"), "{}", done.stderr);
}

#[test]
fn a_bad_category_or_model_exits_2_naming_it() {
    let t = TestRun::new("model-bad");
    let cmd = t.command("generator", &["show", "--category", "spaceship"], false);
    let done = run(&t, "bad-category", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(done.stderr.contains("field.category"), "{}", done.stderr);

    let dir = t.path("broken-model");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("model.toml"),
        genswarms_generator::network::BUNDLED_CONFIG,
    )
    .unwrap();
    std::fs::write(dir.join("model.safetensors"), b"not a model").unwrap();
    let mut cmd = t.command(
        "generator",
        &["show", "--category", "car", "--model"],
        false,
    );
    cmd.arg(&dir);
    let done = run(&t, "bad-model", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(done.stderr.contains("model.safetensors"), "{}", done.stderr);
}

#[test]
fn train_resume_export_evaluate_and_fly_a_model_end_to_end() {
    let t = TestRun::new("model-train");
    let run_dir = t.path("run");
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--categories",
            "airplane,guitar",
            "--steps",
            "4",
            "--batch",
            "4",
            "--points",
            "64",
            "--encoder-points",
            "64",
            "--train-shapes",
            "4",
            "--val-shapes",
            "2",
            "--validate-every",
            "2",
            "--checkpoint-every",
            "1",
            "--json",
        ];
        args.extend(extra);
        let mut cmd = t.command("generator", &args, false);
        cmd.arg("--out").arg(&run_dir);
        run(&t, "train", cmd, Duration::from_secs(300))
    };
    let first = train(&["--stop-after", "2"]);
    first.assert_code(0);
    let s: serde_json::Value = serde_json::from_str(&first.stdout).unwrap();
    assert_eq!((s["step"].as_u64(), s["ran"].as_u64()), (Some(2), Some(2)));
    // A second fresh run into the same folder is refused; --resume continues it.
    train(&[]).assert_code(2);
    let second = train(&["--resume"]);
    second.assert_code(0);
    let s: serde_json::Value = serde_json::from_str(&second.stdout).unwrap();
    assert_eq!((s["step"].as_u64(), s["ran"].as_u64()), (Some(4), Some(2)));
    for f in [
        "train.toml",
        "manifest.json",
        "log.csv",
        "val.csv",
        "curves.png",
        "galleries/step-000004.png",
    ] {
        assert!(run_dir.join(f).exists(), "{f}");
    }
    let log = std::fs::read_to_string(run_dir.join("log.csv")).unwrap();
    assert_eq!(
        log.lines().count(),
        5,
        "a header and one row per step:\n{log}"
    );

    let model = t.path("model");
    let mut cmd = t.command("generator", &["export-model", "--half", "--run"], false);
    cmd.arg(&run_dir).arg("--out").arg(&model);
    run(&t, "export", cmd, Duration::from_secs(60)).assert_code(0);

    // Three samples of 128 points, four Euler steps, on the exported model.
    let evaluate = |extra: &[&str], out: &std::path::Path| {
        let mut args = vec!["evaluate", "--samples", "3", "--airplane-samples", "3"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--points", "128", "--steps", "4", "--json", "--model"]);
        let mut cmd = t.command("generator", &args, false);
        cmd.arg(&model).arg("--out").arg(out);
        cmd
    };
    let out = t.path("eval");
    let done = run(
        &t,
        "evaluate",
        evaluate(&[], &out),
        Duration::from_secs(300),
    );
    // Four steps of training do not reach the oracle: exit 1, with the table written.
    done.assert_code(1);
    let rows: serde_json::Value = serde_json::from_str(&done.stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 2);
    assert_eq!(rows[1]["category"], "guitar");
    assert!(rows[0]["oracle"]["mmd"].as_f64().unwrap() > 0.0);
    // The encoder's latent information: a finite, non-negative figure per category.
    let nats = rows[1]["latent"]["nats"].as_f64().unwrap();
    assert!(nats.is_finite() && nats >= 0.0, "{nats}");
    assert!(rows[1]["latent"]["active_dims"].as_u64().is_some());
    assert!(out.join("evaluation.md").exists() && out.join("samples-guitar.png").exists());

    // The prior-free diagnostic: latents from the encoder of the oracle's shapes.
    let encoded = t.path("eval-encoded");
    let evaluate_encoded = |extra: &[&str], what: &str| {
        let args = [
            &["--latents", "encoded", "--categories", "guitar"][..],
            extra,
        ]
        .concat();
        let done = run(
            &t,
            what,
            evaluate(&args, &encoded),
            Duration::from_secs(300),
        );
        done.assert_code(1);
        let table = std::fs::read_to_string(encoded.join("evaluation.md")).unwrap();
        (done, table)
    };
    let (done, table) = evaluate_encoded(&[], "evaluate --latents encoded");
    let rows: serde_json::Value = serde_json::from_str(&done.stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 1);
    assert_eq!(rows[0]["n"], 3);
    assert!(table.contains("latents: the encoder's z"), "{table}");
    // The encoder can be given the view it was trained on; prior samples have no encoder.
    let (_, table) = evaluate_encoded(&["--encoder-points", "32"], "evaluate --encoder-points");
    assert!(table.contains("training shapes, 32 points each"), "{table}");
    let cmd = evaluate(&["--encoder-points", "32"], &t.path("eval-bad"));
    let done = run(
        &t,
        "evaluate prior --encoder-points",
        cmd,
        Duration::from_secs(60),
    );
    done.assert_code(2);
    assert!(
        done.stderr.contains("--encoder-points = 32"),
        "{}",
        done.stderr
    );

    // The exported model flies a show; a category it does not serve is refused.
    let mut cmd = t.command(
        "generator",
        &[
            "show",
            "--category",
            "guitar",
            "--drones",
            "64",
            "--steps",
            "5",
            "--json",
            "--model",
        ],
        false,
    );
    cmd.arg(&model)
        .arg("--out")
        .arg(t.path("show"))
        .arg("--ipc-root")
        .arg(t.ipc_root());
    run(&t, "show", cmd, Duration::from_secs(120)).assert_code(0);
    let mut cmd = t.command(
        "generator",
        &["show", "--category", "chair", "--model"],
        false,
    );
    cmd.arg(&model);
    let done = run(&t, "show-chair", cmd, Duration::from_secs(60));
    done.assert_code(2);
    assert!(
        done.stderr.contains("field.category = chair")
            && done.stderr.contains("it serves: airplane, guitar)"),
        "{}",
        done.stderr
    );
}

#[test]
fn a_warm_start_grows_a_compact_model_into_the_paper_preset() {
    let t = TestRun::new("model-grow");
    // The compact model the bundled paper-width one was grown from.
    let compact = workspace().join("models/steps-31k");
    let train = |init: &std::path::Path, preset: Option<&str>, out: &str| {
        let mut args = vec![
            "train",
            "--stop-after",
            "1",
            "--batch",
            "4",
            "--points",
            "64",
            "--encoder-points",
            "64",
            "--train-shapes",
            "2",
            "--json",
        ];
        if let Some(p) = preset {
            args.extend(["--preset", p]);
        }
        let mut cmd = t.command("generator", &args, false);
        cmd.arg("--init").arg(init).arg("--out").arg(t.path(out));
        run(&t, out, cmd, Duration::from_secs(300))
    };
    train(&compact, None, "compact").assert_code(0);
    train(&compact, Some("paper"), "paper").assert_code(0);
    let config = std::fs::read_to_string(t.path("paper/train.toml")).unwrap();
    assert!(
        config.contains("velocity_widths = [128, 256, 512, 256, 128]"),
        "{config}"
    );
    // The same batch, and the grown model computes the compact one's function: the first
    // step's loss terms agree (the columns after step and LR; step time and speed differ).
    let first_loss = |out: &str| {
        let log = std::fs::read_to_string(t.path(out).join("log.csv")).unwrap();
        let row = log.lines().nth(1).expect("one step").to_string();
        row.split(',').skip(2).take(4).collect::<Vec<_>>().join(",")
    };
    assert_eq!(first_loss("paper"), first_loss("compact"));

    // A paper-width model does not shrink back into the compact preset.
    let grown = t.path("grown-model");
    let mut cmd = t.command("generator", &["export-model", "--run"], false);
    cmd.arg(t.path("paper")).arg("--out").arg(&grown);
    run(&t, "export", cmd, Duration::from_secs(60)).assert_code(0);
    let done = train(&grown, Some("compact"), "shrunk");
    done.assert_code(2);
    assert!(done.stderr.contains("cannot grow"), "{}", done.stderr);
}

/// Several categories take turns over the episodes: episode e of `airplane,chair` is episode e
/// of a show of its own category (same X_T, same latent draw), frame for frame.
#[test]
fn comma_separated_categories_take_turns_over_the_episodes() {
    let show = |name: &str, category: &str| {
        let t = TestRun::new(name);
        let mut cmd = t.command(
            "generator",
            &[
                "show",
                "--category",
                category,
                "--drones",
                "512",
                "--steps",
                "30",
                "--episodes",
                "2",
                "--json",
            ],
            false,
        );
        cmd.arg("--out")
            .arg(t.path("out"))
            .arg("--ipc-root")
            .arg(t.ipc_root());
        run(&t, name, cmd, Duration::from_secs(300)).assert_code(0);
        let frames = recorded_frames(&t.path("out/show.mcap"));
        let episode = |e: u64| -> Vec<Vec<[f32; 3]>> {
            frames
                .iter()
                .filter(|f| f.episode == e)
                .map(|f| f.positions.clone())
                .collect()
        };
        (episode(0), episode(1))
    };
    let (turns0, turns1) = show("model-turns", "airplane,chair");
    let (chair0, chair1) = show("model-chair", "chair");
    assert_eq!(turns1.len(), 31);
    assert_eq!(turns1, chair1, "episode 1 samples the chair");
    assert_eq!(turns0[0], chair0[0], "the same X_T");
    assert_ne!(
        turns0.last(),
        chair0.last(),
        "episode 0 samples the airplane"
    );
}

/// Every episode's final frame is checked, and the summary has a row per episode.
#[test]
fn every_episode_final_frame_is_checked_not_only_the_last_one() {
    let t = TestRun::new("model-cfm-episodes");
    let (summary, _) = model_show(&t, &["--method", "cfm", "--episodes", "2"], 1);
    let rows = summary["per_episode"].as_array().expect("per_episode");
    assert_eq!(rows.len(), 2);
    let unsafe_ends: Vec<u64> = rows
        .iter()
        .filter(|r| r["fin_pct"].as_f64().unwrap() > 0.0)
        .map(|r| r["episode"].as_u64().unwrap())
        .collect();
    assert!(
        !unsafe_ends.is_empty(),
        "open loop ends with collisions: {summary}"
    );
    let listed: Vec<String> = unsafe_ends.iter().map(u64::to_string).collect();
    let expected = format!(
        "{} of 2 episodes end with drones closer than κ at the final frame (episode {})",
        unsafe_ends.len(),
        listed.join(", ")
    );
    assert!(
        summary["failed_checks"].to_string().contains(&expected),
        "{summary}"
    );
    assert!(rows.iter().all(|r| r["subject"] == "airplane"));
}

/// The generator's latent and field for a chair, against the network written again in NumPy
/// from docs/method.md §2 with the bundled weights read straight from their file
/// (`tests/python/check_network.py`): z = F⁻¹(w | c) through the 14 couplings, and v at three
/// flow times on more drones than one tile, in the show frame.
#[test]
fn an_independent_numpy_network_from_the_spec_gives_the_generators_latent_and_field() {
    use genswarms_common::episode::{Stream, initial_positions, rng};
    use genswarms_common::planes::{Planes, PlanesMut};
    use genswarms_common::points::{write_npy_f32, write_points};
    use genswarms_generator::field::VelocityField;
    use rand_distr::{Distribution, StandardNormal};

    let t = TestRun::new("numpy-network");
    let dir = t.path("case");
    std::fs::create_dir_all(&dir).unwrap();
    let mut config = ShowConfig::default();
    config.field = genswarms_common::config::FieldSource::Category(
        genswarms_common::config::CategoryField::named("chair"),
    );
    // Past one tile of the field (2048 points): a whole tile and part of one.
    config.drones = 3000;
    let m = config.drones as usize;
    let seed = 7;
    let mut field = NetworkField::from_config(&config).expect("the bundled model");
    let start = initial_positions(&config, 0).expect("X_T");
    let positions = Planes::new(&start, m).unwrap();
    field.begin_episode(&config, 0, seed, positions).unwrap();

    // w of an episode seed: the first 256 standard normals of its latent stream.
    let mut r = rng(seed, Stream::Latent);
    let w: Vec<f32> = (0..256).map(|_| StandardNormal.sample(&mut r)).collect();
    let z: Vec<f32> = field.latent(seed).into_data().try_to_vec::<f32>().unwrap();
    let times = [1.0f32, 0.5, 0.01];
    let mut fields = Vec::new();
    for &time in &times {
        let mut out = vec![0.0f32; 3 * m];
        field.field(time, positions, PlanesMut::new(&mut out, m).unwrap());
        fields.extend((0..m).flat_map(|i| [out[i], out[m + i], out[2 * m + i]]));
    }
    write_npy_f32(&dir.join("w.npy"), &[256], &w).unwrap();
    write_npy_f32(&dir.join("z.npy"), &[256], &z).unwrap();
    let points: Vec<[f32; 3]> = (0..m).map(|i| positions.point(i)).collect();
    write_points(&dir.join("positions.npy"), &points).unwrap();
    write_npy_f32(
        &dir.join("fields.npy"),
        &[times.len() as u64, m as u64, 3],
        &fields,
    )
    .unwrap();
    let case = serde_json::json!({
        "category": "chair",
        "scale_m": config.metrics.scale_m,
        "times": times,
        // float32 against float64 through 14 couplings or 6 layers, relative to the largest
        // value.
        "tolerance": 1e-5,
    });
    std::fs::write(dir.join("case.json"), case.to_string()).unwrap();

    let (report, ok) = genswarms_tests::python_checker(
        "check_network.py",
        [dir.clone(), workspace().join("models/default")],
    );
    assert!(ok, "{report}");
    assert_eq!(report["drones"], 3000);
    // A latent, not zeros: the check compared something.
    assert!(report["z_norm"].as_f64().unwrap() > 1.0, "{report}");
}
