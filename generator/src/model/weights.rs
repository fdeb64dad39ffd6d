//! Saving and loading models. Checkpoints use burnpack (it keeps parameter ids, which the
//! optimiser state is keyed by); the exported model is SafeTensors, optionally half precision,
//! next to a `model.toml` with its [`ModelConfig`]. Every failure names the file.

use std::path::{Path, PathBuf};

use burn::store::{
    BurnpackStore, FloatCastAdapter, HalfPrecisionAdapter, ModuleSnapshot, SafetensorsStore,
};
use burn::tensor::{DType, Device};

use super::{GenSwarms, ModelConfig};

/// Errors of model files.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The file is not a model of this architecture (corrupt, truncated or foreign).
    #[error("{}: not a valid model file for this architecture ({message})", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What did not match.
        message: String,
    },
}

fn io(path: &Path, e: impl std::fmt::Display) -> WeightsError {
    WeightsError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn invalid(path: &Path, e: impl std::fmt::Display) -> WeightsError {
    WeightsError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Runs a burn store call, turning its errors and panics on malformed input into an error
/// naming `path`.
fn guarded<T, E: std::fmt::Display>(
    path: &Path,
    f: impl FnOnce() -> Result<T, E>,
) -> Result<T, WeightsError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(invalid(path, e)),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "the reader panicked".into());
            Err(invalid(path, msg))
        }
    }
}

/// Writes a full-precision burnpack of `model` (parameter ids included) to `path`.
pub fn save_checkpoint(model: &GenSwarms, path: &Path) -> Result<(), WeightsError> {
    let mut store = BurnpackStore::from_file(path)
        .auto_extension(false)
        .overwrite(true);
    model.save_into(&mut store).map_err(|e| io(path, e))
}

/// Loads a burnpack written by [`save_checkpoint`] into `model` (all tensors must match).
pub fn load_checkpoint(model: &mut GenSwarms, path: &Path) -> Result<(), WeightsError> {
    // Read whole, not with `BurnpackStore::from_file`: that one leaves each tensor a lazy
    // window on the path, read at first use. A tensor no step rewrites (frozen BatchNorm
    // statistics) would then be read after the next checkpoint replaced the file.
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    if bytes.is_empty() {
        return Err(invalid(path, "the file is empty"));
    }
    let mut store = BurnpackStore::from_bytes(Some(burn::tensor::Bytes::from_bytes_vec(bytes)));
    guarded(path, || model.load_from(&mut store).map(|_| ()))
}

/// Writes `model` as SafeTensors (`half`: weights stored as f16) to `path`.
pub fn export_safetensors(model: &GenSwarms, path: &Path, half: bool) -> Result<(), WeightsError> {
    let mut store = SafetensorsStore::from_file(path).overwrite(true);
    if half {
        store = store.with_to_adapter(HalfPrecisionAdapter::new());
    }
    model.save_into(&mut store).map_err(|e| io(path, e))
}

/// Builds a `config` model on `device` from SafeTensors bytes (f32 or f16); `path` names the
/// source in errors.
pub fn from_safetensors(
    config: &ModelConfig,
    bytes: Vec<u8>,
    path: &Path,
    device: &Device,
) -> Result<GenSwarms, WeightsError> {
    if bytes.is_empty() {
        return Err(invalid(path, "the file is empty"));
    }
    let mut model = GenSwarms::new(config, device);
    // Every float to f32, whatever the file holds: HalfPrecisionAdapter flips the precision
    // (f32 → f16 as well as back), so it loaded a full-precision export as f16 weights.
    let mut store = SafetensorsStore::from_bytes(Some(bytes))
        .with_from_adapter(FloatCastAdapter::to(DType::F32));
    guarded(path, || model.load_from(&mut store).map(|_| ()))?;
    Ok(model)
}

/// A model directory: `model.toml` (the [`ModelConfig`]) and `model.safetensors`.
pub fn load_dir(dir: &Path, device: &Device) -> Result<(ModelConfig, GenSwarms), WeightsError> {
    let (config, weights, bytes) = read_dir(dir)?;
    let model = from_safetensors(&config, bytes, &weights, device)?;
    Ok((config, model))
}

/// A model directory's validated config, the path of its weights file and that file's bytes,
/// without building the network (what a warm start needs).
pub fn read_dir(dir: &Path) -> Result<(ModelConfig, PathBuf, Vec<u8>), WeightsError> {
    let cfg_path = dir.join("model.toml");
    let text = std::fs::read_to_string(&cfg_path).map_err(|e| io(&cfg_path, e))?;
    let config = parse_config(&text, &cfg_path)?;
    let (weights, bytes) = read_weights(dir)?;
    Ok((config, weights, bytes))
}

/// A model directory's `model.safetensors`: its path and bytes.
pub fn read_weights(dir: &Path) -> Result<(PathBuf, Vec<u8>), WeightsError> {
    let weights = dir.join("model.safetensors");
    let bytes = std::fs::read(&weights).map_err(|e| io(&weights, e))?;
    Ok((weights, bytes))
}

/// Parses and validates a `model.toml`.
pub fn parse_config(text: &str, path: &Path) -> Result<ModelConfig, WeightsError> {
    let config: ModelConfig = toml::from_str(text).map_err(|e| invalid(path, e))?;
    config.validate().map_err(|e| invalid(path, e))?;
    Ok(config)
}

/// Writes a model directory (see [`load_dir`]).
pub fn save_dir(
    dir: &Path,
    config: &ModelConfig,
    model: &GenSwarms,
    half: bool,
) -> Result<(), WeightsError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let cfg_path = dir.join("model.toml");
    let text = toml::to_string(config).map_err(|e| io(&cfg_path, e))?;
    std::fs::write(&cfg_path, text).map_err(|e| io(&cfg_path, e))?;
    export_safetensors(model, &dir.join("model.safetensors"), half)
}
