//! What defines an episode apart from the config: its seed, its initial cloud, and the mapping
//! between the model frame and the show frame.
//!
//! The navigator owns the drones, so it draws X_T; the generator only ever sees positions it is
//! sent. Both, and the in-process reference used by the tests, call these functions, so the
//! same config and seed always give the same show.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::ShowConfig;
use crate::error::Result;
use crate::points;

/// Random streams drawn from one episode seed; each tag gives an independent stream.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Stream {
    /// The initial cloud X_T.
    Start = 1,
    /// The generator's latent draw w.
    Latent = 2,
    /// The diffusion sampler's noise ξ, tick after tick.
    Diffusion = 3,
}

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of episode `episode` of a run with base seed `seed`.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    splitmix64(seed ^ splitmix64(episode))
}

/// A portable, seeded generator for one stream of one episode (ChaCha8: identical on every
/// machine and rand version that keeps ChaCha8).
pub fn rng(episode_seed: u64, stream: Stream) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(splitmix64(episode_seed ^ splitmix64(stream as u64)))
}

/// Maps a model-frame vector (model units, Y up) to the show frame (metres, Z up):
/// (x, y, z)_show = s · (x, −z, y)_model (docs/formats.md §1).
#[inline]
pub fn model_to_show(p: [f32; 3], scale_m: f32) -> [f32; 3] {
    [p[0] * scale_m, -p[2] * scale_m, p[1] * scale_m]
}

/// Inverse of [`model_to_show`].
#[inline]
pub fn show_to_model(p: [f32; 3], scale_m: f32) -> [f32; 3] {
    [p[0] / scale_m, p[2] / scale_m, -p[1] / scale_m]
}

/// The initial positions of episode `episode`, as show-frame planes (3·M values, metres).
///
/// Without a start file: X_T ~ N(0, I) in model units (docs/method.md §5.1), converted to the
/// show frame. With one: its points (metres), which must number exactly M.
pub fn initial_positions(config: &ShowConfig, episode: u64) -> Result<Vec<f32>> {
    let m = config.drones as usize;
    let scale = config.metrics.scale_m;
    if let Some(path) = &config.start.path {
        let pts = points::read_points(path)?;
        if pts.len() != m {
            return Err(crate::Error::Points {
                path: path.clone(),
                message: format!("holds {} points but the show has {m} drones", pts.len()),
            });
        }
        return Ok(crate::planes::to_planes(&pts));
    }
    let mut rng = rng(episode_seed(config.seed, episode), Stream::Start);
    let mut out = vec![0.0f32; 3 * m];
    for i in 0..m {
        let p: [f32; 3] = [
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        ];
        let s = model_to_show(p, scale);
        out[i] = s[0];
        out[m + i] = s[1];
        out[2 * m + i] = s[2];
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_maps_are_inverse_and_put_model_up_on_show_z() {
        let p = [0.5, 2.0, -1.0];
        let s = model_to_show(p, 10.0);
        assert_eq!(s, [5.0, 10.0, 20.0]);
        let back = show_to_model(s, 10.0);
        for (a, b) in back.iter().zip(p) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn initial_cloud_is_deterministic_per_seed_and_episode() {
        let c = ShowConfig {
            drones: 64,
            ..ShowConfig::default()
        };
        let a = initial_positions(&c, 0).unwrap();
        assert_eq!(a, initial_positions(&c, 0).unwrap());
        assert_ne!(a, initial_positions(&c, 1).unwrap());
        let d = ShowConfig {
            seed: 1,
            ..c.clone()
        };
        assert_ne!(a, initial_positions(&d, 0).unwrap());
    }

    #[test]
    fn initial_cloud_is_standard_normal_in_model_units() {
        let c = ShowConfig {
            drones: 20_000,
            ..ShowConfig::default()
        };
        let a = initial_positions(&c, 3).unwrap();
        let s = c.metrics.scale_m as f64;
        let n = a.len() as f64;
        let mean = a.iter().map(|&v| v as f64 / s).sum::<f64>() / n;
        let var = a
            .iter()
            .map(|&v| (v as f64 / s - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "var {var}");
    }
}
