//! `generator train`: the training loop of docs/method.md §4 with resumable checkpoints.
//!
//! A run lives in one directory:
//! - `train.toml`: the [`TrainConfig`] (model architecture included);
//! - `manifest.json`: the data (categories, pool sizes, split sizes, seeds, digest);
//! - `checkpoint/`: `model.bpk` (weights and BatchNorm statistics, parameter ids kept),
//!   `optim.bpk` (Adam moments) and `state.json` (next step); replaced atomically;
//! - `log.csv`: one row per step (loss terms, LR, gradient norm, throughput);
//! - `val.csv`: one row per validation (val loss, MMD/COV per category);
//! - `galleries/step-NNNNNN.png`: samples at each validation;
//! - `curves.png`: validation loss and MMD per category against the step.
//!
//! Every random draw of step s is derived from (seed, s), so `--resume` continues the same
//! sequence of batches and the same noise as a run that never stopped.

pub mod config;
pub mod curves;
pub mod data;
pub mod validate;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

pub use config::{Coupling, TrainConfig, WarmStart};

use crate::model::{self, GenSwarms, LossTerms, ModelConfig, grow, weights};

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Bad settings or an unusable run directory.
    #[error("{0}")]
    BadInput(String),
    /// A model or optimiser file.
    #[error(transparent)]
    Weights(#[from] weights::WeightsError),
    /// A file of the run directory.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The run directory.
    pub dir: PathBuf,
    /// Continue the run in `dir` (its `train.toml` is authoritative).
    pub resume: bool,
    /// On resume, change the run's total steps to this (the LR schedule is rescaled); `None`
    /// keeps the length in `train.toml`.
    pub new_length: Option<u64>,
    /// Stop after this many steps of this invocation (the run stays resumable).
    pub stop_after: Option<u64>,
    /// Show a progress bar.
    pub progress: bool,
}

/// `checkpoint/state.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointState {
    /// The next step to run.
    pub step: u64,
    /// Training wall time so far (seconds, all invocations).
    pub elapsed_s: f64,
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Steps completed in total.
    pub step: u64,
    /// Steps of the run.
    pub steps: u64,
    /// Steps run by this invocation.
    pub ran: u64,
    /// Median step time of this invocation (ms).
    pub median_step_ms: f64,
    /// CFM points per second (median step).
    pub points_per_s: f64,
    /// The last step's loss terms.
    pub last: LossTerms,
    /// Training wall time so far (s).
    pub elapsed_s: f64,
    /// Whether the run was interrupted by a signal.
    pub interrupted: bool,
}

/// File names inside a run directory.
pub struct RunDir(pub PathBuf);

impl RunDir {
    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    /// `train.toml`.
    pub fn config(&self) -> PathBuf {
        self.file("train.toml")
    }
    /// `checkpoint/`.
    pub fn checkpoint(&self) -> PathBuf {
        self.file("checkpoint")
    }
    /// `log.csv`.
    pub fn log(&self) -> PathBuf {
        self.file("log.csv")
    }
    /// `val.csv`.
    pub fn val(&self) -> PathBuf {
        self.file("val.csv")
    }
    /// `galleries/`.
    pub fn galleries(&self) -> PathBuf {
        self.file("galleries")
    }
}

const LOG_HEADER: &str = "step,lr,loss,cfm,entropy,log_prior,grad_norm,step_ms,points_per_s";

/// Reads a run's `train.toml`.
pub fn read_config(dir: &Path) -> Result<TrainConfig, TrainError> {
    let path = RunDir(dir.to_path_buf()).config();
    let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, e))?;
    let config: TrainConfig = toml::from_str(&text)
        .map_err(|e| TrainError::BadInput(format!("{}: {e}", path.display())))?;
    config
        .validate()
        .map_err(|e| TrainError::BadInput(format!("{}: {e}", path.display())))?;
    Ok(config)
}

/// Reads the model folder `dir` for `generator train --init`: the run's architecture and the
/// record of where the weights come from. The run takes over the folder's architecture, with
/// the per-point widths of `grow_to` when given (`--preset`): the trained model then grows into
/// them ([`grow`]), refused if they are narrower.
pub fn warm_start(
    dir: &Path,
    grow_to: Option<&ModelConfig>,
) -> Result<(ModelConfig, WarmStart), TrainError> {
    let (model, init, _) = read_warm_start(dir)?;
    let Some(preset) = grow_to else {
        return Ok((model, init));
    };
    let wide = grow::with_widths_of(&model, preset);
    grow::check(&model, &wide)
        .map_err(|e| TrainError::BadInput(format!("{}: {e}", dir.display())))?;
    Ok((wide, init))
}

