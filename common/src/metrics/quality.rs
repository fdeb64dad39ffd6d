//! Shape quality: squared Chamfer distance, MMD, COV and 1-NNA (docs/method.md §8.2–8.3), at the
//! quality scale of docs/method.md §8.1 ([`quality_cloud`]).
//!
//! CD(A, B) = mean over a of min_b ‖a − b‖² + mean over b of min_a ‖a − b‖² (squared, sides
//! summed). All pairwise CDs of a set evaluation are computed as blocked distance matrices with
//! running row and column minima: each pair costs |A|·|B| distance evaluations in a loop the
//! compiler vectorises (AVX2 + FMA when the CPU has them, detected at run time), and pairs are
//! spread over scoped worker threads.

use serde::{Deserialize, Serialize};

/// A cloud prepared for distance evaluation: coordinates as planes, plus squared norms.
#[derive(Debug, Clone)]
pub struct Cloud {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

impl Cloud {
    /// From points.
    pub fn new(points: &[[f32; 3]]) -> Self {
        Self {
            x: points.iter().map(|p| p[0]).collect(),
            y: points.iter().map(|p| p[1]).collect(),
            z: points.iter().map(|p| p[2]).collect(),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the cloud is empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// `points` centred on their bounding box and scaled so that the longest side spans 2·`half`
/// (the `shape_bbox` normalisation, docs/method.md §3.3).
pub fn bbox_scaled(points: &[[f32; 3]], half: f32) -> Vec<[f32; 3]> {
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let centre: [f32; 3] = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let side = (0..3)
        .map(|k| hi[k] - lo[k])
        .fold(0.0f32, f32::max)
        .max(1e-12)
        * 0.5;
    points
        .iter()
        .map(|p| [0, 1, 2].map(|k| (p[k] - centre[k]) / side * half))
        .collect()
}

/// The quality-scale cloud (shape_bbox, ×100, docs/method.md §8.1) of a model-frame cloud.
pub fn quality_cloud(points: &[[f32; 3]]) -> Cloud {
    Cloud::new(&bbox_scaled(points, 100.0))
}

/// f32 lanes of an AVX2 register.
const LANES: usize = 8;

/// Row minima and column minima of the pair's distances, folded over the tail `b[from..]`.
fn tail(
    px: f32,
    py: f32,
    pz: f32,
    b: &Cloud,
    from: usize,
    col_min: &mut [f32],
    mut best: f32,
) -> f32 {
    let pts = b.x[from..].iter().zip(&b.y[from..]).zip(&b.z[from..]);
    for (((bx, by), bz), c) in pts.zip(&mut col_min[from..]) {
        let (dx, dy, dz) = (px - bx, py - by, pz - bz);
        let d = dx * dx + dy * dy + dz * dz;
        best = best.min(d);
        *c = c.min(d);
    }
    best
}

/// The portable kernel (CPUs without AVX2).
fn chamfer_kernel(a: &Cloud, b: &Cloud, col_min: &mut [f32]) -> f64 {
    col_min.fill(f32::INFINITY);
    let mut row_sum = 0.0f64;
    for i in 0..a.len() {
        row_sum += tail(a.x[i], a.y[i], a.z[i], b, 0, col_min, f32::INFINITY) as f64;
    }
    let col_sum: f64 = col_min.iter().map(|&c| c as f64).sum();
    row_sum / a.len() as f64 + col_sum / b.len() as f64
}

/// The AVX2 kernel: four rows of A against eight points of B per step, so each load of B and
/// of the column minima serves four rows.
///
/// # Safety
/// The CPU must support AVX2 and FMA; `col_min.len() == b.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chamfer_avx2(a: &Cloud, b: &Cloud, col_min: &mut [f32]) -> f64 {
    use std::arch::x86_64::*;
    debug_assert_eq!(col_min.len(), b.len());
    col_min.fill(f32::INFINITY);
    let n = b.len();
    let full = n / LANES * LANES;
    let hmin = |v: __m256| -> f32 {
        let mut lanes = [0.0f32; LANES];
        // SAFETY: `lanes` holds 8 f32.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), v) };
        lanes.iter().copied().fold(f32::INFINITY, f32::min)
    };
    let mut row_sum = 0.0f64;
    let rows4 = a.len() / 4 * 4;
    let mut i = 0;
    while i < a.len() {
        let block = if i < rows4 { 4 } else { 1 };
        let ax: [__m256; 4] =
            std::array::from_fn(|r| _mm256_set1_ps(a.x[(i + r).min(a.len() - 1)]));
        let ay: [__m256; 4] =
            std::array::from_fn(|r| _mm256_set1_ps(a.y[(i + r).min(a.len() - 1)]));
        let az: [__m256; 4] =
            std::array::from_fn(|r| _mm256_set1_ps(a.z[(i + r).min(a.len() - 1)]));
        let mut row = [_mm256_set1_ps(f32::INFINITY); 4];
        let mut j = 0;
        while j < full {
            // SAFETY: j + 8 ≤ full ≤ n = len of every plane and of col_min.
            let (bx, by, bz, cm) = unsafe {
                (
                    _mm256_loadu_ps(b.x.as_ptr().add(j)),
                    _mm256_loadu_ps(b.y.as_ptr().add(j)),
                    _mm256_loadu_ps(b.z.as_ptr().add(j)),
                    _mm256_loadu_ps(col_min.as_ptr().add(j)),
                )
            };
            let mut c = cm;
            for r in 0..block {
                let dx = _mm256_sub_ps(ax[r], bx);
                let dy = _mm256_sub_ps(ay[r], by);
                let dz = _mm256_sub_ps(az[r], bz);
                let d = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
                row[r] = _mm256_min_ps(row[r], d);
                c = _mm256_min_ps(c, d);
            }
            // SAFETY: as for the loads.
            unsafe { _mm256_storeu_ps(col_min.as_mut_ptr().add(j), c) };
            j += LANES;
        }
        for (r, lanes) in row.iter().enumerate().take(block) {
            let (px, py, pz) = (a.x[i + r], a.y[i + r], a.z[i + r]);
            row_sum += tail(px, py, pz, b, full, col_min, hmin(*lanes)) as f64;
        }
        i += block;
    }
    let col_sum: f64 = col_min.iter().map(|&c| c as f64).sum();
    row_sum / a.len() as f64 + col_sum / b.len() as f64
}

/// Squared Chamfer distance of two clouds; `scratch` is reused between calls.
pub fn chamfer(a: &Cloud, b: &Cloud, scratch: &mut Vec<f32>) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    scratch.resize(b.len(), 0.0);
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function was compiled for.
        return unsafe { chamfer_avx2(a, b, scratch) };
    }
    chamfer_kernel(a, b, scratch)
}

/// CDs of every (row, col) pair, row-major [rows.len() × cols.len()]; with `symmetric` (the same
/// set on both sides) only i < j is computed and mirrored, the diagonal left at 0.
pub fn cd_matrix(rows: &[Cloud], cols: &[Cloud], symmetric: bool, threads: usize) -> Vec<f64> {
    let (nr, nc) = (rows.len(), cols.len());
    let mut out = vec![0.0f64; nr * nc];
    let next = std::sync::atomic::AtomicUsize::new(0);
    let rows_out: Vec<std::sync::Mutex<&mut [f64]>> = out
        .chunks_mut(nc.max(1))
        .map(std::sync::Mutex::new)
        .collect();
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                let mut scratch = Vec::new();
                let mut row = vec![0.0f64; nc];
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= nr {
                        break;
                    }
                    for j in 0..nc {
                        row[j] = if symmetric && j <= i {
                            0.0
                        } else {
                            chamfer(&rows[i], &cols[j], &mut scratch)
                        };
                    }
                    rows_out[i]
                        .lock()
                        .expect("one worker per row")
                        .copy_from_slice(&row);
                }
            });
        }
    });
    drop(rows_out);
    if symmetric {
        for i in 0..nr {
            for j in 0..i {
                out[i * nc + j] = out[j * nc + i];
            }
        }
    }
    out
}

