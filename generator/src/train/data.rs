//! Training batches: a fixed pool of procedural shapes per category, reshuffled every epoch
//! (pitfall P13), with every random draw of step s derived from (seed, s) so that a resumed run
//! continues exactly where it stopped.

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::data::{self, Category, Selection, Split};
use crate::model::{self, Batch};

use super::config::{CategoryWeights, Coupling, TrainConfig};
use burn::tensor::{Device, Tensor, TensorData};
use genswarms_common::assign::optimal_assignment;

/// The shapes a run trains on.
pub struct Pool {
    /// (category, cloud) in pool order.
    pub shapes: Vec<(Category, Vec<[f32; 3]>)>,
    /// The pool indices one epoch visits: each shape once, or as many times as its
    /// category's weight.
    slots: Vec<usize>,
}

/// Streams of randomness, one per purpose.
#[derive(Clone, Copy)]
enum Stream {
    Epoch = 1,
    Step = 2,
    Init = 3,
    Validation = 4,
}

/// SplitMix-style mixing of (seed, stream, index) into one generator seed.
fn rng(seed: u64, stream: Stream, index: u64) -> ChaCha8Rng {
    let mut x = seed ^ ((stream as u64) << 56) ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(x ^ (x >> 31))
}

/// The seed the model is initialised with.
pub fn init_seed(config: &TrainConfig) -> u64 {
    use rand::Rng;
    rng(config.seed, Stream::Init, 0).next_u64()
}

/// The generator of validation draws (fixed over the run).
pub fn validation_rng(config: &TrainConfig) -> ChaCha8Rng {
    rng(config.seed, Stream::Validation, 0)
}

impl Pool {
    /// A pool of `shapes` whose epochs visit each shape of category c `weights[c]` times (once
    /// when c has no weight).
    pub fn new(shapes: Vec<(Category, Vec<[f32; 3]>)>, weights: &CategoryWeights) -> Self {
        let slots = shapes
            .iter()
            .enumerate()
            .flat_map(|(i, (c, _))| {
                std::iter::repeat_n(i, weights.get(c).map_or(1, |&w| w as usize))
            })
            .collect();
        Self { shapes, slots }
    }

    /// Generates `config.train_shapes` training shapes of each category.
    pub fn build(config: &TrainConfig, progress: &(dyn Fn(usize) + Sync)) -> Self {
        let threads = genswarms_common::threads::per_core();
        let mut shapes = Vec::new();
        for (k, &category) in config.data_categories().iter().enumerate() {
            let sel = Selection {
                category,
                split: Split::Train,
                first: 0,
                count: config.train_shapes,
                seed: config.data_seed,
                mode: config.scale_mode,
            };
            let offset = k * config.train_shapes;
            let clouds = data::shapes(&sel, threads, &|d| progress(offset + d));
            shapes.extend(clouds.into_iter().map(|c| (category, c)));
        }
        Self::new(shapes, &config.category_weights)
    }

    /// SHA-256 of the pool's points (for the run's data manifest).
    pub fn digest(&self) -> String {
        use sha2::Digest;
        let mut h = sha2::Sha256::new();
        for (cat, cloud) in &self.shapes {
            h.update(cat.name().as_bytes());
            for p in cloud {
                for v in p {
                    h.update(v.to_le_bytes());
                }
            }
        }
        hex(&h.finalize())
    }
}

/// Lower-case hexadecimal of `bytes` (how run files write a SHA-256).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The SHA-256 of `bytes`, in hex (how a warm start and an evaluation name a weights file).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex(&sha2::Sha256::digest(bytes))
}

/// Pool indices of epoch `epoch`: a seeded permutation.
pub fn epoch_order(config: &TrainConfig, len: usize, epoch: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..len).collect();
    let mut r = rng(config.seed, Stream::Epoch, epoch);
    for i in (1..len).rev() {
        let j = r.random_range(0..=i);
        order.swap(i, j);
    }
    order
}

/// `k` distinct indices of 0..n, seeded (partial Fisher–Yates).
pub(crate) fn subset(
    n: usize,
    k: usize,
    r: &mut ChaCha8Rng,
    scratch: &mut Vec<usize>,
) -> Vec<usize> {
    scratch.clear();
    scratch.extend(0..n);
    for i in 0..k.min(n) {
        let j = r.random_range(i..n);
        scratch.swap(i, j);
    }
    scratch[..k.min(n)].to_vec()
}

/// A seeded subset of `k` points of `cloud` (all of them, reordered, when `k` ≥ its size).
pub(crate) fn subsample(cloud: &[[f32; 3]], k: usize, rng: &mut ChaCha8Rng) -> Vec<[f32; 3]> {
    subset(cloud.len(), k, rng, &mut Vec::new())
        .into_iter()
        .map(|i| cloud[i])
        .collect()
}

