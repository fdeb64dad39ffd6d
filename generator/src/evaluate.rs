//! `generator evaluate`: the model's shape quality on the procedural test split, against an
//! oracle (docs/method.md §8.1–8.3).
//!
//! For each category, n samples are drawn (w ~ N(0, I), z = F_α(w | c), X_T ~ N(0, I) with
//! M points, open-loop Euler over K steps on the paper grid) and compared with the first n
//! test shapes: COV and MMD on squared Chamfer distances at the quality scale (shape_bbox,
//! ×100). The oracle is n training-split shapes against the same references: what a perfect
//! generator of the training distribution would score with the same number of samples.
//!
//! With [`Latents::Encoded`] the samples use the encoder's z of the oracle's own shapes instead
//! of prior draws: the decoder's quality under a perfect prior. Against the oracle it tells
//! whether the prior (few modes drawn) or the decoder (blurred shapes) holds the model back.
//!
//! Every category also reports how much the encoder's latent says about its shapes
//! ([`LatentInformation`]): a decoder trained on latents that carry little about a category
//! can only draw that category's average, blurred shape.

use std::borrow::Cow;
use std::path::Path;

use burn::tensor::{Tensor, TensorData};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::Serialize;

use genswarms_common::metrics::quality::{Cloud, Quality, quality, quality_cloud};

use crate::data::{self, Category, ScaleMode, Selection, Split, gallery};
use crate::model::{self, GenSwarms, ModelConfig};

/// Where the samples' latents come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Latents {
    /// w ~ N(0, I), z = F_α(w | c): what a show does.
    #[default]
    Prior,
    /// z = the encoder's mean for each oracle shape: the decoder under a perfect prior.
    Encoded,
}

impl Latents {
    /// Where the latents came from, for titles (none for the prior, the normal case).
    fn source(self) -> Option<&'static str> {
        match self {
            Latents::Prior => None,
            Latents::Encoded => Some("the encoder's z of the oracle's training shapes"),
        }
    }
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvaluateOptions {
    /// Where the latents come from.
    pub latents: Latents,
    /// Categories (each must be served by the model).
    pub categories: Vec<Category>,
    /// Samples (and references, and oracle shapes) per category.
    pub samples: usize,
    /// Samples for airplane (the paper's 607).
    pub airplane_samples: usize,
    /// Points per sample (drones).
    pub points: usize,
    /// Euler steps.
    pub steps: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Also compute 1-NNA (three more CD matrices).
    pub nna: bool,
    /// Points of each oracle shape the encoder sees with [`Latents::Encoded`] (`None`: all of
    /// them). The max-pool's features grow with the points pooled, so the training run's
    /// `encoder_points` gives the encoder the view it was trained on.
    pub encoder_points: Option<usize>,
    /// Show progress bars.
    pub progress: bool,
}

/// One category's result.
#[derive(Debug, Clone, Serialize)]
pub struct CategoryResult {
    /// Category name.
    pub category: String,
    /// Samples = references = oracle shapes.
    pub n: usize,
    /// The model's quality.
    pub model: Quality,
    /// The oracle's quality.
    pub oracle: Quality,
    /// COV / oracle COV (goal ≥ 0.9).
    pub cov_ratio: f64,
    /// MMD / oracle MMD (goal ≤ 1.25).
    pub mmd_ratio: f64,
    /// Both goals met.
    pub pass: bool,
    /// Sampling wall time (s).
    pub sample_s: f64,
    /// What the encoder's latent carries about the oracle's shapes.
    pub latent: LatentInformation,
}

/// How much the encoder's posterior q(z | X) = N(μ, σ²) tells shapes of one category apart,
/// treating each latent dimension as a Gaussian channel: the spread of the posterior means
/// across shapes is the signal, the posterior's own variance the noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatentInformation {
    /// Σ_d ½ ln(1 + SNR_d) with SNR_d = Var_shapes(μ_d) / mean_shapes(σ²_d), in nats. The
    /// spread is estimated from the shapes given, so compare figures over equal counts.
    pub nats: f64,
    /// Dimensions with SNR_d > 1: where shapes differ by more than the posterior's noise.
    pub active_dims: usize,
}

impl LatentInformation {
    /// From the posterior means and log-variances of n shapes (row-major n × `dim`).
    pub fn of(means: &[f32], log_vars: &[f32], dim: usize) -> Self {
        let n = means.len() / dim.max(1);
        let mut nats = 0.0;
        let mut active_dims = 0;
        for d in 0..dim {
            let mu: Vec<f64> = (0..n).map(|i| f64::from(means[i * dim + d])).collect();
            let mean = mu.iter().sum::<f64>() / n as f64;
            let signal = mu.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / n as f64;
            let noise = (0..n)
                .map(|i| f64::from(log_vars[i * dim + d]).exp())
                .sum::<f64>()
                / n as f64;
            let snr = signal / noise.max(1e-30);
            nats += 0.5 * snr.ln_1p();
            active_dims += usize::from(snr > 1.0);
        }
        Self { nats, active_dims }
    }
}

