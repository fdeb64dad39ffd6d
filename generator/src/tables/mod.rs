//! `generator tables`: the paper's comparison (Table 1) and its sampling-steps study (Table 2),
//! reproduced through the real three-process pipeline (docs/method.md §7, §8).
//!
//! Every method is a show config; every sample is one episode of it, seeded from the base seed
//! and the episode number, so a method's episode e starts from the same X_T as every other
//! method's episode e. A run flies its episodes in parts of a few episodes (each part is one
//! `generator show` with its own processes); a finished part leaves `part.json`, so an
//! interrupted evaluation resumes at the first unfinished part. When all parts are in, they are
//! joined into one MCAP per method and the part recordings are removed. The monitor's report
//! then computes every metric from those recordings, against the procedural test split, into
//! `report-table1/` or `report-table2/` (one folder can hold both tables).
//!
//! - [`results`]: Table 1 and Table 2 in the paper's layout, next to the paper's numbers;
//! - [`figures`]: the paper-style figures that are not per-run report figures.

pub mod figures;
pub mod results;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use genswarms_common::config::{
    CategoryField, FieldSource, Frame, Objective, OrcaConfig, ShowConfig, TargetFile,
};
use genswarms_common::episode::show_to_model;
pub use genswarms_common::method::Method;
use genswarms_common::points;
use genswarms_common::report::RunReport;

use crate::data::{self, Category, ScaleMode, Selection, Split};
use crate::network::WeightsProvenance;
use crate::show::{Launch, ShowSummary, monitor_tool, run_show};

/// Which table to produce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Table {
    /// Table 1: the methods at K steps.
    Methods,
    /// Table 2: Gen-Swarms at 5, 10, 25, 50 and 100 steps.
    Steps,
}

/// Where CFM+ORCA's drones start (docs/method.md §7.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OrcaStart {
    /// The CFM episode's own X_T (default).
    #[default]
    SameNoise,
    /// A fresh X_T (another seed); the goals stay the CFM episode's final shape.
    FreshNoise,
}

/// Seed offset of CFM+ORCA's fresh start clouds.
const FRESH_NOISE_SEED: u64 = 0x5EED_F4E5;

/// The step counts of Table 2.
pub const TABLE2_STEPS: [u32; 5] = [5, 10, 25, 50, 100];

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct TablesOptions {
    /// Category (the paper: airplane).
    pub category: Category,
    /// Samples = episodes per method = reference shapes (the paper: 607).
    pub samples: u32,
    /// Methods of Table 1 (CFM+ORCA brings CFM with it).
    pub methods: Vec<Method>,
    /// Sampling steps K of Table 1.
    pub steps: u32,
    /// Start cloud of CFM+ORCA.
    pub orca_start: OrcaStart,
    /// Which table.
    pub table: Table,
    /// Drones per episode.
    pub drones: u32,
    /// Base seed of the episodes.
    pub seed: u64,
    /// Episodes per part (the unit of resumption).
    pub part_size: u32,
    /// Gen-Swarms (CFM) model folder; default: the bundled model.
    pub model: Option<PathBuf>,
    /// Diffusion model folder; default: the bundled diffusion model.
    pub diffusion_model: Option<PathBuf>,
    /// The show config every run starts from (ORCA, metrics, IPC settings …); each run then
    /// sets drones, steps, episodes, seed, field and avoidance. Default: the paper profile.
    pub base: ShowConfig,
    /// Also compute 1-NNA.
    pub nna: bool,
    /// Draw figures (report figures, final-shape galleries, the evolution figure).
    pub figures: bool,
    /// Output folder.
    pub out: PathBuf,
    /// IPC root for the shows' processes (tests isolate runs with it).
    pub ipc_root: Option<PathBuf>,
    /// Show progress bars.
    pub progress: bool,
    /// The command line, recorded with the results.
    pub command: String,
}

/// One run of the evaluation: a method at a step count.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunPlan {
    /// File and row name (`gen-swarms`, `gen-swarms-k25`, …).
    pub name: String,
    /// Method.
    pub method: Method,
    /// Steps K.
    pub steps: u32,
}

