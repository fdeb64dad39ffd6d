use super::*;
use crate::data::Category;
use crate::model::ModelConfig;

fn tiny_run() -> TrainConfig {
    let model = ModelConfig {
        flow_layers: 2,
        ..crate::model::tests::tiny(vec![Category::Airplane, Category::Guitar])
    };
    TrainConfig {
        steps: 6,
        batch: 4,
        points: 32,
        encoder_points: 32,
        train_shapes: 3,
        checkpoint_every: 2,
        validate_every: 1000,
        val_shapes: 2,
        val_points: 64,
        val_steps: 4,
        ..TrainConfig::new(model)
    }
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gs-train-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn options(dir: &Path, resume: bool, stop_after: Option<u64>) -> TrainOptions {
    TrainOptions {
        dir: dir.to_path_buf(),
        resume,
        new_length: None,
        stop_after,
        progress: false,
    }
}

/// Trains `tiny_run` for 2 steps in `base` and exports it to `base/export` (a model folder to
/// warm-start from); returns the run's config, its model and the folder.
fn exported_base_run(base: &Path) -> (TrainConfig, GenSwarms, PathBuf) {
    train(tiny_run(), &options(base, false, Some(2))).expect("base run");
    let (config, trained, _) = load_model(base, &crate::model::cpu()).expect("base model");
    let export = base.join("export");
    weights::save_dir(&export, &config.model, &trained, false).expect("export");
    (config, trained, export)
}

#[test]
fn a_resumed_run_equals_a_straight_run() {
    let config = tiny_run();
    let straight = temp("straight");
    let split = temp("split");
    train(config.clone(), &options(&straight, false, None)).expect("straight run");
    let first = train(config.clone(), &options(&split, false, Some(3))).expect("first half");
    assert_eq!(first.step, 3);
    let second = train(config.clone(), &options(&split, true, None)).expect("second half");
    assert_eq!((second.step, second.ran), (6, 3));
    let device = crate::model::cpu();
    let (_, a, sa) = load_model(&straight, &device).expect("straight model");
    let (_, b, sb) = load_model(&split, &device).expect("split model");
    assert_eq!((sa, sb), (6, 6));
    for (x, y) in crate::model::tests::params(&a)
        .iter()
        .zip(crate::model::tests::params(&b))
    {
        for (u, v) in x.iter().zip(&y) {
            assert!((u - v).abs() <= 1e-5 * u.abs().max(1.0), "{u} vs {v}");
        }
    }
    // The log has one row per step, with no duplicates from the resume.
    let log = std::fs::read_to_string(RunDir(split.clone()).log()).expect("log");
    let steps: Vec<&str> = log
        .lines()
        .skip(1)
        .map(|l| &l[..l.find(',').unwrap_or(0)])
        .collect();
    assert_eq!(steps, ["0", "1", "2", "3", "4", "5"]);
    for d in [straight, split] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn validation_writes_metrics_and_a_gallery() {
    let config = TrainConfig {
        steps: 2,
        validate_every: 2,
        ..tiny_run()
    };
    let dir = temp("val");
    train(config, &options(&dir, false, None)).expect("run");
    let val = std::fs::read_to_string(dir.join("val.csv")).expect("val.csv");
    let mut lines = val.lines();
    assert_eq!(
        lines.next(),
        Some("step,val_loss,val_cfm,mmd_airplane,cov_airplane,mmd_guitar,cov_guitar")
    );
    let row: Vec<f64> = lines
        .next()
        .expect("one row")
        .split(',')
        .map(|v| v.parse().expect("a number"))
        .collect();
    assert_eq!(row[0], 2.0);
    assert!(row.iter().all(|v| v.is_finite()));
    assert!(dir.join("galleries/step-000002.png").exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_run_on_some_of_the_models_categories_trains_and_validates_on_those_only() {
    let config = TrainConfig {
        steps: 2,
        validate_every: 2,
        train_categories: Some(vec![Category::Guitar]),
        ..tiny_run()
    };
    let dir = temp("subset");
    train(config, &options(&dir, false, None)).expect("run");
    let val = std::fs::read_to_string(dir.join("val.csv")).expect("val.csv");
    assert_eq!(
        val.lines().next(),
        Some("step,val_loss,val_cfm,mmd_guitar,cov_guitar")
    );
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
    assert!(manifest.contains("\"guitar\"") && !manifest.contains("\"airplane\""));
    // The model still serves both categories, and the stored settings say which one trained.
    let stored = read_config(&dir).expect("config");
    assert_eq!(stored.model.categories, tiny_run().model.categories);
    assert_eq!(stored.train_categories, Some(vec![Category::Guitar]));
    let _ = std::fs::remove_dir_all(&dir);

    let unserved = TrainConfig {
        train_categories: Some(vec![Category::Car]),
        ..tiny_run()
    };
    let err = train(unserved, &options(&dir, false, None)).expect_err("car is not served");
    assert!(
        err.to_string().contains("train.train_categories has car"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_runs_are_refused_clearly() {
    let dir = temp("bad");
    let err = train(tiny_run(), &options(&dir, true, None)).expect_err("nothing to resume");
    assert!(err.to_string().contains("nothing to resume"), "{err}");
    let bad = TrainConfig {
        batch: 1,
        ..tiny_run()
    };
    let err = train(bad, &options(&dir, false, None)).expect_err("batch 1");
    assert!(err.to_string().contains("train.batch"), "{err}");
    for w in [0.0, -1e-3, f32::NAN] {
        let bad = TrainConfig {
            prior_weight: w,
            ..tiny_run()
        };
        let err = train(bad, &options(&dir, false, None)).expect_err("prior weight");
        assert!(err.to_string().contains("train.prior_weight"), "{err}");
    }
    train(
        TrainConfig {
            steps: 1,
            ..tiny_run()
        },
        &options(&dir, false, None),
    )
    .expect("run");
    let err = train(tiny_run(), &options(&dir, false, None)).expect_err("existing run");
    assert!(err.to_string().contains("--resume"), "{err}");
    // A corrupt checkpoint names its file.
    std::fs::write(dir.join("checkpoint/model.bpk"), b"junk").expect("write");
    let err = train(tiny_run(), &options(&dir, true, None)).expect_err("corrupt");
    assert!(err.to_string().contains("model.bpk"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_resume_keeps_the_run_length_unless_told() {
    let dir = temp("length");
    train(tiny_run(), &options(&dir, false, Some(3))).expect("first half");
    // The command line's default length must not shorten the run being resumed.
    let longer_default = TrainConfig {
        steps: 100,
        ..tiny_run()
    };
    let shorter = TrainOptions {
        new_length: Some(2),
        ..options(&dir, true, None)
    };
    let err = train(longer_default.clone(), &shorter).expect_err("below the current step");
    assert!(
        err.to_string().contains("below the run's current step 3"),
        "{err}"
    );
    let kept = train(longer_default, &options(&dir, true, None)).expect("resume");
    assert_eq!((kept.step, kept.steps), (6, 6));
    let longer = TrainOptions {
        new_length: Some(8),
        ..options(&dir, true, None)
    };
    let grown = train(tiny_run(), &longer).expect("longer run");
    assert_eq!((grown.step, grown.steps, grown.ran), (8, 8, 2));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_lr_schedule_is_constant_then_linear() {
    let c = TrainConfig {
        steps: 1000,
        ..tiny_run()
    };
    assert_eq!(c.lr_at(0), 2e-3);
    assert_eq!(c.lr_at(500), 2e-3);
    assert!((c.lr_at(750) - 1.05e-3).abs() < 1e-12);
    assert!((c.lr_at(1000) - 1e-4).abs() < 1e-12);
    // An anneal of a warm start: decaying from the first step, below the starting LR.
    let anneal = TrainConfig {
        lr: 1e-4,
        lr_final: 1e-5,
        decay_start: 0.0,
        ..c
    };
    assert_eq!(anneal.lr_at(0), 1e-4);
    assert!((anneal.lr_at(500) - 5.5e-5).abs() < 1e-15);
    assert!((anneal.lr_at(1000) - 1e-5).abs() < 1e-15);
    anneal.validate().expect("an anneal is valid");
    let late = TrainConfig {
        decay_start: 1.5,
        ..anneal
    };
    let err = late.validate().expect_err("decay_start past the end");
    assert!(err.contains("train.decay_start is 1.5"), "{err}");
}

#[test]
fn a_run_written_before_prior_weight_existed_loads_with_the_spec_value() {
    let written = toml::to_string(&tiny_run()).expect("serialise");
    let old: String = written
        .lines()
        .filter(|l| !l.starts_with("prior_weight"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(old, written, "the field was written");
    let loaded: TrainConfig = toml::from_str(&old).expect("an old train.toml");
    assert_eq!(loaded.prior_weight, crate::model::PRIOR_WEIGHT);
}

#[test]
fn a_warm_start_trains_on_from_the_model_folder() {
    // The base run has another seed, so the warm run's own seeded initialisation lies far
    // from the folder's weights.
    let base = temp("warm-base");
    let base_config = TrainConfig {
        seed: 11,
        ..tiny_run()
    };
    train(base_config, &options(&base, false, Some(2))).expect("base run");
    let device = crate::model::cpu();
    let (config, trained, _) = load_model(&base, &device).expect("base model");
    let export = base.join("export");
    weights::save_dir(&export, &config.model, &trained, false).expect("export");

    let (model_config, init) = warm_start(&export, None).expect("warm start");
    assert_eq!(model_config, config.model);
    let warm_config = TrainConfig {
        init: Some(init.clone()),
        ..tiny_run()
    };
    let start = warm_start_weights(&warm_config, &init, &device).expect("weights");
    let init_params = crate::model::tests::params(&trained);
    assert_eq!(crate::model::tests::params(&start), init_params);

    // One Adam step moves no parameter by more than the LR: the run trained on from the
    // folder, not from its seeded initialisation. (The velocity network and the flow: the
    // encoder's BatchNorm statistics move with each batch, not by Adam.)
    let warm = temp("warm");
    train(warm_config.clone(), &options(&warm, false, Some(1))).expect("warm run");
    assert_eq!(read_config(&warm).expect("config").init, Some(init.clone()));
    let (_, stepped, _) = load_model(&warm, &device).expect("warm model");
    let seeded = GenSwarms::seeded(&config.model, &device, data::init_seed(&warm_config));
    let adam_params = |m: &GenSwarms| {
        let mut p = crate::model::tests::params(&m.velocity);
        p.extend(crate::model::tests::params(&m.flow));
        p
    };
    let init_adam = adam_params(&trained);
    let max_moved = |m: &GenSwarms| {
        adam_params(m)
            .iter()
            .flatten()
            .zip(init_adam.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max)
    };
    let lr = warm_config.lr as f32;
    assert!(max_moved(&stepped) <= lr * 1.01, "{}", max_moved(&stepped));
    assert!(max_moved(&seeded) > 10.0 * lr, "{}", max_moved(&seeded));

    // A folder that changed after the run recorded it is refused, naming it.
    let other = GenSwarms::seeded(&config.model, &device, 7);
    weights::save_dir(&export, &config.model, &other, false).expect("overwrite");
    let err = warm_start_weights(&warm_config, &init, &device).expect_err("changed folder");
    assert!(err.to_string().contains("changed"), "{err}");
    let err = warm_start(&base.join("missing"), None).expect_err("no folder");
    assert!(err.to_string().contains("model.toml"), "{err}");
    for d in [base, warm] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_warm_start_grows_into_wider_networks() {
    let base = temp("grow-base");
    let (config, trained, export) = exported_base_run(&base);
    let device = crate::model::cpu();

    // The folder's architecture with the preset's widths, growing from 16 to 32 everywhere.
    let preset = ModelConfig {
        velocity_widths: vec![32, 32],
        encoder_widths: vec![32, 32],
        head_widths: vec![32],
        ..crate::model::tests::tiny(Vec::new())
    };
    let (wide, init) = warm_start(&export, Some(&preset)).expect("grows");
    assert_eq!(wide.velocity_widths, vec![32, 32]);
    assert_eq!(wide.categories, config.model.categories);
    let warm_config = TrainConfig {
        init: Some(init.clone()),
        ..TrainConfig::new(wide.clone())
    };
    let start = warm_start_weights(&warm_config, &init, &device).expect("weights");
    assert_eq!(start.velocity.layers[0].layer.weight.val().dims(), [3, 32]);
    let mut rng = rand::SeedableRng::seed_from_u64(1);
    let x = crate::model::normal_tensor(&mut rng, [1, 40, 3], &device);
    let z = crate::model::normal_tensor(&mut rng, [1, wide.latent_dim], &device);
    let t = burn::tensor::Tensor::<2>::from_floats([[0.5]], &device);
    let field = |m: &GenSwarms| {
        m.velocity
            .forward(x.clone(), t.clone(), z.clone())
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    };
    let (narrow_field, grown_field) = (field(&trained), field(&start));
    let gap = narrow_field
        .iter()
        .zip(&grown_field)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(gap < 1e-5, "the grown field differs by {gap}");

    // A narrower preset is refused, naming the folder.
    let narrower = ModelConfig {
        velocity_widths: vec![8, 8],
        ..preset
    };
    let err = warm_start(&export, Some(&narrower)).expect_err("narrower");
    assert!(err.to_string().contains("export"), "{err}");
    assert!(err.to_string().contains("velocity_widths"), "{err}");
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_frozen_encoder_norm_keeps_the_init_statistics_and_trains_the_rest() {
    let base = temp("frozen-base");
    let (_, trained, export) = exported_base_run(&base);
    let device = crate::model::cpu();
    let (_, init) = warm_start(&export, None).expect("warm start");

    // Every BatchNorm's running statistics, and every trainable encoder weight.
    let statistics = |m: &GenSwarms| {
        let e = &m.encoder;
        e.norms
            .iter()
            .chain(&e.mean.norms)
            .chain(&e.log_var.norms)
            .flat_map(|n| [n.running_mean.value(), n.running_var.value()])
            .map(|t| t.into_data().try_to_vec::<f32>().expect("f32"))
            .collect::<Vec<_>>()
    };
    let continued = |freeze: bool, name: &str| {
        let dir = temp(name);
        let config = TrainConfig {
            init: Some(init.clone()),
            train_categories: Some(vec![Category::Guitar]),
            freeze_encoder_norm: freeze,
            ..tiny_run()
        };
        train(config, &options(&dir, false, Some(2))).expect("warm run");
        let stored = read_config(&dir).expect("config").freeze_encoder_norm;
        let (_, model, _) = load_model(&dir, &device).expect("warm model");
        let _ = std::fs::remove_dir_all(dir);
        (stored, model)
    };
    let (stored, frozen) = continued(true, "frozen");
    assert!(stored);
    assert_eq!(statistics(&frozen), statistics(&trained));
    let encoder = |m: &GenSwarms| crate::model::tests::params(&m.encoder);
    assert_ne!(
        encoder(&frozen),
        encoder(&trained),
        "the encoder still trains"
    );
    // Without the flag, guitar-only batches move the statistics (the check above can fail).
    let (stored, batch_norm) = continued(false, "unfrozen");
    assert!(!stored);
    assert_ne!(statistics(&batch_norm), statistics(&trained));

    // A fresh model has no statistics worth keeping.
    let fresh = TrainConfig {
        freeze_encoder_norm: true,
        ..tiny_run()
    };
    let err = train(fresh, &options(&base.join("fresh"), false, None)).expect_err("no init");
    assert!(
        err.to_string()
            .contains("freeze_encoder_norm needs a warm start"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn category_weights_repeat_a_categorys_shapes_in_every_epoch() {
    // 3 airplanes + 3 guitars visited 3 times each: an epoch is 12 draws, 3 steps of 4.
    let config = TrainConfig {
        category_weights: [(Category::Guitar, 3)].into(),
        ..tiny_run()
    };
    config.validate().expect("valid");
    let pool = data::Pool::build(&config, &|_| {});
    let mut batcher = data::Batcher::new();
    for epoch in 0..2 {
        let ids: Vec<usize> = (3 * epoch..3 * epoch + 3)
            .flat_map(|step| batcher.shapes_of(&config, &pool, step))
            .collect();
        let guitars = ids
            .iter()
            .filter(|&&i| pool.shapes[i].0 == Category::Guitar)
            .count();
        assert_eq!((guitars, ids.len()), (9, 12), "epoch {epoch}: {ids:?}");
        for i in 0..6 {
            let visits = ids.iter().filter(|&&j| j == i).count();
            let expected = if pool.shapes[i].0 == Category::Guitar {
                3
            } else {
                1
            };
            assert_eq!(visits, expected, "shape {i} in epoch {epoch}");
        }
    }
    // Unweighted, the epochs are the pool's permutations, as before weights existed.
    let plain = tiny_run();
    let pool = data::Pool::build(&plain, &|_| {});
    let ids: Vec<usize> = (0..3)
        .flat_map(|step| data::Batcher::new().shapes_of(&plain, &pool, step))
        .collect();
    let order = data::epoch_order(&plain, 6, 0);
    assert_eq!(ids[..6], order[..]);

    for (weights, message) in [
        ([(Category::Guitar, 0)], "the weight 0"),
        (
            [(Category::Car, 2)],
            "weights car, which the run does not train on",
        ),
    ] {
        let bad = TrainConfig {
            category_weights: weights.into(),
            ..tiny_run()
        };
        let err = bad.validate().expect_err("bad weights");
        assert!(err.contains(message), "{err}");
    }
}

#[test]
fn an_optimal_coupling_reorders_each_shapes_noise_to_the_least_total_distance() {
    use genswarms_common::assign::{assignment_cost, optimal_assignment};
    let independent = tiny_run();
    let optimal = TrainConfig {
        coupling: Coupling::Optimal,
        ..tiny_run()
    };
    optimal.validate().expect("valid");
    let pool = data::Pool::build(&independent, &|_| {});
    let device = crate::model::cpu();
    let flat = |t: &Tensor<3>| t.to_data().try_to_vec::<f32>().expect("floats");
    let p = independent.points;
    for step in 0..2 {
        let a = data::Batcher::new().batch(&independent, &pool, step, &device);
        let b = data::Batcher::new().batch(&optimal, &pool, step, &device);
        // Everything but the noise's order is the independent run's.
        assert_eq!(flat(&a.x0), flat(&b.x0));
        assert_eq!(flat(&a.encoder_points), flat(&b.encoder_points));
        assert_eq!(a.t.to_data(), b.t.to_data());
        assert_eq!(a.latent_noise.to_data(), b.latent_noise.to_data());
        let (x0, drawn, paired) = (flat(&a.x0), flat(&a.noise), flat(&b.noise));
        for s in 0..independent.batch {
            let range = s * p * 3..(s + 1) * p * 3;
            let (shape, drawn, paired) = (
                x0[range.clone()].as_chunks::<3>().0,
                drawn[range.clone()].as_chunks::<3>().0,
                paired[range].as_chunks::<3>().0,
            );
            // The same noise points, each once ...
            let key = |q: &[f32; 3]| q.map(f32::to_bits);
            let mut left: Vec<_> = drawn.iter().map(key).collect();
            let mut right: Vec<_> = paired.iter().map(key).collect();
            left.sort_unstable();
            right.sort_unstable();
            assert_eq!(left, right, "step {step} shape {s}: a permutation");
            // ... paired at the least total squared distance, which beats the draw's order.
            let identity: Vec<usize> = (0..p).collect();
            let cost = assignment_cost(shape, paired, &identity);
            let best = assignment_cost(
                shape,
                drawn,
                &optimal_assignment(shape, drawn).expect("finite"),
            );
            let as_drawn = assignment_cost(shape, drawn, &identity);
            assert!((cost - best).abs() <= 1e-9 * best, "{cost} against {best}");
            assert!(cost < 0.8 * as_drawn, "{cost} against {as_drawn} as drawn");
        }
    }
    // The diffusion objective regresses independent noise: refused.
    let diffusion = TrainConfig {
        model: ModelConfig {
            objective: crate::model::Objective::Diffusion,
            ..optimal.model.clone()
        },
        ..optimal
    };
    let err = diffusion.validate().expect_err("diffusion");
    assert!(err.contains("train.coupling"), "{err}");
}
