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
    let floor = config.parameter_floor();
    if floor.saturating_mul(2) > bytes.len() as u64 {
        return Err(invalid(
            path,
            format!(
                "the model.toml beside it describes at least {floor} weights, and this file of \
                 {} bytes holds at most {}: they are not one model",
                bytes.len(),
                bytes.len() / 2
            ),
        ));
    }
    if let Some(tensor) = first_non_finite(&bytes) {
        return Err(invalid(
            path,
            format!(
                "tensor {tensor} holds NaN or infinite weights (a diverged training run?): such a \
                 model computes no field, and its drones would hold still"
            ),
        ));
    }
    let mut model = GenSwarms::new(config, device);
    // Every float to f32, whatever the file holds: HalfPrecisionAdapter flips the precision
    // (f32 → f16 as well as back), so it loaded a full-precision export as f16 weights.
    let mut store = SafetensorsStore::from_bytes(Some(bytes))
        .with_from_adapter(FloatCastAdapter::to(DType::F32));
    guarded(path, || model.load_from(&mut store).map(|_| ()))
        .map_err(|e| mismatch_named(e, path))?;
    Ok(model)
}

/// The loader's error for weights whose shapes the `model.toml` does not describe lists every
/// tensor in Debug form (9 KB for one changed width): said instead as how many differ, the
/// first of them, and the settings that shape it.
fn mismatch_named(e: WeightsError, path: &Path) -> WeightsError {
    let WeightsError::Invalid { message, .. } = &e else {
        return e;
    };
    let count = message.matches("ShapeMismatch").count();
    let field = |name: &str| -> Option<String> {
        let at = message.find(&format!("{name}: "))? + name.len() + 2;
        let rest = &message[at..];
        let end = match rest.strip_prefix('"') {
            Some(quoted) => quoted.find('"')? + 2,
            None => rest.find(']')? + 1,
        };
        Some(rest[..end].trim_start_matches("Shape { dims: ").to_string())
    };
    if count > 0
        && let (Some(tensor), Some(expected), Some(found)) =
            (field("path"), field("expected"), field("found"))
    {
        let tensor = tensor.trim_matches('"');
        let settings = match tensor.split('.').next().unwrap_or("") {
            "flow" => "flow_layers, flow_hidden, latent_dim, categories",
            "encoder" => "encoder_widths, head_widths, latent_dim",
            "velocity" => "velocity_widths, residual, latent_dim",
            _ => "the model.toml",
        };
        return invalid(
            path,
            format!(
                "the model.toml beside it does not describe these weights: {count} tensor(s) \
                 differ in shape, the first {tensor}: the config makes {expected}, the file holds \
                 {found} (set by {settings})"
            ),
        );
    }
    const KEEP: usize = 400;
    if message.len() > KEEP {
        let cut = (0..=KEEP)
            .rev()
            .find(|&i| message.is_char_boundary(i))
            .unwrap_or(0);
        return invalid(
            path,
            format!(
                "{}… ({} more characters)",
                &message[..cut],
                message.len() - cut
            ),
        );
    }
    e
}