/// What one run cost and where its time went.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    /// The run.
    pub plan: RunPlan,
    /// Episodes recorded.
    pub episodes: u64,
    /// Parts flown.
    pub parts: u32,
    /// Wall time of its shows, summed over parts (s), including process start-up.
    pub wall_s: f64,
    /// Median over parts of the navigator's median generator + IPC wait per tick (µs).
    pub field_wait_us: f64,
    /// Median over parts of the navigator's median step (avoidance + integration) (µs).
    pub navigator_step_us: f64,
    /// The joined recording.
    pub mcap: PathBuf,
    /// The run's config (its first part's, with the whole episode range).
    pub config_hash: String,
}

/// What `generator tables` produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TablesSummary {
    /// Category.
    pub category: String,
    /// Samples per method.
    pub samples: u32,
    /// Drones per episode.
    pub drones: u32,
    /// Base seed.
    pub seed: u64,
    /// Which table.
    pub table: Table,
    /// The ORCA parameters of the ORCA runs (model units, flow time).
    pub orca: OrcaConfig,
    /// Where CFM+ORCA started (absent in summaries of Table 2 runs: the default).
    #[serde(default)]
    pub orca_start: OrcaStart,
    /// The runs, in table order.
    pub runs: Vec<RunRecord>,
    /// Wall time of the report (metrics of every recording, quality, figures) (s).
    pub report_s: f64,
    /// Wall time of this invocation (s); resumed parts are not counted again.
    pub wall_s: f64,
    /// The reference set.
    pub reference: PathBuf,
    /// The command that produced the evaluation (its last invocation when resumed).
    pub command: String,
    /// The weights the methods flew: the Gen-Swarms model (CFM, Gen-Swarms) and the Diffusion
    /// model, each with its folder and SHA-256 (empty in summaries written before it was
    /// recorded).
    #[serde(default)]
    pub models: Vec<(String, WeightsProvenance)>,
}

