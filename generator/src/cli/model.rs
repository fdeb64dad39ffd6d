//! `generator train`, `export-model`, `curves` and `evaluate`: the generative model's
//! training, its model folder, its curves and its shape quality.

use std::path::PathBuf;

use genswarms_common::cli::{EXIT_FAILED, EXIT_OK};
use genswarms_generator::data::Category;
use genswarms_generator::{model, network};

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Run directory
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Continue the run in --out (its train.toml wins; --steps, when given, changes its length)
    #[arg(long)]
    pub resume: bool,
    /// Categories the model serves (comma-separated) [default: all five]. With --init, the
    /// model keeps the --init model's categories and the run trains on these only, a subset
    /// of them (e.g. --init models/default --categories car continues the bundled model on
    /// cars)
    #[arg(long, value_enum, value_delimiter = ',')]
    pub categories: Vec<Category>,
    /// Architecture preset: paper (docs/method.md §2, the bundled model's) or compact (half-width
    /// per-point networks, 2.7× faster steps) [default: paper; with --init, the --init model's].
    /// With --init, a compact model grows into the paper's wider per-point networks, computing
    /// the same function at the start (e.g. --init models/steps-31k --preset paper)
    #[arg(long, value_parser = ["paper", "compact"], conflicts_with = "resume")]
    pub preset: Option<String>,
    /// What to learn: cfm (the Gen-Swarms model) or diffusion (DPM's DDPM, the Diffusion
    /// baseline of docs/method.md §7.1)
    #[arg(long, value_enum, default_value = "cfm")]
    pub objective: model::Objective,
    /// Total steps of the run (the LR schedule is rescaled to it) [default: 6000, or the
    /// resumed run's own length]
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,
    /// Shapes per step
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Points per shape in the CFM loss
    #[arg(long, default_value_t = 512)]
    pub points: usize,
    /// Points per shape the encoder sees
    #[arg(long, default_value_t = 512)]
    pub encoder_points: usize,
    /// Adam learning rate until the decay (reference 2e-3). A lower one suits a warm start
    /// (--init): a fresh Adam moves every weight by about the LR at first
    #[arg(long, default_value_t = 2e-3)]
    pub lr: f64,
    /// Learning rate at the end of the run, reached by a linear decay from --lr (reference
    /// 1e-4). Below --lr on a warm start, it anneals the weights instead of leaving them to
    /// wander at a constant LR, e.g. --lr 1e-4 --lr-final 1e-5 --decay-start 0
    #[arg(long, value_name = "LR", default_value_t = 1e-4)]
    pub lr_final: f64,
    /// Fraction of the run at constant --lr before the linear decay to --lr-final begins
    /// (reference 0.5: 200k of 400k steps; 0 decays from the first step)
    #[arg(long, value_name = "FRACTION", default_value_t = 0.5)]
    pub decay_start: f64,
    /// Weight λ of the prior terms (−entropy − log p(z)) in the loss; the paper's code uses
    /// 0.001. Smaller lets the latent carry more of each shape
    #[arg(long, default_value_t = model::PRIOR_WEIGHT)]
    pub prior_weight: f32,
    /// Training shapes per category
    #[arg(long, default_value_t = 2000)]
    pub train_shapes: usize,
    /// Seed (initialisation, batches, noise)
    #[arg(long, default_value_t = 2020)]
    pub seed: u64,
    /// Steps between checkpoints
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: u64,
    /// Steps between validations
    #[arg(long, default_value_t = 500)]
    pub validate_every: u64,
    /// Validation shapes per category
    #[arg(long, default_value_t = 16)]
    pub val_shapes: usize,
    /// Start from the weights of this model folder (an export, or models/default) instead of
    /// a fresh initialisation: a warm start that continues a model in a new run. The folder's
    /// model.toml sets the architecture (--preset can widen it) and categories; Adam and the
    /// LR schedule start afresh
    #[arg(long, value_name = "DIR", conflicts_with_all = ["resume", "objective"])]
    pub init: Option<PathBuf>,
    /// Normalise the encoder by the --init model's running statistics, as at inference,
    /// instead of each batch's own (gamma and beta still train). For a warm start whose
    /// batches mix categories differently from the init model's training, e.g. --categories
    /// car: batch statistics would move every latent at the first step. Needs --init
    #[arg(long, requires = "init")]
    pub freeze_encoder_norm: bool,
    /// Visit each shape of these categories this many times an epoch (comma-separated
    /// CATEGORY=N, N ≥ 1; the others once), to spend more of the steps on the categories that
    /// lag, e.g. car=3,table=2. With --init, add --freeze-encoder-norm so that the new mix does
    /// not move the encoder's batch statistics
    #[arg(long, value_name = "CATEGORY=N", value_delimiter = ',', value_parser = parse_category_weight)]
    pub category_weights: Vec<(Category, u32)>,
    /// Which noise point starts each shape point's CFM path: independent (docs/method.md §4.1)
    /// or optimal (each shape's noise reordered by the exact assignment of least total squared
    /// distance, mini-batch optimal transport, so that the paths of a shape barely cross)
    #[arg(
        long,
        value_enum,
        default_value = "independent",
        conflicts_with = "resume"
    )]
    pub coupling: genswarms_generator::train::Coupling,
    /// Stop after this many steps of this invocation (resume later)
    #[arg(long, value_name = "N")]
    pub stop_after: Option<u64>,
    /// After training, export the model folder (model.toml + model.safetensors) here, as
    /// `generator export-model` does
    #[arg(long = "export-model", alias = "export", value_name = "DIR")]
    pub export: Option<PathBuf>,
    /// Export the weights in half precision
    #[arg(long)]
    pub half: bool,
    /// Print the summary as JSON
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct EvaluateArgs {
    /// Model folder (default: the bundled model)
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// Categories (default: all the model serves)
    #[arg(long, value_enum, value_delimiter = ',')]
    pub categories: Vec<Category>,
    /// Samples per category (= references = oracle shapes)
    #[arg(long, default_value_t = 128)]
    pub samples: usize,
    /// Samples for airplane (the paper's 607, the whole test split)
    #[arg(long, default_value_t = 607)]
    pub airplane_samples: usize,
    /// Points (drones) per sample
    #[arg(long, default_value_t = 2048)]
    pub points: usize,
    /// Euler steps K
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Seed of the draws
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also compute 1-NNA
    #[arg(long)]
    pub nna: bool,
    /// Where the latents come from: prior (w ~ N(0, I) through the flow, as a show does) or
    /// encoded (the encoder's z of the oracle's training shapes: the decoder's quality under a
    /// perfect prior, to tell whether the prior or the decoder limits the model)
    #[arg(long, value_enum, default_value = "prior")]
    pub latents: genswarms_generator::evaluate::Latents,
    /// With --latents encoded: the points of each shape the encoder sees (default: all). Its
    /// max-pool's features grow with the points pooled, so give it the training run's
    /// encoder_points (train.toml) to see the decoder under the encoder it was trained with
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub encoder_points: Option<u64>,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/evaluate")]
    pub out: PathBuf,
    /// Print the results as JSON
    #[arg(long)]
    pub json: bool,
}

