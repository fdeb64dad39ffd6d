//! v_θ(x, t, z): the gated context network of method-spec §2.3 (six CSL layers, ReLU between,
//! residual output), which gives every drone its velocity. The diffusion baseline's ε_θ
//! (method-spec §7.1) is the same stack with DPM's time context and leaky ReLU.

use burn::module::Module;
use burn::tensor::activation::{leaky_relu, relu};
use burn::tensor::{Device, Tensor};

use super::config::{ModelConfig, Objective};
use super::layers::{ConcatSquashLinear, beta_context, time_embedding};

/// Slope of DPM's leaky ReLU.
const LEAKY_SLOPE: f64 = 0.01;

/// The velocity network.
#[derive(Module, Debug)]
pub struct VelocityNet {
    /// 3 → widths… → 3, each under the 8 + D context.
    pub layers: Vec<ConcatSquashLinear>,
    /// Output x + MLP(x, c) rather than MLP(x, c).
    pub residual: bool,
    /// The diffusion baseline's ε_θ: `t` is β_t, context [β, sin β, cos β, z], leaky ReLU.
    pub diffusion: bool,
}

impl VelocityNet {
    /// A fresh network of `config`'s widths.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let mut widths = vec![3];
        widths.extend(&config.velocity_widths);
        widths.push(3);
        let layers = widths
            .windows(2)
            .map(|w| ConcatSquashLinear::new(w[0], w[1], config.context_dim(), device))
            .collect();
        Self {
            layers,
            residual: config.residual,
            diffusion: config.objective == Objective::Diffusion,
        }
    }

    /// Velocities (B×N×3) at points `x` (B×N×3), flow times `t` (B×1, 1 = noise) and latents
    /// `z` (B×D). For the diffusion baseline `t` holds β_t and the output is ε_θ.
    pub fn forward(&self, x: Tensor<3>, t: Tensor<2>, z: Tensor<2>) -> Tensor<3> {
        let time = if self.diffusion {
            beta_context(t)
        } else {
            time_embedding(t)
        };
        let ctx = Tensor::cat(vec![time, z], 1).unsqueeze_dim::<3>(1);
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h, ctx.clone());
            if i < last {
                h = if self.diffusion {
                    leaky_relu(h, LEAKY_SLOPE)
                } else {
                    relu(h)
                };
            }
        }
        if self.residual { x + h } else { h }
    }
}
