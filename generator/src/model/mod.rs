//! The Gen-Swarms network (docs/method.md §2), in burn: the gated context network v_θ that gives
//! every drone its velocity, the PointNet encoder q_φ(z | X₀) used in training, and the
//! affine-coupling latent flow F_α that turns base noise w into a shape latent z.
//!
//! - [`config`]: widths and depths as config values, with the paper's preset and a smaller one;
//! - [`layers`]: ConcatSquashLinear and the sin/cos time embedding;
//! - [`velocity`], [`encoder`], [`flow`]: the three networks;
//! - [`GenSwarms`]: the three together, the training loss and sampling;
//! - [`kernel`]: the sampling field on the matrix kernel directly (what a show evaluates);
//! - [`grow`]: a trained model embedded in wider per-point networks, computing the same
//!   function;
//! - [`diffusion`]: the DDPM objective and sampler of the Diffusion baseline (docs/method.md §7.1);
//! - [`weights`]: saving and loading (burnpack checkpoints, SafeTensors exports) with errors
//!   that name the file.
//!
//! Everything runs on burn's `flex` CPU backend; a training device is the same device with
//! autodiff switched on.

pub mod config;
pub mod diffusion;
pub mod encoder;
pub mod flow;
pub mod grow;
pub mod kernel;
pub mod layers;
pub mod velocity;
pub mod weights;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

pub use config::{ModelConfig, Objective};
pub use encoder::PointNetEncoder;
pub use flow::LatentFlow;
pub use velocity::VelocityNet;

use crate::data::Category;

/// CFM minimum noise σ_min (docs/method.md §1).
pub const SIGMA_MIN: f32 = 1e-4;

/// Weight λ of the prior terms in the training loss (docs/method.md §4.1); the default of
/// `TrainConfig::prior_weight`.
pub const PRIOR_WEIGHT: f32 = 1e-3;

/// The inference device: burn-flex on this machine's CPU. The first call also sets up the
/// allocator for tensor traffic ([`keep_freed_memory`]).
pub fn cpu() -> Device {
    static ALLOCATOR: std::sync::Once = std::sync::Once::new();
    ALLOCATOR.call_once(keep_freed_memory);
    Device::flex()
}

/// Every burn op allocates its output and frees its inputs, megabytes at a time. With glibc's
/// defaults a freed block at the top of the heap goes back to the kernel and the next op faults
/// it in again page by page: a third of an evaluation's time was spent in the kernel. A fixed
/// mmap threshold (32 MiB, the most glibc allows) and no trimming keep freed memory for reuse.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only changes two allocator parameters; it is safe at any time.
    let ok = unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX) == 1
    };
    if !ok {
        log::warn!("glibc refused the allocator settings; tensor memory churns through the kernel");
    }
}

/// Other allocators keep their own policy.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

/// Serialises every draw from burn's per-process initialisation generator.
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `init` (which initialises burn modules) right after seeding burn's generator with
/// `seed`, with no other initialisation in between: the same seed gives the same weights.
/// burn initialises parameters lazily, on first access, so the module's parameters are read
/// here, under the lock.
pub fn seeded_init<T: Module>(device: &Device, seed: u64, init: impl FnOnce() -> T) -> T {
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    materialise(init())
}

/// Forces burn's lazy parameter initialisation of `module` now.
fn materialise<T: Module>(module: T) -> T {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
            let _ = p.val();
        }
    }
    module.visit(&mut Touch);
    module
}

/// The three networks of the model.
#[derive(Module, Debug)]
pub struct GenSwarms {
    /// q_φ(z | X₀), used only in training.
    pub encoder: PointNetEncoder,
    /// F_α, category-conditioned when the model serves several categories.
    pub flow: LatentFlow,
    /// v_θ(x, t, z).
    pub velocity: VelocityNet,
}

/// The terms of one training loss (scalars, for logs).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct LossTerms {
    /// L = L_CFM + λ(−H − log q(z)).
    pub total: f32,
    /// The regression term, a per-coordinate mean: the CFM velocity error, or for the
    /// diffusion baseline the noise-prediction error.
    pub cfm: f32,
    /// Mean entropy H of q_φ(z | X₀) (nats).
    pub entropy: f32,
    /// Mean log q(z) under the flow prior (nats, with the correct normal constant).
    pub log_prior: f32,
}

/// One training batch, already on the training device.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Points the encoder sees, B×E×3.
    pub encoder_points: Tensor<3>,
    /// Points the CFM loss is estimated on, B×P×3.
    pub x0: Tensor<3>,
    /// Gaussian noise paired with `x0`, B×P×3.
    pub noise: Tensor<3>,
    /// Flow time per shape, B×1, in [0, 1).
    pub t: Tensor<2>,
    /// Reparameterisation noise of z, B×D.
    pub latent_noise: Tensor<2>,
    /// One-hot categories, B×C (None for a single-category model).
    pub categories: Option<Tensor<2>>,
}

