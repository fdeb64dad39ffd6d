//! `generator`: the velocity-field node of a genswarms show, and the show launcher.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_generator::data::{self, Category, DATA_SEED, ScaleMode, Selection, Split};
use genswarms_generator::{model, network, node, show};

/// genswarms turns a target into a safe, smooth drone show: a conditional flow-matching field
/// drives the drones from a random cloud to the shape, tick by tick, through three processes
/// (generator, navigator, monitor) that share the swarm state over iceoryx2.
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP)]
struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run a whole show: monitor, navigator and generator as child processes, then a summary.
    ///
    /// Outputs go to --out: show.mcap (open it in Foxglove), show.toml (the resolved config),
    /// monitor.json and navigator.json (the processes' summaries).
    Show {
        #[command(flatten)]
        config: ConfigArgs,
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "out/show")]
        out: PathBuf,
        /// Print the summary as JSON instead of text
        #[arg(long)]
        json: bool,
        /// iceoryx2 root directory (default: iceoryx2's own)
        #[arg(long, value_name = "DIR")]
        ipc_root: Option<PathBuf>,
    },
    /// Write a procedural dataset split as float32 .npy [K, 2048, 3], optionally with a gallery.
    ///
    /// Shapes are fixed by (category, split, index, seed): the same command gives the same file
    /// on every machine. Splits: val has 405 shapes, test 607; train is unbounded (--count).
    Dataset(DatasetArgs),
    /// Import real shapes as float32 .npy [K, 2048, 3]: meshes (OBJ, PLY, STL), PointFlow's
    /// per-shape .npy folders, or DPM's shapenet.hdf5 (with the `hdf5` build feature).
    Import(ImportArgs),
    /// Train the Gen-Swarms model (method-spec §4) in a resumable run directory.
    ///
    /// The run directory holds train.toml, manifest.json, checkpoint/ (weights, Adam state,
    /// step), log.csv (every step), val.csv (every --validate-every steps: val loss, MMD and
    /// COV per category) and galleries/. Ctrl-C checkpoints and stops; --resume continues
    /// exactly where the run stopped. --export writes the model folder that `show --model`
    /// and the bundled default use.
    Train(TrainArgs),
    /// Measure the model's shape quality (COV, MMD) on the procedural test split against an
    /// oracle of training shapes; writes evaluation.md, evaluation.json and galleries.
    ///
    /// Each category also gets the nats its shapes' latents carry (z nats, z dims): how well
    /// the encoder tells that category's shapes apart. A decoder trained on latents that carry
    /// little can only draw the category's average shape, blurred.
    Evaluate(EvaluateArgs),
    /// Reproduce the paper's Table 1 (Diffusion, CFM, CFM+ORCA, Gen-Swarms) or Table 2
    /// (Gen-Swarms at 5–100 steps) through the real three-process pipeline.
    ///
    /// Every sample is one episode of each method, seeded from --seed and its number, so all
    /// methods start sample e from the same X_T. Episodes fly in parts of --part-size; an
    /// interrupted evaluation resumes at its first unfinished part. Writes one MCAP per method,
    /// report-table1/ or report-table2/ (the monitor's report.md, report.json and figures,
    /// against the first --samples shapes of the procedural test split), table1.md/json or
    /// table2.md/json, galleries of final shapes and, for Table 1, evolution.png (every
    /// category, X_T to shape). Both tables may share one --out (they share the 100-step
    /// Gen-Swarms run). This is the pipeline's comparison; `generator evaluate` measures the
    /// model alone.
    Eval(EvalArgs),
    /// Re-render every generated table block of a results document (e.g. docs/results.md)
    /// from the JSON `generator eval --doc` stored next to it, without running anything.
    Results {
        /// The document
        #[arg(long, value_name = "FILE", default_value = "docs/results.md")]
        doc: PathBuf,
    },
    /// Draw a run's curves.png (validation loss and MMD per category against the step) from
    /// its val.csv; training redraws it after every validation.
    Curves {
        /// Training run directory
        #[arg(long, value_name = "DIR")]
        run: PathBuf,
    },
    /// Export a training run's latest checkpoint as a model folder (model.toml +
    /// model.safetensors), the format `--model` and the bundled default use.
    Export {
        /// Training run directory
        #[arg(long, value_name = "DIR")]
        run: PathBuf,
        /// Model folder to write
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Store the weights in half precision (half the size)
        #[arg(long)]
        half: bool,
    },
    /// Run only the generator node (for deployments that start the processes themselves).
    Node {
        #[command(flatten)]
        config: ConfigArgs,
        #[command(flatten)]
        ipc: IpcArgs,
    },
}

