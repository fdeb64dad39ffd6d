use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Tensor, TensorData};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use super::*;
use crate::data::Category;

/// Every float parameter's values, in visit order.
pub(crate) fn params(model: &impl Module) -> Vec<Vec<f32>> {
    struct Collect(Vec<Vec<f32>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0
                .push(p.val().into_data().try_to_vec::<f32>().expect("f32"));
        }
    }
    let mut c = Collect(Vec::new());
    model.visit(&mut c);
    c.0
}

/// A model small enough for unit tests.
pub(crate) fn tiny(categories: Vec<Category>) -> ModelConfig {
    ModelConfig {
        objective: Objective::Cfm,
        latent_dim: 8,
        velocity_widths: vec![16, 16],
        residual: true,
        encoder_widths: vec![16, 16],
        head_widths: vec![16],
        flow_layers: 4,
        flow_hidden: 16,
        categories,
    }
}

#[test]
fn paper_parameter_counts_match_the_spec() {
    let device = cpu();
    let model = GenSwarms::new(&ModelConfig::paper(vec![Category::Airplane]), &device);
    assert_eq!(model.velocity.num_params(), 1_008_438);
    // burn counts BatchNorm's running mean and variance; the spec counts trainable weights.
    let e = &model.encoder;
    let running: usize = e
        .norms
        .iter()
        .chain(&e.mean.norms)
        .chain(&e.log_var.norms)
        .map(|n| 2 * n.gamma.dims()[0])
        .sum();
    assert_eq!(e.num_params() - running, 579_712);
    assert_eq!(model.flow.num_params(), 2_304_512);
    assert_eq!(model.num_params() - running, 3_892_662);
    // Five categories add a one-hot input (5 × 256 weights) to each of the 14 conditioners.
    let five = GenSwarms::new(&ModelConfig::paper(Category::ALL.to_vec()), &device);
    assert_eq!(five.flow.num_params(), 2_304_512 + 14 * 5 * 256);
    assert_eq!(five.velocity.num_params(), 1_008_438);
    // One CSL layer: d_out · (d_in + 2·d_ctx + 2).
    assert_eq!(
        model.velocity.layers[2].num_params(),
        512 * (256 + 2 * 264 + 2)
    );
}

#[test]
fn layer_shapes_follow_the_widths() {
    let device = cpu();
    let config = ModelConfig::paper(vec![Category::Airplane]);
    let model = GenSwarms::new(&config, &device);
    let x = Tensor::<3>::zeros([2, 5, 3], &device);
    let t = Tensor::<2>::full([2, 1], 0.5, &device);
    let z = Tensor::<2>::zeros([2, 256], &device);
    assert_eq!(model.velocity.forward(x.clone(), t, z).dims(), [2, 5, 3]);
    let (m, v) = model.encoder.forward(x);
    assert_eq!((m.dims(), v.dims()), ([2, 256], [2, 256]));
    let widths: Vec<usize> = model
        .velocity
        .layers
        .iter()
        .map(|l| l.layer.weight.dims()[1])
        .collect();
    assert_eq!(widths, [128, 256, 512, 256, 128, 3]);
}

#[test]
fn time_embedding_is_sines_then_cosines() {
    let device = cpu();
    let t = Tensor::<2>::from_floats([[0.25]], &device);
    let e: Vec<f32> = layers::time_embedding(t)
        .into_data()
        .try_to_vec()
        .expect("f32");
    let pi = std::f32::consts::PI;
    for k in 0..4 {
        let a = (k + 1) as f32 * pi * 0.25;
        assert!((e[k] - a.sin()).abs() < 1e-6);
        assert!((e[k + 4] - a.cos()).abs() < 1e-6);
    }
}

#[test]
fn flow_inverts_exactly() {
    let device = cpu();
    let config = tiny(vec![Category::Airplane, Category::Car]);
    let flow = seeded_init(&device, 3, || LatentFlow::new(&config, &device));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let z = normal_tensor(&mut rng, [6, 8], &device);
    let cats = one_hot(
        &config,
        &[
            Category::Airplane,
            Category::Car,
            Category::Car,
            Category::Airplane,
            Category::Car,
            Category::Airplane,
        ],
        &device,
    );
    let (w, _) = flow.forward(z.clone(), cats.clone());
    let back = flow.inverse(w.clone(), cats.clone());
    let err = (back - z).abs().max().into_scalar::<f32>();
    assert!(err < 1e-5, "F⁻¹(F(z)) differs from z by {err}");
    let z2 = flow.inverse(w.clone(), cats.clone());
    let (w2, _) = flow.forward(z2, cats);
    let err = (w2 - w).abs().max().into_scalar::<f32>();
    assert!(err < 1e-5, "F(F⁻¹(w)) differs from w by {err}");
}