impl GenSwarms {
    /// A model initialised from `seed` (weights U(±1/√fan_in), docs/method.md §2.6): the same
    /// seed gives the same weights. burn's generator is per process, so seeding and drawing
    /// happen under one lock.
    pub fn seeded(config: &ModelConfig, device: &Device, seed: u64) -> Self {
        seeded_init(device, seed, || Self::build(config, device))
    }

    /// A freshly initialised model from burn's generator as it stands (use [`Self::seeded`]
    /// for a reproducible one; loading weights overwrites these anyway). It draws under the
    /// same lock, so it never takes numbers from a seeded initialisation in another thread.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
        materialise(Self::build(config, device))
    }

    fn build(config: &ModelConfig, device: &Device) -> Self {
        Self {
            encoder: PointNetEncoder::new(config, device),
            flow: LatentFlow::new(config, device),
            velocity: VelocityNet::new(config, device),
        }
    }

    /// The training loss of docs/method.md §4.1 on `batch`, the prior terms weighted by
    /// `prior_weight` (λ): returns the loss tensor (for `backward`) and its terms.
    pub fn loss(&self, batch: &Batch, prior_weight: f32) -> (Tensor<1>, LossTerms) {
        let (mean, log_var) = self.encoder.forward(batch.encoder_points.clone());
        let [_, d] = mean.dims();
        let z = mean + log_var.clone().mul_scalar(0.5).exp() * batch.latent_noise.clone();
        let ln_2pi = (2.0 * std::f32::consts::PI).ln();
        // Entropy of a diagonal Gaussian: ½ Σ log σ² + (D/2)(1 + ln 2π).
        let entropy = log_var
            .sum_dim(1)
            .mul_scalar(0.5)
            .add_scalar(0.5 * d as f32 * (1.0 + ln_2pi));
        let (w, log_det) = self.flow.forward(z.clone(), batch.categories.clone());
        // log N(w; 0, I) with the constant counted once per sample (pitfall P5).
        let log_normal = w
            .square()
            .sum_dim(1)
            .mul_scalar(-0.5)
            .sub_scalar(0.5 * d as f32 * ln_2pi);
        let log_prior = log_normal + log_det;

        let cfm = if self.velocity.diffusion {
            diffusion::regression(
                &self.velocity,
                &diffusion::Schedule::default(),
                batch.x0.clone(),
                batch.noise.clone(),
                batch.t.clone(),
                z,
            )
        } else {
            let t = batch.t.clone();
            let x_t = path_point(batch.x0.clone(), batch.noise.clone(), t.clone());
            let target = target_velocity(batch.x0.clone(), batch.noise.clone());
            let v = self.velocity.forward(x_t, t, z);
            (v - target).square().mean()
        };

        let entropy_mean = entropy.mean();
        let prior_mean = log_prior.mean();
        let total = cfm.clone()
            + (entropy_mean.clone().neg() - prior_mean.clone()).mul_scalar(prior_weight);
        let terms = LossTerms {
            total: scalar(&total),
            cfm: scalar(&cfm),
            entropy: scalar(&entropy_mean),
            log_prior: scalar(&prior_mean),
        };
        (total, terms)
    }

    /// z = F_α(w | c) for base latents `w` (B×D).
    pub fn latent(&self, w: Tensor<2>, categories: Option<Tensor<2>>) -> Tensor<2> {
        self.flow.inverse(w, categories)
    }

    /// Open-loop sampling from `x` (B×M×3, model units) toward the data end; returns the final
    /// clouds. CFM: Euler on the paper grid t_k = 1 − k/K (docs/method.md §5.3; `rng` unused).
    /// Diffusion: DPM's stochastic sampler over its T steps (`steps` unused), ξ from `rng`.
    pub fn sample(
        &self,
        z: Tensor<2>,
        x: Tensor<3>,
        steps: usize,
        rng: &mut rand::rngs::ChaCha8Rng,
    ) -> Tensor<3> {
        if self.velocity.diffusion {
            let schedule = diffusion::Schedule::default();
            return diffusion::sample(&self.velocity, &schedule, z, x, rng);
        }
        self.euler(z, x, steps)
    }

    /// Open-loop Euler on the paper grid (the CFM sampler).
    fn euler(&self, z: Tensor<2>, mut x: Tensor<3>, steps: usize) -> Tensor<3> {
        let [b, _, _] = x.dims();
        let device = x.device();
        let dt = 1.0 / steps as f32;
        for k in 0..steps {
            let t = Tensor::<2>::full([b, 1], 1.0 - k as f32 * dt, &device);
            let v = self.velocity.field(x.clone(), t, z.clone());
            x = x + v.mul_scalar(dt);
        }
        x
    }
}

/// X_t = (σ_min + (1 − σ_min) t) ε + (1 − t) X₀ (docs/method.md §1), `t` B×1.
pub fn path_point(x0: Tensor<3>, noise: Tensor<3>, t: Tensor<2>) -> Tensor<3> {
    let t3 = t.unsqueeze_dim::<3>(2);
    let sigma = t3.clone().mul_scalar(1.0 - SIGMA_MIN).add_scalar(SIGMA_MIN);
    noise * sigma + x0 * t3.neg().add_scalar(1.0)
}

