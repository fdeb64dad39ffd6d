//! Command-line pieces every binary shares: the flags that override the show config (so each
//! process resolves the same config from the same arguments), the IPC flags, and the mapping
//! from errors to the exit codes 0 (ok), 1 (a run or check failed), 2 (bad input or usage).

use std::path::PathBuf;

use crate::config::overrides::{self, Override};
use crate::config::{
    Approach, Assignment, Avoidance, BuiltinShape, CategoryField, FieldSource, Frame, Profile,
    ShapeField, ShowConfig, TargetFile,
};
use crate::error::{Error, Result};
use crate::ipc::IpcSettings;
use crate::method::Method;
use crate::session::SessionError;

/// Exit code: success.
pub const EXIT_OK: u8 = 0;
/// Exit code: the run failed or a check did not pass.
pub const EXIT_FAILED: u8 = 1;
/// Exit code: bad input (config, flags, files).
pub const EXIT_BAD_INPUT: u8 = 2;

/// Text for `--help` footers.
pub const EXIT_CODES_HELP: &str = "Exit codes: 0 ok · 1 the run failed or a check did not pass · 2 bad input (config, flags, files)";

/// Flags that build the show config: a TOML file (or a profile's defaults), then `--set`
/// overrides, then these typed shortcuts.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConfigArgs {
    /// Show config (TOML); defaults to the chosen profile
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Defaults to start from when no --config is given
    #[arg(long, value_enum)]
    pub profile: Option<Profile>,
    /// Set any config key by its dotted TOML path, e.g. --set orca.radius=0.05 (repeatable;
    /// applied after --config, before the flags below; see show.toml in an output folder for
    /// every key)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Override>,
    /// Number of drones M
    #[arg(long, value_name = "M")]
    pub drones: Option<u32>,
    /// Sampling steps K (Δt = 1/K)
    #[arg(long, value_name = "K")]
    pub steps: Option<u32>,
    /// Base seed of the episodes
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Number of episodes to fly
    #[arg(long, value_name = "N")]
    pub episodes: Option<u32>,
    /// Target formation file (.npy [N,3] or CSV x,y,z)
    #[arg(long, value_name = "FILE", conflicts_with = "shape")]
    pub target: Option<PathBuf>,
    /// Frame of --target: model units (Y up) or show metres (Z up)
    #[arg(long, value_enum)]
    pub target_frame: Option<Frame>,
    /// Built-in target formation
    #[arg(long, value_enum)]
    pub shape: Option<BuiltinShape>,
    /// Start positions file (show metres); default: X_T ~ N(0, I) from the seed
    #[arg(long, value_name = "FILE")]
    pub start: Option<PathBuf>,
    /// Sample this shape category from the Gen-Swarms network (airplane, car, chair, table,
    /// guitar) instead of flying to --shape/--target; several, comma-separated, take turns
    /// over the episodes (with --transition, one continuous show of several shapes)
    #[arg(long, value_name = "NAME", conflicts_with_all = ["shape", "target"])]
    pub category: Option<String>,
    /// Model folder for --category (model.toml + model.safetensors); default: the bundled model
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// The method of the paper's comparison (docs/method.md §7): gen-swarms (the field through
    /// ORCA in the loop), cfm (the field integrated as is, open loop), diffusion (the bundled
    /// diffusion model, open loop) or cfm-orca (ORCA alone, goal-directed to --target's points
    /// by index). Shorthand for --avoidance, the model's objective and the approach
    #[arg(long, value_enum, conflicts_with = "avoidance")]
    pub method: Option<Method>,
    /// How drones approach --target/--shape: cfm (land on it at t = 0) or goal (prefer goal − x,
    /// capped at the ORCA speed limit: the CFM+ORCA baseline's rule)
    #[arg(long, value_enum)]
    pub approach: Option<Approach>,
    /// Collision-avoidance stage of the navigator
    #[arg(long, value_enum)]
    pub avoidance: Option<Avoidance>,
    /// Transition mode (docs/method.md §5.5): from the second episode on, the drones fly from
    /// where the last episode ended to the next X_T (goal-directed, through the avoidance
    /// stage) instead of jumping there; the flights are recorded before each episode's tick 0,
    /// and every episode's final frame is held for transition.hold frames (20) after it
    #[arg(long)]
    pub transition: bool,
    /// With --transition, which drone flies to which point of the next X_T: index (drone i to
    /// point i, docs/method.md §5.5) or optimal (the least total squared distance: the same
    /// cloud, a far shorter flight; transition.assignment)
    #[arg(long, value_enum, value_name = "HOW")]
    pub transition_assignment: Option<Assignment>,
    /// Do not wait for a monitor before starting
    #[arg(long)]
    pub no_monitor: bool,
    /// Realtime show: the navigator runs ORCA and integration at a fixed rate on the wall
    /// clock whatever the model does, flow time advances with show time, and a stale field
    /// brakes the drones to a hover (realtime.enabled; realtime.md, "Realtime")
    #[arg(long)]
    pub realtime: bool,
    /// With --realtime, the control rate (Hz; realtime.control_hz, 50)
    #[arg(long, value_name = "HZ", requires = "realtime")]
    pub rate: Option<f32>,
    /// With --realtime, the seconds an episode's formation lasts, random cloud to shape
    /// (realtime.formation_s, 100)
    #[arg(
        long,
        value_name = "S",
        requires = "realtime",
        allow_negative_numbers = true
    )]
    pub duration: Option<f32>,
    /// In a realtime show, stream every drone's setpoint over MAVLink each tick to
    /// udpout:HOST:PORT (fleet.link; realtime.md, "Fleet link")
    #[arg(long, value_name = "LINK")]
    pub fleet: Option<String>,
}