fn io(path: &Path, e: impl std::fmt::Display) -> crate::Error {
    crate::Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn bad(field: &'static str, value: impl ToString, expected: &'static str) -> crate::Error {
    genswarms_common::Error::Config {
        field,
        value: value.to_string(),
        expected,
    }
    .into()
}

/// The runs of `options`, in table order (dependencies first: CFM before CFM+ORCA).
pub fn plan(options: &TablesOptions) -> crate::Result<Vec<RunPlan>> {
    match options.table {
        Table::Methods => {
            let mut methods = options.methods.clone();
            if methods.contains(&Method::CfmOrca) && !methods.contains(&Method::Cfm) {
                log::info!("CFM+ORCA flies to the CFM run's final shapes: adding CFM");
                methods.push(Method::Cfm);
            }
            if methods.contains(&Method::Diffusion) && options.steps != 100 {
                return Err(bad(
                    "--steps",
                    options.steps,
                    "must be 100 with the diffusion method (one tick per DDPM step); leave diffusion out of --methods",
                ));
            }
            methods.sort();
            methods.dedup();
            Ok(methods
                .into_iter()
                .map(|method| RunPlan {
                    name: method.name().into(),
                    method,
                    steps: options.steps,
                })
                .collect())
        }
        Table::Steps => Ok(TABLE2_STEPS
            .iter()
            .map(|&steps| RunPlan {
                name: steps_run_name(steps),
                method: Method::GenSwarms,
                steps,
            })
            .collect()),
    }
}

/// Name of Table 2's run at `steps` (the 100-step run is Table 1's Gen-Swarms run).
pub fn steps_run_name(steps: u32) -> String {
    if steps == 100 {
        Method::GenSwarms.name().into()
    } else {
        format!("{}-k{steps}", Method::GenSwarms.name())
    }
}

/// The show config of a run (all of its episodes).
pub fn run_config(options: &TablesOptions, plan: &RunPlan, goals: &Path) -> ShowConfig {
    let mut c = ShowConfig {
        drones: options.drones,
        steps: plan.steps,
        episodes: options.samples,
        first_episode: 0,
        seed: options.seed,
        ..options.base.clone()
    };
    c.field = if plan.method.samples_a_category() {
        FieldSource::Category(CategoryField {
            model: match plan.method {
                Method::Diffusion => options.diffusion_model.clone(),
                _ => options.model.clone(),
            },
            ..CategoryField::named(options.category.name())
        })
    } else {
        FieldSource::Target(TargetFile {
            frame: Frame::Model,
            ..TargetFile::new(goals.to_path_buf())
        })
    };
    plan.method.apply(&mut c);
    if plan.method == Method::CfmOrca && options.orca_start == OrcaStart::FreshNoise {
        // Episode e keeps CFM episode e's goals (targets are by episode number) and starts
        // from another cloud.
        c.seed ^= FRESH_NOISE_SEED;
    }
    c
}

/// Runs the evaluation: every run (resuming finished parts), the report, the tables.
pub fn run(options: &TablesOptions) -> crate::Result<(TablesSummary, Vec<RunReport>)> {
    let started = Instant::now();
    if options.samples == 0 || options.part_size == 0 {
        return Err(bad(
            "--samples",
            options.samples,
            "samples and --part-size must be ≥ 1",
        ));
    }
    let out = &options.out;
    std::fs::create_dir_all(out.join("runs")).map_err(|e| io(out, e))?;
    let plans = plan(options)?;
    // A show in flight handles Ctrl-C itself; between parts this flag stops the run.
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&interrupted)).map_err(|e| io(out, e))?;
    }
    let reference = write_reference(options)?;
    let goals = out.join("runs").join(Method::Cfm.name()).join("finals.npy");
    let mut runs = Vec::new();
    for (i, p) in plans.iter().enumerate() {
        let config = run_config(options, p, &goals);
        config.validate()?;
        log::info!(
            "run {}/{}: {} ({} steps)",
            i + 1,
            plans.len(),
            p.name,
            p.steps
        );
        runs.push(fly_run(options, p, &config, &interrupted)?);
    }
    let report_started = Instant::now();
    let mcaps: Vec<PathBuf> = runs.iter().map(|r| r.mcap.clone()).collect();
    let name = results::block_name(options.table);
    // One folder may hold both tables: they share the reference set and the 100-step
    // Gen-Swarms run, and each keeps its own report.
    let report_dir = out.join(format!("report-{name}"));
    let mut args: Vec<std::ffi::OsString> = vec!["report".into()];
    args.extend(mcaps.iter().map(|m| m.as_os_str().to_owned()));
    args.extend(["--reference".into(), reference.as_os_str().to_owned()]);
    args.extend([
        "--out".into(),
        report_dir.as_os_str().to_owned(),
        "--json".into(),
    ]);
    if options.nna {
        args.push("--nna".into());
    }
    if !options.figures {
        args.push("--no-figures".into());
    }
    let stdout = monitor_tool(&args).map_err(|e| io(&report_dir, format!("{e:#}")))?;
    let rows: Vec<RunReport> = serde_json::from_str(&stdout).map_err(|e| {
        io(
            &report_dir,
            format!("monitor report --json printed no rows: {e}"),
        )
    })?;
    let summary = TablesSummary {
        category: options.category.name().into(),
        samples: options.samples,
        drones: options.drones,
        seed: options.seed,
        table: options.table,
        orca: options.base.orca.clone(),
        orca_start: options.orca_start,
        runs,
        report_s: report_started.elapsed().as_secs_f64(),
        wall_s: started.elapsed().as_secs_f64(),
        reference,
        command: options.command.clone(),
        models: provenance(options, &plans)?,
    };
    let p = out.join(format!("{name}.json"));
    let json = serde_json::to_string_pretty(&summary).expect("the summary serialises");
    std::fs::write(&p, json).map_err(|e| io(&p, e))?;
    let p = out.join(format!("{name}.md"));
    std::fs::write(&p, results::render(&summary, &rows)).map_err(|e| io(&p, e))?;
    if options.figures {
        figures::finals_gallery(out, &summary)?;
        if options.table == Table::Methods {
            let (model, _) = crate::network::load_model(options.model.as_deref())?;
            figures::evolution(options, &model.categories)?;
        }
    }
    Ok((summary, rows))
}

