//! `monitor join` and `monitor frames`: the recording format is the monitor's, so tools that
//! need a recording's frames (the paper-table harness of `generator tables`) ask for them here,
//! as point files, instead of reading MCAP themselves.

use std::collections::BTreeMap;
use std::path::PathBuf;

use genswarms_common::cli::EXIT_OK;
use genswarms_common::config::ShowConfig;
use genswarms_monitor::record::concat::concat;
use genswarms_monitor::report::read_episodes;
use genswarms_monitor::report::reader::ReadError;

/// The flags of `monitor join`.
#[derive(Debug, clap::Args)]
pub struct JoinArgs {
    /// The recordings, in order (complete recordings of one run, made in parts)
    #[arg(required = true, value_name = "PART.mcap")]
    pub parts: Vec<PathBuf>,
    /// The run's config (TOML): its text and hash go into the joined file's metadata;
    /// default: the first part's
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The joined recording (written to a temporary file first, so it is whole or absent)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// Runs `monitor join`.
pub fn join(a: JoinArgs) -> anyhow::Result<u8> {
    let config_toml = match &a.config {
        Some(path) => ShowConfig::load(path)?.to_toml(),
        None => {
            let mut first = None;
            read_episodes(&a.parts[0], |metadata, _| {
                first.get_or_insert_with(|| metadata.get("config_toml").cloned());
                Ok::<_, ReadError>(())
            })
            .map_err(genswarms_monitor::report::ReportError::from)
            .map_err(genswarms_monitor::Error::from)?;
            first.flatten().unwrap_or_default()
        }
    };
    let hash = ShowConfig::from_toml(&config_toml, &a.parts[0])
        .map(|c| format!("{:016x}", c.hash()))
        .unwrap_or_default();
    let metadata = BTreeMap::from([
        ("config_toml".to_string(), config_toml),
        ("config_hash".to_string(), hash),
        (
            "genswarms_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("parts".to_string(), a.parts.len().to_string()),
    ]);
    let messages = concat(&a.parts, &a.out, metadata).map_err(genswarms_monitor::Error::from)?;
    println!(
        "joined {} recordings ({messages} messages) into {}",
        a.parts.len(),
        a.out.display()
    );
    Ok(EXIT_OK)
}

/// Which episodes `monitor frames` takes.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodePick {
    /// Every episode, in recording order.
    All,
    /// The episode of this number.
    One(u64),
}

impl std::str::FromStr for EpisodePick {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" => Ok(Self::All),
            n => n
                .parse()
                .map(Self::One)
                .map_err(|_| format!("{s:?}: an episode number or all")),
        }
    }
}

/// Which frames of an episode `monitor frames` takes.
#[derive(Debug, Clone, PartialEq)]
pub enum TickPick {
    /// Every recorded frame of the episode's trajectory.
    All,
    /// Its last recorded frame (the final shape of a whole episode).
    Last,
    /// These ticks, in this order.
    These(Vec<u64>),
}

impl std::str::FromStr for TickPick {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" => Ok(Self::All),
            "last" => Ok(Self::Last),
            list => list
                .split(',')
                .map(|t| t.trim().parse::<u64>())
                .collect::<Result<Vec<_>, _>>()
                .map(Self::These)
                .map_err(|_| format!("{s:?}: ticks K,K,…, last or all")),
        }
    }
}

/// The flags of `monitor frames`.
#[derive(Debug, clap::Args)]
pub struct FramesArgs {
    /// The recording
    #[arg(value_name = "RUN.mcap")]
    pub run: PathBuf,
    /// Episodes: a number, or all
    #[arg(long, value_name = "N|all", default_value = "0")]
    pub episode: EpisodePick,
    /// Frames of each episode's trajectory (transition and hold frames are not in it): ticks
    /// K,K,… in that order, last, or all
    #[arg(long, value_name = "K,…|last|all", default_value = "all")]
    pub ticks: TickPick,
    /// The point file to write: float32 .npy [F, N, 3], show frame (metres, Z up)
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

fn missing(path: &std::path::Path, message: String) -> anyhow::Error {
    genswarms_monitor::Error::from(genswarms_monitor::report::ReportError::from(ReadError {
        path: path.to_path_buf(),
        message,
    }))
    .into()
}

/// Runs `monitor frames`.
pub fn frames(a: FramesArgs) -> anyhow::Result<u8> {
    let mut picked: Vec<Vec<[f32; 3]>> = Vec::new();
    let mut seen = 0usize;
    let mut fault: Option<String> = None;
    read_episodes(&a.run, |_, ep| {
        if fault.is_some() || matches!(a.episode, EpisodePick::One(n) if n != ep.episode) {
            return Ok::<_, ReadError>(());
        }
        seen += 1;
        match &a.ticks {
            TickPick::All => picked.extend(ep.frames),
            TickPick::Last => picked.extend(ep.frames.last().cloned()),
            TickPick::These(ticks) => {
                for t in ticks {
                    match ep.ticks.iter().position(|k| k == t) {
                        Some(i) => picked.push(ep.frames[i].clone()),
                        None => {
                            fault = Some(format!("episode {} has no recorded tick {t}", ep.episode))
                        }
                    }
                }
            }
        }
        Ok(())
    })
    .map_err(genswarms_monitor::report::ReportError::from)
    .map_err(genswarms_monitor::Error::from)?;
    if let Some(f) = fault {
        return Err(missing(&a.run, f));
    }
    if seen == 0 {
        return Err(missing(&a.run, format!("holds no episode {:?}", a.episode)));
    }
    genswarms_common::points::write_clouds(&a.out, &picked)?;
    println!("wrote {} frames to {}", picked.len(), a.out.display());
    Ok(EXIT_OK)
}