/// [`warm_start`] and the bytes of the weights it hashed.
fn read_warm_start(dir: &Path) -> Result<(ModelConfig, WarmStart, Vec<u8>), TrainError> {
    // A folder that cannot be read is the caller's input (a weights error), not a failure of
    // the run.
    let (model, _, bytes) = weights::read_dir(dir)?;
    let sha256 = data::sha256_hex(&bytes);
    // Absolute, so a resume from another directory finds it again.
    let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    let init = WarmStart {
        dir: dir.display().to_string(),
        sha256,
    };
    Ok((model, init, bytes))
}

/// The weights a warm-started run begins with, refused if the folder changed since the run
/// recorded it (a resume before the first checkpoint reads it again).
fn warm_start_weights(
    config: &TrainConfig,
    init: &WarmStart,
    device: &Device,
) -> Result<GenSwarms, TrainError> {
    let dir = Path::new(&init.dir);
    let (model_config, now, bytes) = read_warm_start(dir)?;
    if now.sha256 != init.sha256 || grow::check(&model_config, &config.model).is_err() {
        return Err(TrainError::BadInput(format!(
            "{}: the model folder changed since this run recorded it as its --init",
            dir.display()
        )));
    }
    let path = dir.join("model.safetensors");
    let trained = weights::from_safetensors(&model_config, bytes, &path, device)?;
    if model_config == config.model {
        return Ok(trained);
    }
    log::info!(
        "growing {} into wider networks: velocity {:?} -> {:?}, encoder {:?} -> {:?}, heads {:?} -> {:?}",
        dir.display(),
        model_config.velocity_widths,
        config.model.velocity_widths,
        model_config.encoder_widths,
        config.model.encoder_widths,
        model_config.head_widths,
        config.model.head_widths
    );
    let fresh = GenSwarms::seeded(&config.model, device, data::init_seed(config));
    grow::grow(&trained, fresh)
        .map_err(|e| TrainError::BadInput(format!("{}: {e}", path.display())))
}

/// Loads the latest checkpoint of the run in `dir` on `device` (weights only).
pub fn load_model(
    dir: &Path,
    device: &Device,
) -> Result<(TrainConfig, GenSwarms, u64), TrainError> {
    let config = read_config(dir)?;
    let run = RunDir(dir.to_path_buf());
    let state = read_state(&run)?
        .ok_or_else(|| TrainError::BadInput(format!("{}: no checkpoint yet", dir.display())))?;
    let mut model = GenSwarms::new(&config.model, device);
    weights::load_checkpoint(&mut model, &run.checkpoint().join("model.bpk"))?;
    Ok((config, model, state.step))
}

fn read_state(run: &RunDir) -> Result<Option<CheckpointState>, TrainError> {
    let path = run.checkpoint().join("state.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, e))?;
    serde_json::from_str(&text).map(Some).map_err(|e| {
        TrainError::BadInput(format!("{}: corrupt checkpoint state: {e}", path.display()))
    })
}

/// Global L2 norm of the gradients of `model`'s parameters.
struct NormVisitor<'a> {
    grads: &'a GradientsParams,
    sum_sq: f64,
}

impl ModuleVisitor for NormVisitor<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.sum_sq += g.square().sum().into_scalar::<f32>() as f64;
        }
    }
}

/// Multiplies every gradient by `factor`.
struct ScaleVisitor<'a> {
    grads: &'a mut GradientsParams,
    factor: f32,
}