/// Set-level quality of generated clouds G against references R (docs/method.md §8.3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    /// Coverage: distinct references that are some generated cloud's nearest, over |R|.
    pub cov: f64,
    /// Minimum matching distance: mean over references of the nearest generated CD.
    pub mmd: f64,
    /// Mean over generated clouds of the nearest reference CD (MMD-smp).
    pub mmd_smp: f64,
    /// 1-nearest-neighbour accuracy of the pooled set (ideal 0.5), when computed.
    pub nna: Option<f64>,
    /// 1-NNA accuracy on the references alone.
    pub nna_ref: Option<f64>,
    /// 1-NNA accuracy on the generated clouds alone.
    pub nna_gen: Option<f64>,
}

/// COV, MMD (and 1-NNA with `with_nna`) of `generated` against `references`.
pub fn quality(
    generated: &[Cloud],
    references: &[Cloud],
    with_nna: bool,
    threads: usize,
) -> Quality {
    let (ng, nr) = (generated.len(), references.len());
    if ng == 0 || nr == 0 {
        return Quality::default();
    }
    let m_rg = cd_matrix(references, generated, false, threads); // [r][g]
    let argmin = |v: &[f64]| {
        // Ties go to the lowest subscript.
        let mut best = 0;
        for (k, &x) in v.iter().enumerate() {
            if x < v[best] {
                best = k;
            }
        }
        best
    };
    let mmd = (0..nr)
        .map(|r| {
            m_rg[r * ng..(r + 1) * ng]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
        })
        .sum::<f64>()
        / nr as f64;
    let mut covered = vec![false; nr];
    let mut mmd_smp = 0.0;
    let mut col = vec![0.0f64; nr];
    for g in 0..ng {
        for r in 0..nr {
            col[r] = m_rg[r * ng + g];
        }
        let r = argmin(&col);
        covered[r] = true;
        mmd_smp += col[r];
    }
    let mut q = Quality {
        cov: covered.iter().filter(|&&c| c).count() as f64 / nr as f64,
        mmd,
        mmd_smp: mmd_smp / ng as f64,
        ..Quality::default()
    };
    if with_nna {
        let m_rr = cd_matrix(references, references, true, threads);
        let m_gg = cd_matrix(generated, generated, true, threads);
        // Pooled: references labelled 1, generated 0; each takes its nearest's label (self
        // excluded); ties go to the lowest pooled subscript (references first).
        let mut correct_r = 0usize;
        for r in 0..nr {
            let (mut best, mut label) = (f64::INFINITY, 1);
            for r2 in (0..nr).filter(|&k| k != r) {
                if m_rr[r * nr + r2] < best {
                    (best, label) = (m_rr[r * nr + r2], 1);
                }
            }
            for g in 0..ng {
                if m_rg[r * ng + g] < best {
                    (best, label) = (m_rg[r * ng + g], 0);
                }
            }
            correct_r += (label == 1) as usize;
        }
        let mut correct_g = 0usize;
        for g in 0..ng {
            let (mut best, mut label) = (f64::INFINITY, 0);
            for r in 0..nr {
                if m_rg[r * ng + g] < best {
                    (best, label) = (m_rg[r * ng + g], 1);
                }
            }
            for g2 in (0..ng).filter(|&k| k != g) {
                if m_gg[g * ng + g2] < best {
                    (best, label) = (m_gg[g * ng + g2], 0);
                }
            }
            correct_g += (label == 0) as usize;
        }
        q.nna = Some((correct_r + correct_g) as f64 / (nr + ng) as f64);
        q.nna_ref = Some(correct_r as f64 / nr as f64);
        q.nna_gen = Some(correct_g as f64 / ng as f64);
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random_cloud(rng: &mut impl rand::Rng, n: usize, offset: f32) -> Vec<[f32; 3]> {
        (0..n)
            .map(|_| {
                [
                    rng.random::<f32>() + offset,
                    rng.random::<f32>(),
                    rng.random::<f32>(),
                ]
            })
            .collect()
    }

    #[test]
    fn identical_clouds_have_zero_chamfer_and_a_shift_gives_twice_its_square() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(1);
        let a = random_cloud(&mut rng, 300, 0.0);
        let mut s = Vec::new();
        assert_eq!(chamfer(&Cloud::new(&a), &Cloud::new(&a), &mut s), 0.0);
        // Two single points 3 apart: each side's nearest is 9 away, sides summed: 18.
        let p = Cloud::new(&[[0.0, 0.0, 0.0]]);
        let q = Cloud::new(&[[3.0, 0.0, 0.0]]);
        assert_eq!(chamfer(&p, &q, &mut s), 18.0);
        // A far shift δ along x of a cloud: every nearest is its own shifted copy → 2δ².
        let shifted: Vec<[f32; 3]> = a.iter().map(|p| [p[0] + 10.0, p[1], p[2]]).collect();
        let cd = chamfer(&Cloud::new(&a), &Cloud::new(&shifted), &mut s);
        assert!(cd < 2.0 * 100.0 + 1e-3 && cd > 2.0 * 81.0, "{cd}");
    }

    #[test]
    fn chamfer_matches_a_brute_force_reference() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(2);
        let a = random_cloud(&mut rng, 123, 0.0);
        let b = random_cloud(&mut rng, 77, 0.3);
        let d2 = |p: &[f32; 3], q: &[f32; 3]| {
            (0..3).map(|k| ((p[k] - q[k]) as f64).powi(2)).sum::<f64>()
        };
        let side = |x: &[[f32; 3]], y: &[[f32; 3]]| {
            x.iter()
                .map(|p| y.iter().map(|q| d2(p, q)).fold(f64::INFINITY, f64::min))
                .sum::<f64>()
                / x.len() as f64
        };
        let expected = side(&a, &b) + side(&b, &a);
        let got = chamfer(&Cloud::new(&a), &Cloud::new(&b), &mut Vec::new());
        assert!(
            (got - expected).abs() < 1e-5 * expected,
            "{got} vs {expected}"
        );
    }

    #[test]
    fn a_generated_set_equal_to_the_references_is_perfect_and_separated_sets_are_told_apart() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
        let refs: Vec<Cloud> = (0..12)
            .map(|k| Cloud::new(&random_cloud(&mut rng, 64, k as f32 * 3.0)))
            .collect();
        let q = quality(&refs, &refs, true, 2);
        assert_eq!(q.cov, 1.0);
        assert_eq!(q.mmd, 0.0);
        // Every cloud's nearest (self excluded) is its twin, of the other label: accuracy 0.
        assert_eq!(q.nna, Some(0.0));
        let far: Vec<Cloud> = (0..12)
            .map(|k| Cloud::new(&random_cloud(&mut rng, 64, 1000.0 + k as f32 * 3.0)))
            .collect();
        let q = quality(&far, &refs, true, 2);
        assert_eq!(q.nna, Some(1.0));
        // All far clouds are nearest to the last reference: coverage 1/12.
        assert!((q.cov - 1.0 / 12.0).abs() < 1e-12, "{}", q.cov);
        assert!(q.mmd > 1e5);
    }

    #[test]
    fn cd_matrix_is_the_same_for_any_thread_count_and_symmetric_when_asked() {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(4);
        let set: Vec<Cloud> = (0..7)
            .map(|_| Cloud::new(&random_cloud(&mut rng, 40, 0.0)))
            .collect();
        let a = cd_matrix(&set, &set, true, 1);
        let b = cd_matrix(&set, &set, false, 3);
        for i in 0..7 {
            for j in 0..7 {
                assert!((a[i * 7 + j] - b[i * 7 + j]).abs() < 1e-6, "{i},{j}");
            }
        }
    }
}
