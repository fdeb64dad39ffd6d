//! q_φ(z | X₀): the PointNet encoder of docs/method.md §2.4. Pointwise (kernel-1) convolutions are
//! linear layers over all B·N points, each with BatchNorm over those points; a max-pool gives
//! one feature per shape, and two heads give the mean and the log-variance.

use burn::module::Module;
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use super::config::ModelConfig;

/// One head: Linear, BN, ReLU per hidden width, then a Linear to D.
#[derive(Module, Debug)]
pub struct Head {
    /// Hidden layers.
    pub hidden: Vec<Linear>,
    /// Their BatchNorms.
    pub norms: Vec<BatchNorm>,
    /// Output layer to D.
    pub out: Linear,
}

impl Head {
    fn new(d_in: usize, widths: &[usize], d_out: usize, device: &Device) -> Self {
        let mut dims = vec![d_in];
        dims.extend(widths);
        Self {
            hidden: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
            norms: widths
                .iter()
                .map(|w| BatchNormConfig::new(*w).init(device))
                .collect(),
            out: LinearConfig::new(*dims.last().expect("d_in"), d_out).init(device),
        }
    }

    fn forward(&self, mut h: Tensor<2>) -> Tensor<2> {
        for (layer, norm) in self.hidden.iter().zip(&self.norms) {
            h = relu(norm.forward(layer.forward(h)));
        }
        self.out.forward(h)
    }
}

/// The PointNet encoder q(z | X₀) (docs/method.md §2.4): pointwise convolutions, a max-pool
/// over the points, and two heads, the latent's mean and log-variance.
#[derive(Module, Debug)]
pub struct PointNetEncoder {
    /// Pointwise convolutions 3 → widths….
    pub convs: Vec<Linear>,
    /// Their BatchNorms (ReLU after all but the last).
    pub norms: Vec<BatchNorm>,
    /// Mean head.
    pub mean: Head,
    /// Log-variance head (the reference calls it `z_sigma`; pitfall P20).
    pub log_var: Head,
}

impl PointNetEncoder {
    /// A fresh encoder of `config`'s widths.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let mut dims = vec![3];
        dims.extend(&config.encoder_widths);
        let feat = *dims.last().expect("widths");
        Self {
            convs: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
            norms: config
                .encoder_widths
                .iter()
                .map(|w| BatchNormConfig::new(*w).init(device))
                .collect(),
            mean: Head::new(feat, &config.head_widths, config.latent_dim, device),
            log_var: Head::new(feat, &config.head_widths, config.latent_dim, device),
        }
    }

    /// The encoder with every BatchNorm normalising by its running statistics, as at inference,
    /// even on an autodiff device; the statistics stop updating, gamma and beta still train.
    /// (burn keeps this flag out of records, so a loaded model must be frozen again.)
    pub fn with_frozen_norms(self) -> Self {
        Self {
            norms: freeze(self.norms),
            mean: Head {
                norms: freeze(self.mean.norms),
                ..self.mean
            },
            log_var: Head {
                norms: freeze(self.log_var.norms),
                ..self.log_var
            },
            ..self
        }
    }

    /// (mean, log-variance), each B×D, of clouds `x` (B×N×3).
    pub fn forward(&self, x: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let [b, n, _] = x.dims();
        let last = self.convs.len() - 1;
        let mut h = x.reshape([b * n, 3]);
        for (i, (conv, norm)) in self.convs.iter().zip(&self.norms).enumerate() {
            h = norm.forward(conv.forward(h));
            if i < last {
                h = relu(h);
            }
        }
        let [_, c] = h.dims();
        let pooled = h.reshape([b, n, c]).max_dim(1).reshape([b, c]);
        (
            self.mean.forward(pooled.clone()),
            self.log_var.forward(pooled),
        )
    }
}

/// `norms` switched to their inference path (burn's per-layer `training` flag).
fn freeze(norms: Vec<BatchNorm>) -> Vec<BatchNorm> {
    norms
        .into_iter()
        .map(|mut n| {
            n.training = n.training.with_value(false);
            n
        })
        .collect()
}
