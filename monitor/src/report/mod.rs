//! `monitor report`: the paper's metrics for recorded shows, as tables and figures.
//!
//! Reads recordings (never the live processes), computes per episode TRAJ, FIN and INIT
//! (docs/method.md §8.4), ACC, JERK, DIR, DIST (§8.5) and, with a reference set, COV and MMD of
//! the final shapes (§8.3, at the quality scale of §8.1), and writes `report.md` (the paper's
//! table layout, one row per run) and `report.json` (every value by name, with mean, median,
//! std, min and max over episodes, and the config that produced it), plus figures.

pub mod figures;
pub mod reader;
pub mod record_check;

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use serde::Serialize;

use genswarms_common::config::{Profile, ShowConfig};
use genswarms_common::episode::show_to_model;
use genswarms_common::method::Method;
use genswarms_common::metrics::frame;
use genswarms_common::metrics::quality::{Cloud, bbox_scaled, quality, quality_cloud};
use genswarms_common::metrics::smoothness::smoothness_of;
use genswarms_common::nearest::NearestNeighbours;
use genswarms_common::planes::{Planes, to_planes};
pub use genswarms_common::report::RunReport;
pub use genswarms_common::stats::Stat;

pub use reader::{
    EpisodeFrames, Recording, RecordingInfo, read_episodes, read_recording, read_recording_keeping,
};

/// Errors of a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A recording could not be read.
    #[error(transparent)]
    Read(#[from] reader::ReadError),
    /// The reference set could not be read.
    #[error(transparent)]
    Reference(#[from] genswarms_common::Error),
    /// A figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] genswarms_common::figures::FigureError),
    /// An output file.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// The metrics of one episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeMetrics {
    /// Episode number.
    pub episode: u64,
    /// Frames (K + 1 for a whole episode).
    pub frames: usize,
    /// Collision share per frame (%).
    pub collision_pct: Vec<f64>,
    /// Minimum nearest-neighbour distance per frame (m).
    pub min_distance_m: Vec<f64>,
    /// Mean and max displacement per frame, frames k → k+1 (m/frame).
    pub speed_mean: Vec<f64>,
    /// Max displacement per frame (m/frame).
    pub speed_max: Vec<f64>,
    /// Mean collision share over all frames (%).
    pub traj: f64,
    /// Collision share at the final frame (%).
    pub fin: f64,
    /// Collision share at the first frame (%).
    pub init: f64,
    /// Mean ‖a‖ (m/frame²).
    pub acc: f64,
    /// Mean ‖j‖ (m/frame³).
    pub jerk: f64,
    /// Mean over drones of the std of turning angles (rad).
    pub dir: f64,
    /// Mean path length (m).
    pub dist: f64,
}

/// Nearest-neighbour distance of every drone of `frame` into `out` (self excluded by
/// subscript), reusing `nn`'s grid.
pub fn nearest_distances(nn: &mut NearestNeighbours, frame: &[[f32; 3]], out: &mut Vec<f32>) {
    let planes = to_planes(frame);
    out.resize(frame.len(), 0.0);
    nn.distances(Planes::new(&planes, frame.len()).expect("3·M values"), out);
}

/// Computes the metrics of `ep` with collision threshold `kappa_m` (metres), by the
/// definitions the live monitor uses (`genswarms_common::metrics`).
pub fn episode_metrics(ep: &EpisodeFrames, kappa_m: f32) -> EpisodeMetrics {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    let (mut pct, mut mind) = (Vec::new(), Vec::new());
    let planes: Vec<Vec<f32>> = ep.frames.iter().map(|f| to_planes(f)).collect();
    let view = |k: usize| Planes::new(&planes[k], ep.frames[k].len()).expect("3·M values");
    for k in 0..planes.len() {
        let c = frame::collisions(&mut nn, view(k), kappa_m, &mut d);
        pct.push(c.pct);
        mind.push(c.min_distance_m.map_or(f64::INFINITY, f64::from));
    }
    let (mut sm, mut sx) = (Vec::new(), Vec::new());
    for k in 1..planes.len() {
        let s = frame::speeds(view(k - 1), view(k), 1);
        sm.push(s.mean);
        sx.push(s.max);
    }
    let smooth = smoothness_of(&ep.frames);
    EpisodeMetrics {
        episode: ep.episode,
        frames: ep.frames.len(),
        traj: pct.iter().sum::<f64>() / pct.len().max(1) as f64,
        fin: pct.last().copied().unwrap_or(0.0),
        init: pct.first().copied().unwrap_or(0.0),
        collision_pct: pct,
        min_distance_m: mind,
        speed_mean: sm,
        speed_max: sx,
        acc: smooth.acc,
        jerk: smooth.jerk,
        dir: smooth.dir,
        dist: smooth.dist,
    }
}

/// The frames the metrics of `profile` are computed on, and κ in metres (docs/method.md §5.6,
/// §8.1): `paper` takes the recorded frames at the fixed show scale with κ from the config;
/// `release` (what the reference code does) drops X_T and re-normalises every frame on its own
/// with `shape_bbox`, ×100 (longest side 200 m), with κ = 2 m.
pub fn profile_frames(
    ep: &EpisodeFrames,
    profile: Profile,
    kappa_m: f32,
) -> (Cow<'_, EpisodeFrames>, f32) {
    match profile {
        Profile::Paper => (Cow::Borrowed(ep), kappa_m),
        Profile::Release => {
            let skip = usize::from(ep.frames.len() > 1);
            let frames = ep.frames[skip..]
                .iter()
                .map(|f| bbox_scaled(f, 100.0))
                .collect();
            let ticks = ep.ticks[skip..].to_vec();
            let frames = EpisodeFrames {
                episode: ep.episode,
                ticks,
                frames,
                transition: Vec::new(),
                ended: ep.ended,
            };
            (Cow::Owned(frames), 2.0)
        }
    }
}

/// Options of a report.
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// Metric profile (default: each recording's own config profile).
    pub profile: Option<Profile>,
    /// Reference clouds (.npy [K, N, 3], model units) for COV/MMD.
    pub reference: Option<PathBuf>,
    /// Also compute 1-NNA.
    pub nna: bool,
    /// Output folder.
    pub out: PathBuf,
    /// Draw figures.
    pub figures: bool,
    /// A line on stderr naming the recording and episode being read.
    pub progress: bool,
}

