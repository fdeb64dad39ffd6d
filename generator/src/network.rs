//! The Gen-Swarms field: the trained velocity network v_θ(X_t, t, z) evaluated at the drones'
//! actual positions every tick (closed loop, docs/method.md §5.4).
//!
//! Each episode draws w ~ N(0, I) from the episode seed, maps it through the category's flow
//! prior to z = F_α(w | c), and keeps z for the whole episode. Positions arrive in the show
//! frame (metres, Z up); the network works in model units (Y up); the field goes back in show
//! units (metres per unit of flow time). The navigator owns X_T, so M may be any number of
//! drones, not only the 2048 points of the training clouds.
//!
//! The Diffusion baseline (docs/method.md §7.1) runs through the same node: with a diffusion model
//! tick k is DDPM step t = T − k, and the field is that step's displacement divided by Δt, so
//! the navigator's Euler step (without avoidance) reproduces DPM's stochastic update; its noise
//! ξ is drawn from the episode seed.

use std::path::{Path, PathBuf};

use burn::tensor::{Tensor, TensorData};
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use genswarms_common::config::{Grid, Objective, ShowConfig};
use genswarms_common::episode::{Stream, model_to_show, rng, show_to_model};
use genswarms_common::planes::{Planes, PlanesMut};

use crate::data::Category;
use crate::field::VelocityField;
use crate::model::diffusion::{self, Schedule};
use crate::model::kernel::FieldKernel;
use crate::model::{self, GenSwarms, ModelConfig, weights};

/// A model compiled into the binary: its folder name, config and weights.
struct Bundled {
    folder: &'static str,
    config: &'static str,
    weights: &'static [u8],
}

/// The bundled Gen-Swarms (CFM) model (see docs/model.md for how it was trained).
const BUNDLED_CFM: Bundled = Bundled {
    folder: "models/default",
    config: include_str!("../../models/default/model.toml"),
    weights: include_bytes!("../../models/default/model.safetensors"),
};

/// The bundled Diffusion-baseline model (see docs/model.md).
const BUNDLED_DIFFUSION: Bundled = Bundled {
    folder: "models/diffusion",
    config: include_str!("../../models/diffusion/model.toml"),
    weights: include_bytes!("../../models/diffusion/model.safetensors"),
};

/// The bundled Gen-Swarms model's config (TOML).
pub const BUNDLED_CONFIG: &str = BUNDLED_CFM.config;

/// Loads the model of `dir`, or the bundled Gen-Swarms model.
pub fn load_model(dir: Option<&Path>) -> crate::Result<(ModelConfig, GenSwarms)> {
    load_model_for(dir, Objective::Cfm)
}

/// Loads the model of `dir`, or the bundled model of `objective`.
pub fn load_model_for(
    dir: Option<&Path>,
    objective: Objective,
) -> crate::Result<(ModelConfig, GenSwarms)> {
    let device = model::cpu();
    if let Some(d) = dir {
        return Ok(weights::load_dir(d, &device)?);
    }
    let bundled = bundled(objective);
    let folder = format!("<bundled>/{}", bundled.folder);
    let config = weights::parse_config(bundled.config, &PathBuf::from(&folder).join("model.toml"))?;
    let path = PathBuf::from(&folder).join("model.safetensors");
    let model = weights::from_safetensors(&config, bundled.weights.to_vec(), &path, &device)?;
    Ok((config, model))
}

/// Where the weights `load_model_for(dir, objective)` loads come from: the folder (or the
/// bundled folder's name) and the SHA-256 of its `model.safetensors`, so a result can say which
/// weights made it.
pub fn weights_provenance(
    dir: Option<&Path>,
    objective: Objective,
) -> crate::Result<WeightsProvenance> {
    use crate::train::data::sha256_hex;
    Ok(match dir {
        Some(d) => {
            let (_, bytes) = weights::read_weights(d)?;
            WeightsProvenance {
                folder: d.display().to_string(),
                bundled: false,
                sha256: sha256_hex(&bytes),
            }
        }
        None => {
            let bundled = bundled(objective);
            WeightsProvenance {
                folder: bundled.folder.to_string(),
                bundled: true,
                sha256: sha256_hex(bundled.weights),
            }
        }
    })
}

/// The model compiled in for `objective`.
fn bundled(objective: Objective) -> &'static Bundled {
    match objective {
        Objective::Cfm => &BUNDLED_CFM,
        Objective::Diffusion => &BUNDLED_DIFFUSION,
    }
}

