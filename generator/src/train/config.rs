//! The settings of a training run, stored as `train.toml` in its directory.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::data::{Category, DATA_SEED, ScaleMode};
use crate::model::{ModelConfig, Objective, PRIOR_WEIGHT};

fn spec_prior_weight() -> f32 {
    PRIOR_WEIGHT
}

/// Everything that determines a training run (with the seed, the run is reproducible step by
/// step, across resumes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The architecture (and the categories it serves).
    pub model: ModelConfig,
    /// Seed of initialisation, batches and noise (reference: 2020).
    pub seed: u64,
    /// Total optimiser steps of the run; the LR schedule is rescaled to it.
    pub steps: u64,
    /// Shapes per step.
    pub batch: usize,
    /// Points per shape on which the CFM loss (a per-point mean) is estimated.
    pub points: usize,
    /// Points per shape the encoder sees.
    pub encoder_points: usize,
    /// Adam learning rate of the first phase (reference 2e-3).
    pub lr: f64,
    /// Learning rate at the end of the run (reference 1e-4).
    pub lr_final: f64,
    /// Fraction of the run at constant LR before the linear decay (reference 200k of 400k).
    pub decay_start: f64,
    /// Global gradient L2-norm clip (reference 10).
    pub clip_norm: f32,
    /// Weight λ of the prior terms −H − log q(z) in the loss (docs/method.md §4.1: 0.001). Runs
    /// written before the field existed used the spec's value.
    #[serde(default = "spec_prior_weight")]
    pub prior_weight: f32,
    /// Normalisation of the training shapes (paper: shape_unit).
    pub scale_mode: ScaleMode,
    /// Procedural training shapes per category (the pool reshuffled every epoch).
    pub train_shapes: usize,
    /// Seed of the procedural dataset.
    pub data_seed: u64,
    /// Steps between checkpoints.
    pub checkpoint_every: u64,
    /// Steps between validations (loss, MMD/COV and a gallery).
    pub validate_every: u64,
    /// Validation shapes per category.
    pub val_shapes: usize,
    /// Points per validation cloud.
    pub val_points: usize,
    /// Euler steps of validation sampling.
    pub val_steps: usize,
    /// The model folder the weights started from instead of the seeded initialisation
    /// (`generator train --init`); absent for a run trained from scratch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<WarmStart>,
    /// The categories the run trains and validates on, when only some of the model's (a warm
    /// start continued on one category keeps the others' embeddings); absent: all of them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_categories: Option<Vec<Category>>,
    /// The encoder's BatchNorms normalise with their running statistics, as at inference,
    /// instead of each batch's own (`generator train --freeze-encoder-norm`). A warm start
    /// whose batches mix categories differently from the init model's training (one category
    /// alone, say) would otherwise move every latent at its first step. The statistics stay
    /// those of the init model; gamma and beta still train.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub freeze_encoder_norm: bool,
    /// How many times an epoch visits each shape of a category (`generator train
    /// --category-weights car=3`); a category not named is visited once. Weighting the
    /// categories that lag spends more of the steps on them without dropping the others.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub category_weights: CategoryWeights,
    /// Which noise point each shape point's CFM path starts from (`generator train
    /// --coupling`); runs written before the field existed drew them independently.
    #[serde(default, skip_serializing_if = "Coupling::is_independent")]
    pub coupling: Coupling,
}

/// How a step pairs each shape's points with its noise points, the two ends of the CFM paths.
///
/// Any pairing that keeps both marginals (the noise N(0, I), the points the shape's) makes a
/// flow from the noise to the shape; the pairing decides which flow is learnt.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Coupling {
    /// Independent draws (docs/method.md §4.1): the paths of one shape cross, and the regression
    /// target at a point is the mean over every path through it.
    #[default]
    Independent,
    /// Each shape's noise points reordered by the exact assignment of minimum total squared
    /// distance to its points (mini-batch optimal transport, Tong et al. 2023; Pooladian et
    /// al. 2023): the paths barely cross, so the target at a point is nearly one path's.
    Optimal,
}

impl Coupling {
    fn is_independent(&self) -> bool {
        *self == Coupling::Independent
    }
}

/// Visits per epoch of each shape of a category (see [`TrainConfig::category_weights`]).
pub type CategoryWeights = BTreeMap<Category, u32>;

/// The model folder a warm-started run began from, recorded so the run says exactly which
/// weights it continued.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStart {
    /// The folder (`model.toml` + `model.safetensors`), made absolute.
    pub dir: String,
    /// SHA-256 of its `model.safetensors`.
    pub sha256: String,
}