#[derive(Debug, clap::Args)]
struct DatasetArgs {
    /// Shape category
    #[arg(long, value_enum)]
    category: Category,
    /// Split
    #[arg(long, value_enum)]
    split: Split,
    /// Number of shapes (default: the whole split; required for train)
    #[arg(long)]
    count: Option<usize>,
    /// Index of the first shape
    #[arg(long, default_value_t = 0)]
    first: u64,
    /// Dataset seed
    #[arg(long, default_value_t = DATA_SEED)]
    seed: u64,
    /// Normalisation (method-spec §3.3)
    #[arg(long, value_enum, default_value = "shape_unit")]
    scale: ScaleMode,
    /// Output file (.npy float32 [K, 2048, 3])
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Also render a gallery of the first shapes to this PNG
    #[arg(long, value_name = "PNG")]
    png: Option<PathBuf>,
    /// Shapes in the gallery
    #[arg(long, default_value_t = 24)]
    gallery_count: usize,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

#[derive(Debug, clap::Args)]
#[group(id = "source", required = true, multiple = false)]
struct ImportSource {
    /// Mesh files (.obj, .ply, .stl), one shape each, sampled by area
    #[arg(long, value_name = "FILE", num_args = 1.., group = "source")]
    mesh: Vec<PathBuf>,
    /// PointFlow root (ShapeNetCore.v2.PC15k): reads <root>/<synset>/<split>/*.npy
    #[arg(long, value_name = "DIR", group = "source")]
    pointflow: Option<PathBuf>,
    /// DPM's shapenet.hdf5: reads f[<synset>][<split>]
    #[arg(long, value_name = "FILE", group = "source")]
    hdf5: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct ImportArgs {
    #[command(flatten)]
    source: ImportSource,
    /// Category (for --pointflow and --hdf5)
    #[arg(long, value_enum)]
    category: Option<Category>,
    /// Split (for --pointflow and --hdf5)
    #[arg(long, value_enum, default_value = "test")]
    split: Split,
    /// Normalisation (method-spec §3.3)
    #[arg(long, value_enum, default_value = "shape_unit")]
    scale: ScaleMode,
    /// Seed of the mesh sampling (and of --random-subset)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// PointFlow: keep a seeded random 2048 of each shape's points instead of the first 2048
    #[arg(long)]
    random_subset: bool,
    /// Output file (.npy float32 [K, 2048, 3])
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Also render a gallery of the first shapes to this PNG
    #[arg(long, value_name = "PNG")]
    png: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct EvalArgs {
    /// Shape category
    #[arg(long, value_enum, default_value = "airplane")]
    category: Category,
    /// Samples per method (= episodes = reference test shapes; the paper: 607)
    #[arg(long, default_value_t = 607)]
    samples: u32,
    /// Methods of Table 1 (comma-separated, or all); cfm-orca brings cfm with it
    #[arg(long, value_delimiter = ',', default_value = "all", value_parser = parse_methods)]
    methods: Vec<Vec<genswarms_generator::tables::Method>>,
    /// Sampling steps K of Table 1 (100 with diffusion)
    #[arg(long, default_value_t = 100)]
    steps: u32,
    /// Where CFM+ORCA starts: the CFM episode's own X_T, or a fresh cloud (method-spec §7.3)
    #[arg(long, value_enum, default_value = "same-noise")]
    orca_start: genswarms_generator::tables::OrcaStart,
    /// Which table: methods (Table 1) or steps (Table 2)
    #[arg(long, value_enum, default_value = "methods")]
    table: genswarms_generator::tables::Table,
    /// Drones per episode
    #[arg(long, default_value_t = 2048)]
    drones: u32,
    /// Base seed of the episodes (the reference code's 998)
    #[arg(long, default_value_t = 998)]
    seed: u64,
    /// Episodes per part, the unit of resumption
    #[arg(long, default_value_t = 16)]
    part_size: u32,
    /// Gen-Swarms model folder (default: the bundled model)
    #[arg(long, value_name = "DIR")]
    model: Option<PathBuf>,
    /// Diffusion model folder (default: the bundled diffusion model)
    #[arg(long, value_name = "DIR")]
    diffusion_model: Option<PathBuf>,
    /// Also compute 1-NNA
    #[arg(long)]
    nna: bool,
    /// Skip the figures (report figures, galleries, evolution)
    #[arg(long)]
    no_figures: bool,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/eval")]
    out: PathBuf,
    /// Show config every run starts from (ORCA, metrics, IPC …; each method sets its own
    /// field and avoidance): for ablations such as another orca.radius
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Also rewrite the table's generated block in this document (e.g. docs/results.md)
    #[arg(long, value_name = "FILE")]
    doc: Option<PathBuf>,
    /// Name of that block (default: table1 or table2)
    #[arg(long, value_name = "NAME", requires = "doc")]
    block: Option<String>,
    /// iceoryx2 root directory (default: iceoryx2's own)
    #[arg(long, value_name = "DIR")]
    ipc_root: Option<PathBuf>,
    /// Print the summary as JSON
    #[arg(long)]
    json: bool,
}

fn parse_methods(s: &str) -> Result<Vec<genswarms_generator::tables::Method>, String> {
    use clap::ValueEnum;
    use genswarms_generator::tables::Method;
    if s == "all" {
        return Ok(Method::ALL.to_vec());
    }
    Method::from_str(s, false).map(|m| vec![m]).map_err(|_| {
        format!("unknown method {s:?}: expected all, diffusion, cfm, cfm-orca or gen-swarms")
    })
}

fn run_eval(a: EvalArgs) -> anyhow::Result<u8> {
    use genswarms_generator::tables;
    let base = match &a.config {
        Some(path) => {
            let c = genswarms_common::config::ShowConfig::load(path)?;
            c.validate()?;
            if c.transition.enabled {
                // Each table row is an independent sample from its own X_T.
                return Err(genswarms_common::Error::Config {
                    field: "transition.enabled",
                    value: "true".into(),
                    expected: "must be off for `generator eval`: method-spec §5.5 keeps transition mode out of the paper's tables",
                }
                .into());
            }
            c
        }
        None => genswarms_common::config::ShowConfig::default(),
    };
    let options = tables::EvalOptions {
        base,
        category: a.category,
        samples: a.samples,
        methods: a.methods.into_iter().flatten().collect(),
        steps: a.steps,
        orca_start: a.orca_start,
        table: a.table,
        drones: a.drones,
        seed: a.seed,
        part_size: a.part_size,
        model: a.model,
        diffusion_model: a.diffusion_model,
        nna: a.nna,
        figures: !a.no_figures,
        out: a.out.clone(),
        ipc_root: a.ipc_root,
        progress: !a.json,
        command: std::env::args()
            .enumerate()
            .map(|(i, a)| if i == 0 { "generator".into() } else { a })
            .collect::<Vec<_>>()
            .join(" "),
    };
    let (summary, rows) = tables::evaluate(&options)?;
    if let Some(doc) = &a.doc {
        let name = a
            .block
            .unwrap_or_else(|| tables::results::block_name(a.table).to_string());
        tables::results::update_doc(doc, &name, &summary, &rows)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", tables::results::render(&summary, &rows));
        println!("\nwritten to {}", a.out.display());
    }
    Ok(EXIT_OK)
}

#[derive(Debug, clap::Args)]
struct EvaluateArgs {
    /// Model folder (default: the bundled model)
    #[arg(long, value_name = "DIR")]
    model: Option<PathBuf>,
    /// Categories (default: all the model serves)
    #[arg(long, value_enum, value_delimiter = ',')]
    categories: Vec<Category>,
    /// Samples per category (= references = oracle shapes)
    #[arg(long, default_value_t = 128)]
    samples: usize,
    /// Samples for airplane (the paper's 607, the whole test split)
    #[arg(long, default_value_t = 607)]
    airplane_samples: usize,
    /// Points (drones) per sample
    #[arg(long, default_value_t = 2048)]
    points: usize,
    /// Euler steps K
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Seed of the draws
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also compute 1-NNA
    #[arg(long)]
    nna: bool,
    /// Where the latents come from: prior (w ~ N(0, I) through the flow, as a show does) or
    /// encoded (the encoder's z of the oracle's training shapes: the decoder's quality under a
    /// perfect prior, to tell whether the prior or the decoder limits the model)
    #[arg(long, value_enum, default_value = "prior")]
    latents: genswarms_generator::evaluate::Latents,
    /// With --latents encoded: the points of each shape the encoder sees (default: all). Its
    /// max-pool's features grow with the points pooled, so give it the training run's
    /// encoder_points (train.toml) to see the decoder under the encoder it was trained with
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    encoder_points: Option<u64>,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/evaluate")]
    out: PathBuf,
    /// Print the results as JSON
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct TrainArgs {
    /// Run directory
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Continue the run in --out (its train.toml wins; --steps, when given, changes its length)
    #[arg(long)]
    resume: bool,
    /// Categories the model serves (comma-separated) [default: all five]. With --init, the
    /// model keeps the --init model's categories and the run trains on these only, a subset
    /// of them (e.g. --init models/default --categories car continues the bundled model on
    /// cars)
    #[arg(long, value_enum, value_delimiter = ',')]
    categories: Vec<Category>,
    /// Architecture preset: paper (method-spec §2, the bundled model's) or compact (half-width
    /// per-point networks, 2.7× faster steps) [default: paper; with --init, the --init model's].
    /// With --init, a compact model grows into the paper's wider per-point networks, computing
    /// the same function at the start (e.g. --init models/steps-31k --preset paper)
    #[arg(long, value_parser = ["paper", "compact"], conflicts_with = "resume")]
    preset: Option<String>,
    /// What to learn: cfm (the Gen-Swarms model) or diffusion (DPM's DDPM, the Diffusion
    /// baseline of method-spec §7.1)
    #[arg(long, value_enum, default_value = "cfm")]
    objective: model::Objective,
    /// Total steps of the run (the LR schedule is rescaled to it) [default: 6000, or the
    /// resumed run's own length]
    #[arg(long, value_name = "N")]
    steps: Option<u64>,
    /// Shapes per step
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Points per shape in the CFM loss
    #[arg(long, default_value_t = 512)]
    points: usize,
    /// Points per shape the encoder sees
    #[arg(long, default_value_t = 512)]
    encoder_points: usize,
    /// Adam learning rate until the decay (reference 2e-3). A lower one suits a warm start
    /// (--init): a fresh Adam moves every weight by about the LR at first
    #[arg(long, default_value_t = 2e-3)]
    lr: f64,
    /// Learning rate at the end of the run, reached by a linear decay from --lr (reference
    /// 1e-4). Below --lr on a warm start, it anneals the weights instead of leaving them to
    /// wander at a constant LR, e.g. --lr 1e-4 --lr-final 1e-5 --decay-start 0
    #[arg(long, value_name = "LR", default_value_t = 1e-4)]
    lr_final: f64,
    /// Fraction of the run at constant --lr before the linear decay to --lr-final begins
    /// (reference 0.5: 200k of 400k steps; 0 decays from the first step)
    #[arg(long, value_name = "FRACTION", default_value_t = 0.5)]
    decay_start: f64,
    /// Weight λ of the prior terms (−entropy − log p(z)) in the loss; the paper's code uses
    /// 0.001. Smaller lets the latent carry more of each shape
    #[arg(long, default_value_t = model::PRIOR_WEIGHT)]
    prior_weight: f32,
    /// Training shapes per category
    #[arg(long, default_value_t = 2000)]
    train_shapes: usize,
    /// Seed (initialisation, batches, noise)
    #[arg(long, default_value_t = 2020)]
    seed: u64,
    /// Steps between checkpoints
    #[arg(long, default_value_t = 100)]
    checkpoint_every: u64,
    /// Steps between validations
    #[arg(long, default_value_t = 500)]
    validate_every: u64,
    /// Validation shapes per category
    #[arg(long, default_value_t = 16)]
    val_shapes: usize,
    /// Start from the weights of this model folder (an export, or models/default) instead of
    /// a fresh initialisation: a warm start that continues a model in a new run. The folder's
    /// model.toml sets the architecture (--preset can widen it) and categories; Adam and the
    /// LR schedule start afresh
    #[arg(long, value_name = "DIR", conflicts_with_all = ["resume", "objective"])]
    init: Option<PathBuf>,
    /// Normalise the encoder by the --init model's running statistics, as at inference,
    /// instead of each batch's own (gamma and beta still train). For a warm start whose
    /// batches mix categories differently from the init model's training, e.g. --categories
    /// car: batch statistics would move every latent at the first step. Needs --init
    #[arg(long, requires = "init")]
    freeze_encoder_norm: bool,
    /// Visit each shape of these categories this many times an epoch (comma-separated
    /// CATEGORY=N, N ≥ 1; the others once), to spend more of the steps on the categories that
    /// lag, e.g. car=3,table=2. With --init, add --freeze-encoder-norm so that the new mix does
    /// not move the encoder's batch statistics
    #[arg(long, value_name = "CATEGORY=N", value_delimiter = ',', value_parser = parse_category_weight)]
    category_weights: Vec<(Category, u32)>,
    /// Which noise point starts each shape point's CFM path: independent (method-spec §4.1)
    /// or optimal (each shape's noise reordered by the exact assignment of least total squared
    /// distance, mini-batch optimal transport, so that the paths of a shape barely cross)
    #[arg(
        long,
        value_enum,
        default_value = "independent",
        conflicts_with = "resume"
    )]
    coupling: genswarms_generator::train::Coupling,
    /// Stop after this many steps of this invocation (resume later)
    #[arg(long, value_name = "N")]
    stop_after: Option<u64>,
    /// After training, export the model folder (model.toml + model.safetensors) here
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
    /// Export the weights in half precision
    #[arg(long)]
    half: bool,
    /// Print the summary as JSON
    #[arg(long)]
    json: bool,
}

fn run_evaluate(a: EvaluateArgs) -> anyhow::Result<u8> {
    use genswarms_generator::evaluate;
    let (config, trained) = network::load_model(a.model.as_deref())?;
    let categories = if a.categories.is_empty() {
        config.categories.clone()
    } else {
        a.categories
    };
    let options = evaluate::EvalOptions {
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

fn run_train(a: TrainArgs) -> anyhow::Result<u8> {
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

fn need_category(c: Option<Category>) -> anyhow::Result<Category> {
    c.ok_or_else(|| {
        genswarms_common::Error::Config {
            field: "--category",
            value: "(none)".into(),
            expected: "required with --pointflow and --hdf5",
        }
        .into()
    })
}

fn bad_file(path: &std::path::Path, message: String) -> anyhow::Error {
    genswarms_common::Error::Points {
        path: path.to_path_buf(),
        message,
    }
    .into()
}

fn run_import(a: ImportArgs) -> anyhow::Result<u8> {
    let clouds: Vec<Vec<[f32; 3]>> = if !a.source.mesh.is_empty() {
        a.source
            .mesh
            .iter()
            .enumerate()
            .map(|(i, m)| {
                data::mesh::cloud(m, data::POINTS, a.seed ^ i as u64, a.scale)
                    .map_err(|e| bad_file(&e.path, e.message))
            })
            .collect::<anyhow::Result<_>>()?
    } else if let Some(root) = &a.source.pointflow {
        let subset = if a.random_subset {
            data::shapenet::Subset::Random(a.seed)
        } else {
            data::shapenet::Subset::First
        };
        data::shapenet::load_pointflow(root, need_category(a.category)?, a.split, subset, a.scale)
            .map_err(|e| bad_file(&e.path, e.message))?
    } else if let Some(path) = &a.source.hdf5 {
        load_hdf5(path, need_category(a.category)?, a.split, a.scale)?
    } else {
        unreachable!("clap requires one source")
    };
    genswarms_common::points::write_clouds(&a.out, &clouds)?;
    println!("wrote {} shapes to {}", clouds.len(), a.out.display());
    if let Some(png) = &a.png {
        let panels: Vec<data::gallery::Panel<'_>> = clouds
            .iter()
            .take(24)
            .enumerate()
            .map(|(i, points)| data::gallery::Panel {
                title: format!("#{i}"),
                points,
            })
            .collect();
        data::gallery::render(
            png,
            &format!("imported shapes ({})", a.out.display()),
            &panels,
            6,
        )?;
        println!("gallery: {}", png.display());
    }
    Ok(EXIT_OK)
}

#[cfg(feature = "hdf5")]
fn load_hdf5(
    path: &std::path::Path,
    c: Category,
    s: Split,
    m: ScaleMode,
) -> anyhow::Result<Vec<Vec<[f32; 3]>>> {
    data::shapenet::load_dpm_hdf5(path, c, s, m).map_err(|e| bad_file(&e.path, e.message))
}

#[cfg(not(feature = "hdf5"))]
fn load_hdf5(
    path: &std::path::Path,
    _: Category,
    _: Split,
    _: ScaleMode,
) -> anyhow::Result<Vec<Vec<[f32; 3]>>> {
    Err(bad_file(
        path,
        "this generator was built without HDF5 support: rebuild with `cargo build --release \
         --features genswarms-generator/hdf5` (needs the system libhdf5, Debian: libhdf5-dev)"
            .into(),
    ))
}

fn run_dataset(a: DatasetArgs) -> anyhow::Result<u8> {
    let limit = a.split.size();
    let count = match (a.count, limit) {
        (Some(c), _) => c,
        (None, Some(n)) => n.saturating_sub(a.first as usize),
        (None, None) => anyhow::bail!(genswarms_common::Error::Config {
            field: "--count",
            value: "(none)".into(),
            expected: "required for the unbounded train split",
        }),
    };
    if let Some(n) = limit
        && a.first as usize + count > n
    {
        anyhow::bail!(genswarms_common::Error::Config {
            field: "--count",
            value: count.to_string(),
            expected: "the shapes requested run past the end of the split (val 405, test 607)",
        });
    }
    if count == 0 {
        anyhow::bail!(genswarms_common::Error::Config {
            field: "--count",
            value: "0".into(),
            expected: "must be ≥ 1",
        });
    }
    let threads = match a.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let sel = Selection {
        category: a.category,
        split: a.split,
        first: a.first,
        count,
        seed: a.seed,
        mode: a.scale,
    };
    let bar = indicatif::ProgressBar::new(count as u64).with_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} shapes, ETA {eta}")
            .expect("a valid progress template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("{} {}", a.category.name(), a.split.name()));
    let clouds = data::shapes(&sel, threads, &|done| bar.set_position(done as u64));
    bar.finish_and_clear();
    genswarms_common::points::write_clouds(&a.out, &clouds)?;
    println!(
        "wrote {count} {} shapes ({} split, first {}, seed {}, {:?}) to {}",
        a.category.name(),
        a.split.name(),
        a.first,
        a.seed,
        a.scale,
        a.out.display()
    );
    if let Some(png) = &a.png {
        let shown = count.min(a.gallery_count.max(1));
        let titles: Vec<String> = (0..shown)
            .map(|i| {
                let idx = a.first + i as u64;
                let spec = data::raw_shape(a.category, a.split, idx, a.seed, 1).spec;
                format!("#{idx} {}", spec.variant)
            })
            .collect();
        let panels: Vec<data::gallery::Panel<'_>> = titles
            .into_iter()
            .zip(&clouds)
            .map(|(title, points)| data::gallery::Panel { title, points })
            .collect();
        let heading = format!(
            "{} — {} split, shapes {}–{} of seed {} ({} points each)",
            a.category.name(),
            a.split.name(),
            a.first,
            a.first + shown as u64 - 1,
            a.seed,
            data::POINTS
        );
        data::gallery::render(png, &heading, &panels, 6)?;
        println!("gallery: {}", png.display());
    }
    Ok(EXIT_OK)
}

fn run(args: Args) -> anyhow::Result<u8> {
    match args.command {
        Cmd::Dataset(a) => run_dataset(a),
        Cmd::Import(a) => run_import(a),
        Cmd::Train(a) => run_train(a),
        Cmd::Evaluate(a) => run_evaluate(a),
        Cmd::Eval(a) => run_eval(a),
        Cmd::Results { doc } => {
            let names = genswarms_generator::tables::results::rerender_doc(&doc)?;
            println!("re-rendered {} in {}", names.join(", "), doc.display());
            Ok(EXIT_OK)
        }
        Cmd::Curves { run } => {
            let csv = run.join("val.csv");
            let text =
                std::fs::read_to_string(&csv).map_err(|e| genswarms_generator::Error::Output {
                    path: csv.clone(),
                    message: e.to_string(),
                })?;
            let png = run.join("curves.png");
            genswarms_generator::train::curves::draw(&text, &png).map_err(|e| {
                genswarms_generator::Error::Output {
                    path: png.clone(),
                    message: e.to_string(),
                }
            })?;
            println!("{}", png.display());
            Ok(EXIT_OK)
        }
        Cmd::Export { run, out, half } => {
            use genswarms_generator::{model, train};
            let (config, trained, step) =
                train::load_model(&run, &model::cpu()).map_err(genswarms_generator::Error::from)?;
            model::weights::save_dir(&out, &config.model, &trained, half)
                .map_err(genswarms_generator::Error::from)?;
            println!(
                "exported step {step} of {} to {}",
                run.display(),
                out.display()
            );
            Ok(EXIT_OK)
        }
        Cmd::Show {
            config,
            out,
            json,
            ipc_root,
        } => {
            let config = config.resolve()?;
            // Check the field's inputs here, so bad input fails before any process starts.
            network::velocity_field(&config)?;
            let summary = show::run_show(&config, &out, ipc_root.as_deref(), json)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{}", show::render(&summary));
            }
            Ok(if summary.ok { EXIT_OK } else { EXIT_FAILED })
        }
        Cmd::Node { config, ipc } => {
            let config = config.resolve()?;
            let ipc = ipc.resolve()?;
            let source = network::velocity_field(&config)?;
            let (report, _stop) = node::run(&ipc, &config, source)?;
            log::info!(
                "generator done: {} episodes, {} fields, {} frames ignored, {} states found by \
                 polling, not by their wake-up",
                report.episodes,
                report.fields,
                report.ignored,
                report.lost_wakeups
            );
            Ok(EXIT_OK)
        }
    }
}

fn main() -> ExitCode {
    cli::init_logging();
    let result = run(Args::parse());
    if let Err(e) = &result {
        cli::report("generator", e);
    }
    ExitCode::from(cli::exit_code::<genswarms_generator::Error>(&result))
}
