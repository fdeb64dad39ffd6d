//! The CFM velocity field for sampling, computed on the matrix kernel itself.
//!
//! [`VelocityNet::field`] runs each layer through burn's tensors, and at the show's sizes that
//! costs 10–20 % over the `gemm` kernel that burn-flex calls underneath: burn allocates and
//! zeroes each output, copies operands into its layout, and adds the bias and applies ReLU in
//! passes of their own. Sampling needs none of burn's graph, so [`FieldKernel`] keeps the
//! weights as plain row-major matrices and, per call, folds each layer's gate into them once
//! (as `ConcatSquashLinear::forward` does): (W h + b) ⊙ g + s = (W ⊙ g) h + (b ⊙ g + s). Each
//! layer of a tile of points is then one `gemm` call that accumulates onto the bias rows, and
//! one ReLU pass in place, between two buffers that are reused from call to call.
//!
//! It computes the same function as [`VelocityNet::field`] (a unit test holds it to 1e-5), for
//! the CFM objective; the diffusion baseline keeps burn's path.

use super::velocity::{TILE_POINTS, VelocityNet};

/// One ConcatSquashLinear layer's weights, row-major with inputs as rows.
#[derive(Debug, Clone)]
struct Layer {
    d_in: usize,
    d_out: usize,
    /// W: d_in × d_out.
    weight: Vec<f32>,
    /// b: d_out.
    bias: Vec<f32>,
    /// W_g: d_ctx × d_out.
    gate_weight: Vec<f32>,
    /// b_g: d_out.
    gate_bias: Vec<f32>,
    /// W_h: d_ctx × d_out.
    hyper_weight: Vec<f32>,
}

/// The velocity network's weights and the buffers a field evaluation reuses.
#[derive(Debug, Clone)]
pub struct FieldKernel {
    layers: Vec<Layer>,
    residual: bool,
    /// Per layer, W ⊙ g and b ⊙ g + s for the current (t, z).
    folded: Vec<(Vec<f32>, Vec<f32>)>,
    /// Two activation buffers of one tile.
    buffers: [Vec<f32>; 2],
    threads: usize,
}

fn values(t: burn::tensor::Tensor<2>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("a float tensor")
}

impl FieldKernel {
    /// The kernel of a CFM velocity network (`None` for the diffusion baseline's, whose time
    /// context and activation differ).
    pub fn new(net: &VelocityNet) -> Option<Self> {
        if net.diffusion {
            return None;
        }
        let layers: Vec<Layer> = net
            .layers
            .iter()
            .map(|l| {
                let [d_in, d_out] = l.layer.weight.dims();
                let bias = |b: &Option<burn::module::Param<burn::tensor::Tensor<1>>>| match b {
                    Some(b) => values(b.val().unsqueeze::<2>()),
                    None => vec![0.0; d_out],
                };
                Layer {
                    d_in,
                    d_out,
                    weight: values(l.layer.weight.val()),
                    bias: bias(&l.layer.bias),
                    gate_weight: values(l.gate.weight.val()),
                    gate_bias: bias(&l.gate.bias),
                    hyper_weight: values(l.hyper_bias.weight.val()),
                }
            })
            .collect();
        let widest = layers.iter().map(|l| l.d_out).max().unwrap_or(3);
        Some(Self {
            folded: layers
                .iter()
                .map(|l| (vec![0.0; l.d_in * l.d_out], vec![0.0; l.d_out]))
                .collect(),
            layers,
            residual: net.residual,
            buffers: [
                Vec::with_capacity(TILE_POINTS * widest),
                Vec::with_capacity(TILE_POINTS * widest),
            ],
            threads: genswarms_common::threads::per_core(),
        })
    }

    /// The kernel on `threads` threads (at least one) instead of one per core.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads.max(1);
        self
    }

    /// Width of the context [e(t), z] the layers expect.
    pub fn context_dim(&self) -> usize {
        self.layers[0].gate_weight.len() / self.layers[0].d_out
    }

    /// v_θ(x, t, z) for `points` (M×3, row-major, model units) into `out` (resized to 3·M):
    /// the velocities of [`VelocityNet::field`] for one shape's latent `z`.
    pub fn field(&mut self, points: &[f32], t: f32, z: &[f32], out: &mut Vec<f32>) {
        let ctx = context(t, z);
        assert_eq!(
            ctx.len(),
            self.context_dim(),
            "a latent of the model's width"
        );
        self.fold(&ctx);
        let m = points.len() / 3;
        out.clear();
        out.resize(3 * m, 0.0);
        for start in (0..m).step_by(TILE_POINTS) {
            let rows = TILE_POINTS.min(m - start);
            let x = &points[3 * start..3 * (start + rows)];
            let [a, b] = &mut self.buffers;
            a.clear();
            a.extend_from_slice(x);
            let last = self.layers.len() - 1;
            for (i, (layer, (w, bias))) in self.layers.iter().zip(&self.folded).enumerate() {
                b.clear();
                for _ in 0..rows {
                    b.extend_from_slice(bias);
                }
                matmul_add(b, a, w, rows, layer.d_in, layer.d_out, self.threads);
                if i < last {
                    for v in b.iter_mut() {
                        *v = v.max(0.0);
                    }
                }
                std::mem::swap(a, b);
            }
            let v = &mut out[3 * start..3 * (start + rows)];
            v.copy_from_slice(a);
            if self.residual {
                for (v, x) in v.iter_mut().zip(x) {
                    *v += x;
                }
            }
        }
    }

    /// Each layer's gate and shift for `ctx`, folded into its weights and bias.
    fn fold(&mut self, ctx: &[f32]) {
        for (l, (w, bias)) in self.layers.iter().zip(&mut self.folded) {
            let n = l.d_out;
            let mut gate = l.gate_bias.clone();
            let mut shift = vec![0.0f32; n];
            for (c, &x) in ctx.iter().enumerate() {
                let (gw, hw) = (&l.gate_weight[c * n..][..n], &l.hyper_weight[c * n..][..n]);
                for j in 0..n {
                    gate[j] += x * gw[j];
                    shift[j] += x * hw[j];
                }
            }
            for g in &mut gate {
                *g = 1.0 / (1.0 + (-*g).exp());
            }
            for (row, folded) in l.weight.chunks_exact(n).zip(w.chunks_exact_mut(n)) {
                for j in 0..n {
                    folded[j] = row[j] * gate[j];
                }
            }
            for j in 0..n {
                bias[j] = l.bias[j] * gate[j] + shift[j];
            }
        }
    }
}