/// A model's folder and the SHA-256 of its weights file.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct WeightsProvenance {
    /// The folder given, or the folder the bundled weights were compiled from.
    pub folder: String,
    /// Whether the weights are the ones compiled into the binary (no folder was given).
    #[serde(default)]
    pub bundled: bool,
    /// SHA-256 of `model.safetensors`, hex.
    pub sha256: String,
}

/// Parses a category name, listing the valid ones on failure.
pub fn parse_category(name: &str, served: &[Category]) -> crate::Result<Category> {
    let found = Category::ALL.iter().find(|c| c.name() == name).copied();
    match found {
        Some(c) if served.contains(&c) => Ok(c),
        _ => Err(crate::Error::Category {
            name: name.to_string(),
            served: served
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

/// The network as a [`VelocityField`].
pub struct NetworkField {
    config: ModelConfig,
    model: GenSwarms,
    /// The categories the episodes take turns at (`field.category`).
    categories: Vec<Category>,
    /// The current episode's.
    category: Category,
    scale_m: f32,
    z: Option<Tensor<2>>,
    input: Vec<f32>,
    /// The CFM field on the matrix kernel (`None` for a diffusion model), the episode's
    /// latent as values, and the field's output (model units, M×3), reused tick to tick.
    kernel: Option<FieldKernel>,
    z_values: Vec<f32>,
    output: Vec<f32>,
    /// The diffusion model's schedule, Δt and the episode's noise stream.
    diffusion: Option<DiffusionSampler>,
}

/// What a diffusion model needs besides the network: its schedule, the show's Δt and the noise
/// stream ξ of the current episode.
struct DiffusionSampler {
    schedule: Schedule,
    dt: f32,
    noise: ChaCha8Rng,
}

impl NetworkField {
    /// The field of `config.field.category` (one category, or several that take turns over
    /// the episodes) from `config.field.model` (or the bundled model).
    pub fn from_config(config: &ShowConfig) -> crate::Result<Self> {
        let names = match config.field.categories() {
            names if names.is_empty() => vec!["airplane"],
            names => names,
        };
        let objective = config.field.objective();
        let model_dir = config.field.category().and_then(|c| c.model.as_deref());
        let (model_config, model) = load_model_for(model_dir, objective)?;
        if model_config.objective != objective {
            return Err(genswarms_common::Error::Config {
                field: "field.objective",
                value: objective.name().into(),
                expected: if model_config.objective == Objective::Diffusion {
                    "\"diffusion\": the model in field.model is a diffusion model"
                } else {
                    "\"cfm\": the model in field.model is a CFM model"
                },
            }
            .into());
        }
        let categories = names
            .iter()
            .map(|name| parse_category(name, &model_config.categories))
            .collect::<crate::Result<Vec<_>>>()?;
        let diffusion = match objective {
            Objective::Cfm => None,
            Objective::Diffusion => {
                let schedule = Schedule::default();
                if config.steps as usize != schedule.steps() {
                    return Err(genswarms_common::Error::Config {
                        field: "steps",
                        value: config.steps.to_string(),
                        expected: "must be 100 for the diffusion model (one tick per DDPM step)",
                    }
                    .into());
                }
                if config.sample.grid != Grid::Paper {
                    return Err(genswarms_common::Error::Config {
                        field: "sample.grid",
                        value: "release".into(),
                        expected: "\"paper\" for the diffusion model (tick k is DDPM step T − k)",
                    }
                    .into());
                }
                Some(DiffusionSampler {
                    schedule,
                    dt: config.dt(),
                    noise: rng(0, Stream::Diffusion),
                })
            }
        };
        Ok(Self {
            kernel: FieldKernel::new(&model.velocity).map(|k| {
                k.with_threads(genswarms_common::threads::resolve(
                    config.generator.threads as usize,
                ))
            }),
            config: model_config,
            model,
            category: categories[0],
            categories,
            scale_m: config.metrics.scale_m,
            z: None,
            input: Vec::new(),
            z_values: Vec::new(),
            output: Vec::new(),
            diffusion,
        })
    }

    /// The shape latent of an episode seed: z = F_α(w | c), w ~ N(0, I).
    pub fn latent(&self, episode_seed: u64) -> Tensor<2> {
        let device = model::cpu();
        let mut r = rng(episode_seed, Stream::Latent);
        let d = self.config.latent_dim;
        let w: Vec<f32> = (0..d).map(|_| StandardNormal.sample(&mut r)).collect();
        let w = Tensor::<2>::from_data(TensorData::new(w, [1, d]), &device);
        let c = model::one_hot(&self.config, &[self.category], &device);
        self.model.latent(w, c)
    }

    /// Sets the episode's latent (`latent(seed)`), and its values for the kernel.
    fn set_latent(&mut self, episode_seed: u64) {
        let z = self.latent(episode_seed);
        self.z_values = z
            .to_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .expect("a float tensor");
        self.z = Some(z);
    }

    /// v_θ at `self.input` (model units, M×3 row-major) and flow time `t` into
    /// `self.output`; for a diffusion model, the displacement of DDPM step round(t·T) divided
    /// by Δt.
    fn velocity(&mut self, t: f32) {
        let z = self.z.clone().expect("set_latent ran first");
        if let Some(kernel) = &mut self.kernel {
            kernel.field(&self.input, t, &self.z_values, &mut self.output);
            return;
        }
        let device = model::cpu();
        let m = self.input.len() / 3;
        let x = Tensor::<3>::from_data(TensorData::new(self.input.clone(), [1, m, 3]), &device);
        let v = match &mut self.diffusion {
            None => {
                let t = Tensor::<2>::full([1, 1], t, &device);
                self.model.velocity.field(x, t, z)
            }
            Some(d) => {
                let steps = d.schedule.steps();
                let step = ((t * steps as f32).round() as usize).clamp(1, steps);
                let next = diffusion::step(
                    &self.model.velocity,
                    &d.schedule,
                    step,
                    x.clone(),
                    z,
                    &mut d.noise,
                );
                (next - x).div_scalar(d.dt)
            }
        };
        self.output = v.into_data().try_to_vec::<f32>().expect("a float tensor");
    }
}

impl VelocityField for NetworkField {
    fn name(&self) -> &'static str {
        if self.diffusion.is_some() {
            "diffusion"
        } else {
            "gen-swarms"
        }
    }

    fn begin_episode(
        &mut self,
        _config: &ShowConfig,
        episode: u64,
        seed: u64,
        _initial: Planes<'_>,
    ) -> crate::Result<()> {
        self.category = self.categories[(episode % self.categories.len() as u64) as usize];
        self.set_latent(seed);
        if let Some(d) = &mut self.diffusion {
            d.noise = rng(seed, Stream::Diffusion);
        }
        Ok(())
    }

    fn field(&mut self, t: f32, positions: Planes<'_>, out: PlanesMut<'_>) {
        let m = positions.len();
        if self.z.is_none() {
            self.set_latent(0);
        }
        self.input.clear();
        for i in 0..m {
            self.input
                .extend(show_to_model(positions.point(i), self.scale_m));
        }
        self.velocity(t);
        let v = &self.output;
        for i in 0..m {
            let s = model_to_show([v[3 * i], v[3 * i + 1], v[3 * i + 2]], self.scale_m);
            out.x[i] = s[0];
            out.y[i] = s[1];
            out.z[i] = s[2];
        }
    }
}

/// The field `config` asks for: the network for a category show, otherwise the CFM-to-target
/// field.
pub fn velocity_field(config: &ShowConfig) -> crate::Result<Box<dyn VelocityField + Send>> {
    if config.field.category().is_some() {
        Ok(Box::new(NetworkField::from_config(config)?))
    } else {
        Ok(Box::new(crate::target::TargetField::from_config(config)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bundled model's provenance is the hash of the committed file it was compiled from,
    /// and naming that folder gives the same hash.
    #[test]
    fn the_bundled_weights_are_named_by_the_hash_of_their_file() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/default");
        let file = std::fs::read(dir.join("model.safetensors")).expect("committed weights");
        let expected = crate::train::data::sha256_hex(&file);
        let bundled = weights_provenance(None, Objective::Cfm).unwrap();
        assert_eq!(bundled.sha256, expected);
        assert_eq!(bundled.folder, "models/default");
        assert!(bundled.bundled);
        assert_eq!(
            weights_provenance(Some(&dir), Objective::Cfm)
                .unwrap()
                .sha256,
            expected
        );
        let diffusion = weights_provenance(None, Objective::Diffusion).unwrap();
        assert_ne!(diffusion.sha256, expected);
        let missing = weights_provenance(Some(Path::new("/nonexistent-model")), Objective::Cfm);
        let message = missing.unwrap_err().to_string();
        assert!(
            message.contains("/nonexistent-model/model.safetensors"),
            "{message}"
        );
    }
}
