//! v_θ(x, t, z): the gated context network of method-spec §2.3 (six CSL layers, ReLU between,
//! residual output), which gives every drone its velocity.

use burn::module::Module;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use super::config::ModelConfig;
use super::layers::{ConcatSquashLinear, time_embedding};

/// The velocity network.
#[derive(Module, Debug)]
pub struct VelocityNet {
    /// 3 → widths… → 3, each under the 8 + D context.
    pub layers: Vec<ConcatSquashLinear>,
    /// Output x + MLP(x, c) rather than MLP(x, c).
    pub residual: bool,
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
        }
    }

    /// Velocities (B×N×3) at points `x` (B×N×3), flow times `t` (B×1, 1 = noise) and latents
    /// `z` (B×D).
    pub fn forward(&self, x: Tensor<3>, t: Tensor<2>, z: Tensor<2>) -> Tensor<3> {
        let ctx = Tensor::cat(vec![time_embedding(t), z], 1).unsqueeze_dim::<3>(1);
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h, ctx.clone());
            if i < last {
                h = relu(h);
            }
        }
        if self.residual { x + h } else { h }
    }
}
