//! Loaders for users who hold ShapeNet: PointFlow's per-shape `.npy` folders (docs/method.md §3.2)
//! and, with the `hdf5` cargo feature, DPM's `shapenet.hdf5` (§3.1). Both give clouds of 2048
//! points normalised with the modes of §3.3, like the procedural data.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::seq::SliceRandom;

use super::normalize::{ScaleMode, normalize};
use super::{Category, POINTS, Split};

/// Errors of the ShapeNet loaders.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct LoadError {
    /// The file or folder.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

fn err(path: &Path, message: impl Into<String>) -> LoadError {
    LoadError {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Which 2048 points of a larger PointFlow cloud to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subset {
    /// Points 0..2048 (PointFlow's "train points" start).
    First,
    /// A seeded random subset.
    Random(u64),
}

/// Loads `<root>/<synset>/<split>/*.npy` (each float [≥2048, 3]), in file-name order.
pub fn load_pointflow(
    root: &Path,
    category: Category,
    split: Split,
    subset: Subset,
    mode: ScaleMode,
) -> Result<Vec<Vec<[f32; 3]>>, LoadError> {
    let dir = root.join(category.synset()).join(split.name());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| err(&dir, format!("cannot list the split folder: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "npy"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(err(&dir, "holds no .npy shapes"));
    }
    files
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let pts =
                genswarms_common::points::read_points(f).map_err(|e| err(f, e.to_string()))?;
            if pts.len() < POINTS {
                return Err(err(
                    f,
                    format!("holds {} points, fewer than {POINTS}", pts.len()),
                ));
            }
            let mut cloud: Vec<[f32; 3]> = match subset {
                Subset::First => pts[..POINTS].to_vec(),
                Subset::Random(seed) => {
                    let mut idx: Vec<usize> = (0..pts.len()).collect();
                    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed ^ i as u64);
                    idx.shuffle(&mut rng);
                    idx[..POINTS].iter().map(|&j| pts[j]).collect()
                }
            };
            normalize(&mut cloud, mode);
            Ok(cloud)
        })
        .collect()
}

/// The most a DPM dataset may expand from the file's bytes (its points compress that well at
/// best).
#[cfg(feature = "hdf5")]
const MAX_HDF5_RATIO: u64 = 64;

#[cfg(feature = "hdf5")]
fn per_shape(shape: &[usize]) -> usize {
    (shape[1] * 3).max(1)
}

/// Loads `f[<synset>][<split>]` (float32 [n, ≥2048, 3]) of DPM's `shapenet.hdf5`, in file
/// order, keeping the first 2048 points of each shape.
#[cfg(feature = "hdf5")]
pub fn load_dpm_hdf5(
    path: &Path,
    category: Category,
    split: Split,
    mode: ScaleMode,
) -> Result<Vec<Vec<[f32; 3]>>, LoadError> {
    let file =
        hdf5::File::open(path).map_err(|e| err(path, format!("not a readable HDF5 file: {e}")))?;
    let name = format!("{}/{}", category.synset(), split.name());
    let ds = file.dataset(&name).map_err(|e| {
        err(
            path,
            format!("has no dataset {name} ({}): {e}", category.name()),
        )
    })?;
    let shape = ds.shape();
    if shape.len() != 3 || shape[2] != 3 || shape[1] < POINTS {
        return Err(err(
            path,
            format!("dataset {name} has shape {shape:?}: expected [n, ≥{POINTS}, 3]"),
        ));
    }
    // A damaged header can claim any shape, and libhdf5 fills what was never written: the
    // claim is held to what the file could hold at a generous compression ratio.
    let claimed = shape.iter().fold(4u64, |b, &d| b.saturating_mul(d as u64));
    let file_len = std::fs::metadata(path).map_or(0, |m| m.len());
    if claimed > file_len.saturating_mul(MAX_HDF5_RATIO) {
        return Err(err(
            path,
            format!(
                "dataset {name} claims {claimed} bytes of points ({shape:?}) in a file of \
                 {file_len}: damaged"
            ),
        ));
    }
    let raw: Vec<f32> = ds
        .read_raw()
        .map_err(|e| err(path, format!("dataset {name} is not float32 data: {e}")))?;
    if let Some(i) = raw.iter().position(|v| !v.is_finite()) {
        return Err(err(
            path,
            format!(
                "dataset {name} holds a value that is not finite (shape {})",
                i / per_shape(&shape)
            ),
        ));
    }
    let per = shape[1] * 3;
    Ok(raw
        .chunks_exact(per)
        .map(|shape_data| {
            let mut cloud: Vec<[f32; 3]> = shape_data[..POINTS * 3]
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect();
            normalize(&mut cloud, mode);
            cloud
        })
        .collect())
}

/// One (category, split) dataset of clouds to write.
#[cfg(feature = "hdf5")]
pub type ClassSet<'a> = (Category, Split, &'a [Vec<[f32; 3]>]);

