//! Smoothness and energy of trajectories: ACC, JERK, DIR, DIST (docs/method.md §8.5).
//!
//! Frames X⁽⁰⁾…X⁽ᶠ⁻¹⁾ in metres, time unit one frame: v_k = X⁽ᵏ⁺¹⁾ − X⁽ᵏ⁾, a_k = v_{k+1} − v_k,
//! j_k = a_{k+1} − a_k. ACC = mean over (k, i) of ‖a‖, JERK = mean ‖j‖, DIR = mean over drones
//! of the population std over k of the turning angle between v_k and v_{k+1} (0 when either
//! speed is below 1e-12), DIST = mean over drones of Σ‖v‖.
//!
//! [`Smoothness`] accumulates them frame by frame in O(M) memory (what the live monitor keeps);
//! [`smoothness_of`] computes them from a whole trajectory by the definitions, as the offline
//! reference the live values are checked against.

use serde::{Deserialize, Serialize};

/// The four metrics (per frame units: m, m/frame², m/frame³, rad).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SmoothnessMetrics {
    /// Mean acceleration norm (m/frame²).
    pub acc: f64,
    /// Mean jerk norm (m/frame³).
    pub jerk: f64,
    /// Mean over drones of the std of turning angles (rad).
    pub dir: f64,
    /// Mean path length (m).
    pub dist: f64,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn angle(u: [f64; 3], v: [f64; 3]) -> f64 {
    let (nu, nv) = (norm(u), norm(v));
    if nu < 1e-12 || nv < 1e-12 {
        return 0.0; // docs/method.md §8.5 (the reference gives NaN, pitfall P14)
    }
    let c = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / (nu * nv);
    c.clamp(-1.0, 1.0).acos()
}

/// Live accumulator over the frames of one episode.
#[derive(Debug, Clone, Default)]
pub struct Smoothness {
    prev_x: Vec<[f64; 3]>,
    prev_v: Vec<[f64; 3]>,
    prev_a: Vec<[f64; 3]>,
    frames: usize,
    acc_sum: f64,
    acc_n: u64,
    jerk_sum: f64,
    jerk_n: u64,
    /// Per drone: path length, and Welford count/mean/M2 of the turning angles.
    dist: Vec<f64>,
    dir_n: Vec<u64>,
    dir_mean: Vec<f64>,
    dir_m2: Vec<f64>,
}

impl Smoothness {
    /// Adds the next frame (positions of every drone, metres).
    pub fn push(&mut self, frame: impl ExactSizeIterator<Item = [f32; 3]>) {
        let m = frame.len();
        if self.frames == 0 {
            self.prev_x.clear();
            self.prev_x.extend(frame.map(|p| p.map(f64::from)));
            self.dist = vec![0.0; m];
            self.dir_n = vec![0; m];
            self.dir_mean = vec![0.0; m];
            self.dir_m2 = vec![0.0; m];
            self.frames = 1;
            return;
        }
        let have_v = self.frames >= 2;
        let have_a = self.frames >= 3;
        self.prev_v.resize(m, [0.0; 3]);
        self.prev_a.resize(m, [0.0; 3]);
        for (i, p) in frame.enumerate() {
            let x = p.map(f64::from);
            let v = sub(x, self.prev_x[i]);
            self.dist[i] += norm(v);
            if have_v {
                let a = sub(v, self.prev_v[i]);
                self.acc_sum += norm(a);
                self.acc_n += 1;
                let theta = angle(self.prev_v[i], v);
                self.dir_n[i] += 1;
                let d = theta - self.dir_mean[i];
                self.dir_mean[i] += d / self.dir_n[i] as f64;
                self.dir_m2[i] += d * (theta - self.dir_mean[i]);
                if have_a {
                    self.jerk_sum += norm(sub(a, self.prev_a[i]));
                    self.jerk_n += 1;
                }
                self.prev_a[i] = a;
            }
            self.prev_v[i] = v;
            self.prev_x[i] = x;
        }
        self.frames += 1;
    }

    /// Frames seen.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The metrics so far.
    pub fn metrics(&self) -> SmoothnessMetrics {
        let m = self.dist.len().max(1) as f64;
        let dir = self
            .dir_n
            .iter()
            .zip(&self.dir_m2)
            .map(|(&n, &m2)| if n > 0 { (m2 / n as f64).sqrt() } else { 0.0 })
            .sum::<f64>()
            / m;
        SmoothnessMetrics {
            acc: if self.acc_n > 0 {
                self.acc_sum / self.acc_n as f64
            } else {
                0.0
            },
            jerk: if self.jerk_n > 0 {
                self.jerk_sum / self.jerk_n as f64
            } else {
                0.0
            },
            dir,
            dist: self.dist.iter().sum::<f64>() / m,
        }
    }
}