fn needs(flag: &'static str, what: &'static str) -> Error {
    Error::Config {
        field: flag,
        value: "(given)".into(),
        expected: what,
    }
}

impl ConfigArgs {
    /// Loads the config file (or the profile's defaults), applies `--set`, then the typed
    /// flags, and validates.
    pub fn resolve(&self) -> Result<ShowConfig> {
        let c = match (&self.config, self.profile) {
            (Some(path), _) => ShowConfig::load(path)?,
            (None, p) => ShowConfig::of_profile(p.unwrap_or(Profile::Paper)),
        };
        if let (Some(_), Some(p)) = (&self.config, self.profile)
            && p != c.profile
        {
            return Err(Error::Config {
                field: "--profile",
                value: format!("{p:?}").to_lowercase(),
                expected: "must match the config file's profile (or be left out)",
            });
        }
        let mut c = overrides::apply(&c, &self.set)?;
        if let Some(v) = self.drones {
            c.drones = v;
        }
        if let Some(v) = self.steps {
            c.steps = v;
        }
        if let Some(v) = self.seed {
            c.seed = v;
        }
        if let Some(v) = self.episodes {
            c.episodes = v;
        }
        if self.transition {
            c.transition.enabled = true;
        }
        if let Some(v) = self.transition_assignment {
            c.transition.assignment = v;
        }
        self.resolve_field(&mut c)?;
        if let Some(v) = &self.start {
            c.start.path = Some(v.clone());
        }
        if let Some(v) = self.avoidance {
            c.navigator.avoidance = v;
        }
        if self.no_monitor {
            c.ipc.require_monitor = false;
        }
        if self.realtime {
            c.realtime.enabled = true;
        }
        if let Some(v) = self.rate {
            c.realtime.control_hz = v;
        }
        if let Some(v) = self.duration {
            c.realtime.formation_s = v;
        }
        if let Some(v) = &self.fleet {
            c.fleet.link = v.clone();
        }
        c.validate()?;
        Ok(c)
    }