pub fn run_evaluate(a: EvaluateArgs) -> anyhow::Result<u8> {
    use genswarms_generator::evaluate;
    let (config, trained) = network::load_model(a.model.as_deref())?;
    let categories = if a.categories.is_empty() {
        config.categories.clone()
    } else {
        a.categories
    };
    let options = evaluate::EvaluateOptions {
        latents: a.latents,
        categories,
        samples: a.samples,
        airplane_samples: a.airplane_samples,
        points: a.points,
        steps: a.steps,
        seed: a.seed,
        nna: a.nna,
        encoder_points: a.encoder_points.map(|k| k as usize),
        progress: !a.json,
    };
    let results = evaluate::evaluate(&trained, &config, &options, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        print!("{}", evaluate::table(&results, &options));
        println!("\nwritten to {}", a.out.display());
    }
    Ok(if results.iter().all(|r| r.pass) {
        EXIT_OK
    } else {
        EXIT_FAILED
    })
}

/// One `CATEGORY=N` of `--category-weights`.
fn parse_category_weight(s: &str) -> Result<(Category, u32), String> {
    use clap::ValueEnum;
    let (name, n) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?} is not CATEGORY=N (e.g. car=3)"))?;
    let category = Category::from_str(name.trim(), true)?;
    let n = n
        .trim()
        .parse()
        .map_err(|e| format!("{s:?}: the weight must be a whole number: {e}"))?;
    Ok((category, n))
}

/// `categories`, or all of them when none were named.
fn categories_or_all(categories: &[Category]) -> Vec<Category> {
    if categories.is_empty() {
        Category::ALL.to_vec()
    } else {
        categories.to_vec()
    }
}