/// The metrics of a whole trajectory (`frames[k][i]`, metres), straight from the definitions.
pub fn smoothness_of(frames: &[Vec<[f32; 3]>]) -> SmoothnessMetrics {
    let f = frames.len();
    let m = frames.first().map_or(0, Vec::len);
    if f < 2 || m == 0 {
        return SmoothnessMetrics::default();
    }
    let x = |k: usize, i: usize| frames[k][i].map(f64::from);
    let v: Vec<Vec<[f64; 3]>> = (0..f - 1)
        .map(|k| (0..m).map(|i| sub(x(k + 1, i), x(k, i))).collect())
        .collect();
    let a: Vec<Vec<[f64; 3]>> = (0..v.len().saturating_sub(1))
        .map(|k| (0..m).map(|i| sub(v[k + 1][i], v[k][i])).collect())
        .collect();
    let mean_norm = |w: &[Vec<[f64; 3]>]| {
        let n = w.len() * m;
        if n == 0 {
            0.0
        } else {
            w.iter().flatten().map(|&u| norm(u)).sum::<f64>() / n as f64
        }
    };
    let j: Vec<Vec<[f64; 3]>> = (0..a.len().saturating_sub(1))
        .map(|k| (0..m).map(|i| sub(a[k + 1][i], a[k][i])).collect())
        .collect();
    let dir = (0..m)
        .map(|i| {
            let th: Vec<f64> = (0..v.len().saturating_sub(1))
                .map(|k| angle(v[k][i], v[k + 1][i]))
                .collect();
            if th.is_empty() {
                return 0.0;
            }
            let mean = th.iter().sum::<f64>() / th.len() as f64;
            (th.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / th.len() as f64).sqrt()
        })
        .sum::<f64>()
        / m as f64;
    let dist = (0..m)
        .map(|i| v.iter().map(|vk| norm(vk[i])).sum::<f64>())
        .sum::<f64>()
        / m as f64;
    SmoothnessMetrics {
        acc: mean_norm(&a),
        jerk: mean_norm(&j),
        dir,
        dist,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn live(frames: &[Vec<[f32; 3]>]) -> SmoothnessMetrics {
        let mut s = Smoothness::default();
        for f in frames {
            s.push(f.iter().copied());
        }
        s.metrics()
    }

    #[test]
    fn constant_acceleration_gives_exact_acc_and_zero_jerk() {
        // x_k = ½ a k², a = (0.5, 0, 0.25): every second difference is a itself.
        let a = [0.5f32, 0.0, 0.25];
        let frames: Vec<Vec<[f32; 3]>> = (0..12)
            .map(|k| vec![a.map(|c| 0.5 * c * (k * k) as f32), [1.0, 2.0, 3.0]])
            .collect();
        for m in [live(&frames), smoothness_of(&frames)] {
            let norm_a = ((0.5f64).powi(2) + 0.25f64.powi(2)).sqrt();
            // Drone 0 accelerates, drone 1 rests: the mean over (k, i) is half.
            assert!((m.acc - norm_a / 2.0).abs() < 1e-6, "{m:?}");
            assert!(m.jerk.abs() < 1e-6, "{m:?}");
        }
    }

    #[test]
    fn a_straight_constant_speed_path_has_zero_acc_jerk_dir_and_its_length() {
        let frames: Vec<Vec<[f32; 3]>> =
            (0..11).map(|k| vec![[k as f32 * 2.0, 0.0, 0.0]]).collect();
        for m in [live(&frames), smoothness_of(&frames)] {
            assert_eq!((m.acc, m.jerk, m.dir), (0.0, 0.0, 0.0));
            assert!((m.dist - 20.0).abs() < 1e-9);
        }
    }

    #[test]
    fn dir_is_zero_on_a_circle_and_pi_over_4_for_alternating_right_angle_turns() {
        let circle: Vec<Vec<[f32; 3]>> = (0..40)
            .map(|k| {
                let t = k as f32 * 0.2;
                vec![[10.0 * t.cos(), 10.0 * t.sin(), 0.0]]
            })
            .collect();
        let m = live(&circle);
        assert!(m.dir < 1e-5, "constant turning: std 0, got {}", m.dir);
        // Alternate turns of 0 and 90 degrees: angles {0, π/2, 0, π/2, …}, std π/4.
        let mut p = [0.0f32, 0.0, 0.0];
        // Steps x, x, y, y, x, x, …: turns 0, π/2, 0, π/2, … (16 turns from 17 steps).
        let dirs = [
            [1.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let mut frames = vec![vec![p]];
        for k in 0..17 {
            let d = dirs[k % 4];
            p = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
            frames.push(vec![p]);
        }
        let (l, o) = (live(&frames), smoothness_of(&frames));
        assert!((l.dir - o.dir).abs() < 1e-12);
        assert!(
            (l.dir - std::f64::consts::FRAC_PI_4).abs() < 1e-6,
            "{}",
            l.dir
        );
    }

    #[test]
    fn live_accumulation_agrees_with_the_definitions_on_a_random_walk() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(8);
        let mut pos = vec![[0.0f32; 3]; 50];
        let mut frames = vec![pos.clone()];
        for _ in 0..60 {
            for p in &mut pos {
                for c in p.iter_mut() {
                    *c += rng.random::<f32>() - 0.5;
                }
            }
            frames.push(pos.clone());
        }
        let (l, o) = (live(&frames), smoothness_of(&frames));
        for (a, b) in [
            (l.acc, o.acc),
            (l.jerk, o.jerk),
            (l.dir, o.dir),
            (l.dist, o.dist),
        ] {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{l:?} vs {o:?}");
        }
        assert!(l.dir <= std::f64::consts::FRAC_PI_2);
        assert!(l.jerk <= 2.0 * l.acc + 1e-9, "JERK ≤ 2·ACC");
    }
}
