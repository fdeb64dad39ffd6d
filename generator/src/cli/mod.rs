//! The generator's command line: one module per command family, each with its flags and its
//! `run_…`; this file only dispatches.

mod cue;
mod data;
mod model;
mod show;
mod tables;

use clap::Parser;
use genswarms_common::cli::EXIT_CODES_HELP;

/// genswarms turns a target into a safe, smooth drone show: a conditional flow-matching field
/// drives the drones from a random cloud to the shape, tick by tick, through three processes
/// (generator, navigator, monitor) that share the swarm state over iceoryx2.
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES_HELP)]
pub struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, clap::Subcommand)]
enum Cmd {
    /// Run a whole show: monitor, navigator and generator as child processes, then a summary.
    ///
    /// Outputs go to --out: show.mcap (open it in Foxglove), show.toml (the resolved config),
    /// monitor.json and navigator.json (the processes' summaries).
    Show(show::ShowArgs),
    /// Write a procedural dataset split as float32 .npy [K, 2048, 3], optionally with a gallery.
    ///
    /// Shapes are fixed by (category, split, index, seed): the same command gives the same file
    /// on every machine. Splits: val has 405 shapes, test 607; train is unbounded (--count).
    Dataset(data::DatasetArgs),
    /// Import real shapes as float32 .npy [K, 2048, 3]: meshes (OBJ, PLY, STL), PointFlow's
    /// per-shape .npy folders, or DPM's shapenet.hdf5 (with the `hdf5` build feature).
    Import(data::ImportArgs),
    /// Train the Gen-Swarms model (docs/method.md §4) in a resumable run directory.
    ///
    /// The run directory holds train.toml, manifest.json, checkpoint/ (weights, Adam state,
    /// step), log.csv (every step), val.csv (every --validate-every steps: val loss, MMD and
    /// COV per category) and galleries/. Ctrl-C checkpoints and stops; --resume continues
    /// exactly where the run stopped. --export writes the model folder that `show --model`
    /// and the bundled default use.
    Train(model::TrainArgs),
    /// Measure the model's shape quality (COV, MMD) on the procedural test split against an
    /// oracle of training shapes; writes evaluation.md, evaluation.json and galleries.
    ///
    /// Each category also gets the nats its shapes' latents carry (z nats, z dims): how well
    /// the encoder tells that category's shapes apart. A decoder trained on latents that carry
    /// little can only draw the category's average shape, blurred.
    Evaluate(model::EvaluateArgs),
    /// Reproduce the paper's Table 1 (Diffusion, CFM, CFM+ORCA, Gen-Swarms) or Table 2
    /// (Gen-Swarms at 5–100 steps) through the real three-process pipeline.
    ///
    /// Every sample is one episode of each method, seeded from --seed and its number, so all
    /// methods start sample e from the same X_T. Episodes fly in parts of --part-size; an
    /// interrupted evaluation resumes at its first unfinished part. Writes one MCAP per method,
    /// report-table1/ or report-table2/ (the monitor's report.md, report.json and figures,
    /// against the first --samples shapes of the procedural test split), table1.md/json or
    /// table2.md/json, galleries of final shapes and, for Table 1, evolution.png (every
    /// category, X_T to shape). Both tables may share one --out (they share the 100-step
    /// Gen-Swarms run). This is the pipeline's comparison; `generator evaluate` measures the
    /// model alone.
    #[command(alias = "eval")]
    Tables(tables::TablesArgs),
    /// Re-render every generated table block of a results document (e.g. docs/results.md)
    /// from the JSON `generator tables --doc` stored next to it, without running anything.
    Results(tables::ResultsArgs),
    /// Draw a run's curves.png (validation loss and MMD per category against the step) from
    /// its val.csv; training redraws it after every validation.
    Curves(model::CurvesArgs),
    /// Export a training run's latest checkpoint as a model folder (model.toml +
    /// model.safetensors), the format `--model` and the bundled default use.
    ExportModel(model::ExportModelArgs),
    /// Run only the generator node (for deployments that start the processes themselves).
    Node(show::NodeArgs),
    /// Cue what a running realtime show forms next: a category, a built-in shape or a point
    /// file. The show's generator checks it (the model must serve the category, the file must
    /// read) and answers; then the formation under way ends where the drones are, they fly to
    /// the next X_T (transition mode's flight, ORCA on), the cued shape forms and holds, and
    /// the show ends there unless cued again. Name the show by its run id (`generator show
    /// --run-id`, or the id it printed). Exits 0 when the cue is accepted, 1 when it is
    /// refused (the reason is printed, and recorded) or no generator answered.
    Cue(cue::CueArgs),
}

/// Runs the command `args` names; the exit code on success.
pub fn run(args: Args) -> anyhow::Result<u8> {
    // The commands that print a result and supervise nothing.
    if matches!(
        args.command,
        Cmd::Dataset(_) | Cmd::Results(_) | Cmd::Curves(_) | Cmd::Evaluate(_) | Cmd::Cue(_)
    ) {
        genswarms_common::cli::quiet_broken_pipe();
    }
    match args.command {
        Cmd::Show(a) => show::run_show(a),
        Cmd::Node(a) => show::run_node(a),
        Cmd::Cue(a) => cue::run(a),
        Cmd::Dataset(a) => data::run_dataset(a),
        Cmd::Import(a) => data::run_import(a),
        Cmd::Train(a) => model::run_train(a),
        Cmd::ExportModel(a) => model::run_export_model(a),
        Cmd::Curves(a) => model::run_curves(a),
        Cmd::Evaluate(a) => model::run_evaluate(a),
        Cmd::Tables(a) => tables::run_tables(a),
        Cmd::Results(a) => tables::run_results(a),
    }
}