/// A name per run, for its row and its figures' files: the file's stem (`show` for
/// `out/a/show.mcap`), with as many of its folders in front as it takes to tell runs apart
/// (`a-show` and `b-show`), so that no run's figures overwrite another's.
pub fn run_names(paths: &[PathBuf]) -> Vec<String> {
    let parts: Vec<Vec<String>> = paths
        .iter()
        .map(|p| {
            let stem = p
                .file_stem()
                .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
            let folders = p
                .parent()
                .into_iter()
                .flat_map(|d| d.components().rev())
                .filter_map(|c| match c {
                    std::path::Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
                    _ => None,
                });
            std::iter::once(stem).chain(folders).collect()
        })
        .collect();
    let name = |p: &[String], depth: usize| {
        let mut taken: Vec<&str> = p.iter().take(depth).map(String::as_str).collect();
        taken.reverse();
        taken.join("-")
    };
    let deepest = parts.iter().map(Vec::len).max().unwrap_or(1);
    let mut names: Vec<String> = parts.iter().map(|p| name(p, 1)).collect();
    for depth in 2..=deepest {
        let clashing: Vec<bool> = names
            .iter()
            .map(|n| names.iter().filter(|m| *m == n).count() > 1)
            .collect();
        if !clashing.contains(&true) {
            break;
        }
        for (i, p) in parts.iter().enumerate() {
            if clashing[i] {
                names[i] = name(p, depth);
            }
        }
    }
    // The same file twice, or paths that only differ outside their normal components.
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for n in &mut names {
        let k = seen.entry(n.clone()).or_default();
        *k += 1;
        if *k > 1 {
            *n = format!("{n}-{k}");
        }
    }
    names
}

