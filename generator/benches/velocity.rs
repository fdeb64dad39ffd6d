//! One evaluation of the velocity field v_θ(X, t, z) — what the generator computes every tick,
//! `model::kernel::FieldKernel::field` — at M = 2048, 10 000 and 100 000 drones, for the
//! bundled model (paper preset) and the compact preset's half-width network.
//!
//! Three baselines, each with its time over the field's: "burn field" is
//! `VelocityNet::field`, the same tiles and folded layers through burn's tensors, as the
//! generator ran before the kernel; "one call" is `VelocityNet::forward` on all M points at
//! once, as the field ran before it was computed in tiles of `TILE_POINTS` points (the same
//! below that size); "unfolded" is that one call with every layer written the direct way,
//! (W h + b) ⊙ g + s over the points, as it ran before the gate was folded into the weights
//! (`ConcatSquashLinear::forward`).
//!
//! The ceiling is a plain matrix product on the same kernel (`gemm`, through
//! `kernel::matmul_add`) with the same FLOP count, timed in the same process: M×k times k×k
//! with k² equal to the network's multiply-accumulates per point. The ratio says how close the
//! network gets to what this CPU and library can do on its matrix shapes.
//!
//! Run: `cargo bench -p genswarms-generator --bench velocity` (`-- --sizes 2048,10000` for
//! other sizes; `-- --field-only` times the bundled model's field alone, one line per size,
//! for `scripts/bench-vs-pytorch.py`, which runs it between its PyTorch timings).

use std::time::Instant;

use burn::tensor::activation::relu;
use burn::tensor::{Tensor, TensorData};
use genswarms_generator::data::Category;
use genswarms_generator::model::kernel::{FieldKernel, matmul_add};
use genswarms_generator::model::layers::time_embedding;
use genswarms_generator::model::{self, GenSwarms, ModelConfig, VelocityNet};
use genswarms_generator::network;

const SIZES: [usize; 3] = [2048, 10_000, 100_000];

/// `--sizes A,B,…` (default [`SIZES`]) and `--field-only`; cargo's own `--bench` is ignored.
struct Options {
    sizes: Vec<usize>,
    field_only: bool,
}

fn options() -> Options {
    let mut o = Options {
        sizes: SIZES.to_vec(),
        field_only: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--field-only" => o.field_only = true,
            "--sizes" => {
                let list = args.next().unwrap_or_default();
                o.sizes = list
                    .split(',')
                    .map(|s| match s.trim().parse::<usize>() {
                        Ok(m) if m > 0 => m,
                        _ => {
                            eprintln!("--sizes takes drone counts like 2048,10000, not {list:?}");
                            std::process::exit(2);
                        }
                    })
                    .collect();
            }
            _ => {}
        }
    }
    o
}

fn bench_points(m: usize) -> Vec<f32> {
    (0..3 * m)
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    genswarms_common::stats::median(&mut v)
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

fn bench(label: &str, config: &ModelConfig, model: &GenSwarms, sizes: &[usize]) {
    let device = model::cpu();
    let macs = config.velocity_macs_per_point();
    let k = ((macs as f64).sqrt().round() as usize).max(1);
    println!("\n{label}: {macs} multiply-adds per drone; ceiling: [M×{k}]·[{k}×{k}] matmul");
    println!(
        "{:>8}  {:>9}  {:>8}  {:>9}  {:>10}  {:>6}  {:>13}  {:>7}  {:>11}  {:>7}  {:>11}  {:>7}",
        "drones",
        "field ms",
        "GFLOP/s",
        "matmul ms",
        "matmul GF/s",
        "ratio",
        "burn field ms",
        "speedup",
        "one call ms",
        "speedup",
        "unfolded ms",
        "speedup"
    );
    let zeros = vec![0.0f32; config.latent_dim];
    let z = Tensor::<2>::zeros([1, config.latent_dim], &device);
    let mut kernel = FieldKernel::new(&model.velocity).expect("a CFM model");
    let threads = genswarms_common::threads::per_core();
    let mut out = Vec::new();
    for &m in sizes {
        let pts = bench_points(m);
        let x = Tensor::<3>::from_data(TensorData::new(pts.clone(), [1, m, 3]), &device);
        let t = Tensor::<2>::full([1, 1], 0.5, &device);
        let field = time(reps(m), || {
            kernel.field(&pts, 0.5, &zeros, &mut out);
            std::hint::black_box(&out);
        });
        let burn_field = time(reps(m), || {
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
        let (a, b) = (vec![1.0f32; m * k], vec![1.0f32 / k as f32; k * k]);
        let mut c = vec![0.0f32; m * k];
        let mm = time(reps(m), || {
            matmul_add(&mut c, &a, &b, m, k, k, threads);
            std::hint::black_box(&c);
        });
        let flop = 2.0 * (m * macs) as f64;
        let mm_flop = 2.0 * (m * k * k) as f64;
        let (gf, mm_gf) = (flop / field / 1e9, mm_flop / mm / 1e9);
        println!(
            "{m:>8}  {:>9.2}  {gf:>8.1}  {:>9.2}  {mm_gf:>10.1}  {:>5.0}%  {:>13.2}  {:>6.2}×  {:>11.2}  {:>6.2}×  {:>11.2}  {:>6.2}×",
            field * 1e3,
            mm * 1e3,
            100.0 * gf / mm_gf,
            burn_field * 1e3,
            burn_field / field,
            one_call * 1e3,
            one_call / field,
            plain * 1e3,
            plain / field
        );
    }
}

/// The bundled model's field alone: `field M ms` per size (median of the usual repetitions).
fn field_only(config: &ModelConfig, model: &GenSwarms, sizes: &[usize]) {
    let z = vec![0.0f32; config.latent_dim];
    let mut kernel = FieldKernel::new(&model.velocity).expect("a CFM model");
    let mut out = Vec::new();
    for &m in sizes {
        let pts = bench_points(m);
        let field = time(reps(m), || {
            kernel.field(&pts, 0.5, &z, &mut out);
            std::hint::black_box(&out);
        });
        println!("field {m} {:.3} ms", field * 1e3);
    }
}

fn main() {
    let options = options();
    let (config, model) = network::load_model(None).expect("the bundled model loads");
    if options.field_only {
        field_only(&config, &model, &options.sizes);
        return;
    }
    bench(
        "bundled model (paper preset)",
        &config,
        &model,
        &options.sizes,
    );
    let compact = ModelConfig::compact(Category::ALL.to_vec());
    let device = model::cpu();
    bench(
        "compact preset",
        &compact,
        &GenSwarms::new(&compact, &device),
        &options.sizes,
    );
}
