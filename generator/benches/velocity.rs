//! One evaluation of the velocity field v_θ(X, t, z) — what the generator computes every tick,
//! `VelocityNet::field` — at M = 2048, 10 000 and 100 000 drones, for the bundled model (paper
//! preset) and the compact preset's half-width network.
//!
//! Two baselines, each with its time over the field's: "one call" is `VelocityNet::forward`
//! on all M points at once, as the field ran before it was computed in tiles of
//! `TILE_POINTS` points (the same below that size); "unfolded" is that one call with every
//! layer written the direct way, (W h + b) ⊙ g + s over the points, as it ran before the gate
//! was folded into the weights (`ConcatSquashLinear::forward`).
//!
//! The ceiling is a plain matrix product through the same backend (burn-flex's gemm) with the
//! same FLOP count, timed in the same process: M×k times k×k with k² equal to the network's
//! multiply-accumulates per point. The ratio says how close the network gets to what this CPU
//! and library can do on its matrix shapes.
//!
//! Run: `cargo bench -p genswarms-generator --bench velocity`

use std::time::Instant;

use burn::tensor::activation::relu;
use burn::tensor::{Tensor, TensorData};
use genswarms_generator::data::Category;
use genswarms_generator::model::layers::time_embedding;
use genswarms_generator::model::{self, GenSwarms, ModelConfig, VelocityNet};
use genswarms_generator::network;

const SIZES: [usize; 3] = [2048, 10_000, 100_000];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn reps(m: usize) -> usize {
    if m >= 100_000 {
        5
    } else if m >= 10_000 {
        15
    } else {
        150
    }
}

fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// The velocity field (CFM, ReLU) with every layer in its direct form.
fn unfolded(net: &VelocityNet, x: Tensor<3>, t: Tensor<2>, z: Tensor<2>) -> Tensor<3> {
    let ctx = Tensor::cat(vec![time_embedding(t), z], 1).unsqueeze_dim::<3>(1);
    let last = net.layers.len() - 1;
    let mut h = x.clone();
    for (i, l) in net.layers.iter().enumerate() {
        h = l.forward_direct(h, ctx.clone());
        if i < last {
            h = relu(h);
        }
    }
    if net.residual { x + h } else { h }
}

fn bench(label: &str, config: &ModelConfig, model: &GenSwarms) {
    let device = model::cpu();
    let macs = config.velocity_macs_per_point();
    let k = ((macs as f64).sqrt().round() as usize).max(1);
    println!("\n{label}: {macs} multiply-adds per drone; ceiling: [M×{k}]·[{k}×{k}] matmul");
    println!(
        "{:>8}  {:>10}  {:>9}  {:>12}  {:>12}  {:>7}  {:>12}  {:>8}  {:>12}  {:>8}",
        "drones",
        "field ms",
        "GFLOP/s",
        "matmul ms",
        "matmul GF/s",
        "ratio",
        "one call ms",
        "speedup",
        "unfolded ms",
        "speedup"
    );
    let z = Tensor::<2>::zeros([1, config.latent_dim], &device);
    for m in SIZES {
        let pts: Vec<f32> = (0..3 * m)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let x = Tensor::<3>::from_data(TensorData::new(pts, [1, m, 3]), &device);
        let t = Tensor::<2>::full([1, 1], 0.5, &device);
        let field = time(reps(m), || {
            let v = model.velocity.field(x.clone(), t.clone(), z.clone());
            std::hint::black_box(v.into_data());
        });
        let one_call = time(reps(m), || {
            let v = model.velocity.forward(x.clone(), t.clone(), z.clone());
            std::hint::black_box(v.into_data());
        });
        let plain = time(reps(m), || {
            let v = unfolded(&model.velocity, x.clone(), t.clone(), z.clone());
            std::hint::black_box(v.into_data());
        });
        let a = Tensor::<2>::ones([m, k], &device);
        let b = Tensor::<2>::ones([k, k], &device);
        let mm = time(reps(m), || {
            std::hint::black_box(a.clone().matmul(b.clone()).into_data());
        });
        let flop = 2.0 * (m * macs) as f64;
        let mm_flop = 2.0 * (m * k * k) as f64;
        let (gf, mm_gf) = (flop / field / 1e9, mm_flop / mm / 1e9);
        println!(
            "{m:>8}  {:>10.2}  {gf:>9.1}  {:>12.2}  {mm_gf:>12.1}  {:>6.0}%  {:>12.2}  {:>7.2}×  {:>12.2}  {:>7.2}×",
            field * 1e3,
            mm * 1e3,
            100.0 * gf / mm_gf,
            one_call * 1e3,
            one_call / field,
            plain * 1e3,
            plain / field
        );
    }
}

fn main() {
    let (config, model) = network::load_model(None).expect("the bundled model loads");
    bench("bundled model (paper preset)", &config, &model);
    let compact = ModelConfig::compact(Category::ALL.to_vec());
    let device = model::cpu();
    bench(
        "compact preset",
        &compact,
        &GenSwarms::new(&compact, &device),
    );
}