/// Writes clouds in DPM's layout (`f[<synset>][<split>]`, float32 [n, N, 3]), e.g. to convert
/// procedural or imported data for tools that read `shapenet.hdf5`.
#[cfg(feature = "hdf5")]
pub fn write_dpm_hdf5(path: &Path, sets: &[ClassSet<'_>]) -> Result<(), LoadError> {
    let e = |m: hdf5::Error| err(path, m.to_string());
    let file = hdf5::File::create(path).map_err(e)?;
    for (category, split, clouds) in sets {
        let group = match file.group(category.synset()) {
            Ok(g) => g,
            Err(_) => file.create_group(category.synset()).map_err(e)?,
        };
        let n = clouds.first().map_or(0, Vec::len);
        if clouds.iter().any(|c| c.len() != n) {
            return Err(err(
                path,
                "every cloud of a set must have the same number of points",
            ));
        }
        let flat: Vec<f32> = clouds.iter().flatten().flatten().copied().collect();
        let ds = group
            .new_dataset::<f32>()
            .shape([clouds.len(), n, 3])
            .create(split.name())
            .map_err(e)?;
        ds.write_raw(&flat).map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pointflow_folders_round_trip_in_file_order() {
        let root = std::env::temp_dir().join(format!("gs-pointflow-{}", std::process::id()));
        let dir = root.join(Category::Guitar.synset()).join("test");
        std::fs::create_dir_all(&dir).unwrap();
        let mut expected = Vec::new();
        for (k, name) in ["b.npy", "a.npy"].iter().enumerate() {
            let pts: Vec<[f32; 3]> = (0..3000).map(|i| [i as f32, (k * i) as f32, 1.0]).collect();
            genswarms_common::points::write_points(&dir.join(name), &pts).unwrap();
            expected.push((name.to_string(), pts));
        }
        let got = load_pointflow(
            &root,
            Category::Guitar,
            Split::Test,
            Subset::First,
            ScaleMode::ShapeBbox,
        )
        .unwrap();
        assert_eq!(got.len(), 2);
        // a.npy sorts first; its first 2048 points, bbox-normalised.
        let mut a = expected[1].1[..POINTS].to_vec();
        normalize(&mut a, ScaleMode::ShapeBbox);
        assert_eq!(got[0], a);
        let r = load_pointflow(
            &root,
            Category::Guitar,
            Split::Test,
            Subset::Random(3),
            ScaleMode::ShapeUnit,
        )
        .unwrap();
        assert_eq!(r[0].len(), POINTS);
        assert_ne!(r[0], got[0]);
        let missing = load_pointflow(
            &root,
            Category::Car,
            Split::Test,
            Subset::First,
            ScaleMode::ShapeUnit,
        );
        assert!(
            missing
                .unwrap_err()
                .to_string()
                .contains(Category::Car.synset())
        );
    }

    #[cfg(feature = "hdf5")]
    #[test]
    fn a_dataset_claiming_more_points_than_its_file_holds_is_refused_unread() {
        // libhdf5 allocates a dataset's space when it is written: one declared with 10⁶ shapes
        // and never written takes a few kB, and reading it would allocate 24 GB of fill.
        let dir = std::env::temp_dir().join(format!("gs-hdf5-claim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("claims.hdf5");
        {
            let file = hdf5::File::create(&path).unwrap();
            let group = file.create_group(Category::Airplane.synset()).unwrap();
            group
                .new_dataset::<f32>()
                .shape([1_000_000, POINTS, 3])
                .create(Split::Test.name())
                .unwrap();
        }
        let e = load_dpm_hdf5(&path, Category::Airplane, Split::Test, ScaleMode::ShapeUnit)
            .expect_err("refused");
        assert!(e.to_string().contains("damaged"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[cfg(feature = "hdf5")]
    #[test]
    fn dpm_hdf5_round_trips_and_reports_missing_categories() {
        let dir = std::env::temp_dir().join(format!("gs-hdf5-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("shapenet.hdf5");
        let clouds: Vec<Vec<[f32; 3]>> = (0..3)
            .map(|k| {
                (0..POINTS)
                    .map(|i| [i as f32, k as f32 * 2.0, (i % 7) as f32])
                    .collect()
            })
            .collect();
        write_dpm_hdf5(
            &path,
            &[
                (Category::Airplane, Split::Test, &clouds),
                (Category::Airplane, Split::Val, &clouds[..1]),
            ],
        )
        .unwrap();
        let got =
            load_dpm_hdf5(&path, Category::Airplane, Split::Test, ScaleMode::ShapeBbox).unwrap();
        assert_eq!(got.len(), 3);
        let mut expected = clouds[2].clone();
        normalize(&mut expected, ScaleMode::ShapeBbox);
        assert_eq!(got[2], expected);
        assert_eq!(
            load_dpm_hdf5(&path, Category::Airplane, Split::Val, ScaleMode::ShapeUnit)
                .unwrap()
                .len(),
            1
        );
        let e =
            load_dpm_hdf5(&path, Category::Chair, Split::Test, ScaleMode::ShapeUnit).unwrap_err();
        assert!(e.to_string().contains("03001627/test"), "{e}");
        let junk = dir.join("junk.hdf5");
        std::fs::write(&junk, b"not hdf5").unwrap();
        assert!(
            load_dpm_hdf5(&junk, Category::Airplane, Split::Test, ScaleMode::ShapeUnit).is_err()
        );
    }
}