#[test]
fn flow_log_det_matches_a_finite_difference_jacobian() {
    let device = cpu();
    let config = ModelConfig {
        latent_dim: 4,
        ..tiny(vec![Category::Airplane])
    };
    let flow = seeded_init(&device, 5, || LatentFlow::new(&config, &device));
    let z0 = [0.3f32, -0.7, 1.1, 0.2];
    let f = |z: [f32; 4]| -> Vec<f32> {
        let t = Tensor::<2>::from_data(TensorData::new(z.to_vec(), [1, 4]), &device);
        flow.forward(t, None)
            .0
            .into_data()
            .try_to_vec()
            .expect("f32")
    };
    let h = 1e-2f32;
    let mut jac = nalgebra::DMatrix::<f64>::zeros(4, 4);
    for j in 0..4 {
        let (mut zp, mut zm) = (z0, z0);
        zp[j] += h;
        zm[j] -= h;
        let (fp, fm) = (f(zp), f(zm));
        for i in 0..4 {
            jac[(i, j)] = ((fp[i] - fm[i]) / (2.0 * h)) as f64;
        }
    }
    let numeric = jac.determinant().abs().ln();
    let t = Tensor::<2>::from_data(TensorData::new(z0.to_vec(), [1, 4]), &device);
    let analytic = flow.forward(t, None).1.into_scalar::<f32>() as f64;
    assert!(
        (numeric - analytic).abs() < 1e-2,
        "log|det J| numeric {numeric}, analytic {analytic}"
    );
    assert!(
        analytic <= 0.0,
        "scales are below 1, so the log-det is negative"
    );
}

#[test]
fn cfm_path_and_target_match_hand_values() {
    let device = cpu();
    let x0 = Tensor::<3>::from_floats([[[1.0, 2.0, -1.0]]], &device);
    let eps = Tensor::<3>::from_floats([[[0.5, -0.5, 2.0]]], &device);
    let at = |t: f32| -> Vec<f32> {
        let t = Tensor::<2>::from_floats([[t]], &device);
        path_point(x0.clone(), eps.clone(), t)
            .into_data()
            .try_to_vec()
            .expect("f32")
    };
    // t = 1 is noise; t = 0 is the data plus σ_min ε.
    for (a, b) in at(1.0).iter().zip([0.5, -0.5, 2.0]) {
        assert!((a - b).abs() < 1e-6);
    }
    for (a, b) in at(0.0)
        .iter()
        .zip([1.0 + 0.5e-4, 2.0 - 0.5e-4, -1.0 + 2e-4])
    {
        assert!((a - b).abs() < 1e-6);
    }
    // t = 0.25: (1e-4 + 0.9999·0.25)·ε + 0.75·x0, by hand for the first coordinate.
    let s = 1e-4 + 0.9999 * 0.25;
    assert!((at(0.25)[0] - (s * 0.5 + 0.75)).abs() < 1e-6);
    // V* = −dX_t/dt, by central differences.
    let v: Vec<f32> = target_velocity(x0.clone(), eps.clone())
        .into_data()
        .try_to_vec()
        .expect("f32");
    let (hi, lo) = (at(0.6), at(0.4));
    for k in 0..3 {
        let numeric = -(hi[k] - lo[k]) / 0.2;
        assert!((v[k] - numeric).abs() < 1e-4, "{} vs {numeric}", v[k]);
    }
    assert!((v[0] - (1.0 - 0.9999 * 0.5)).abs() < 1e-6);
}

fn fixed_batch(config: &ModelConfig, device: &Device) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let shape = crate::data::shape(
        Category::Chair,
        crate::data::Split::Train,
        0,
        crate::data::DATA_SEED,
        crate::data::ScaleMode::ShapeUnit,
    );
    let pts: Vec<[f32; 3]> = shape[..64].to_vec();
    let x0 = clouds_tensor(&[&pts, &pts], device);
    Batch {
        encoder_points: x0.clone(),
        x0,
        noise: normal_tensor(&mut rng, [2, 64, 3], device),
        t: Tensor::from_floats([[0.3], [0.7]], device),
        latent_noise: normal_tensor(&mut rng, [2, config.latent_dim], device),
        categories: None,
    }
}