/// The weights behind each planned method: CFM and Gen-Swarms fly the Gen-Swarms model,
/// Diffusion its own; CFM+ORCA flies to CFM's shapes and has none of its own.
fn provenance(
    options: &TablesOptions,
    plans: &[RunPlan],
) -> crate::Result<Vec<(String, WeightsProvenance)>> {
    let mut models: Vec<(String, WeightsProvenance)> = Vec::new();
    for p in plans {
        let (name, dir, objective) = match p.method {
            Method::Cfm | Method::GenSwarms => ("Gen-Swarms", &options.model, Objective::Cfm),
            Method::Diffusion => ("Diffusion", &options.diffusion_model, Objective::Diffusion),
            Method::CfmOrca => continue,
        };
        if !models.iter().any(|(n, _)| n == name) {
            let weights = crate::network::weights_provenance(dir.as_deref(), objective)?;
            models.push((name.to_string(), weights));
        }
    }
    Ok(models)
}

/// The first `samples` test-split shapes of the category (model units), as the report's
/// reference set; written once.
fn write_reference(options: &TablesOptions) -> crate::Result<PathBuf> {
    let path = options.out.join(format!(
        "reference-{}-{}.npy",
        options.category.name(),
        options.samples
    ));
    if path.is_file() {
        return Ok(path);
    }
    let threads = genswarms_common::threads::per_core();
    let shapes = data::shapes(
        &Selection {
            category: options.category,
            split: Split::Test,
            first: 0,
            count: options.samples as usize,
            seed: data::DATA_SEED,
            mode: ScaleMode::ShapeUnit,
        },
        threads,
        &|_| {},
    );
    write_clouds(&path, &shapes)?;
    Ok(path)
}

/// [`points::write_clouds`] through a temporary file, so `path` is complete or absent.
fn write_clouds(path: &Path, clouds: &[Vec<[f32; 3]>]) -> crate::Result<()> {
    let tmp = path.with_extension("npy.partial");
    points::write_clouds(&tmp, clouds)?;
    std::fs::rename(&tmp, path).map_err(|e| io(path, e))
}

/// What a finished part leaves behind.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PartRecord {
    first_episode: u64,
    episodes: u32,
    config_hash: String,
    wall_s: f64,
    field_wait_us: f64,
    navigator_step_us: f64,
}

fn median(v: impl Iterator<Item = f64>) -> f64 {
    genswarms_common::stats::median(&mut v.collect::<Vec<_>>())
}

