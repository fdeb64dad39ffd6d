//! v_θ(x, t, z): the gated context network of docs/method.md §2.3 (six CSL layers, ReLU between,
//! residual output), which gives every drone its velocity. The diffusion baseline's ε_θ
//! (docs/method.md §7.1) is the same stack with DPM's time context and leaky ReLU.

use burn::module::Module;
use burn::tensor::activation::{leaky_relu, relu};
use burn::tensor::{Device, Tensor};

use super::config::{ModelConfig, Objective};
use super::layers::{ConcatSquashLinear, beta_context, time_embedding};

/// Slope of DPM's leaky ReLU.
const LEAKY_SLOPE: f64 = 0.01;

/// Points per network call in [`VelocityNet::field`]. At paper widths a tile's widest
/// activation (2048 × 512 floats, 4 MiB) still fits a core's L2 here, so the passes over the
/// points after each matmul run from cache. The velocity bench measured 100 000 drones
/// 1.8–1.9× faster (compact) and 1.6–1.9× (paper widths) than in one call; tiles of 1024,
/// 4096 and 8192 points were slower or level.
pub const TILE_POINTS: usize = 2048;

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

    /// `forward` for sampling: the same velocities, computed in calls of at most
    /// [`TILE_POINTS`] points (one shape's points in tiles, or several small shapes together),
    /// since every point's velocity depends only on its own position and its shape's context.
    /// Training keeps `forward`: its batches are already small per call, and one graph is
    /// cheaper to differentiate than many.
    pub fn field(&self, x: Tensor<3>, t: Tensor<2>, z: Tensor<2>) -> Tensor<3> {
        let [shapes, points, _] = x.dims();
        if shapes * points <= TILE_POINTS {
            return self.forward(x, t, z);
        }
        let group = (TILE_POINTS / points.max(1)).max(1);
        let per_group = (0..shapes).step_by(group).map(|first| {
            let rows = first..(first + group).min(shapes);
            let (x, t, z) = (
                x.clone().slice(rows.clone()),
                t.clone().slice(rows.clone()),
                z.clone().slice(rows),
            );
            let tiles: Vec<Tensor<3>> = (0..points)
                .step_by(TILE_POINTS)
                .map(|start| {
                    let tile = start..(start + TILE_POINTS).min(points);
                    self.forward(
                        x.clone().slice([0..x.dims()[0], tile]),
                        t.clone(),
                        z.clone(),
                    )
                })
                .collect();
            Tensor::cat(tiles, 1)
        });
        Tensor::cat(per_group.collect(), 0)
    }
}
