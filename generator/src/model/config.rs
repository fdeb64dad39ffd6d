//! Widths and depths of the model, as config values. [`ModelConfig::paper`] is docs/method.md §2
//! exactly; [`ModelConfig::compact`] narrows the two per-point networks (velocity and encoder)
//! so that training and 100-step sampling fit this project's 2-core CPU budget.

use serde::{Deserialize, Serialize};

use crate::data::Category;

/// What the per-point network learns (shared with the show config's `field.objective`).
pub use genswarms_common::config::Objective;

/// The model's architecture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// What the per-point network learns (absent in older model files: CFM).
    #[serde(default)]
    pub objective: Objective,
    /// Latent size D (paper 256).
    pub latent_dim: usize,
    /// Hidden widths of the velocity network's CSL stack (paper 128, 256, 512, 256, 128).
    pub velocity_widths: Vec<usize>,
    /// v_θ = x + MLP(x, c) (paper profile: true).
    pub residual: bool,
    /// Widths of the encoder's pointwise convolutions (paper 128, 128, 256, 512).
    pub encoder_widths: Vec<usize>,
    /// Hidden widths of each encoder head (paper 256, 128).
    pub head_widths: Vec<usize>,
    /// Coupling layers of the latent flow (paper 14).
    pub flow_layers: usize,
    /// Hidden width of each coupling conditioner (paper 256).
    pub flow_hidden: usize,
    /// Categories the model serves. With more than one, the flow's conditioners also see a
    /// one-hot category (the category-conditioned prior); with one, the model is exactly the
    /// paper's.
    pub categories: Vec<Category>,
}

/// The widest layer and the longest list of layers a `model.toml` may name.
pub const MAX_WIDTH: usize = 65_536;
/// See [`MAX_WIDTH`].
pub const MAX_LAYERS: usize = 256;

/// Width of the time embedding (docs/method.md §2.2).
pub const TIME_DIM: usize = 8;

/// Width of DPM's time context [β, sin β, cos β] (docs/method.md §7.1).
pub const BETA_DIM: usize = 3;

impl ModelConfig {
    /// Method-spec §2, for `categories`.
    pub fn paper(categories: Vec<Category>) -> Self {
        Self {
            objective: Objective::Cfm,
            latent_dim: 256,
            velocity_widths: vec![128, 256, 512, 256, 128],
            residual: true,
            encoder_widths: vec![128, 128, 256, 512],
            head_widths: vec![256, 128],
            flow_layers: 14,
            flow_hidden: 256,
            categories,
        }
    }

    /// The paper's model with the per-point networks at half width (a quarter of the FLOPs per
    /// point); the latent flow and latent size are the paper's.
    pub fn compact(categories: Vec<Category>) -> Self {
        Self {
            velocity_widths: vec![64, 128, 256, 128, 64],
            encoder_widths: vec![64, 64, 128, 256],
            head_widths: vec![128, 128],
            ..Self::paper(categories)
        }
    }

    /// A preset by name (`paper`, `compact`).
    pub fn preset(name: &str, categories: Vec<Category>) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper(categories)),
            "compact" => Some(Self::compact(categories)),
            _ => None,
        }
    }

    /// Width of the CSL context: time embedding, then the latent (paper 264; the diffusion
    /// baseline's [β, sin β, cos β, z] is 259).
    pub fn context_dim(&self) -> usize {
        match self.objective {
            Objective::Cfm => TIME_DIM + self.latent_dim,
            Objective::Diffusion => BETA_DIM + self.latent_dim,
        }
    }

    /// Width of the one-hot category input of the flow's conditioners (0 for one category).
    pub fn condition_width(&self) -> usize {
        if self.categories.len() > 1 {
            self.categories.len()
        } else {
            0
        }
    }

    /// Position of `cat` among the served categories.
    pub fn category_index(&self, cat: Category) -> Option<usize> {
        self.categories.iter().position(|c| *c == cat)
    }

    /// Multiply-accumulates of one velocity evaluation per drone (the context terms are per
    /// shape and not counted).
    pub fn velocity_macs_per_point(&self) -> usize {
        let mut widths = vec![3];
        widths.extend(&self.velocity_widths);
        widths.push(3);
        widths.windows(2).map(|w| w[0] * w[1]).sum()
    }

    /// A lower bound of the model's weights: the products of consecutive widths of its
    /// networks and a hidden × hidden layer per flow layer. A weights file holds at least two
    /// bytes a weight (f16), so a `model.toml` whose floor exceeds half its file's size cannot
    /// describe it, and is refused before a network of that size is allocated.
    pub fn parameter_floor(&self) -> u64 {
        let chain = |w: &[usize]| -> u64 {
            w.windows(2)
                .map(|p| p[0] as u64 * p[1] as u64)
                .fold(0u64, u64::saturating_add)
        };
        let velocity = self.velocity_macs_per_point() as u64;
        let flow = (self.flow_layers as u64)
            .saturating_mul(self.flow_hidden as u64 * self.flow_hidden as u64);
        velocity
            .saturating_add(chain(&self.encoder_widths))
            .saturating_add(chain(&self.head_widths))
            .saturating_add(flow)
    }

    /// Checks the values, naming the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        if self.latent_dim < 2 || !self.latent_dim.is_multiple_of(2) {
            return Err(format!(
                "model.latent_dim must be even and at least 2, got {}",
                self.latent_dim
            ));
        }
        for (name, widths) in [
            ("velocity_widths", &self.velocity_widths),
            ("encoder_widths", &self.encoder_widths),
            ("head_widths", &self.head_widths),
        ] {
            if widths.is_empty() || widths.contains(&0) {
                return Err(format!(
                    "model.{name} must be a non-empty list of positive widths, got {widths:?}"
                ));
            }
        }
        if self.flow_layers == 0 || self.flow_hidden == 0 {
            return Err("model.flow_layers and model.flow_hidden must be positive".into());
        }
        // Bounds far above any model this architecture trains, so a typo (10⁸ flow layers)
        // is refused naming its key instead of building a network that fills the memory.
        for (name, v, max) in [
            ("latent_dim", self.latent_dim, MAX_WIDTH),
            ("flow_hidden", self.flow_hidden, MAX_WIDTH),
            ("flow_layers", self.flow_layers, MAX_LAYERS),
            ("categories", self.categories.len(), MAX_LAYERS),
        ] {
            if v > max {
                return Err(format!("model.{name} = {v}: at most {max}"));
            }
        }
        for (name, widths) in [
            ("velocity_widths", &self.velocity_widths),
            ("encoder_widths", &self.encoder_widths),
            ("head_widths", &self.head_widths),
        ] {
            if widths.len() > MAX_LAYERS || widths.iter().any(|&w| w > MAX_WIDTH) {
                return Err(format!(
                    "model.{name}: at most {MAX_LAYERS} layers of at most {MAX_WIDTH} each, got \
                     {} layers up to {}",
                    widths.len(),
                    widths.iter().max().unwrap_or(&0)
                ));
            }
        }
        if self.categories.is_empty() {
            return Err("model.categories must name at least one category".into());
        }
        Ok(())
    }
}
