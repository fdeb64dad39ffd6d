//! Growing a trained model into wider per-point networks (`generator train --init DIR --preset
//! paper`), so that a run at the paper's widths starts from everything the compact model has
//! learnt instead of from scratch.
//!
//! Every layer is a `Linear` (weight `[in, out]`, bias `[out]`) or a `BatchNorm` (four
//! `[channels]` tensors), and only hidden widths grow, so one rule covers every tensor: its
//! narrow block is copied, the weights *from* new units (a weight's rows past the narrow input
//! width) are zero, and the rest of each new unit keeps the wide model's initialisation. The new
//! units then add nothing to any output, so the grown model computes the narrow one's function
//! exactly; their outgoing weights get gradients at once, and training puts them to use.

use std::collections::HashMap;

use burn::store::{ModuleSnapshot, bridge};
use burn::tensor::TensorData;

use super::{GenSwarms, ModelConfig};

/// `narrow` with the per-point widths of `preset` (velocity network, encoder and its heads);
/// everything else (latent, flow, categories, objective) stays `narrow`'s.
pub fn with_widths_of(narrow: &ModelConfig, preset: &ModelConfig) -> ModelConfig {
    ModelConfig {
        velocity_widths: preset.velocity_widths.clone(),
        encoder_widths: preset.encoder_widths.clone(),
        head_widths: preset.head_widths.clone(),
        ..narrow.clone()
    }
}

/// Checks that a `narrow` model can grow into `wide`: the same architecture but for hidden
/// widths, each at least as large, with the same number of layers.
pub fn check(narrow: &ModelConfig, wide: &ModelConfig) -> Result<(), String> {
    if with_widths_of(narrow, wide) != *wide {
        return Err(
            "only the widths of the velocity network, the encoder and its heads can \
                    grow; the latent size, the flow, the categories and the objective must \
                    stay those of the --init model"
                .into(),
        );
    }
    for (name, n, w) in [
        (
            "velocity_widths",
            &narrow.velocity_widths,
            &wide.velocity_widths,
        ),
        (
            "encoder_widths",
            &narrow.encoder_widths,
            &wide.encoder_widths,
        ),
        ("head_widths", &narrow.head_widths, &wide.head_widths),
    ] {
        if n.len() != w.len() || n.iter().zip(w).any(|(n, w)| w < n) {
            return Err(format!(
                "model.{name} {n:?} cannot grow into {w:?}: a model grows only into as many \
                 layers, each at least as wide"
            ));
        }
    }
    Ok(())
}

/// `wide` (a fresh initialisation of the wider architecture) carrying `narrow`'s weights, so
/// that it computes the same function (see the module docs). The caller checks the configs
/// with [`check`]; a tensor that still does not fit is an error naming it.
pub fn grow(narrow: &GenSwarms, mut wide: GenSwarms) -> Result<GenSwarms, String> {
    let mut trained: HashMap<String, TensorData> = HashMap::new();
    for t in narrow.collect(None, None, false) {
        let name = t.name.clone();
        let data = bridge::into_data(t).map_err(|e| format!("{name}: {e}"))?;
        trained.insert(name, data);
    }
    let mut grown = Vec::new();
    for t in wide.collect(None, None, false) {
        let (name, id) = (t.name.clone(), t.param_id);
        let fresh = bridge::into_data(t).map_err(|e| format!("{name}: {e}"))?;
        let small = trained
            .remove(&name)
            .ok_or_else(|| format!("{name}: the narrow model has no such tensor"))?;
        grown.push(bridge::from_data(embed(&name, &small, &fresh)?, name, id));
    }
    if let Some(name) = trained.keys().next() {
        return Err(format!("{name}: the wider model has no such tensor"));
    }
    let result = wide.apply(grown, None, None, false);
    if let Some(e) = result.errors.first() {
        return Err(format!("applying the grown weights: {e:?}"));
    }
    if let Some((name, _)) = result.missing.first() {
        return Err(format!("{name}: no grown weights were applied"));
    }
    Ok(wide)
}

/// The wide tensor `fresh` with the trained `small` in its leading block and zero rows from
/// new inputs.
fn embed(name: &str, small: &TensorData, fresh: &TensorData) -> Result<TensorData, String> {
    let (s, f) = (small.shape().to_vec(), fresh.shape().to_vec());
    let misfit = || format!("{name}: shape {s:?} cannot grow into {f:?}");
    if s.len() != f.len() || s.iter().zip(&f).any(|(s, f)| s > f) {
        return Err(misfit());
    }
    let values = |d: &TensorData| d.try_to_vec::<f32>().map_err(|e| format!("{name}: {e:?}"));
    let (old, mut new) = (values(small)?, values(fresh)?);
    match f.as_slice() {
        [_] => new[..s[0]].copy_from_slice(&old),
        [rows, cols] => {
            for i in 0..*rows {
                let row = &mut new[i * cols..(i + 1) * cols];
                if i < s[0] {
                    row[..s[1]].copy_from_slice(&old[i * s[1]..(i + 1) * s[1]]);
                } else {
                    row.fill(0.0);
                }
            }
        }
        _ => return Err(misfit()),
    }
    Ok(TensorData::new(new, f))
}
