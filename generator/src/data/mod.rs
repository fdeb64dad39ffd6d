//! Shape data: the procedural ShapeNet-like categories (the default training and evaluation
//! data), their fixed splits, normalisation, and the point-cloud files any tool can read.
//!
//! Every shape is determined by (category, split, index, seed): the same inputs give the same
//! points on every machine and with any number of threads.

pub mod gallery;
pub mod mesh;
pub mod normalize;
pub mod parts;
pub mod procedural;
pub mod shapenet;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

pub use normalize::{ScaleMode, normalize};
pub use procedural::{Category, Spec};

/// Points per shape (docs/method.md §1).
pub const POINTS: usize = 2048;

/// The fixed splits of every category.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training shapes (unbounded; generated on the fly).
    Train,
    /// 405 validation shapes.
    Val,
    /// 607 test shapes (the size of the paper's airplane test set).
    Test,
}

impl Split {
    /// Number of shapes (`None`: unbounded).
    pub fn size(self) -> Option<usize> {
        match self {
            Split::Train => None,
            Split::Val => Some(405),
            Split::Test => Some(607),
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    fn code(self) -> u64 {
        match self {
            Split::Train => 1,
            Split::Val => 2,
            Split::Test => 3,
        }
    }
}

/// The base seed of the project's datasets.
pub const DATA_SEED: u64 = 2020;

fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The generator of shape (category, split, index) under `seed`: independent streams per
/// split, so no split can repeat another's shapes.
pub fn shape_rng(category: Category, split: Split, index: u64, seed: u64) -> ChaCha8Rng {
    let cat = Category::ALL
        .iter()
        .position(|c| *c == category)
        .unwrap_or(0) as u64
        + 1;
    let key = mix(mix(mix(seed) ^ (cat << 40)) ^ (split.code() << 32)) ^ mix(index);
    ChaCha8Rng::seed_from_u64(key)
}

/// A sampled shape: its spec, its raw points (L units) and the part each point came from.
#[derive(Debug, Clone)]
pub struct RawShape {
    /// What was drawn.
    pub spec: Spec,
    /// Points on the visible surface, before normalisation.
    pub points: Vec<[f64; 3]>,
    /// Index into `spec.parts` of each point.
    pub owner: Vec<usize>,
}

/// Draws and samples shape (category, split, index, seed) with `n` points, unnormalised.
pub fn raw_shape(category: Category, split: Split, index: u64, seed: u64, n: usize) -> RawShape {
    let mut rng = shape_rng(category, split, index, seed);
    let spec = procedural::draw(category, &mut rng);
    let (pts, owner) = parts::sample_union(&spec.parts, n, &mut rng);
    RawShape {
        spec,
        points: pts.iter().map(|p| [p.x, p.y, p.z]).collect(),
        owner,
    }
}

/// Shape (category, split, index, seed) as a normalised cloud of [`POINTS`] points.
pub fn shape(
    category: Category,
    split: Split,
    index: u64,
    seed: u64,
    mode: ScaleMode,
) -> Vec<[f32; 3]> {
    let raw = raw_shape(category, split, index, seed, POINTS);
    let mut pts: Vec<[f32; 3]> = raw
        .points
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    normalize(&mut pts, mode);
    pts
}

/// A run of consecutive shapes of one category and split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Selection {
    /// Category.
    pub category: Category,
    /// Split.
    pub split: Split,
    /// Index of the first shape.
    pub first: u64,
    /// Number of shapes.
    pub count: usize,
    /// Dataset seed ([`DATA_SEED`] for the project's data).
    pub seed: u64,
    /// Normalisation.
    pub mode: ScaleMode,
}

/// The shapes of `sel`, generated on `threads` workers (the result does not depend on the
/// thread count). `progress` is called with the number done so far.
pub fn shapes(
    sel: &Selection,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<Vec<[f32; 3]>> {
    let mut out: Vec<Vec<[f32; 3]>> = vec![Vec::new(); sel.count];
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<&mut Vec<[f32; 3]>>> =
        out.iter_mut().map(std::sync::Mutex::new).collect();
    crossbeam::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|_| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= sel.count {
                        break;
                    }
                    let cloud = shape(
                        sel.category,
                        sel.split,
                        sel.first + i as u64,
                        sel.seed,
                        sel.mode,
                    );
                    **slots[i].lock().expect("a slot is locked by one worker") = cloud;
                    progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                }
            });
        }
    })
    .expect("shape workers do not panic");
    drop(slots);
    out
}

#[cfg(test)]
mod tests;