fn normal(r: &mut ChaCha8Rng) -> f32 {
    StandardNormal.sample(r)
}

/// Reorders each shape's `p` noise points (`noise`, like `x0`, is shapes × p × 3, flat) so that
/// noise point j starts the path to shape point j in the pairing of least total squared
/// distance. Draws nothing, so the batch's other draws are those of an independent run. The
/// shapes are shared among the cores, which the network leaves idle between steps.
fn couple_optimally(x0: &[f32], noise: &mut [f32], p: usize) {
    let shapes = x0.len() / (p * 3);
    let threads = genswarms_common::threads::per_core();
    let per_thread = shapes.div_ceil(threads).max(1) * p * 3;
    std::thread::scope(|scope| {
        for (x0, noise) in x0.chunks(per_thread).zip(noise.chunks_mut(per_thread)) {
            scope.spawn(move || {
                for (shape, eps) in x0.chunks_exact(p * 3).zip(noise.chunks_exact_mut(p * 3)) {
                    couple_shape(shape, eps);
                }
            });
        }
    });
}

/// [`couple_optimally`] for one shape's points and noise (flat, equal lengths).
fn couple_shape(shape: &[f32], eps: &mut [f32]) {
    let (shape, _) = shape.as_chunks::<3>();
    let (slots, _) = eps.as_chunks_mut::<3>();
    let drawn = slots.to_vec();
    // Both clouds are finite, so the solver cannot refuse them; were it to, the shape keeps
    // the independent pairing, which is also a valid one.
    if let Ok(pairs) = optimal_assignment(shape, &drawn) {
        for (slot, &k) in slots.iter_mut().zip(&pairs) {
            *slot = drawn[k];
        }
    }
}

/// Builds batch `step` of the run on `device`.
pub struct Batcher {
    order: Vec<usize>,
    epoch: Option<u64>,
    scratch: Vec<usize>,
}

impl Default for Batcher {
    fn default() -> Self {
        Self::new()
    }
}

impl Batcher {
    /// An empty batcher (epoch orders are computed on demand).
    pub fn new() -> Self {
        Self {
            order: Vec::new(),
            epoch: None,
            scratch: Vec::new(),
        }
    }

    /// The pool indices of the shapes of step `step`.
    pub fn shapes_of(&mut self, config: &TrainConfig, pool: &Pool, step: u64) -> Vec<usize> {
        let len = pool.slots.len();
        (0..config.batch as u64)
            .map(|j| {
                let pos = step * config.batch as u64 + j;
                let epoch = pos / len as u64;
                if self.epoch != Some(epoch) {
                    self.order = epoch_order(config, len, epoch);
                    self.epoch = Some(epoch);
                }
                pool.slots[self.order[(pos % len as u64) as usize]]
            })
            .collect()
    }

    /// Batch `step` (deterministic in (config, step)).
    pub fn batch(
        &mut self,
        config: &TrainConfig,
        pool: &Pool,
        step: u64,
        device: &Device,
    ) -> Batch {
        let ids = self.shapes_of(config, pool, step);
        let mut r = rng(config.seed, Stream::Step, step);
        let (b, p, e) = (ids.len(), config.points, config.encoder_points);
        let d = config.model.latent_dim;
        let mut enc = Vec::with_capacity(b * e * 3);
        let mut x0 = Vec::with_capacity(b * p * 3);
        let mut cats = Vec::with_capacity(b);
        for &id in &ids {
            let (cat, cloud) = &pool.shapes[id];
            cats.push(*cat);
            for i in subset(cloud.len(), e, &mut r, &mut self.scratch) {
                enc.extend(cloud[i]);
            }
            for i in subset(cloud.len(), p, &mut r, &mut self.scratch) {
                x0.extend(cloud[i]);
            }
        }
        let mut noise: Vec<f32> = (0..b * p * 3).map(|_| normal(&mut r)).collect();
        if config.coupling == Coupling::Optimal {
            couple_optimally(&x0, &mut noise, p);
        }
        let t: Vec<f32> = (0..b).map(|_| r.random::<f32>()).collect();
        let latent_noise: Vec<f32> = (0..b * d).map(|_| normal(&mut r)).collect();
        let f3 =
            |v: Vec<f32>, n: usize| Tensor::<3>::from_data(TensorData::new(v, [b, n, 3]), device);
        Batch {
            encoder_points: f3(enc, e),
            x0: f3(x0, p),
            noise: f3(noise, p),
            t: Tensor::from_data(TensorData::new(t, [b, 1]), device),
            latent_noise: Tensor::from_data(TensorData::new(latent_noise, [b, d]), device),
            categories: model::one_hot(&config.model, &cats, device),
        }
    }
}
