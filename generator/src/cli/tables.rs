//! `generator tables` and `generator results`: the paper's tables through the pipeline, and
//! their blocks in a results document.

use std::path::PathBuf;

use genswarms_common::cli::EXIT_OK;
use genswarms_common::method::Method;
use genswarms_generator::data::Category;

#[derive(Debug, clap::Args)]
pub struct TablesArgs {
    /// Shape category
    #[arg(long, value_enum, default_value = "airplane")]
    pub category: Category,
    /// Samples per method (= episodes = reference test shapes; the paper: 607)
    #[arg(long, default_value_t = 607)]
    pub samples: u32,
    /// Methods of Table 1 (comma-separated, or all); cfm-orca brings cfm with it
    #[arg(long, value_delimiter = ',', default_value = "all", value_parser = parse_methods)]
    pub methods: Vec<Vec<Method>>,
    /// Sampling steps K of Table 1 (100 with diffusion)
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// Where CFM+ORCA starts: the CFM episode's own X_T, or a fresh cloud (docs/method.md §7.3)
    #[arg(long, value_enum, default_value = "same-noise")]
    pub orca_start: genswarms_generator::tables::OrcaStart,
    /// Which table: methods (Table 1) or steps (Table 2)
    #[arg(long, value_enum, default_value = "methods")]
    pub table: genswarms_generator::tables::Table,
    /// Drones per episode
    #[arg(long, default_value_t = 2048)]
    pub drones: u32,
    /// Base seed of the episodes (the reference code's 998)
    #[arg(long, default_value_t = 998)]
    pub seed: u64,
    /// Episodes per part, the unit of resumption
    #[arg(long, default_value_t = 16)]
    pub part_size: u32,
    /// Gen-Swarms model folder (default: the bundled model)
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// Diffusion model folder (default: the bundled diffusion model)
    #[arg(long, value_name = "DIR")]
    pub diffusion_model: Option<PathBuf>,
    /// Also compute 1-NNA
    #[arg(long)]
    pub nna: bool,
    /// Skip the figures (report figures, galleries, evolution)
    #[arg(long)]
    pub no_figures: bool,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "out/eval")]
    pub out: PathBuf,
    /// Show config every run starts from (ORCA, metrics, IPC …; each method sets its own
    /// field and avoidance): for ablations such as another orca.radius
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Also rewrite the table's generated block in this document (e.g. docs/results.md)
    #[arg(long, value_name = "FILE")]
    pub doc: Option<PathBuf>,
    /// Name of that block (default: table1 or table2)
    #[arg(long, value_name = "NAME", requires = "doc")]
    pub block: Option<String>,
    /// iceoryx2 root directory (default: iceoryx2's own)
    #[arg(long, value_name = "DIR")]
    pub ipc_root: Option<PathBuf>,
    /// Print the summary as JSON
    #[arg(long)]
    pub json: bool,
}

fn parse_methods(s: &str) -> Result<Vec<Method>, String> {
    use Method;
    use clap::ValueEnum;
    if s == "all" {
        return Ok(Method::ALL.to_vec());
    }
    Method::from_str(s, false).map(|m| vec![m]).map_err(|_| {
        format!("unknown method {s:?}: expected all, diffusion, cfm, cfm-orca or gen-swarms")
    })
}

pub fn run_tables(a: TablesArgs) -> anyhow::Result<u8> {
    use genswarms_generator::tables;
    let base = match &a.config {
        Some(path) => {
            let c = genswarms_common::config::ShowConfig::load(path)?;
            c.validate()?;
            if c.transition.enabled {
                // Each table row is an independent sample from its own X_T.
                return Err(genswarms_common::Error::Config {
                    field: "transition.enabled",
                    value: "true".into(),
                    expected: "must be off for `generator tables`: docs/method.md §5.5 keeps transition mode out of the paper's tables",
                }
                .into());
            }
            c
        }
        None => genswarms_common::config::ShowConfig::default(),
    };
    let options = tables::TablesOptions {
        base,
        category: a.category,
        samples: a.samples,
        methods: a.methods.into_iter().flatten().collect(),
        steps: a.steps,
        orca_start: a.orca_start,
        table: a.table,
        drones: a.drones,
        seed: a.seed,
        part_size: a.part_size,
        model: a.model,
        diffusion_model: a.diffusion_model,
        nna: a.nna,
        figures: !a.no_figures,
        out: a.out.clone(),
        ipc_root: a.ipc_root,
        progress: !a.json,
        command: std::env::args()
            .enumerate()
            .map(|(i, a)| if i == 0 { "generator".into() } else { a })
            .collect::<Vec<_>>()
            .join(" "),
    };
    let (summary, rows) = tables::run(&options)?;
    if let Some(doc) = &a.doc {
        let name = a
            .block
            .unwrap_or_else(|| tables::results::block_name(a.table).to_string());
        tables::results::update_doc(doc, &name, &summary, &rows)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", tables::results::render(&summary, &rows));
        println!("\nwritten to {}", a.out.display());
    }
    Ok(EXIT_OK)
}

/// The flags of `generator results`.
#[derive(Debug, clap::Args)]
pub struct ResultsArgs {
    /// The document
    #[arg(long, value_name = "FILE", default_value = "docs/results.md")]
    pub doc: PathBuf,
}

/// Runs `generator results`.
pub fn run_results(a: ResultsArgs) -> anyhow::Result<u8> {
    let names = genswarms_generator::tables::results::rerender_doc(&a.doc)?;
    println!("re-rendered {} in {}", names.join(", "), a.doc.display());
    Ok(EXIT_OK)
}