#[test]
fn a_tiny_model_overfits_one_shape() {
    let device = cpu().autodiff();
    let config = ModelConfig {
        velocity_widths: vec![64, 64, 64],
        ..tiny(vec![Category::Chair])
    };
    let mut model = GenSwarms::seeded(&config, &device, 11);
    let batch = fixed_batch(&config, &device);
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let mut first = None;
    let mut cfm = f32::NAN;
    // 400 steps at a constant LR, then a linear decay to a tenth over 200, as training does:
    // at the constant LR the loss spikes now and then, and whether the last step lands on a
    // spike depends on the matmul kernels' rounding.
    for step in 0..600_usize {
        let (loss, terms) = model.loss(&batch, PRIOR_WEIGHT);
        first.get_or_insert(terms.cfm);
        cfm = terms.cfm;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let decay = step.saturating_sub(400) as f64 / 200.0;
        model = optim.step(5e-3 * (1.0 - 0.9 * decay), model, grads);
    }
    let first = first.expect("ran");
    assert!(cfm < first / 10.0, "CFM loss went from {first} to {cfm}");
}

#[test]
fn checkpoints_round_trip_bit_exactly_and_bad_files_are_named() {
    let device = cpu();
    let config = tiny(vec![Category::Airplane, Category::Table]);
    let model = GenSwarms::seeded(&config, &device, 1);
    let dir = std::env::temp_dir().join(format!("gs-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("model.bpk");
    weights::save_checkpoint(&model, &path).expect("saved");
    let mut other = GenSwarms::seeded(&config, &device, 2);
    assert_ne!(params(&model), params(&other));
    weights::load_checkpoint(&mut other, &path).expect("loaded");
    assert_eq!(params(&model), params(&other), "bit-exact round trip");

    // A truncated file and a garbage file fail with the file's name in the message.
    let bytes = std::fs::read(&path).expect("read");
    let truncated = dir.join("truncated.bpk");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).expect("write");
    let garbage = dir.join("garbage.bpk");
    std::fs::write(&garbage, b"this is not a model").expect("write");
    for bad in [&truncated, &garbage, &dir.join("missing.bpk")] {
        let err = weights::load_checkpoint(&mut other, bad).expect_err("a bad checkpoint");
        assert!(
            err.to_string().contains(&bad.display().to_string()),
            "{err}"
        );
    }

    // The exported folder loads back: bit-exactly at full precision, close at half, and
    // either one samples (a full-precision export once loaded as f16 weights and panicked).
    let reference = draw(&model, &config, 3, Category::Airplane, 2, 16, 4);
    for half in [false, true] {
        let export = dir.join(format!("export-{half}"));
        weights::save_dir(&export, &config, &model, half).expect("exported");
        let (cfg2, loaded) = weights::load_dir(&export, &device).expect("loaded");
        assert_eq!(cfg2, config);
        if !half {
            assert_eq!(params(&model), params(&loaded), "full precision is exact");
        }
        for (a, b) in params(&model).iter().zip(params(&loaded)) {
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-3 * x.abs().max(1.0), "{x} vs {y}");
            }
        }
        let sampled = draw(&loaded, &config, 3, Category::Airplane, 2, 16, 4);
        if !half {
            assert_eq!(sampled, reference, "the same samples");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `count` samples of `points` points in one batch, drawn from `seed`.
fn draw(
    model: &GenSwarms,
    config: &ModelConfig,
    seed: u64,
    category: Category,
    count: usize,
    points: usize,
    steps: usize,
) -> Vec<Vec<[f32; 3]>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let spec = SampleSpec {
        category,
        count,
        points,
        steps,
        batch: count,
    };
    sample_clouds(model, config, spec, &mut rng, &|_| {})
}

#[test]
fn sampling_is_deterministic_per_seed() {
    let device = cpu();
    let config = tiny(vec![Category::Airplane, Category::Car]);
    let model = GenSwarms::seeded(&config, &device, 4);
    let run = |seed| draw(&model, &config, seed, Category::Car, 2, 50, 10);
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn the_diffusion_baseline_has_dpms_parameter_count_and_context() {
    let device = cpu();
    let config = ModelConfig {
        objective: Objective::Diffusion,
        ..ModelConfig::paper(vec![Category::Airplane])
    };
    let model = GenSwarms::new(&config, &device);
    // Method-spec §7.1: PointwiseNet has 995,608 parameters (context 3 + 256 = 259).
    assert_eq!(config.context_dim(), 259);
    assert_eq!(model.velocity.num_params(), 995_608);
    assert!(model.velocity.diffusion);
    let ctx = layers::beta_context(Tensor::<2>::from_floats([[0.02f32]], &device));
    let v = ctx.into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(v, vec![0.02, 0.02f32.sin(), 0.02f32.cos()]);
}

#[test]
fn the_ddpm_schedule_and_reverse_step_match_method_spec_7_1() {
    let s = diffusion::Schedule::default();
    assert_eq!(s.steps(), 100);
    assert_eq!(s.beta[0], 0.0);
    assert!((s.beta[1] - 1e-4).abs() < 1e-9 && (s.beta[100] - 0.02).abs() < 1e-9);
    let product: f64 = (1..=100).map(|t| 1.0 - s.beta[t] as f64).product();
    assert!((s.alpha_bar[100] as f64 - product).abs() < 1e-6);
    // σ_1 = 0: the first step's posterior has no spread (1 − ᾱ_0 = 0).
    assert_eq!(s.sigma[1], 0.0);
    let t = 50;
    let expected_sigma = (s.beta[t] as f64 * (1.0 - s.alpha_bar[t - 1] as f64)
        / (1.0 - s.alpha_bar[t] as f64))
        .sqrt();
    assert!((s.sigma[t] as f64 - expected_sigma).abs() < 1e-7);
    // t ~ uniform{1..T} from u ∈ [0, 1).
    assert_eq!(
        (s.step_of(0.0), s.step_of(0.999_99), s.step_of(0.5)),
        (1, 100, 51)
    );
    // One reverse step on hand values: x = 1, ε = 0.5, ξ = 2.
    let device = cpu();
    let one = |v: f32| Tensor::<1>::from_floats([v], &device);
    let x = s.reverse(t, one(1.0), one(0.5), Some(one(2.0)));
    let hand = (1.0 - s.beta[t] / (1.0 - s.alpha_bar[t]).sqrt() * 0.5) / s.alpha[t].sqrt()
        + s.sigma[t] * 2.0;
    assert!((scalar(&x) - hand).abs() < 1e-6);
    // The last step adds no noise.
    let last = s.reverse(1, one(1.0), one(0.5), Some(one(2.0)));
    let hand = (1.0 - s.beta[1] / (1.0 - s.alpha_bar[1]).sqrt() * 0.5) / s.alpha[1].sqrt();
    assert!((scalar(&last) - hand).abs() < 1e-6);
}

#[test]
fn a_tiny_diffusion_model_learns_and_samples_deterministically() {
    let device = cpu();
    let config = ModelConfig {
        objective: Objective::Diffusion,
        ..tiny(vec![Category::Airplane])
    };
    let model = GenSwarms::seeded(&config, &device, 3);
    let batch = fixed_batch(&config, &device);
    let (loss, terms) = model.loss(&batch, PRIOR_WEIGHT);
    // ε-prediction of unit noise by an untrained net: an MSE of order 1, finite.
    assert!(terms.cfm.is_finite() && terms.cfm > 0.1, "{terms:?}");
    assert!(scalar(&loss).is_finite());
    let run = |seed| draw(&model, &config, seed, Category::Airplane, 1, 20, 100);
    let a = run(5);
    assert_eq!(a, run(5));
    assert_ne!(a, run(6), "the sampler's noise ξ comes from the seed");
    assert!(a[0].iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn a_grown_model_computes_the_narrow_ones_function() {
    let config = tiny(vec![Category::Chair]);
    let device = cpu().autodiff();
    // A few steps, so that the weights and BatchNorm's running statistics are not an
    // initialisation's.
    let mut trained = GenSwarms::seeded(&config, &device, 3);
    let batch = fixed_batch(&config, &device);
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    for _ in 0..3 {
        let (loss, _) = trained.loss(&batch, PRIOR_WEIGHT);
        let grads = GradientsParams::from_grads(loss.backward(), &trained);
        trained = optim.step(1e-2, trained, grads);
    }
    let narrow = trained.valid();
    let wide_config = ModelConfig {
        velocity_widths: vec![24, 32],
        encoder_widths: vec![20, 32],
        head_widths: vec![24],
        ..config.clone()
    };
    grow::check(&config, &wide_config).expect("growable");
    let fresh = GenSwarms::seeded(&wide_config, &cpu(), 5);
    let grown = grow::grow(&narrow, fresh).expect("grows");
    assert_eq!(grown.velocity.layers[1].layer.weight.val().dims(), [24, 32]);

    let cpu = cpu();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let x = normal_tensor(&mut rng, [2, 50, 3], &cpu);
    let z = normal_tensor(&mut rng, [2, config.latent_dim], &cpu);
    let t = Tensor::<2>::from_floats([[0.2], [0.9]], &cpu);
    let max_diff = |a: Tensor<3>, b: Tensor<3>| -> f32 { (a - b).abs().max().into_scalar::<f32>() };
    let v_narrow = narrow.velocity.forward(x.clone(), t.clone(), z.clone());
    let v_grown = grown.velocity.forward(x.clone(), t, z);
    assert!(max_diff(v_narrow, v_grown) < 1e-5);
    // The encoder in inference mode reads the running statistics, so they were carried too.
    let (m_narrow, s_narrow) = narrow.encoder.forward(x.clone());
    let (m_grown, s_grown) = grown.encoder.forward(x);
    assert!(max_diff(m_narrow.unsqueeze(), m_grown.unsqueeze()) < 1e-5);
    assert!(max_diff(s_narrow.unsqueeze(), s_grown.unsqueeze()) < 1e-5);
    // A new unit has weights into it of its own (row 0, column 23 of the first layer) and
    // none out of it (rows 16.. of the second layer's [24, 32] weight).
    let first = params(&grown.velocity.layers[0].layer)[0].clone();
    assert_ne!(first[23], 0.0);
    let second = params(&grown.velocity.layers[1].layer)[0].clone();
    assert!(second[16 * 32..].iter().all(|&w| w == 0.0));
    assert!(second[..16 * 32].iter().any(|&w| w != 0.0));

    // Narrower, deeper or otherwise different architectures are refused, by name.
    let refused = [
        (vec![8, 32], vec![24], 8, "velocity_widths"),
        (vec![24, 32], vec![24, 24], 8, "head_widths"),
        (vec![24, 32], vec![24], 16, "latent size"),
    ];
    for (velocity_widths, head_widths, latent_dim, named) in refused {
        let other = ModelConfig {
            velocity_widths,
            head_widths,
            latent_dim,
            ..wide_config.clone()
        };
        let err = grow::check(&config, &other).unwrap_err();
        assert!(err.contains(named), "{err}");
    }
}

#[test]
fn a_folded_gate_computes_the_direct_layer() {
    use burn::tensor::activation::sigmoid;
    let device = cpu();
    let values = |shape: [usize; 3], seed: usize| {
        let n = shape.iter().product::<usize>();
        let v: Vec<f32> = (0..n)
            .map(|i| ((i * 37 + seed) as f32 * 0.71).sin())
            .collect();
        Tensor::<3>::from_data(TensorData::new(v, shape), &device)
    };
    let layer = layers::ConcatSquashLinear::new(4, 6, 5, &device);
    let ctx = values([2, 1, 5], 1);
    // 3 points ≤ 4 inputs runs the direct form, 9 points the folded one: both must equal
    // (W h + b) ⊙ sigmoid(W_g c + b_g) + W_h c, shape by shape.
    for points in [3, 9] {
        let h = values([2, points, 4], 2);
        let gate = sigmoid(layer.gate.forward(ctx.clone()));
        let want = layer.layer.forward(h.clone()) * gate + layer.hyper_bias.forward(ctx.clone());
        let got = layer.forward(h, ctx.clone());
        assert_eq!(got.dims(), [2, points, 6]);
        let gap = (got - want).abs().max().into_scalar::<f32>();
        assert!(gap < 1e-5, "{points} points: off by {gap}");
    }
}

#[test]
fn the_tiled_field_equals_one_call() {
    let device = cpu();
    let config = tiny(vec![Category::Airplane]);
    let net = VelocityNet::new(&config, &device);
    let tile = velocity::TILE_POINTS;
    // One shape in two tiles and a remainder; groups of two small shapes and a last group of
    // one; a call below the tile. Every shape gets its own t and z, so a tile that took
    // another shape's context would be caught.
    for (shapes, points) in [(2, 2 * tile + 5), (5, tile / 2 - 1), (1, 100)] {
        let n = shapes * points * 3;
        let x: Vec<f32> = (0..n).map(|i| ((i * 37) as f32 * 0.013).sin()).collect();
        let x = Tensor::<3>::from_data(TensorData::new(x, [shapes, points, 3]), &device);
        let t: Vec<f32> = (0..shapes).map(|s| 0.1 + 0.17 * s as f32).collect();
        let t = Tensor::<2>::from_data(TensorData::new(t, [shapes, 1]), &device);
        let z: Vec<f32> = (0..shapes * config.latent_dim)
            .map(|i| ((i * 11) as f32 * 0.37).cos())
            .collect();
        let z = Tensor::<2>::from_data(TensorData::new(z, [shapes, config.latent_dim]), &device);
        let want = net.forward(x.clone(), t.clone(), z.clone());
        let got = net.field(x, t, z);
        assert_eq!(got.dims(), [shapes, points, 3]);
        let gap = (got - want).abs().max().into_scalar::<f32>();
        assert!(gap < 1e-5, "{shapes} × {points}: off by {gap}");
    }
}