/// Reports on `paths`; writes report.md, report.json and figures into `options.out`.
pub fn report(paths: &[PathBuf], options: &ReportOptions) -> Result<Vec<RunReport>, ReportError> {
    std::fs::create_dir_all(&options.out).map_err(|e| output(&options.out, e))?;
    let references: Option<Vec<Cloud>> = match &options.reference {
        Some(p) => Some(
            genswarms_common::points::read_clouds(p)?
                .iter()
                .map(|c| quality_cloud(c))
                .collect(),
        ),
        None => None,
    };
    let threads = genswarms_common::threads::per_core();
    let names = run_names(paths);
    let bar = genswarms_common::progress::stage_line(options.progress, "monitor report");
    let mut rows = Vec::new();
    for (n, (path, name)) in paths.iter().zip(names).enumerate() {
        // One episode at a time: what the row needs of each is its metrics, its final shape
        // and, for the figures, the first episode and the first flight between two.
        let mut run: Option<(ShowConfig, Profile, f32)> = None;
        let mut kappa_m = 0.0;
        let mut metrics = Vec::new();
        let mut ended: Vec<bool> = Vec::new();
        let mut finals: Vec<Cloud> = Vec::new();
        let mut figs = Vec::new();
        let mut last_frame: Option<Vec<[f32; 3]>> = None;
        let mut drew_flight = false;
        let of = if paths.len() > 1 {
            format!(" ({} of {})", n + 1, paths.len())
        } else {
            String::new()
        };
        bar.set_message(format!("reading {}{of}", path.display()));
        let info = read_episodes(path, |metadata, ep| {
            let (config, profile, show_kappa) = run.get_or_insert_with(|| {
                let toml = metadata.get("config_toml").map_or("", String::as_str);
                let config = ShowConfig::from_toml(toml, path).unwrap_or_else(|e| {
                    log::warn!(
                        "{}: no usable config in the metadata ({e}); paper defaults",
                        path.display()
                    );
                    ShowConfig::default()
                });
                let profile = options.profile.unwrap_or(config.profile);
                let show_kappa = config.metrics.kappa * config.metrics.scale_m;
                (config, profile, show_kappa)
            });
            bar.set_message(format!(
                "measuring {}{of}: episode {} ({} of {} episodes), {} frames",
                path.display(),
                ep.episode,
                metrics.len() + 1,
                config.episodes.max(metrics.len() as u32 + 1),
                ep.frames.len()
            ));
            let (frames, k) = profile_frames(&ep, *profile, *show_kappa);
            kappa_m = k;
            let m = episode_metrics(&frames, k);
            ended.push(ep.ended);
            if options.figures && metrics.is_empty() {
                figs = figures::run_figures(&options.out, &name, &ep, &m, *show_kappa as f64)?;
            }
            metrics.push(m);
            // The first transition flight, from the end of the episode before it.
            if options.figures
                && !drew_flight
                && !ep.transition.is_empty()
                && let Some(from) = &last_frame
            {
                drew_flight = true;
                figs.extend(figures::transition_figure(&options.out, &name, from, &ep)?);
            }
            if references.is_some()
                && let Some(f) = ep.frames.last()
            {
                let model: Vec<[f32; 3]> = f
                    .iter()
                    .map(|p| show_to_model(*p, config.metrics.scale_m))
                    .collect();
                finals.push(quality_cloud(&model));
            }
            last_frame = ep.frames.last().cloned();
            Ok::<_, ReportError>(())
        })?;
        let (config, profile, _) = run.expect("read_episodes hands over at least one episode");
        // An episode cut mid-flight has no final frame: its FIN would be a mid-flight frame's.
        let cut_episodes: Vec<u64> = metrics
            .iter()
            .zip(&ended)
            .filter(|(_, e)| !**e)
            .map(|(m, _)| m.episode)
            .collect();
        if !cut_episodes.is_empty() {
            let whole = ended.iter().filter(|e| **e).count();
            log::warn!(
                "{}: the recording holds episode(s) {cut_episodes:?} without their end (cut \
                 mid-flight){}",
                path.display(),
                if whole > 0 {
                    format!("; the metrics are of the {whole} that ended")
                } else {
                    "; no episode ended, so the metrics are of the cut ones and FIN is measured on \
                     their last recorded frame, not a final one"
                        .to_string()
                }
            );
            if whole > 0 {
                let mut keep = ended.iter();
                metrics.retain(|_| *keep.next().expect("one per episode"));
                let mut keep = ended.iter();
                finals.retain(|_| *keep.next().expect("one per episode"));
            }
        }
        let stat = |f: &dyn Fn(&EpisodeMetrics) -> f64| {
            Stat::of(&metrics.iter().map(f).collect::<Vec<_>>())
        };
        let (mut cov, mut mmd, mut nna) = (None, None, None);
        if let Some(refs) = &references {
            bar.set_message(format!(
                "COV and MMD of {name}'s {} final shapes against {} references",
                finals.len(),
                refs.len()
            ));
            let q = quality(&finals, refs, options.nna, threads);
            (cov, mmd, nna) = (Some(q.cov), Some(q.mmd), q.nna);
        }
        let config_toml = info
            .metadata
            .get("config_toml")
            .cloned()
            .unwrap_or_default();
        rows.push(RunReport {
            method: Method::label_of(&config),
            metrics_profile: format!("{profile:?}").to_lowercase(),
            path: path.clone(),
            episodes: metrics.len(),
            truncated: info.truncated,
            cut_episodes,
            traj: stat(&|m| m.traj),
            fin: stat(&|m| m.fin),
            init: stat(&|m| m.init),
            acc: stat(&|m| m.acc),
            jerk: stat(&|m| m.jerk),
            dir: stat(&|m| m.dir),
            dist: stat(&|m| m.dist),
            min_distance_m: metrics
                .iter()
                .flat_map(|m| m.min_distance_m.iter().copied())
                .fold(f64::INFINITY, f64::min),
            cov,
            mmd,
            nna,
            kappa_m: kappa_m as f64,
            config_hash: info
                .metadata
                .get("config_hash")
                .cloned()
                .unwrap_or_default(),
            config_toml,
            figures: figs,
            name,
        });
    }
    let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
    let p = options.out.join("report.json");
    std::fs::write(&p, json).map_err(|e| output(&p, e))?;
    let p = options.out.join("report.md");
    std::fs::write(&p, markdown(&rows)).map_err(|e| output(&p, e))?;
    Ok(rows)
}