/// The name of the first float tensor of a SafeTensors file that holds a NaN or an infinity
/// (`None` for a file it cannot parse: the loader says what is wrong with it). SafeTensors is an
/// 8-byte little-endian header length, a JSON header naming each tensor's dtype and byte range,
/// then the data.
fn first_non_finite(bytes: &[u8]) -> Option<String> {
    let len = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(bytes.get(8..8usize.checked_add(len)?)?).ok()?;
    let data = &bytes[8 + len..];
    for (name, t) in &header {
        let (Some(dtype), Some(range)) = (t["dtype"].as_str(), t["data_offsets"].as_array()) else {
            continue;
        };
        let (Some(a), Some(b)) = (range.first()?.as_u64(), range.get(1)?.as_u64()) else {
            continue;
        };
        let Some(raw) = data.get(a as usize..b as usize) else {
            continue;
        };
        let bad = match dtype {
            "F32" => raw
                .chunks_exact(4)
                .any(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) & 0x7f80_0000 == 0x7f80_0000),
            "F16" => raw
                .chunks_exact(2)
                .any(|c| u16::from_le_bytes([c[0], c[1]]) & 0x7c00 == 0x7c00),
            "BF16" => raw
                .chunks_exact(2)
                .any(|c| u16::from_le_bytes([c[0], c[1]]) & 0x7f80 == 0x7f80),
            "F64" => raw.chunks_exact(8).any(|c| {
                u64::from_le_bytes(c.try_into().expect("8 bytes")) & 0x7ff0_0000_0000_0000
                    == 0x7ff0_0000_0000_0000
            }),
            _ => false,
        };
        if bad {
            return Some(name.clone());
        }
    }
    None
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

#[cfg(test)]
mod non_finite_tests {
    use super::{WeightsError, first_non_finite, invalid, mismatch_named};
    use std::path::Path;

    #[test]
    fn a_shape_mismatch_is_said_in_a_line_naming_the_tensor_and_its_settings() {
        let one = r#"ShapeMismatch { path: "flow.layers.0.net.0.weight", expected: Shape { dims: [133, 128] }, found: Shape { dims: [133, 256] } }"#;
        let dump = format!(
            "Validation failed: Import errors: [{}]",
            [one; 40].join(", ")
        );
        let e = mismatch_named(
            invalid(Path::new("m.safetensors"), dump),
            Path::new("m.safetensors"),
        );
        let said = e.to_string();
        assert!(said.len() < 400, "{said}");
        for part in [
            "40 tensor(s)",
            "flow.layers.0.net.0.weight",
            "[133, 128]",
            "[133, 256]",
            "flow_hidden",
        ] {
            assert!(said.contains(part), "{part} in {said}");
        }
        let long = invalid(Path::new("m"), "x".repeat(5000));
        let said = mismatch_named(long, Path::new("m")).to_string();
        assert!(
            said.len() < 500 && said.contains("4600 more characters"),
            "{said}"
        );
        assert!(matches!(
            mismatch_named(invalid(Path::new("m"), "short"), Path::new("m")),
            WeightsError::Invalid { .. }
        ));
    }

    fn safetensors(tensors: &[(&str, &str, Vec<u8>)]) -> Vec<u8> {
        let mut header = serde_json::Map::new();
        let mut data = Vec::new();
        for (name, dtype, raw) in tensors {
            let a = data.len();
            data.extend_from_slice(raw);
            header.insert(
                name.to_string(),
                serde_json::json!({"dtype": dtype, "shape": [raw.len()], "data_offsets": [a, data.len()]}),
            );
        }
        let header = serde_json::to_vec(&header).unwrap();
        let mut out = (header.len() as u64).to_le_bytes().to_vec();
        out.extend(header);
        out.extend(data);
        out
    }

    #[test]
    fn a_nan_or_infinite_weight_is_found_in_every_float_dtype() {
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let good = ("a", "F32", f32s(&[1.0, -2.5, 0.0]));
        assert_eq!(
            first_non_finite(&safetensors(std::slice::from_ref(&good))),
            None
        );
        let nan = ("b", "F32", f32s(&[1.0, f32::NAN]));
        assert_eq!(
            first_non_finite(&safetensors(&[good.clone(), nan])),
            Some("b".into())
        );
        let inf16 = ("c", "F16", 0x7c00u16.to_le_bytes().to_vec());
        assert_eq!(first_non_finite(&safetensors(&[inf16])), Some("c".into()));
        let one16 = ("d", "F16", 0x3c00u16.to_le_bytes().to_vec());
        assert_eq!(first_non_finite(&safetensors(&[one16])), None);
        assert_eq!(first_non_finite(b"garbage"), None, "the loader reports it");
    }
}