/// Flies every unfinished part of a run, joins the recordings and writes the run's finals.
/// `interrupted` (Ctrl-C) stops it before the next part.
fn fly_run(
    options: &TablesOptions,
    plan: &RunPlan,
    config: &ShowConfig,
    interrupted: &AtomicBool,
) -> crate::Result<RunRecord> {
    let dir = options.out.join("runs").join(&plan.name);
    std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
    let hash = format!("{:016x}", config.hash());
    let marker = dir.join("run.toml");
    match std::fs::read_to_string(&marker) {
        Ok(text)
            if ShowConfig::from_toml(&text, &marker).ok().map(|c| c.hash())
                != Some(config.hash()) =>
        {
            return Err(bad(
                "--out",
                options.out.display(),
                "holds this run with a different config (seed, samples, model …): use another --out or remove it",
            ));
        }
        Ok(_) => {}
        Err(_) => config.save(&marker)?,
    }
    let mcap = options.out.join(format!("{}.mcap", plan.name));
    let record_path = dir.join("run.json");
    if mcap.is_file()
        && let Ok(text) = std::fs::read_to_string(&record_path)
        && let Ok(record) = serde_json::from_str::<RunRecord>(&text)
    {
        log::info!("{}: already recorded ({})", plan.name, mcap.display());
        return Ok(record);
    }
    let parts = options.samples.div_ceil(options.part_size);
    let bar = genswarms_common::progress::bar(
        options.progress,
        options.samples as u64,
        &plan.name,
        "episodes",
    );
    let mut records = Vec::new();
    let mut part_mcaps = Vec::new();
    let mut finals: Vec<Vec<[f32; 3]>> = Vec::new();
    for p in 0..parts {
        let first = (p * options.part_size) as u64;
        let count = options
            .part_size
            .min(options.samples - p * options.part_size);
        let part_dir = dir.join(format!("part-{p:04}"));
        let part_json = part_dir.join("part.json");
        let part_config = ShowConfig {
            first_episode: first,
            episodes: count,
            ..config.clone()
        };
        let part_mcap = part_dir.join("show.mcap");
        let done = std::fs::read_to_string(&part_json)
            .ok()
            .and_then(|t| serde_json::from_str::<PartRecord>(&t).ok())
            .filter(|r| r.config_hash == format!("{:016x}", part_config.hash()))
            .filter(|_| part_mcap.is_file());
        if done.is_none() && interrupted.load(Ordering::Relaxed) {
            return Err(io(
                &dir,
                "interrupted: run the same command again to resume from the finished parts",
            ));
        }
        let record = match done {
            Some(r) => r,
            None => {
                bar.set_message(format!("part {}/{parts}", p + 1));
                let summary = run_show(
                    &part_config,
                    &part_dir,
                    &Launch::quiet(options.ipc_root.as_deref()),
                )
                .map_err(|e| io(&part_dir, format!("{e:#}")))?;
                check_complete(&summary, &part_config, &part_dir)?;
                let r = PartRecord {
                    first_episode: first,
                    episodes: count,
                    config_hash: format!("{:016x}", part_config.hash()),
                    wall_s: summary.wall_s,
                    field_wait_us: summary.median_field_wait_us,
                    navigator_step_us: summary.median_step_us,
                };
                let json = serde_json::to_string_pretty(&r).expect("a part record serialises");
                std::fs::write(&part_json, json).map_err(|e| io(&part_json, e))?;
                r
            }
        };
        // Each episode's final shape, read by the monitor (which owns the recording format).
        let part_finals = part_dir.join("finals-show.npy");
        monitor_tool(&[
            "frames".as_ref(),
            part_mcap.as_os_str(),
            "--episode".as_ref(),
            "all".as_ref(),
            "--ticks".as_ref(),
            "last".as_ref(),
            "--out".as_ref(),
            part_finals.as_os_str(),
        ])
        .map_err(|e| io(&part_mcap, format!("{e:#}")))?;
        let shown = points::read_clouds(&part_finals)?;
        if shown.len() != count as usize {
            return Err(io(
                &part_mcap,
                format!("holds {} final shapes for {count} episodes", shown.len()),
            ));
        }
        finals.extend(shown.into_iter().map(|f| {
            f.iter()
                .map(|p| show_to_model(*p, config.metrics.scale_m))
                .collect::<Vec<_>>()
        }));
        let _ = std::fs::remove_file(&part_finals);
        part_mcaps.push(part_mcap);
        records.push(record);
        bar.set_position(first + count as u64);
    }
    bar.finish_and_clear();
    write_clouds(&dir.join("finals.npy"), &finals)?;
    // The parts joined message for message into one recording, by the monitor.
    let mut join: Vec<std::ffi::OsString> = vec!["join".into()];
    join.extend(part_mcaps.iter().map(|m| m.as_os_str().to_owned()));
    join.extend(["--config".into(), marker.as_os_str().to_owned()]);
    join.extend(["--out".into(), mcap.as_os_str().to_owned()]);
    monitor_tool(&join).map_err(|e| io(&mcap, format!("{e:#}")))?;
    let record = RunRecord {
        plan: plan.clone(),
        episodes: finals.len() as u64,
        parts,
        wall_s: records.iter().map(|r| r.wall_s).sum(),
        field_wait_us: median(records.iter().map(|r| r.field_wait_us)),
        navigator_step_us: median(records.iter().map(|r| r.navigator_step_us)),
        mcap,
        config_hash: hash,
    };
    let json = serde_json::to_string_pretty(&record).expect("a run record serialises");
    std::fs::write(&record_path, json).map_err(|e| io(&record_path, e))?;
    // The joined file holds every message: the parts' copies only cost disk.
    for m in &part_mcaps {
        let _ = std::fs::remove_file(m);
    }
    Ok(record)
}