/// Shapes per network call, for the samples and for the encoder alike.
const BATCH: usize = 8;

/// The encoder's posterior N(μ, σ²) for each of n shapes, row-major n × `dim`.
struct Posteriors {
    means: Vec<f32>,
    log_vars: Vec<f32>,
    dim: usize,
}

impl Posteriors {
    /// The encoder over `shapes`, [`BATCH`] shapes a call.
    fn of(model: &GenSwarms, shapes: &[Vec<[f32; 3]>]) -> Self {
        let device = model::cpu();
        let floats = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32");
        let mut p = Self {
            means: Vec::new(),
            log_vars: Vec::new(),
            dim: 0,
        };
        for batch in shapes.chunks(BATCH) {
            let clouds: Vec<&[[f32; 3]]> = batch.iter().map(Vec::as_slice).collect();
            let (mu, log_var) = model
                .encoder
                .forward(model::clouds_tensor(&clouds, &device));
            p.dim = mu.dims()[1];
            p.means.extend(floats(mu));
            p.log_vars.extend(floats(log_var));
        }
        p
    }

    /// The means of shapes `range` as a tensor (range.len() × dim).
    fn means_of(&self, range: std::ops::Range<usize>) -> Tensor<2> {
        let rows = self.means[range.start * self.dim..range.end * self.dim].to_vec();
        Tensor::from_data(
            TensorData::new(rows, [range.len(), self.dim]),
            &model::cpu(),
        )
    }
}

/// Evaluates `model` as `options` says; writes `evaluation.json`, `evaluation.md` and one
/// gallery per category into `out`.
pub fn evaluate(
    model: &GenSwarms,
    config: &ModelConfig,
    options: &EvaluateOptions,
    out: &Path,
) -> crate::Result<Vec<CategoryResult>> {
    if let (Latents::Prior, Some(k)) = (options.latents, options.encoder_points) {
        return Err(genswarms_common::Error::Config {
            field: "--encoder-points",
            value: k.to_string(),
            expected: "only with --latents encoded (prior samples use no encoder)",
        }
        .into());
    }
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let threads = genswarms_common::threads::per_core();
    let mut results = Vec::new();
    for &category in &options.categories {
        if config.category_index(category).is_none() {
            return Err(genswarms_common::Error::Config {
                field: "--categories",
                value: category.name().into(),
                expected: "categories the model serves",
            }
            .into());
        }
        let n = if category == Category::Airplane {
            options.airplane_samples
        } else {
            options.samples
        };
        let bar =
            genswarms_common::progress::bar(options.progress, n as u64, category.name(), "samples");
        let mut rng = ChaCha8Rng::seed_from_u64(
            options.seed ^ (config.category_index(category).unwrap_or(0) as u64) << 32,
        );
        let set = |split| Selection {
            category,
            split,
            first: 0,
            count: n,
            seed: data::DATA_SEED,
            mode: ScaleMode::ShapeUnit,
        };
        let refs = data::shapes(&set(Split::Test), threads, &|_| {});
        let oracle = data::shapes(&set(Split::Train), threads, &|_| {});
        let views = encoder_views(&oracle, options.encoder_points, options.seed);
        let posteriors = Posteriors::of(model, &views);
        let t0 = std::time::Instant::now();
        let spec = model::SampleSpec {
            category,
            count: n,
            points: options.points,
            steps: options.steps,
            batch: BATCH,
        };
        let progress = |d: usize| bar.set_position(d as u64);
        let generated = match options.latents {
            Latents::Prior => model::sample_clouds(model, config, spec, &mut rng, &progress),
            Latents::Encoded => reconstructions(model, &posteriors, spec, &mut rng, &progress),
        };
        let sample_s = t0.elapsed().as_secs_f64();
        let latent = LatentInformation::of(&posteriors.means, &posteriors.log_vars, posteriors.dim);
        bar.set_message("distances");
        let q =
            |v: &[Vec<[f32; 3]>]| -> Vec<Cloud> { v.iter().map(|c| quality_cloud(c)).collect() };
        let (g, r, o) = (q(&generated), q(&refs), q(&oracle));
        let model_q = quality(&g, &r, options.nna, threads);
        let oracle_q = quality(&o, &r, options.nna, threads);
        bar.finish_and_clear();
        let cov_ratio = model_q.cov / oracle_q.cov.max(1e-12);
        let mmd_ratio = model_q.mmd / oracle_q.mmd.max(1e-12);
        let panels: Vec<gallery::Panel<'_>> = generated
            .iter()
            .take(12)
            .enumerate()
            .map(|(i, c)| gallery::Panel {
                title: format!("{} sample {i}", category.name()),
                points: c,
            })
            .collect();
        let png = out.join(format!("samples-{}.png", category.name()));
        gallery::render(
            &png,
            &format!(
                "{}: model samples{} ({} points, {} Euler steps)",
                category.name(),
                options
                    .latents
                    .source()
                    .map_or_else(String::new, |s| format!(" from {s}")),
                options.points,
                options.steps
            ),
            &panels,
            6,
        )
        .map_err(|e| io(&png, e))?;
        let r = CategoryResult {
            category: category.name().into(),
            n,
            cov_ratio,
            mmd_ratio,
            pass: cov_ratio >= 0.9 && mmd_ratio <= 1.25,
            model: model_q,
            oracle: oracle_q,
            sample_s,
            latent,
        };
        log::info!(
            "{}: COV {:.3} (oracle {:.3}), MMD {:.2} (oracle {:.2}); z carries {:.1} nats in {} \
             dimensions",
            r.category,
            r.model.cov,
            r.oracle.cov,
            r.model.mmd,
            r.oracle.mmd,
            r.latent.nats,
            r.latent.active_dims
        );
        results.push(r);
    }
    let json = serde_json::to_string_pretty(&results).expect("results serialise");
    let p = out.join("evaluation.json");
    std::fs::write(&p, json).map_err(|e| io(&p, e))?;
    let p = out.join("evaluation.md");
    std::fs::write(&p, table(&results, options)).map_err(|e| io(&p, e))?;
    Ok(results)
}