impl TrainConfig {
    /// The project's defaults for `model` (batch and point counts chosen by measurement; see
    /// docs/model.md).
    pub fn new(model: ModelConfig) -> Self {
        Self {
            model,
            seed: 2020,
            steps: 6000,
            batch: 32,
            points: 512,
            encoder_points: 512,
            lr: 2e-3,
            lr_final: 1e-4,
            decay_start: 0.5,
            clip_norm: 10.0,
            prior_weight: PRIOR_WEIGHT,
            scale_mode: ScaleMode::ShapeUnit,
            train_shapes: 2000,
            data_seed: DATA_SEED,
            checkpoint_every: 100,
            validate_every: 500,
            val_shapes: 16,
            val_points: 1024,
            val_steps: 100,
            init: None,
            train_categories: None,
            freeze_encoder_norm: false,
            category_weights: CategoryWeights::new(),
            coupling: Coupling::Independent,
        }
    }

    /// The categories whose shapes the run trains and validates on.
    pub fn data_categories(&self) -> &[Category] {
        self.train_categories
            .as_deref()
            .unwrap_or(&self.model.categories)
    }

    /// Learning rate of step `step` (0-based): constant, then linear to `lr_final` at the end.
    pub fn lr_at(&self, step: u64) -> f64 {
        let total = self.steps.max(1) as f64;
        let start = self.decay_start.clamp(0.0, 1.0) * total;
        let s = step as f64;
        if s <= start {
            self.lr
        } else {
            let f = ((s - start) / (total - start).max(1.0)).min(1.0);
            self.lr + (self.lr_final - self.lr) * f
        }
    }

    /// Checks the values, naming the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        self.model.validate()?;
        let positive = [
            ("steps", self.steps as usize),
            ("batch", self.batch),
            ("points", self.points),
            ("encoder_points", self.encoder_points),
            ("train_shapes", self.train_shapes),
            ("checkpoint_every", self.checkpoint_every as usize),
            ("validate_every", self.validate_every as usize),
            ("val_points", self.val_points),
            ("val_steps", self.val_steps),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(format!("train.{name} must be positive"));
            }
        }
        for (name, v) in [
            ("points", self.points),
            ("encoder_points", self.encoder_points),
        ] {
            if v > crate::data::POINTS {
                return Err(format!(
                    "train.{name} is {v}, more than the {} points of a shape",
                    crate::data::POINTS
                ));
            }
        }
        if let Some(cats) = &self.train_categories {
            if cats.is_empty() {
                return Err("train.train_categories is empty".into());
            }
            if let Some(c) = cats
                .iter()
                .find(|&&c| self.model.category_index(c).is_none())
            {
                return Err(format!(
                    "train.train_categories has {}, which the model does not serve (it serves {})",
                    c.name(),
                    self.model
                        .categories
                        .iter()
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
        }
        for (c, &w) in &self.category_weights {
            if w == 0 {
                return Err(format!(
                    "train.category_weights gives {} the weight 0; name the categories to \
                     train on instead (--categories)",
                    c.name()
                ));
            }
            if !self.data_categories().contains(c) {
                return Err(format!(
                    "train.category_weights weights {}, which the run does not train on",
                    c.name()
                ));
            }
        }
        if self.freeze_encoder_norm && self.init.is_none() {
            return Err(
                "train.freeze_encoder_norm needs a warm start (init): a fresh model's \
                 running statistics are 0 and 1, so freezing them would train the encoder \
                 unnormalised"
                    .into(),
            );
        }
        if self.coupling == Coupling::Optimal && self.model.objective != Objective::Cfm {
            return Err(
                "train.coupling = \"optimal\" pairs the ends of CFM paths; the diffusion \
                 objective regresses independent noise"
                    .into(),
            );
        }
        if self.batch < 2 {
            return Err("train.batch must be at least 2 (BatchNorm needs a batch)".into());
        }
        if !(self.lr > 0.0 && self.lr_final > 0.0 && self.clip_norm > 0.0) {
            return Err("train.lr, train.lr_final and train.clip_norm must be positive".into());
        }
        if !(0.0..=1.0).contains(&self.decay_start) {
            return Err(format!(
                "train.decay_start is {}; it is the fraction of the run before the LR decay, \
                 from 0 to 1",
                self.decay_start
            ));
        }
        // Zero would leave the flow prior without a gradient (it learns only through λ log q).
        if !(self.prior_weight > 0.0 && self.prior_weight.is_finite()) {
            return Err(format!(
                "train.prior_weight is {}; it must be positive and finite (spec: {PRIOR_WEIGHT})",
                self.prior_weight
            ));
        }
        Ok(())
    }
}
