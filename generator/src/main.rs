//! `generator`: the velocity-field node of a genswarms show, and the show launcher.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use genswarms_common::cli::{self, ConfigArgs, EXIT_CODES_HELP, EXIT_FAILED, EXIT_OK, IpcArgs};
use genswarms_generator::data::{self, Category, DATA_SEED, ScaleMode, Selection, Split};
use genswarms_generator::{node, show, target::TargetField};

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
    let flat: Vec<f32> = clouds.iter().flatten().flatten().copied().collect();
    genswarms_common::points::write_npy_f32(
        &a.out,
        &[clouds.len() as u64, data::POINTS as u64, 3],
        &flat,
    )?;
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
    let flat: Vec<f32> = clouds.iter().flatten().flatten().copied().collect();
    genswarms_common::points::write_npy_f32(
        &a.out,
        &[count as u64, data::POINTS as u64, 3],
        &flat,
    )?;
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
        Cmd::Show {
            config,
            out,
            json,
            ipc_root,
        } => {
            let config = config.resolve()?;
            // Check the field's inputs here, so bad input fails before any process starts.
            TargetField::from_config(&config)?;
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
            let source = TargetField::from_config(&config)?;
            let (report, _stop) = node::run(&ipc, &config, Box::new(source))?;
            log::info!(
                "generator done: {} episodes, {} fields, {} frames ignored",
                report.episodes,
                report.fields,
                report.ignored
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
