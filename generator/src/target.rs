//! The conditional flow-matching field toward a known formation (docs/method.md §1).
//!
//! Drone i is paired with target point x0ⁱ (by an optimal assignment of the initial cloud) and
//! flown with the CFM conditional field, evaluated closed loop at its current position x:
//!
//!   v = (x0 − (1 − σ_min)·x) / (1 − (1 − σ_min)·t'),   t' = 1 − t.
//!
//! On the path X_t this is the constant target velocity x0 − (1 − σ_min)·ε, and Euler steps on
//! the paper grid land each drone on x0 (up to σ_min). The denominator shrinks to σ_min when the
//! grid evaluates t = 0 (the release grid's last step): a drone that an avoidance layer pushed
//! off its path would then be asked to move (x0 − x)/σ_min in one step. The denominator is
//! therefore floored at Δt, which asks for at most the whole remaining gap in one step; on the
//! paper grid (t ≥ Δt) the floor never applies.
//!
//! With `field.approach = "goal"` the field is instead the goal-directed preferred velocity of
//! the CFM+ORCA baseline (docs/method.md §7.3): v = g − x in model units per unit of flow time,
//! scaled down to `orca.max_speed` when longer. A target file of shape [E, N, 3] gives every
//! episode its own target (episode e flies to cloud e): the CFM+ORCA baseline flies each CFM
//! episode's final shape.

use std::path::PathBuf;

use genswarms_common::config::{Approach, Assignment, FieldSource, Frame, ShowConfig};
use genswarms_common::episode::{model_to_show, show_to_model};
use genswarms_common::planes::{Planes, PlanesMut};
use genswarms_common::points;

use crate::Result;
use crate::field::VelocityField;
use crate::shapes;
use genswarms_common::assign::optimal_assignment;

/// CFM (or goal-directed) field toward a target cloud.
#[derive(Debug, Clone)]
pub struct TargetField {
    /// Target clouds, model frame: one for every episode, or one per episode.
    targets: Vec<Vec<[f32; 3]>>,
    /// Where the target came from (for messages).
    origin: String,
    assignment: Assignment,
    approach: Approach,
    max_speed: f32,
    sigma_min: f32,
    dt: f32,
    scale_m: f32,
    /// Per-drone paired target, model frame, as planes.
    x0: Vec<f32>,
}

impl TargetField {
    /// Builds the field of `config.field`: its target file (in its frame) or built-in shape.
    pub fn from_config(config: &ShowConfig) -> Result<Self> {
        let m = config.drones as usize;
        let scale = config.metrics.scale_m;
        let (targets, origin, path, (assignment, approach)) = match &config.field {
            FieldSource::Target(t) => {
                let is_npy = t
                    .path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
                let clouds = if is_npy {
                    points::read_clouds(&t.path)?
                } else {
                    vec![points::read_points(&t.path)?]
                };
                let clouds = match t.frame {
                    Frame::Model => clouds,
                    Frame::Show => clouds
                        .into_iter()
                        .map(|c| c.into_iter().map(|p| show_to_model(p, scale)).collect())
                        .collect(),
                };
                let origin = t.path.display().to_string();
                (clouds, origin, t.path.clone(), (t.assignment, t.approach))
            }
            FieldSource::Shape(s) => {
                let origin = format!("built-in {}", s.shape.name());
                (
                    vec![shapes::sample(s.shape, m)],
                    origin.clone(),
                    PathBuf::from(origin),
                    (s.assignment, s.approach),
                )
            }
            FieldSource::Category(_) => {
                return Err(genswarms_common::Error::Config {
                    field: "field.source",
                    value: "category".into(),
                    expected: "a target field flies to a shape or a target file, not a category",
                }
                .into());
            }
        };
        let smallest = targets.iter().map(Vec::len).min().unwrap_or(0);
        if smallest < m {
            return Err(genswarms_common::Error::Points {
                path,
                message: format!("holds {smallest} points but the show has {m} drones"),
            }
            .into());
        }
        let last_episode = config.first_episode + config.episodes as u64 - 1;
        if targets.len() > 1 && last_episode >= targets.len() as u64 {
            return Err(genswarms_common::Error::Points {
                path,
                message: format!(
                    "holds {} per-episode targets but the show flies up to episode {last_episode}",
                    targets.len()
                ),
            }
            .into());
        }
        Ok(Self {
            targets,
            origin,
            assignment,
            approach,
            max_speed: config.orca.max_speed,
            sigma_min: config.sample.sigma_min,
            dt: config.dt(),
            scale_m: scale,
            x0: Vec::new(),
        })
    }

