//! Per-shape normalisation (docs/method.md §3.3).

use serde::{Deserialize, Serialize};

/// How a cloud is centred and scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[clap(rename_all = "snake_case")]
pub enum ScaleMode {
    /// Mean of the points, divided by the pooled std of all 3·N coordinates (unbiased):
    /// the paper profile ("an isotropic Gaussian per shape").
    ShapeUnit,
    /// Centre of the bounding box, divided by half its longest side (longest side → [−1, 1]):
    /// the release profile.
    ShapeBbox,
}

/// Normalises `pts` in place; returns (shift, scale) as applied: p ← (p − shift)/scale.
pub fn normalize(pts: &mut [[f32; 3]], mode: ScaleMode) -> ([f64; 3], f64) {
    let n = pts.len().max(1) as f64;
    let (shift, scale) = match mode {
        ScaleMode::ShapeUnit => {
            let mut mean = [0.0f64; 3];
            for p in pts.iter() {
                for k in 0..3 {
                    mean[k] += p[k] as f64;
                }
            }
            mean.iter_mut().for_each(|m| *m /= n);
            // DPM's `pc.flatten().std()`: all 3·N raw coordinates about their one pooled mean.
            let pooled = mean.iter().sum::<f64>() / 3.0;
            let count = 3.0 * n;
            let var = pts
                .iter()
                .flatten()
                .map(|&v| (v as f64 - pooled).powi(2))
                .sum::<f64>();
            let std = (var / (count - 1.0).max(1.0)).sqrt();
            (mean, std)
        }
        ScaleMode::ShapeBbox => {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for p in pts.iter() {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] as f64);
                    hi[k] = hi[k].max(p[k] as f64);
                }
            }
            let centre = [
                0.5 * (lo[0] + hi[0]),
                0.5 * (lo[1] + hi[1]),
                0.5 * (lo[2] + hi[2]),
            ];
            let half = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max) / 2.0;
            (centre, half)
        }
    };
    let scale = if scale > 0.0 && scale.is_finite() {
        scale
    } else {
        1.0
    };
    for p in pts.iter_mut() {
        for k in 0..3 {
            p[k] = ((p[k] as f64 - shift[k]) / scale) as f32;
        }
    }
    (shift, scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_unit_centres_on_the_mean_and_scales_by_the_pooled_raw_std() {
        let mut pts: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let t = i as f32 * 0.37;
                [
                    3.0 + 2.0 * t.sin(),
                    -1.0 + 0.5 * t.cos(),
                    10.0 + 0.1 * (t * 3.0).sin(),
                ]
            })
            .collect();
        // numpy: np.std(P.flatten(), ddof=1), computed by hand here.
        let flat: Vec<f64> = pts.iter().flatten().map(|&v| v as f64).collect();
        let mu = flat.iter().sum::<f64>() / flat.len() as f64;
        let expected =
            (flat.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / (flat.len() - 1) as f64).sqrt();
        let (_, scale) = normalize(&mut pts, ScaleMode::ShapeUnit);
        assert!((scale - expected).abs() < 1e-9 * expected);
        let n = pts.len() as f64;
        for k in 0..3 {
            let m = pts.iter().map(|p| p[k] as f64).sum::<f64>() / n;
            assert!(m.abs() < 1e-6, "axis {k} mean {m}");
        }
    }

    #[test]
    fn shape_bbox_puts_the_longest_side_on_minus_one_to_one() {
        let mut pts = vec![[0.0, 0.0, 0.0], [4.0, 1.0, 2.0], [2.0, 0.5, -2.0]];
        normalize(&mut pts, ScaleMode::ShapeBbox);
        let xs: Vec<f32> = pts.iter().map(|p| p[0]).collect();
        assert_eq!(xs, vec![-1.0, 1.0, 0.0]);
        assert!(pts.iter().flatten().all(|v| v.abs() <= 1.0 + 1e-6));
    }
}