/// [e(t), z] with e(t) = [sin πt, …, sin 4πt, cos πt, …, cos 4πt] in f32, as
/// `layers::time_embedding` computes it.
fn context(t: f32, z: &[f32]) -> Vec<f32> {
    let pi = std::f32::consts::PI;
    let args = [pi, 2.0 * pi, 3.0 * pi, 4.0 * pi].map(|f| t * f);
    let mut ctx: Vec<f32> = args.iter().map(|a| a.sin()).collect();
    ctx.extend(args.iter().map(|a| a.cos()));
    ctx.extend_from_slice(z);
    ctx
}

/// dst (m × n) += lhs (m × k) · rhs (k × n), all row-major, on up to `threads` threads: the
/// one matrix product the kernel runs (and the velocity bench's ceiling).
pub fn matmul_add(
    dst: &mut [f32],
    lhs: &[f32],
    rhs: &[f32],
    m: usize,
    k: usize,
    n: usize,
    threads: usize,
) {
    assert!(dst.len() == m * n && lhs.len() == m * k && rhs.len() == k * n);
    let parallelism = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the three slices hold exactly the m×n, m×k and k×n values the strides address
    // (checked above), `dst` is borrowed mutably and distinct from the others.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            true,
            lhs.as_ptr(),
            1,
            k as isize,
            rhs.as_ptr(),
            1,
            n as isize,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            parallelism,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Category;
    use crate::model::{self, GenSwarms, ModelConfig};
    use burn::tensor::{Tensor, TensorData};

    /// The kernel and burn's field agree on fewer points than one tile, exactly one, and
    /// several with a partial last one, at three flow times.
    #[test]
    fn the_kernel_computes_burns_field() {
        let device = model::cpu();
        let config = ModelConfig::compact(vec![Category::Airplane]);
        let model = GenSwarms::seeded(&config, &device, 11);
        let mut kernel = FieldKernel::new(&model.velocity).expect("a CFM network");
        assert_eq!(kernel.context_dim(), config.context_dim());
        let z: Vec<f32> = (0..config.latent_dim)
            .map(|i| ((i * 37) % 11) as f32 / 5.0 - 1.0)
            .collect();
        let zt = Tensor::<2>::from_data(TensorData::new(z.clone(), [1, z.len()]), &device);
        let mut out = Vec::new();
        for m in [5, TILE_POINTS, 2 * TILE_POINTS + 301] {
            let pts: Vec<f32> = (0..3 * m)
                .map(|i| ((i * 7919) % 1000) as f32 / 400.0 - 1.25)
                .collect();
            let x = Tensor::<3>::from_data(TensorData::new(pts.clone(), [1, m, 3]), &device);
            for t in [1.0f32, 0.43, 0.01] {
                let tt = Tensor::<2>::full([1, 1], t, &device);
                let want: Vec<f32> = model
                    .velocity
                    .field(x.clone(), tt, zt.clone())
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap();
                kernel.field(&pts, t, &z, &mut out);
                assert_eq!(out.len(), want.len());
                let scale = want.iter().fold(1.0f32, |a, v| a.max(v.abs()));
                let err = out
                    .iter()
                    .zip(&want)
                    .fold(0.0f32, |a, (o, w)| a.max((o - w).abs()));
                assert!(err <= 1e-5 * scale, "{m} points, t {t}: {err} of {scale}");
            }
        }
    }

    #[test]
    fn the_diffusion_network_keeps_burns_path() {
        let device = model::cpu();
        let mut config = ModelConfig::compact(vec![Category::Airplane]);
        config.objective = crate::model::Objective::Diffusion;
        let model = GenSwarms::seeded(&config, &device, 1);
        assert!(FieldKernel::new(&model.velocity).is_none());
    }
}