    /// Where the target came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The target point paired with each drone (model frame), valid after `begin_episode`.
    pub fn paired_targets(&self) -> Option<Planes<'_>> {
        Planes::new(&self.x0, self.x0.len() / 3)
    }
}

impl VelocityField for TargetField {
    fn name(&self) -> &'static str {
        match self.approach {
            Approach::Cfm => "cfm-target",
            Approach::Goal => "goal",
        }
    }

    fn begin_episode(
        &mut self,
        _config: &ShowConfig,
        episode: u64,
        _seed: u64,
        initial: Planes<'_>,
    ) -> Result<()> {
        let m = initial.len();
        let target = match self.targets.len() {
            1 => &self.targets[0],
            _ => self
                .targets
                .get(episode as usize)
                .expect("from_config checked the episode range"),
        };
        let start: Vec<[f32; 3]> = (0..m)
            .map(|i| show_to_model(initial.point(i), self.scale_m))
            .collect();
        let pairs: Vec<usize> = match self.assignment {
            Assignment::Optimal => optimal_assignment(&start, target).map_err(|source| {
                genswarms_common::Error::Assign {
                    origin: self.origin.clone(),
                    source,
                }
            })?,
            Assignment::Index => (0..m).collect(),
        };
        self.x0 = vec![0.0; 3 * m];
        for (i, &j) in pairs.iter().enumerate() {
            let p = target[j];
            self.x0[i] = p[0];
            self.x0[m + i] = p[1];
            self.x0[2 * m + i] = p[2];
        }
        Ok(())
    }

    fn field(&mut self, t: f32, positions: Planes<'_>, out: PlanesMut<'_>) {
        let m = positions.len();
        debug_assert_eq!(self.x0.len(), 3 * m, "begin_episode ran for this swarm");
        let keep = 1.0 - self.sigma_min;
        let t_rev = 1.0 - t;
        let denom = (1.0 - keep * t_rev).max(self.dt);
        let (tx, rest) = self.x0.split_at(m);
        let (ty, tz) = rest.split_at(m);
        for i in 0..m {
            let x = show_to_model(positions.point(i), self.scale_m);
            let v = match self.approach {
                Approach::Cfm => [
                    (tx[i] - keep * x[0]) / denom,
                    (ty[i] - keep * x[1]) / denom,
                    (tz[i] - keep * x[2]) / denom,
                ],
                Approach::Goal => genswarms_common::approach::capped(
                    [tx[i] - x[0], ty[i] - x[1], tz[i] - x[2]],
                    self.max_speed,
                ),
            };
            let s = model_to_show(v, self.scale_m);
            out.x[i] = s[0];
            out.y[i] = s[1];
            out.z[i] = s[2];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use genswarms_common::episode::initial_positions;

    fn config(m: u32, k: u32) -> ShowConfig {
        ShowConfig {
            drones: m,
            steps: k,
            ..ShowConfig::default()
        }
    }

    /// Open-loop Euler over the paper grid with the field, in the show frame.
    fn fly(c: &ShowConfig) -> (TargetField, Vec<f32>) {
        let mut f = TargetField::from_config(c).unwrap();
        let mut x = initial_positions(c, 0).unwrap();
        let m = c.drones as usize;
        f.begin_episode(c, 0, 0, Planes::new(&x, m).unwrap())
            .unwrap();
        let mut v = vec![0.0; 3 * m];
        for k in 0..c.steps {
            f.field(
                c.t_flow(k),
                Planes::new(&x, m).unwrap(),
                PlanesMut::new(&mut v, m).unwrap(),
            );
            for (xi, vi) in x.iter_mut().zip(&v) {
                *xi += c.dt() * vi;
            }
        }
        (f, x)
    }

    #[test]
    fn euler_on_the_paper_grid_lands_every_drone_on_its_target() {
        let c = config(256, 100);
        let (f, x) = fly(&c);
        let x0 = f.paired_targets().unwrap();
        let m = 256;
        for i in 0..m {
            let p = show_to_model([x[i], x[m + i], x[2 * m + i]], c.metrics.scale_m);
            let q = x0.point(i);
            let err = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt();
            // σ_min = 1e-4 of the unit noise remains, plus f32 rounding.
            assert!(err < 2e-3, "drone {i}: {err}");
        }
    }

    #[test]
    fn on_the_path_the_field_is_the_cfm_target_velocity() {
        // X_t = (σ + (1−σ)t)ε + (1−t)x0 ⇒ v = x0 − (1−σ)ε (docs/method.md §1), in model units.
        let c = config(1, 10);
        let mut f = TargetField::from_config(&c).unwrap();
        let s = c.metrics.scale_m;
        let eps = [0.3f32, -1.2, 0.7];
        f.begin_episode(
            &c,
            0,
            0,
            Planes::new(&[eps[0] * s, -eps[2] * s, eps[1] * s], 1).unwrap(),
        )
        .unwrap();
        let x0 = f.paired_targets().unwrap().point(0);
        let sigma = c.sample.sigma_min;
        for t in [0.9f32, 0.5, 0.2] {
            let xt: [f32; 3] =
                std::array::from_fn(|k| (sigma + (1.0 - sigma) * t) * eps[k] + (1.0 - t) * x0[k]);
            let shown = model_to_show(xt, s);
            let mut out = [0.0f32; 3];
            f.field(
                t,
                Planes::new(&shown, 1).unwrap(),
                PlanesMut::new(&mut out, 1).unwrap(),
            );
            let v = show_to_model(out, s);
            for k in 0..3 {
                let expected = x0[k] - (1.0 - sigma) * eps[k];
                assert!(
                    (v[k] - expected).abs() < 1e-4,
                    "t={t} k={k}: {} vs {expected}",
                    v[k]
                );
            }
        }
    }

    #[test]
    fn release_grid_last_step_never_asks_more_than_the_whole_gap() {
        let c = ShowConfig {
            drones: 1,
            ..ShowConfig::release()
        };
        let mut f = TargetField::from_config(&c).unwrap();
        f.begin_episode(&c, 0, 0, Planes::new(&[0.0, 0.0, 0.0], 1).unwrap())
            .unwrap();
        let x0 = f.paired_targets().unwrap().point(0);
        // A drone 1 unit away from its target at t = 0.
        let off = [x0[0] + 1.0, x0[1], x0[2]];
        let pos = model_to_show(off, c.metrics.scale_m);
        let mut out = [0.0f32; 3];
        f.field(
            0.0,
            Planes::new(&pos, 1).unwrap(),
            PlanesMut::new(&mut out, 1).unwrap(),
        );
        let v = show_to_model(out, c.metrics.scale_m);
        let step = v[0] * c.dt();
        assert!(
            step.is_finite() && step.abs() <= 1.0 + 1e-3,
            "one step moves {step}"
        );
    }

    #[test]
    fn goal_approach_prefers_the_gap_capped_at_max_speed_per_episode_target() {
        let dir = std::env::temp_dir().join(format!("gs-goal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("two.npy");
        // Two episodes of one drone: targets (1, 0, 0) and (0, 20, 0), model units.
        points::write_npy_f32(&path, &[2, 1, 3], &[1.0, 0.0, 0.0, 0.0, 20.0, 0.0]).unwrap();
        let mut c = config(1, 10);
        c.episodes = 2;
        c.field = FieldSource::Target(genswarms_common::config::TargetFile {
            assignment: Assignment::Index,
            approach: Approach::Goal,
            ..genswarms_common::config::TargetFile::new(path)
        });
        let s = c.metrics.scale_m;
        let origin = [0.0f32; 3];
        let mut f = TargetField::from_config(&c).unwrap();
        for (episode, expected) in [(0u64, [1.0f32, 0.0, 0.0]), (1, [0.0, 6.0, 0.0])] {
            f.begin_episode(&c, episode, 0, Planes::new(&origin, 1).unwrap())
                .unwrap();
            let mut out = [0.0f32; 3];
            f.field(
                0.5,
                Planes::new(&origin, 1).unwrap(),
                PlanesMut::new(&mut out, 1).unwrap(),
            );
            let v = show_to_model(out, s);
            for k in 0..3 {
                assert!(
                    (v[k] - expected[k]).abs() < 1e-5,
                    "episode {episode}: {v:?}"
                );
            }
        }
        // A third episode has no target: a clear error before the show starts.
        c.episodes = 3;
        let e = TargetField::from_config(&c).unwrap_err().to_string();
        assert!(
            e.contains("2 per-episode targets") && e.contains("episode 2"),
            "{e}"
        );
    }

    #[test]
    fn too_small_a_target_file_is_reported() {
        let dir = std::env::temp_dir().join(format!("gs-target-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("three.csv");
        std::fs::write(&path, "0,0,0\n1,0,0\n0,1,0\n").unwrap();
        let mut c = config(8, 10);
        c.field = FieldSource::Target(genswarms_common::config::TargetFile::new(path));
        let e = TargetField::from_config(&c).unwrap_err().to_string();
        assert!(
            e.contains("three.csv") && e.contains("3 points") && e.contains("8 drones"),
            "{e}"
        );
    }
}