/// A part counts as done when every process exited cleanly and every frame was recorded (the
/// show's safety checks are what the evaluation measures, so they do not fail a part).
fn check_complete(summary: &ShowSummary, config: &ShowConfig, dir: &Path) -> crate::Result<()> {
    let expected = config.episodes as u64 * (config.steps as u64 + 1);
    let crashed: Vec<String> = summary
        .children
        .iter()
        .filter(|c| c.code != Some(0))
        .map(|c| format!("the {} exited with {:?}", c.role, c.code))
        .collect();
    if !crashed.is_empty() || summary.ticks != expected || summary.ticks_recorded != expected {
        return Err(io(
            dir,
            format!(
                "the part did not complete ({}; {} of {expected} frames published, {} recorded); \
                 run the command again to retry it",
                if crashed.is_empty() {
                    "no process failed".to_string()
                } else {
                    crashed.join(", ")
                },
                summary.ticks,
                summary.ticks_recorded
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use genswarms_common::config::{
        Approach, Assignment, Avoidance, BuiltinShape, FieldSource, ShapeField,
    };

    fn options() -> TablesOptions {
        TablesOptions {
            category: Category::Airplane,
            samples: 3,
            methods: Method::ALL.to_vec(),
            steps: 100,
            orca_start: OrcaStart::SameNoise,
            table: Table::Methods,
            drones: 64,
            seed: 998,
            part_size: 2,
            model: None,
            diffusion_model: None,
            base: ShowConfig::default(),
            nna: false,
            figures: false,
            out: PathBuf::from("out"),
            ipc_root: None,
            progress: false,
            command: String::new(),
        }
    }

    #[test]
    fn each_method_is_the_show_config_method_spec_7_describes() {
        let mut o = options();
        o.base.orca.radius = 0.03;
        o.base.field = FieldSource::Shape(ShapeField {
            shape: BuiltinShape::Torus,
            ..ShapeField::default()
        });
        let goals = Path::new("out/runs/cfm/finals.npy");
        let plans = plan(&o).unwrap();
        let names: Vec<&str> = plans.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["diffusion", "cfm", "cfm-orca", "gen-swarms"]);
        let c: Vec<ShowConfig> = plans.iter().map(|p| run_config(&o, p, goals)).collect();
        // The base config's ORCA values reach every run; its field does not.
        assert!(c.iter().all(|c| c.orca.radius == 0.03 && c.episodes == 3));
        assert!(c.iter().all(|c| !matches!(c.field, FieldSource::Shape(_))));
        assert_eq!(c[0].field.objective(), Objective::Diffusion);
        assert_eq!(c[0].navigator.avoidance, Avoidance::None);
        assert_eq!(c[1].navigator.avoidance, Avoidance::None);
        assert_eq!(c[1].field.category_of(0), Some("airplane"));
        let FieldSource::Target(t) = &c[2].field else {
            panic!("CFM+ORCA flies to a target: {:?}", c[2].field)
        };
        assert_eq!(t.path, goals);
        assert_eq!(
            (t.approach, t.assignment),
            (Approach::Goal, Assignment::Index)
        );
        assert_eq!(c[3].navigator.avoidance, Avoidance::Orca);
        // Each run reads back as its own method.
        for (p, c) in plans.iter().zip(&c) {
            assert_eq!(Method::of(c), Some(p.method));
        }
        // Same seed everywhere: sample e starts from one X_T for all methods …
        assert!(c.iter().all(|c| c.seed == 998));
        // … except CFM+ORCA from a fresh cloud, which keeps the goals.
        o.orca_start = OrcaStart::FreshNoise;
        let fresh = run_config(&o, &plans[2], goals);
        assert_ne!(fresh.seed, 998);
        assert!(matches!(&fresh.field, FieldSource::Target(t) if t.path == goals));
    }

    #[test]
    fn cfm_orca_brings_cfm_and_table_2_reuses_the_100_step_run() {
        let mut o = options();
        o.methods = vec![Method::CfmOrca];
        let names: Vec<String> = plan(&o).unwrap().into_iter().map(|p| p.name).collect();
        assert_eq!(names, ["cfm", "cfm-orca"]);
        o.steps = 50;
        o.methods = vec![Method::Diffusion];
        assert!(plan(&o).unwrap_err().to_string().contains("--steps = 50"));
        o.table = Table::Steps;
        let steps: Vec<String> = plan(&o).unwrap().into_iter().map(|p| p.name).collect();
        assert_eq!(
            steps,
            [
                "gen-swarms-k5",
                "gen-swarms-k10",
                "gen-swarms-k25",
                "gen-swarms-k50",
                "gen-swarms"
            ]
        );
    }
}
