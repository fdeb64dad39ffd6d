//! F_α: the 14-layer affine-coupling latent flow of docs/method.md §2.5, with an optional
//! one-hot category as an extra conditioner input (the category-conditioned prior).
//!
//! Direction names follow the densities: [`LatentFlow::forward`] maps z → w and returns
//! log|det ∂w/∂z| = Σ log scale; [`LatentFlow::inverse`] maps w → z (the paper's F_α, used to
//! sample shapes).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{log_sigmoid, relu};
use burn::tensor::{Device, Tensor};

use super::config::ModelConfig;

/// One coupling layer: one half conditions an affine map of the other.
#[derive(Module, Debug)]
pub struct Coupling {
    /// Conditioner layers: half (+ categories) → hidden → hidden → 2·half.
    pub net: Vec<Linear>,
    /// Swapped layers transform the first half, conditioned on the second.
    pub swapped: bool,
    /// Half the latent width.
    pub half: usize,
}

impl Coupling {
    fn new(config: &ModelConfig, swapped: bool, device: &Device) -> Self {
        let half = config.latent_dim / 2;
        let h = config.flow_hidden;
        let dims = [half + config.condition_width(), h, h, 2 * half];
        Self {
            net: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
            swapped,
            half,
        }
    }

    /// (log scale, shift) from the conditioning half.
    fn params(&self, cond: Tensor<2>, categories: Option<Tensor<2>>) -> (Tensor<2>, Tensor<2>) {
        let mut h = match categories {
            Some(c) => Tensor::cat(vec![cond, c], 1),
            None => cond,
        };
        let last = self.net.len() - 1;
        for (i, layer) in self.net.iter().enumerate() {
            h = layer.forward(h);
            if i < last {
                h = relu(h);
            }
        }
        let s = h.clone().narrow(1, 0, self.half);
        let m = h.narrow(1, self.half, self.half);
        // scale = sigmoid(s + 2), kept in log form for the determinant.
        (log_sigmoid(s.add_scalar(2.0)), m)
    }

    fn halves(&self, u: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (
            u.clone().narrow(1, 0, self.half),
            u.narrow(1, self.half, self.half),
        )
    }

    /// z → w direction: (output, Σ log scale per row, B×1).
    fn forward(&self, u: Tensor<2>, categories: Option<Tensor<2>>) -> (Tensor<2>, Tensor<2>) {
        let (a, b) = self.halves(u);
        if self.swapped {
            let (log_scale, m) = self.params(b.clone(), categories);
            let a = a * log_scale.clone().exp() + m;
            (Tensor::cat(vec![a, b], 1), log_scale.sum_dim(1))
        } else {
            let (log_scale, m) = self.params(a.clone(), categories);
            let b = b * log_scale.clone().exp() + m;
            (Tensor::cat(vec![a, b], 1), log_scale.sum_dim(1))
        }
    }

    /// w → z direction.
    fn inverse(&self, u: Tensor<2>, categories: Option<Tensor<2>>) -> Tensor<2> {
        let (a, b) = self.halves(u);
        if self.swapped {
            let (log_scale, m) = self.params(b.clone(), categories);
            let a = (a - m) * log_scale.neg().exp();
            Tensor::cat(vec![a, b], 1)
        } else {
            let (log_scale, m) = self.params(a.clone(), categories);
            let b = (b - m) * log_scale.neg().exp();
            Tensor::cat(vec![a, b], 1)
        }
    }
}

/// The stack of coupling layers (layer ℓ swapped iff ℓ is even).
#[derive(Module, Debug)]
pub struct LatentFlow {
    /// Layers 0..L−1 in the z → w order.
    pub layers: Vec<Coupling>,
}

impl LatentFlow {
    /// A fresh flow of `config`'s depth and width.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        Self {
            layers: (0..config.flow_layers)
                .map(|l| Coupling::new(config, l % 2 == 0, device))
                .collect(),
        }
    }

    /// z → w: (w, log|det ∂w/∂z|), B×D and B×1.
    pub fn forward(&self, z: Tensor<2>, categories: Option<Tensor<2>>) -> (Tensor<2>, Tensor<2>) {
        let [b, _] = z.dims();
        let mut log_det = Tensor::<2>::zeros([b, 1], &z.device());
        let mut u = z;
        for layer in &self.layers {
            let (next, ld) = layer.forward(u, categories.clone());
            u = next;
            log_det = log_det + ld;
        }
        (u, log_det)
    }

    /// w → z (the paper's F_α).
    pub fn inverse(&self, w: Tensor<2>, categories: Option<Tensor<2>>) -> Tensor<2> {
        let mut u = w;
        for layer in self.layers.iter().rev() {
            u = layer.inverse(u, categories.clone());
        }
        u
    }
}