/// What the encoder sees of each shape: a seeded subset of `points` points, or all of them.
/// Its own stream, so the samples' X_T draws do not depend on it.
fn encoder_views(
    shapes: &[Vec<[f32; 3]>],
    points: Option<usize>,
    seed: u64,
) -> Cow<'_, [Vec<[f32; 3]>]> {
    let Some(k) = points else {
        return Cow::Borrowed(shapes);
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x454e_434f_4445_5200);
    Cow::Owned(
        shapes
            .iter()
            .map(|c| crate::train::data::subsample(c, k, &mut rng))
            .collect(),
    )
}

/// Samples whose latents are the encoder's means of `posteriors` (X_T and the sampler as in
/// [`model::sample_clouds`]).
fn reconstructions(
    model: &GenSwarms,
    posteriors: &Posteriors,
    spec: model::SampleSpec,
    rng: &mut ChaCha8Rng,
    progress: &dyn Fn(usize),
) -> Vec<Vec<[f32; 3]>> {
    let spec = model::SampleSpec {
        count: posteriors.means.len() / posteriors.dim.max(1),
        ..spec
    };
    model::sample_batches(model, spec, rng, progress, |range, _| {
        posteriors.means_of(range)
    })
}

/// The results as a Markdown table.
pub fn table(results: &[CategoryResult], options: &EvaluateOptions) -> String {
    let mut s = format!(
        "Shape quality on the procedural test split ({} points, {} Euler steps, seed {}{}; \
         CD at shape_bbox ×100). Goals: COV ≥ 0.9 × oracle, MMD ≤ 1.25 × oracle.\n\n",
        options.points,
        options.steps,
        options.seed,
        options
            .latents
            .source()
            .map_or_else(String::new, |s| format!("; latents: {s}"))
            + &match (options.latents, options.encoder_points) {
                (Latents::Encoded, Some(k)) => format!(", {k} points each"),
                _ => String::new(),
            }
    );
    s.push_str(
        "| category | n | COV | oracle COV | COV ratio | MMD | oracle MMD | MMD ratio | goals \
         | z nats | z dims |\n",
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|\n");
    for r in results {
        s.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.1} | {} |\n",
            r.category,
            r.n,
            r.model.cov,
            r.oracle.cov,
            r.cov_ratio,
            r.model.mmd,
            r.oracle.mmd,
            r.mmd_ratio,
            if r.pass { "met" } else { "missed" },
            r.latent.nats,
            r.latent.active_dims
        ));
    }
    s.push_str(
        "\nz nats: what the encoder's latent tells the oracle's shapes apart by, Σ_d ½ ln(1 + \
         SNR_d) with SNR_d the spread of the posterior means across shapes over the posterior \
         variance, over the n oracle shapes (the spread is estimated from them, so compare \
         figures at equal n); z dims: the dimensions with SNR_d > 1.\n",
    );
    s
}

fn io(path: &Path, e: impl std::fmt::Display) -> crate::Error {
    crate::Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::LatentInformation;

    #[test]
    fn latent_information_is_the_gaussian_channel_capacity_per_dimension() {
        // Two shapes, two dimensions. Dimension 0: means ±1 (variance 1) under posterior
        // variances 1 and 0.25 (mean 0.625), SNR 1.6; dimension 1: equal means, SNR 0.
        let means = [1.0, 3.0, -1.0, 3.0];
        let log_vars = [0.0, 0.0, 0.25f32.ln(), 0.0];
        let info = LatentInformation::of(&means, &log_vars, 2);
        assert!((info.nats - 0.5 * 2.6f64.ln()).abs() < 1e-6, "{info:?}");
        assert_eq!(info.active_dims, 1);
        // Posterior noise as wide as the means' spread: SNR 1 is not "active".
        let info = LatentInformation::of(&means, &[0.0; 4], 2);
        assert!((info.nats - 0.5 * 2f64.ln()).abs() < 1e-6, "{info:?}");
        assert_eq!(info.active_dims, 0);
    }
}