    /// The field flags: --category, --shape and --target pick the source (keeping the
    /// config's pairing and approach for a flight, its model and objective for a category);
    /// the others refine it, and are refused where the source has no such setting.
    fn resolve_field(&self, c: &mut ShowConfig) -> Result<()> {
        let flight = c.field.flight();
        if let Some(v) = &self.category {
            let (model, objective) = c.field.category().map_or((None, Default::default()), |f| {
                (f.model.clone(), f.objective)
            });
            c.field = FieldSource::Category(CategoryField {
                category: v.clone(),
                model,
                objective,
            });
        }
        let (assignment, approach) = flight.unwrap_or((Assignment::Optimal, Approach::Cfm));
        if let Some(shape) = self.shape {
            c.field = FieldSource::Shape(ShapeField {
                shape,
                assignment,
                approach,
            });
        }
        if let Some(path) = &self.target {
            let frame = match &c.field {
                FieldSource::Target(t) => t.frame,
                _ => Frame::Model,
            };
            c.field = FieldSource::Target(TargetFile {
                path: path.clone(),
                frame,
                assignment,
                approach,
            });
        }
        if let Some(v) = &self.model {
            match &mut c.field {
                FieldSource::Category(f) => f.model = Some(v.clone()),
                _ => {
                    return Err(needs(
                        "--model",
                        "needs --category: a model samples a category, a --shape or --target \
                         flight uses none",
                    ));
                }
            }
        }
        if let Some(v) = self.target_frame {
            match &mut c.field {
                FieldSource::Target(t) => t.frame = v,
                _ => return Err(needs("--target-frame", "needs --target")),
            }
        }
        if let Some(m) = self.method {
            if m == Method::CfmOrca && c.field.flight().is_none() {
                return Err(needs(
                    "--method",
                    "cfm-orca flies to a target: give --target (the CFM run's final shapes)",
                ));
            }
            if m != Method::CfmOrca && c.field.category().is_none() {
                return Err(needs(
                    "--method",
                    "gen-swarms, cfm and diffusion sample a category: give --category",
                ));
            }
            m.apply(c);
        }
        if let Some(v) = self.approach {
            match c.field.flight_mut() {
                Some((_, approach)) => *approach = v,
                None => {
                    return Err(needs(
                        "--approach",
                        "needs --shape or --target: a category show has no target to approach",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Flags that place a process in a run.
#[derive(Debug, Clone, clap::Args)]
pub struct IpcArgs {
    /// Run id: every service and shared-memory file of the run carries it
    #[arg(long, value_name = "ID", default_value = "genswarms")]
    pub run_id: String,
    /// iceoryx2 root directory (default: iceoryx2's own)
    #[arg(long, value_name = "DIR")]
    pub ipc_root: Option<PathBuf>,
}

impl IpcArgs {
    /// The validated IPC settings.
    pub fn resolve(&self) -> Result<IpcSettings> {
        IpcSettings::new(&self.run_id, self.ipc_root.clone())
    }
}

/// The live view's address when none is given: the Foxglove app's default connection.
pub const LIVE_DEFAULT: &str = "127.0.0.1:8765";

/// Flags of the live view (the show over the Foxglove WebSocket protocol).
#[derive(Debug, Clone, clap::Args)]
pub struct LiveArgs {
    /// Serve the show live to Foxglove (Open connection → Foxglove WebSocket) on HOST:PORT
    /// (127.0.0.1:8765 without a value; port 0 picks a free one). On by default in realtime
    /// shows, off in lockstep
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = LIVE_DEFAULT)]
    pub live: Option<String>,
    /// No live view, even in a realtime show
    #[arg(long, conflicts_with = "live")]
    pub no_live: bool,
}

impl LiveArgs {
    /// The address to serve on, if any, for a show of `config`.
    pub fn resolve(&self, config: &crate::config::ShowConfig) -> Option<String> {
        if self.no_live {
            return None;
        }
        self.live
            .clone()
            .or_else(|| config.realtime.enabled.then(|| LIVE_DEFAULT.to_string()))
    }
}

/// Errors that know whether they were caused by the user's input (exit 2) rather than by a
/// failed run (exit 1). Each crate's error enum implements it, delegating to what it wraps.
pub trait Classify {
    /// Whether the error is bad input: a config value, a flag, a file, a mismatched config.
    fn is_bad_input(&self) -> bool;
}

impl Classify for Error {
    fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Error::Config { .. }
                | Error::ConfigParse { .. }
                | Error::Override { .. }
                | Error::Points { .. }
        )
    }
}

impl Classify for SessionError {
    fn is_bad_input(&self) -> bool {
        match self {
            SessionError::HashMismatch { .. } | SessionError::Refused(_) => true,
            SessionError::Common(e) => e.is_bad_input(),
            _ => false,
        }
    }
}

/// Whether an error is the user's input (exit 2) rather than a failed run (exit 1). `E` is the
/// binary's own library error type; the shared crate's errors are recognised anywhere in the
/// chain.
pub fn is_bad_input<E: Classify + std::error::Error + Send + Sync + 'static>(
    err: &anyhow::Error,
) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<E>()
            .is_some_and(Classify::is_bad_input)
            || cause
                .downcast_ref::<Error>()
                .is_some_and(Classify::is_bad_input)
            || cause
                .downcast_ref::<SessionError>()
                .is_some_and(Classify::is_bad_input)
            || cause.downcast_ref::<clap::Error>().is_some()
            || cause
                .downcast_ref::<std::io::Error>()
                .is_some_and(names_a_bad_path)
    })
}