/// V_* = X₀ − (1 − σ_min) ε, the CFM regression target (= −dX_t/dt).
pub fn target_velocity(x0: Tensor<3>, noise: Tensor<3>) -> Tensor<3> {
    x0 - noise.mul_scalar(1.0 - SIGMA_MIN)
}

/// One-hot rows for `cats` among the model's categories (None when it serves only one).
pub fn one_hot(config: &ModelConfig, cats: &[Category], device: &Device) -> Option<Tensor<2>> {
    let c = config.condition_width();
    if c == 0 {
        return None;
    }
    let mut data = vec![0f32; cats.len() * c];
    for (row, cat) in cats.iter().enumerate() {
        let col = config
            .category_index(*cat)
            .expect("the caller checked that the model serves this category");
        data[row * c + col] = 1.0;
    }
    Some(Tensor::from_data(
        TensorData::new(data, [cats.len(), c]),
        device,
    ))
}

/// Standard-normal values drawn from `rng`, as a tensor of `shape`.
pub fn normal_tensor<const D: usize>(
    rng: &mut rand::rngs::ChaCha8Rng,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D> {
    use rand_distr::Distribution;
    let n = shape.iter().product();
    let v: Vec<f32> = (0..n)
        .map(|_| rand_distr::StandardNormal.sample(rng))
        .collect();
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// What [`sample_clouds`] draws.
#[derive(Debug, Clone, Copy)]
pub struct SampleSpec {
    /// Category of every sample.
    pub category: Category,
    /// Number of samples.
    pub count: usize,
    /// Points (drones) per sample.
    pub points: usize,
    /// Euler steps.
    pub steps: usize,
    /// Samples per network call.
    pub batch: usize,
}

/// Open-loop samples (w ~ N(0, I), z = F_α(w | c), X_T ~ N(0, I), then the model's sampler),
/// drawn `spec.batch` at a time from `rng` (w, then X_T, then any sampler noise, per batch);
/// `progress` gets the count done.
pub fn sample_clouds(
    model: &GenSwarms,
    config: &ModelConfig,
    spec: SampleSpec,
    rng: &mut rand::rngs::ChaCha8Rng,
    progress: &dyn Fn(usize),
) -> Vec<Vec<[f32; 3]>> {
    let device = cpu();
    sample_batches(model, spec, rng, progress, |range, rng| {
        let b = range.len();
        let w = normal_tensor(rng, [b, config.latent_dim], &device);
        model.latent(w, one_hot(config, &vec![spec.category; b], &device))
    })
}

/// Open-loop samples `spec.batch` at a time: `latents` gives the z (B×D) of samples `range`
/// (it may draw from `rng` first), then X_T ~ N(0, I) and any sampler noise come from `rng`.
pub fn sample_batches(
    model: &GenSwarms,
    spec: SampleSpec,
    rng: &mut rand::rngs::ChaCha8Rng,
    progress: &dyn Fn(usize),
    mut latents: impl FnMut(std::ops::Range<usize>, &mut rand::rngs::ChaCha8Rng) -> Tensor<2>,
) -> Vec<Vec<[f32; 3]>> {
    let device = cpu();
    let mut out = Vec::with_capacity(spec.count);
    while out.len() < spec.count {
        let b = spec.batch.max(1).min(spec.count - out.len());
        let z = latents(out.len()..out.len() + b, rng);
        let x = normal_tensor(rng, [b, spec.points, 3], &device);
        out.extend(tensor_clouds(model.sample(z, x, spec.steps, rng)));
        progress(out.len());
    }
    out
}

/// A B×N×3 tensor from clouds of equal size.
pub fn clouds_tensor(clouds: &[&[[f32; 3]]], device: &Device) -> Tensor<3> {
    let n = clouds.first().map_or(0, |c| c.len());
    let mut data: Vec<f32> = Vec::with_capacity(clouds.len() * n * 3);
    for c in clouds {
        assert_eq!(c.len(), n, "clouds of one batch have equal sizes");
        data.extend(c.iter().flatten());
    }
    Tensor::from_data(TensorData::new(data, [clouds.len(), n, 3]), device)
}

/// The clouds of a B×N×3 tensor.
pub fn tensor_clouds(x: Tensor<3>) -> Vec<Vec<[f32; 3]>> {
    let [b, n, _] = x.dims();
    let flat: Vec<f32> = x.into_data().try_to_vec::<f32>().expect("a float tensor");
    (0..b)
        .map(|i| {
            flat[i * n * 3..(i + 1) * n * 3]
                .chunks_exact(3)
                .map(|p| [p[0], p[1], p[2]])
                .collect()
        })
        .collect()
}

/// The value of a one-element tensor.
pub fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_scalar::<f32>()
}

#[cfg(test)]
pub(crate) mod tests;