pub fn run_train(a: TrainArgs) -> anyhow::Result<u8> {
    use genswarms_generator::train;
    let (model_config, init) = match &a.init {
        Some(dir) => {
            let grow_to = a.preset.as_deref().map(|p| {
                model::ModelConfig::preset(p, Vec::new()).expect("clap checked the preset")
            });
            let (config, init) = train::warm_start(dir, grow_to.as_ref())
                .map_err(genswarms_generator::Error::from)?;
            (config, Some(init))
        }
        None => {
            let preset = a.preset.as_deref().unwrap_or("paper");
            let config = model::ModelConfig {
                objective: a.objective,
                ..model::ModelConfig::preset(preset, categories_or_all(&a.categories))
                    .expect("clap checked the preset")
            };
            (config, None)
        }
    };
    let fresh = train::TrainConfig::new(model_config);
    let config = train::TrainConfig {
        seed: a.seed,
        steps: a.steps.unwrap_or(fresh.steps),
        batch: a.batch,
        points: a.points,
        encoder_points: a.encoder_points,
        lr: a.lr,
        lr_final: a.lr_final,
        decay_start: a.decay_start,
        prior_weight: a.prior_weight,
        train_shapes: a.train_shapes,
        checkpoint_every: a.checkpoint_every,
        validate_every: a.validate_every,
        val_shapes: a.val_shapes,
        train_categories: (a.init.is_some() && !a.categories.is_empty())
            .then(|| a.categories.clone()),
        freeze_encoder_norm: a.freeze_encoder_norm,
        category_weights: a.category_weights.into_iter().collect(),
        coupling: a.coupling,
        init,
        ..fresh
    };
    let options = train::TrainOptions {
        dir: a.out.clone(),
        resume: a.resume,
        new_length: a.steps,
        stop_after: a.stop_after,
        progress: !a.json,
    };
    let summary = train::train(config, &options).map_err(genswarms_generator::Error::from)?;
    if let Some(dir) = &a.export {
        let (config, trained, _) =
            train::load_model(&a.out, &model::cpu()).map_err(genswarms_generator::Error::from)?;
        model::weights::save_dir(dir, &config.model, &trained, a.half)
            .map_err(genswarms_generator::Error::from)?;
        if !a.json {
            println!("exported {}", dir.display());
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "step {}/{} ({} this run, median {:.0} ms/step, {:.0} points/s); loss {:.4}, cfm {:.4}{}",
            summary.step,
            summary.steps,
            summary.ran,
            summary.median_step_ms,
            summary.points_per_s,
            summary.last.total,
            summary.last.cfm,
            if summary.interrupted {
                "; interrupted, resume with --resume"
            } else {
                ""
            }
        );
    }
    Ok(if summary.interrupted {
        EXIT_FAILED
    } else {
        EXIT_OK
    })
}

/// The flags of `generator export-model`.
#[derive(Debug, clap::Args)]
pub struct ExportModelArgs {
    /// Training run directory
    #[arg(long, value_name = "DIR")]
    pub run: PathBuf,
    /// Model folder to write
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Store the weights in half precision (half the size)
    #[arg(long)]
    pub half: bool,
}

/// Runs `generator export-model`.
pub fn run_export_model(a: ExportModelArgs) -> anyhow::Result<u8> {
    use genswarms_generator::train;
    let (config, trained, step) =
        train::load_model(&a.run, &model::cpu()).map_err(genswarms_generator::Error::from)?;
    model::weights::save_dir(&a.out, &config.model, &trained, a.half)
        .map_err(genswarms_generator::Error::from)?;
    println!(
        "exported step {step} of {} to {}",
        a.run.display(),
        a.out.display()
    );
    Ok(EXIT_OK)
}

/// The flags of `generator curves`.
#[derive(Debug, clap::Args)]
pub struct CurvesArgs {
    /// Training run directory
    #[arg(long, value_name = "DIR")]
    pub run: PathBuf,
}

/// Runs `generator curves`.
pub fn run_curves(a: CurvesArgs) -> anyhow::Result<u8> {
    let csv = a.run.join("val.csv");
    let text = std::fs::read_to_string(&csv).map_err(|e| genswarms_generator::Error::Output {
        path: csv.clone(),
        message: e.to_string(),
    })?;
    let png = a.run.join("curves.png");
    genswarms_generator::train::curves::draw(&text, &png).map_err(|e| {
        genswarms_generator::Error::Output {
            path: png.clone(),
            message: e.to_string(),
        }
    })?;
    println!("{}", png.display());
    Ok(EXIT_OK)
}
