//! Periodic validation: the loss on fixed validation shapes (encoder in eval mode), MMD and
//! COV of fresh samples against validation shapes (the monitor's implementation, at the
//! spec's quality scale), and a gallery, so quality-versus-steps is a curve.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use genswarms_common::metrics::quality::{Cloud, quality, quality_cloud};

use crate::data::{self, Category, Selection, Split, gallery};
use crate::model::{self, GenSwarms, LossTerms};

use super::config::TrainConfig;
use super::data::{Batcher, Pool, subsample, validation_rng};
use super::{RunDir, TrainError, io_err};

/// Fixed inputs of every validation of a run.
pub struct Validator {
    pool: Pool,
    /// Per category: reference clouds at `val_points` (quality-normalised).
    references: Vec<(Category, Vec<Cloud>)>,
    seed: u64,
}

/// One validation of a training run: its step, the validation loss and the shape quality per
/// category (a row of `val.csv`).
#[derive(Debug, Clone)]
pub struct ValRow {
    /// After this many steps.
    pub step: u64,
    /// Loss on the validation batch.
    pub loss: LossTerms,
    /// (category, MMD, COV).
    pub quality: Vec<(Category, f64, f64)>,
}

impl ValRow {
    /// One line for the console.
    pub fn summary(&self) -> String {
        let q: Vec<String> = self
            .quality
            .iter()
            .map(|(c, mmd, cov)| format!("{} MMD {mmd:.2} COV {cov:.2}", c.name()))
            .collect();
        format!(
            "step {}: val loss {:.4} (cfm {:.4}); {}",
            self.step,
            self.loss.total,
            self.loss.cfm,
            q.join(", ")
        )
    }
}

/// The `val.csv` header for `config`'s categories.
pub fn header(config: &TrainConfig) -> String {
    let mut h = String::from("step,val_loss,val_cfm");
    for c in config.data_categories() {
        h.push_str(&format!(",mmd_{0},cov_{0}", c.name()));
    }
    h
}

impl Validator {
    /// Generates the validation shapes of `config`.
    pub fn new(config: &TrainConfig) -> Self {
        let mut shapes = Vec::new();
        let mut references = Vec::new();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5641_4c49_4441_5445);
        for &category in config.data_categories() {
            let sel = Selection {
                category,
                split: Split::Val,
                first: 0,
                count: config.val_shapes.max(2),
                seed: config.data_seed,
                mode: config.scale_mode,
            };
            let clouds = data::shapes(&sel, 2, &|_| {});
            references.push((
                category,
                clouds
                    .iter()
                    .map(|c| quality_cloud(&subsample(c, config.val_points, &mut rng)))
                    .collect(),
            ));
            shapes.extend(clouds.into_iter().map(|c| (category, c)));
        }
        Self {
            pool: Pool::new(shapes, &Default::default()),
            references,
            seed: config.seed,
        }
    }

    /// Validates `model` (in eval mode) after `step` steps; appends to `val.csv` and writes a
    /// gallery.
    pub fn run(
        &self,
        model: &GenSwarms,
        config: &TrainConfig,
        step: u64,
        run: &RunDir,
    ) -> Result<ValRow, TrainError> {
        let device = model::cpu();
        let val_config = TrainConfig {
            batch: self.pool.shapes.len(),
            seed: self.seed,
            ..config.clone()
        };
        let batch = Batcher::new().batch(&val_config, &self.pool, 0, &device);
        let (_, loss) = model.loss(&batch, config.prior_weight);

        let mut rng = validation_rng(config);
        let mut row = ValRow {
            step,
            loss,
            quality: Vec::new(),
        };
        let mut panels = Vec::new();
        let mut samples_per_cat = Vec::new();
        for (category, refs) in &self.references {
            let n = refs.len();
            let spec = model::SampleSpec {
                category: *category,
                count: n,
                points: config.val_points,
                steps: config.val_steps,
                batch: n,
            };
            let clouds = model::sample_clouds(model, &config.model, spec, &mut rng, &|_| {});
            let generated: Vec<Cloud> = clouds.iter().map(|c| quality_cloud(c)).collect();
            let q = quality(&generated, refs, false, 2);
            row.quality.push((*category, q.mmd, q.cov));
            samples_per_cat.push((*category, clouds));
        }
        for (category, clouds) in &samples_per_cat {
            for (i, c) in clouds.iter().take(4).enumerate() {
                panels.push(gallery::Panel {
                    title: format!("{} {i}", category.name()),
                    points: c,
                });
            }
        }
        let dir = run.galleries();
        std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
        let png = dir.join(format!("step-{step:06}.png"));
        gallery::render(&png, &format!("samples after {step} steps"), &panels, 4)
            .map_err(|e| io_err(&png, e))?;

        let mut line = format!("{step},{:.6},{:.6}", row.loss.total, row.loss.cfm);
        for (_, mmd, cov) in &row.quality {
            line.push_str(&format!(",{mmd:.4},{cov:.4}"));
        }
        let path = run.val();
        let mut text = std::fs::read_to_string(&path).unwrap_or_else(|_| header(config) + "\n");
        text.push_str(&line);
        text.push('\n');
        std::fs::write(&path, &text).map_err(|e| io_err(&path, e))?;
        let png = run.0.join("curves.png");
        super::curves::draw(&text, &png).map_err(|e| io_err(&png, e))?;
        Ok(row)
    }
}