fn output(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The rows in the paper's Table 1 layout (means over episodes).
pub fn markdown(rows: &[RunReport]) -> String {
    let opt = |v: Option<f64>, digits: usize| v.map_or("–".into(), |x| format!("{x:.digits$}"));
    let mut s = String::from(
        "| run | method | episodes | COV ↑ | MMD ↓ | TRAJ % ↓ | FIN % ↓ | ACC ↓ | JERK ↓ | DIR ↓ | DIST |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {}{} | {} | {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.3} | {:.2} |\n",
            r.name,
            r.method,
            r.episodes,
            match (r.truncated, r.cut_episodes.is_empty()) {
                (_, false) => format!(" ({} cut mid-flight)", r.cut_episodes.len()),
                (true, true) => " (truncated)".to_string(),
                (false, true) => String::new(),
            },
            opt(r.cov, 2),
            opt(r.mmd, 2),
            r.traj.mean,
            r.fin.mean,
            r.acc.mean,
            r.jerk.mean,
            r.dir.mean,
            r.dist.mean
        ));
    }
    s.push_str(
        "\nUnits: collisions in % of drones with a neighbour closer than κ (TRAJ over all frames, \
         X_T included; FIN at the final frame); ACC m/frame², JERK m/frame³, DIR rad, DIST m \
         (docs/method.md §8.5: one frame is the time unit); MMD is a squared Chamfer distance at \
         the quality scale (shape_bbox ×100). Means over episodes; report.json has median, std, \
         min and max.\n",
    );
    for r in rows {
        s.push_str(&format!(
            "\n### {}\n\n`{}` — {} episode(s), {} metric profile, κ = {:.2} m, closest pair {:.3} m, INIT {:.2} %, config hash `{}`.\n",
            r.name,
            r.path.display(),
            r.episodes,
            r.metrics_profile,
            r.kappa_m,
            r.min_distance_m,
            r.init.mean,
            r.config_hash
        ));
        for f in &r.figures {
            let file = f
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            s.push_str(&format!("\n![{file}]({file})\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests;