/// Whether an OS error says a path the user gave is wrong: missing, not theirs, a folder for
/// a file or a file for a folder. Those are bad input (exit 2), like a bad setting; a full
/// disk or a broken pipe is a failed run.
fn names_a_bad_path(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::*;
    matches!(
        e.kind(),
        NotFound
            | PermissionDenied
            | IsADirectory
            | NotADirectory
            | InvalidFilename
            | ReadOnlyFilesystem
    )
}

/// The exit code for the outcome of a binary's `run`; `E` as for [`is_bad_input`].
pub fn exit_code<E: Classify + std::error::Error + Send + Sync + 'static>(
    result: &anyhow::Result<u8>,
) -> u8 {
    match result {
        Ok(code) => *code,
        Err(e) if is_bad_input::<E>(e) => EXIT_BAD_INPUT,
        Err(_) => EXIT_FAILED,
    }
}

/// Prints an error chain the way every binary does (`error: a: b: c`).
pub fn report(program: &str, err: &anyhow::Error) {
    eprintln!("{program}: error: {}", error_chain(err));
}

/// `err` and its causes, joined by `: `, leaving out a cause the text so far already says
/// (an error whose message includes its source's, as `thiserror`'s `{source}` does, would print
/// it twice).
pub fn error_chain(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let said = cause.to_string();
        if text.contains(&said) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&said);
    }
    text
}

/// For the commands that print a result and run nothing else (`monitor latency`, `generator
/// dataset`, …): the default SIGPIPE, so output piped into a reader that stops early
/// (`monitor latency … | head`) ends the process quietly, as other Unix tools do, instead of
/// failing a print. Not for the show's processes: a node whose log pipe closed must go on
/// and finish its recording.
pub fn quiet_broken_pipe() {
    // SAFETY: restoring a signal's default disposition, before the command starts threads.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Starts logging: `RUST_LOG` if set, else `info` for our crates (the libraries, `genswarms_*`,
/// and the three binaries, whose own modules log as `generator::…`, `navigator::…`,
/// `monitor::…`) and `warn` for the rest.
pub fn init_process() {
    let _ = env_logger::Builder::from_env(
        env_logger::Env::default()
            .default_filter_or("warn,genswarms=info,generator=info,navigator=info,monitor=info"),
    )
    .format_timestamp_millis()
    .try_init();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_the_message_already_says_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let inner = anyhow::Error::new(io).context("reading a.csv: No such file or directory");
        let err = inner.context("loading the target");
        assert_eq!(
            error_chain(&err),
            "loading the target: reading a.csv: No such file or directory"
        );
    }

    #[test]
    fn overrides_apply_and_validation_names_the_field() {
        let args = ConfigArgs {
            drones: Some(64),
            steps: Some(10),
            shape: Some(BuiltinShape::Torus),
            ..ConfigArgs::default()
        };
        let c = args.resolve().unwrap();
        assert_eq!((c.drones, c.steps), (64, 10));
        assert!(matches!(
            c.field,
            FieldSource::Shape(ShapeField {
                shape: BuiltinShape::Torus,
                ..
            })
        ));
        let bad = ConfigArgs {
            steps: Some(0),
            ..ConfigArgs::default()
        };
        let e = anyhow::Error::from(bad.resolve().unwrap_err());
        assert!(is_bad_input::<Error>(&e));
        assert!(e.to_string().starts_with("steps = 0"));
    }
}
