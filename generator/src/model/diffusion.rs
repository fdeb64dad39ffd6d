//! The diffusion baseline: DPM's DDPM (docs/method.md §7.1) on the same encoder, latent flow and
//! per-point network as Gen-Swarms, with DPM's time context and activation.
//!
//! β_1..β_T = linspace(1e-4, 0.02, T) with β_0 = 0, α_t = 1 − β_t, ᾱ_t = exp Σ_{s≤t} ln α_s,
//! and the posterior std of flexibility 0, σ_t² = β_t (1 − ᾱ_{t−1}) / (1 − ᾱ_t). Training
//! regresses the noise of x_t = √ᾱ_t x₀ + √(1 − ᾱ_t) ε; sampling runs the stochastic update
//! from t = T to 1. The sampler's trajectory has T + 1 states, like a K = T show.

use burn::tensor::{Device, Tensor, TensorData};
use rand::rngs::ChaCha8Rng;

use super::velocity::VelocityNet;

/// Diffusion steps T (DPM's default; a show of this model has exactly T ticks).
pub const STEPS: usize = 100;

/// DPM's linear variance schedule, indexed 0..=T.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// β_t (β_0 = 0).
    pub beta: Vec<f32>,
    /// α_t = 1 − β_t.
    pub alpha: Vec<f32>,
    /// ᾱ_t = Π_{s≤t} α_s.
    pub alpha_bar: Vec<f32>,
    /// σ_t, the posterior std (σ_0 = 0, unused).
    pub sigma: Vec<f32>,
}

impl Default for Schedule {
    fn default() -> Self {
        Self::dpm(STEPS)
    }
}

impl Schedule {
    /// The schedule of `steps` steps from β = 1e-4 to 0.02.
    pub fn dpm(steps: usize) -> Self {
        let (lo, hi) = (1e-4f64, 0.02f64);
        let mut beta = vec![0.0f64];
        beta.extend((0..steps).map(|i| {
            let f = if steps > 1 {
                i as f64 / (steps - 1) as f64
            } else {
                0.0
            };
            lo + (hi - lo) * f
        }));
        let alpha: Vec<f64> = beta.iter().map(|b| 1.0 - b).collect();
        let mut log_sum = 0.0;
        let alpha_bar: Vec<f64> = alpha
            .iter()
            .map(|a| {
                log_sum += a.ln();
                log_sum.exp()
            })
            .collect();
        let sigma: Vec<f64> = (0..=steps)
            .map(|t| {
                if t == 0 {
                    0.0
                } else {
                    (beta[t] * (1.0 - alpha_bar[t - 1]) / (1.0 - alpha_bar[t])).sqrt()
                }
            })
            .collect();
        let f32s = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect();
        Self {
            beta: f32s(beta),
            alpha: f32s(alpha),
            alpha_bar: f32s(alpha_bar),
            sigma: f32s(sigma),
        }
    }

    /// Steps T.
    pub fn steps(&self) -> usize {
        self.beta.len() - 1
    }

    /// The step t ∈ 1..=T that a uniform draw `u` ∈ [0, 1) picks (t ~ uniform{1..T}).
    pub fn step_of(&self, u: f32) -> usize {
        ((u * self.steps() as f32) as usize).min(self.steps() - 1) + 1
    }

    /// One reverse step x_t → x_{t−1} = (x_t − β_t/√(1 − ᾱ_t) ε)/√α_t + σ_t ξ, with ξ only for
    /// t > 1 (the last step is the posterior mean).
    pub fn reverse<const D: usize>(
        &self,
        t: usize,
        x: Tensor<D>,
        eps: Tensor<D>,
        xi: Option<Tensor<D>>,
    ) -> Tensor<D> {
        let c_eps = self.beta[t] / (1.0 - self.alpha_bar[t]).sqrt();
        let mean = (x - eps.mul_scalar(c_eps)).div_scalar(self.alpha[t].sqrt());
        match xi {
            Some(xi) if t > 1 => mean + xi.mul_scalar(self.sigma[t]),
            _ => mean,
        }
    }
}

/// The ε-regression term of the diffusion loss for clean points `x0` (B×P×3), noise
/// (B×P×3), uniform draws `u` (B×1, one step t per shape) and latents `z` (B×D).
pub fn regression(
    velocity: &VelocityNet,
    schedule: &Schedule,
    x0: Tensor<3>,
    noise: Tensor<3>,
    u: Tensor<2>,
    z: Tensor<2>,
) -> Tensor<1> {
    let device = x0.device();
    let draws: Vec<f32> = u.into_data().try_to_vec::<f32>().expect("a float tensor");
    let b = draws.len();
    let steps: Vec<usize> = draws.iter().map(|&u| schedule.step_of(u)).collect();
    let column = |f: &dyn Fn(usize) -> f32| -> Tensor<2> {
        let v: Vec<f32> = steps.iter().map(|&t| f(t)).collect();
        Tensor::from_data(TensorData::new(v, [b, 1]), &device)
    };
    let signal = column(&|t| schedule.alpha_bar[t].sqrt()).unsqueeze_dim::<3>(2);
    let spread = column(&|t| (1.0 - schedule.alpha_bar[t]).sqrt()).unsqueeze_dim::<3>(2);
    let beta = column(&|t| schedule.beta[t]);
    let x_t = x0 * signal + noise.clone() * spread;
    let eps = velocity.forward(x_t, beta, z);
    (eps - noise).square().mean()
}

/// One reverse step x_t → x_{t−1} (B×M×3) of the ε-network under latents `z`, drawing ξ
/// from `rng` (none at t = 1): the sampler's loop body, and a show's tick.
pub fn step(
    velocity: &VelocityNet,
    schedule: &Schedule,
    t: usize,
    x: Tensor<3>,
    z: Tensor<2>,
    rng: &mut ChaCha8Rng,
) -> Tensor<3> {
    let dims = x.dims();
    let device: Device = x.device();
    let beta = Tensor::<2>::full([dims[0], 1], schedule.beta[t], &device);
    let eps = velocity.field(x.clone(), beta, z);
    let xi = (t > 1).then(|| super::normal_tensor(rng, dims, &device));
    schedule.reverse(t, x, eps, xi)
}

/// DPM's stochastic sampler from `x` = x_T (B×M×3) to x_0, drawing ξ from `rng`.
pub fn sample(
    velocity: &VelocityNet,
    schedule: &Schedule,
    z: Tensor<2>,
    mut x: Tensor<3>,
    rng: &mut ChaCha8Rng,
) -> Tensor<3> {
    for t in (1..=schedule.steps()).rev() {
        x = step(velocity, schedule, t, x, z.clone(), rng);
    }
    x
}