impl ModuleVisitor for ScaleVisitor<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// Clips the global gradient norm to `max_norm` (as torch's `clip_grad_norm_`); returns the
/// norm before clipping.
pub fn clip_global_norm(model: &GenSwarms, grads: &mut GradientsParams, max_norm: f32) -> f32 {
    let mut v = NormVisitor { grads, sum_sq: 0.0 };
    model.visit(&mut v);
    let norm = v.sum_sq.sqrt() as f32;
    if norm.is_finite() && norm > max_norm {
        let mut s = ScaleVisitor {
            grads,
            factor: max_norm / (norm + 1e-6),
        };
        model.visit(&mut s);
    }
    norm
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| io_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

/// Writes model, optimiser and state into a fresh folder, then swaps it in.
fn save_checkpoint(
    run: &RunDir,
    model: &GenSwarms,
    optim: &ModuleOptimizer,
    state: &CheckpointState,
) -> Result<(), TrainError> {
    let dir = run.checkpoint();
    let tmp = run.0.join("checkpoint.tmp");
    let old = run.0.join("checkpoint.old");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| io_err(&tmp, e))?;
    // `valid()` folds pending BatchNorm running-statistics updates in; a plain visit would
    // save them one update stale and a resumed run would drift from a straight one.
    weights::save_checkpoint(&model.valid(), &tmp.join("model.bpk"))?;
    let optim_path = tmp.join("optim.bpk");
    optim
        .save(&optim_path)
        .map_err(|e| io_err(&optim_path, e))?;
    let text = serde_json::to_string_pretty(state).expect("state serialises");
    std::fs::write(tmp.join("state.json"), text).map_err(|e| io_err(&tmp, e))?;
    let _ = std::fs::remove_dir_all(&old);
    if dir.exists() {
        std::fs::rename(&dir, &old).map_err(|e| io_err(&dir, e))?;
    }
    std::fs::rename(&tmp, &dir).map_err(|e| io_err(&dir, e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// Keeps the rows of a CSV log whose first column (the step) is below `step`; creates the file
/// with `header` when missing.
fn truncate_log(path: &Path, header: &str, step: u64) -> Result<(), TrainError> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut out = String::from(header);
    out.push('\n');
    for line in text.lines().skip(1) {
        let keep = line
            .split(',')
            .next()
            .and_then(|s| s.parse::<u64>().ok())
            .is_some_and(|s| s < step);
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    write_atomic(path, out.as_bytes())
}

/// Runs (or resumes) training as `options` says; `config` is the new run's settings (ignored
/// when resuming: the run's `train.toml` and `options.new_length` decide).
pub fn train(config: TrainConfig, options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    let run = RunDir(options.dir.clone());
    let config = prepare_dir(&run, config, options)?;
    let device = model::cpu().autodiff();
    let mut model = GenSwarms::seeded(&config.model, &device, data::init_seed(&config));
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let mut state = CheckpointState {
        step: 0,
        elapsed_s: 0.0,
    };
    if options.resume
        && let Some(saved) = read_state(&run)?
    {
        let ckpt = run.checkpoint();
        weights::load_checkpoint(&mut model, &ckpt.join("model.bpk"))?;
        let optim_path = ckpt.join("optim.bpk");
        optim = optim.load(&optim_path).map_err(|e| {
            TrainError::BadInput(format!(
                "{}: corrupt optimiser state: {e}",
                optim_path.display()
            ))
        })?;
        state = saved;
        log::info!("resuming {} at step {}", run.0.display(), state.step);
    } else if let Some(init) = &config.init {
        model = warm_start_weights(&config, init, &device)?;
        log::info!("starting from the weights of {}", init.dir);
    }
    if config.freeze_encoder_norm {
        model.encoder = model.encoder.with_frozen_norms();
    }
    truncate_log(&run.log(), LOG_HEADER, state.step)?;
    truncate_log(&run.val(), &validate::header(&config), state.step + 1)?;

    let pool_bar = genswarms_common::progress::bar(
        options.progress,
        (config.train_shapes * config.data_categories().len()) as u64,
        "data",
        "shapes",
    );
    let pool = data::Pool::build(&config, &|d| pool_bar.set_position(d as u64));
    pool_bar.finish_and_clear();
    write_manifest(&run, &config, &pool)?;
    let validator = validate::Validator::new(&config);

    let end = match options.stop_after {
        Some(n) => (state.step + n).min(config.steps),
        None => config.steps,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    let bar = genswarms_common::progress::bar(options.progress, config.steps, "train", "steps");
    bar.set_position(state.step);
    let mut log = std::fs::OpenOptions::new()
        .append(true)
        .open(run.log())
        .map_err(|e| io_err(&run.log(), e))?;
    let mut batcher = data::Batcher::new();
    let mut times = Vec::new();
    let mut last = LossTerms::default();
    let start_step = state.step;
    let mut interrupted = false;
    while state.step < end {
        let t0 = Instant::now();
        let step = state.step;
        let batch = batcher.batch(&config, &pool, step, &device);
        let (loss, terms) = model.loss(&batch, config.prior_weight);
        if !terms.total.is_finite() {
            return Err(TrainError::BadInput(format!(
                "the loss became {} at step {step}; the last checkpoint is kept",
                terms.total
            )));
        }
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        let grad_norm = clip_global_norm(&model, &mut grads, config.clip_norm);
        let lr = config.lr_at(step);
        model = optim.step(lr, model, grads);
        let dt = t0.elapsed().as_secs_f64();
        state.elapsed_s += dt;
        state.step += 1;
        times.push(dt);
        last = terms;
        let pts = (config.batch * config.points) as f64 / dt;
        writeln!(
            log,
            "{step},{lr:.6e},{:.6},{:.6},{:.4},{:.4},{grad_norm:.4},{:.1},{pts:.0}",
            terms.total,
            terms.cfm,
            terms.entropy,
            terms.log_prior,
            dt * 1e3
        )
        .map_err(|e| io_err(&run.log(), e))?;
        bar.set_position(state.step);
        bar.set_message(format!(
            "loss {:.4}  cfm {:.4}  {:.0} pts/s",
            terms.total, terms.cfm, pts
        ));
        interrupted = stop.load(Ordering::Relaxed);
        let done = state.step == end;
        if state.step.is_multiple_of(config.checkpoint_every) || done || interrupted {
            log.flush().map_err(|e| io_err(&run.log(), e))?;
            save_checkpoint(&run, &model, &optim, &state)?;
        }
        if state.step.is_multiple_of(config.validate_every) || (done && state.step == config.steps)
        {
            bar.set_message(format!("validating at step {}", state.step));
            let row = validator.run(&model.valid(), &config, state.step, &run)?;
            bar.println(row.summary());
        }
        if interrupted {
            break;
        }
    }
    bar.finish_and_clear();
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    Ok(TrainSummary {
        step: state.step,
        steps: config.steps,
        ran: state.step - start_step,
        median_step_ms: median * 1e3,
        points_per_s: if median > 0.0 {
            (config.batch * config.points) as f64 / median
        } else {
            0.0
        },
        last,
        elapsed_s: state.elapsed_s,
        interrupted,
    })
}

/// Creates or checks the run directory; returns the run's config.
fn prepare_dir(
    run: &RunDir,
    config: TrainConfig,
    options: &TrainOptions,
) -> Result<TrainConfig, TrainError> {
    config.validate().map_err(TrainError::BadInput)?;
    let path = run.config();
    if options.resume {
        if !path.exists() {
            return Err(TrainError::BadInput(format!(
                "{}: nothing to resume (no train.toml)",
                run.0.display()
            )));
        }
        let mut saved = read_config(&run.0)?;
        if let Some(steps) = options.new_length.filter(|&n| n != saved.steps) {
            let done = read_state(run)?.map_or(0, |s| s.step);
            if steps < done {
                return Err(TrainError::BadInput(format!(
                    "{}: --steps {steps} is below the run's current step {done}",
                    run.0.display()
                )));
            }
            log::warn!(
                "the run length changes from {} to {steps} steps; the LR schedule is rescaled",
                saved.steps
            );
            saved.steps = steps;
            let text = toml::to_string(&saved).expect("config serialises");
            write_atomic(&path, text.as_bytes())?;
        }
        return Ok(saved);
    }
    if path.exists() {
        return Err(TrainError::BadInput(format!(
            "{} already holds a run; pass --resume to continue it or choose another --out",
            run.0.display()
        )));
    }
    std::fs::create_dir_all(&run.0).map_err(|e| io_err(&run.0, e))?;
    let text = toml::to_string(&config).expect("config serialises");
    write_atomic(&path, text.as_bytes())?;
    Ok(config)
}

fn write_manifest(run: &RunDir, config: &TrainConfig, pool: &data::Pool) -> Result<(), TrainError> {
    let manifest = serde_json::json!({
        "source": "procedural",
        "categories": config.data_categories().iter().map(|c| c.name()).collect::<Vec<_>>(),
        "train_shapes_per_category": config.train_shapes,
        "val_shapes_per_category": config.val_shapes,
        "split_sizes": { "train": "unbounded", "val": 405, "test": 607 },
        "data_seed": config.data_seed,
        "scale_mode": config.scale_mode,
        "points_per_shape": crate::data::POINTS,
        "pool_sha256": pool.digest(),
    });
    let path = run.0.join("manifest.json");
    write_atomic(
        &path,
        serde_json::to_string_pretty(&manifest)
            .expect("json")
            .as_bytes(),
    )
}

#[cfg(test)]
mod tests;
