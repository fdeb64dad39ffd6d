//! The evaluation's own figures (the per-run ones — final shape with collisions in red,
//! trajectories, x/y/z over time, collision timeline — come from the monitor's report):
//! a gallery of final shapes per run (the variety of the samples), and the evolution of the
//! cloud from X_T to the shape for every category the model serves.

use std::path::{Path, PathBuf};

use genswarms_common::episode::show_to_model;

use super::{Method, RunPlan, TablesOptions, TablesSummary, io, run_config};
use crate::data::{Category, gallery};
use crate::show::{Launch, monitor_tool, run_show};

/// Final shapes shown per run.
const FINALS_SHOWN: usize = 8;

/// `finals-<run>.png`: the first final shapes of every run (model frame).
pub fn finals_gallery(out: &Path, summary: &TablesSummary) -> crate::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for run in &summary.runs {
        let path = out.join("runs").join(&run.plan.name).join("finals.npy");
        let clouds = genswarms_common::points::read_clouds(&path)?;
        let panels: Vec<gallery::Panel<'_>> = clouds
            .iter()
            .take(FINALS_SHOWN)
            .enumerate()
            .map(|(i, c)| gallery::Panel {
                title: format!("sample {i}"),
                points: c,
            })
            .collect();
        let png = out.join(format!("finals-{}.png", run.plan.name));
        gallery::render(
            &png,
            &format!(
                "{} ({} steps): final shapes of the first {} samples, {} drones",
                run.plan.method.label(),
                run.plan.steps,
                panels.len(),
                summary.drones
            ),
            &panels,
            4,
        )
        .map_err(|e| io(&png, e))?;
        written.push(png);
    }
    Ok(written)
}

/// `evolution.png`: one Gen-Swarms episode per category, flown through the pipeline, at
/// flow times 1, ¾, ½, ¼ and 0 (rows: categories; columns: time).
pub fn evolution(options: &TablesOptions, categories: &[Category]) -> crate::Result<PathBuf> {
    let dir = options.out.join("evolution");
    let mut rows: Vec<(Category, Vec<Vec<[f32; 3]>>)> = Vec::new();
    let steps = 100u32;
    let ticks = [0, steps / 4, steps / 2, 3 * steps / 4, steps];
    for &category in categories {
        let one = TablesOptions {
            category,
            samples: 1,
            ..options.clone()
        };
        let plan = RunPlan {
            name: Method::GenSwarms.name().into(),
            method: Method::GenSwarms,
            steps,
        };
        let config = run_config(&one, &plan, Path::new(""));
        let show_dir = dir.join(category.name());
        let summary = run_show(
            &config,
            &show_dir,
            &Launch::quiet(options.ipc_root.as_deref()),
        )
        .map_err(|e| io(&show_dir, format!("{e:#}")))?;
        let picked = show_dir.join("evolution-frames.npy");
        let list = ticks
            .iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(",");
        monitor_tool(&[
            "frames".as_ref(),
            summary.mcap.as_os_str(),
            "--episode".as_ref(),
            "0".as_ref(),
            "--ticks".as_ref(),
            list.as_ref(),
            "--out".as_ref(),
            picked.as_os_str(),
        ])
        .map_err(|e| io(&summary.mcap, format!("{e:#}")))?;
        let frames: Vec<Vec<[f32; 3]>> = genswarms_common::points::read_clouds(&picked)?
            .iter()
            .map(|f| {
                f.iter()
                    .map(|p| show_to_model(*p, config.metrics.scale_m))
                    .collect()
            })
            .collect();
        rows.push((category, frames));
    }
    let panels: Vec<gallery::Panel<'_>> = rows
        .iter()
        .flat_map(|(category, frames)| {
            frames.iter().zip(ticks).map(move |(f, k)| gallery::Panel {
                title: format!(
                    "{} t = {:.2}",
                    category.name(),
                    1.0 - k as f32 / steps as f32
                ),
                points: f,
            })
        })
        .collect();
    let png = options.out.join("evolution.png");
    gallery::render(
        &png,
        &format!(
            "Gen-Swarms: the cloud from X_T (t = 1) to the shape (t = 0), {} drones, {steps} steps",
            options.drones
        ),
        &panels,
        ticks.len(),
    )
    .map_err(|e| io(&png, e))?;
    Ok(png)
}
