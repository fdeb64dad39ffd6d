//! The building blocks of the velocity network: ConcatSquashLinear (docs/method.md §2.1) and the
//! sin/cos time embedding (§2.2), and the diffusion baseline's β context (§7.1).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};

/// CSL(h, c) = (W h + b) ⊙ sigmoid(W_g c + b_g) + W_h c: a per-point linear layer whose output
/// is gated and shifted by the per-shape context.
#[derive(Module, Debug)]
pub struct ConcatSquashLinear {
    /// W, b: d_in → d_out.
    pub layer: Linear,
    /// W_g, b_g: d_ctx → d_out (the gate).
    pub gate: Linear,
    /// W_h: d_ctx → d_out, no bias (the hyper-bias).
    pub hyper_bias: Linear,
}

impl ConcatSquashLinear {
    /// A layer d_in → d_out under a d_ctx context.
    pub fn new(d_in: usize, d_out: usize, d_ctx: usize, device: &Device) -> Self {
        Self {
            layer: LinearConfig::new(d_in, d_out).init(device),
            gate: LinearConfig::new(d_ctx, d_out).init(device),
            hyper_bias: LinearConfig::new(d_ctx, d_out)
                .with_bias(false)
                .init(device),
        }
    }

    /// `h` is B×N×d_in, `ctx` B×1×d_ctx (broadcast over the points).
    ///
    /// The gate and the shift are per shape, so with more points than inputs the gate is folded
    /// into the weights: (W h + b) ⊙ g + s = (W ⊙ g) h + (b ⊙ g + s), one pass over the points
    /// after the matmul instead of three (1.08–1.27× in the velocity bench). The two forms
    /// agree up to rounding; which one runs depends only on the shapes.
    pub fn forward(&self, h: Tensor<3>, ctx: Tensor<3>) -> Tensor<3> {
        let [_, points, d_in] = h.dims();
        if points <= d_in {
            return self.forward_direct(h, ctx);
        }
        let gate = sigmoid(self.gate.forward(ctx.clone()));
        let shift = self.hyper_bias.forward(ctx);
        let weight = self.layer.weight.val().unsqueeze::<3>() * gate.clone();
        let bias = match &self.layer.bias {
            Some(b) => b.val().unsqueeze::<3>() * gate + shift,
            None => shift,
        };
        h.matmul(weight) + bias
    }

    /// The layer as written, (W h + b) ⊙ g + s with the gate applied over the points: what
    /// `forward` runs when there are no more points than inputs, and the velocity bench's
    /// baseline for the fold.
    pub fn forward_direct(&self, h: Tensor<3>, ctx: Tensor<3>) -> Tensor<3> {
        let gate = sigmoid(self.gate.forward(ctx.clone()));
        self.layer.forward(h) * gate + self.hyper_bias.forward(ctx)
    }
}

/// e(t) = [sin πt, sin 2πt, sin 3πt, sin 4πt, cos πt, …, cos 4πt] for `t` (B×1): B×8.
pub fn time_embedding(t: Tensor<2>) -> Tensor<2> {
    let pi = std::f32::consts::PI;
    let freqs =
        Tensor::<1>::from_floats([pi, 2.0 * pi, 3.0 * pi, 4.0 * pi], &t.device()).unsqueeze::<2>();
    let arg = t * freqs;
    Tensor::cat(vec![arg.clone().sin(), arg.cos()], 1)
}

/// DPM's time context [β, sin β, cos β] for `beta` (B×1): B×3 (docs/method.md §7.1).
pub fn beta_context(beta: Tensor<2>) -> Tensor<2> {
    Tensor::cat(vec![beta.clone(), beta.clone().sin(), beta.cos()], 1)
}
