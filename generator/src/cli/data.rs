//! `generator dataset` and `generator import`: the shape data, as point files.

use std::path::PathBuf;

use genswarms_common::cli::EXIT_OK;
use genswarms_generator::data::{self, Category, DATA_SEED, ScaleMode, Selection, Split};

#[derive(Debug, clap::Args)]
pub struct DatasetArgs {
    /// Shape category
    #[arg(long, value_enum)]
    pub category: Category,
    /// Split
    #[arg(long, value_enum)]
    pub split: Split,
    /// Number of shapes (default: the whole split; required for train)
    #[arg(long)]
    pub count: Option<usize>,
    /// Index of the first shape
    #[arg(long, default_value_t = 0)]
    pub first: u64,
    /// Dataset seed
    #[arg(long, default_value_t = DATA_SEED)]
    pub seed: u64,
    /// Normalisation (docs/method.md §3.3)
    #[arg(long, value_enum, default_value = "shape_unit")]
    pub scale: ScaleMode,
    /// Output file (.npy float32 [K, 2048, 3])
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also render a gallery of the first shapes to this PNG
    #[arg(long, value_name = "PNG")]
    pub png: Option<PathBuf>,
    /// Shapes in the gallery
    #[arg(long, default_value_t = 24)]
    pub gallery_count: usize,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

#[derive(Debug, clap::Args)]
#[group(id = "source", required = true, multiple = false)]
pub struct ImportSource {
    /// Mesh files (.obj, .ply, .stl), one shape each, sampled by area
    #[arg(long, value_name = "FILE", num_args = 1.., group = "source")]
    pub mesh: Vec<PathBuf>,
    /// PointFlow root (ShapeNetCore.v2.PC15k): reads <root>/<synset>/<split>/*.npy
    #[arg(long, value_name = "DIR", group = "source")]
    pub pointflow: Option<PathBuf>,
    /// DPM's shapenet.hdf5: reads f[<synset>][<split>]
    #[arg(long, value_name = "FILE", group = "source")]
    hdf5: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    #[command(flatten)]
    pub source: ImportSource,
    /// Category (for --pointflow and --hdf5)
    #[arg(long, value_enum)]
    pub category: Option<Category>,
    /// Split (for --pointflow and --hdf5)
    #[arg(long, value_enum, default_value = "test")]
    pub split: Split,
    /// Normalisation (docs/method.md §3.3)
    #[arg(long, value_enum, default_value = "shape_unit")]
    pub scale: ScaleMode,
    /// Seed of the mesh sampling (and of --random-subset)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// PointFlow: keep a seeded random 2048 of each shape's points instead of the first 2048
    #[arg(long)]
    pub random_subset: bool,
    /// Output file (.npy float32 [K, 2048, 3])
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also render a gallery of the first shapes to this PNG
    #[arg(long, value_name = "PNG")]
    pub png: Option<PathBuf>,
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

pub fn run_import(a: ImportArgs) -> anyhow::Result<u8> {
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

pub fn run_dataset(a: DatasetArgs) -> anyhow::Result<u8> {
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
    let threads = genswarms_common::threads::resolve(a.threads);
    let sel = Selection {
        category: a.category,
        split: a.split,
        first: a.first,
        count,
        seed: a.seed,
        mode: a.scale,
    };
    let label = format!("{} {}", a.category.name(), a.split.name());
    let bar = genswarms_common::progress::bar(true, count as u64, &label, "shapes");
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
