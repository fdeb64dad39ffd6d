//! Stage 1, read: the chosen episodes of each recording, as the parts of one show, checked
//! whole and finite, with the flights into them the recording holds.

use std::path::{Path, PathBuf};

use genswarms_common::config::ShowConfig;
use genswarms_common::nearest::NearestNeighbours;

use super::plan::closest_pair;
use super::{Episodes, ExportError, ExportOptions, TransitionSource, skyc};
use crate::report::read_recording_keeping;
use crate::report::reader::{EpisodeFrames, Recording};

/// The show's parts and what they share: one swarm, one scale, the strictest κ.
pub(super) struct Show {
    /// The parts, in show order.
    pub(super) parts: Vec<Part>,
    /// Metres per model unit.
    pub(super) scale_m: f64,
    /// The strictest part's κ at that scale (m).
    pub(super) kappa_m: f64,
    /// Drones of every part.
    pub(super) drones: usize,
}

/// Reads every part of the show `paths` and `options` ask for: the chosen episodes, one swarm
/// and one hold per part (or one for all), and, with `--transitions recorded`, the recorded
/// flights the export can play.
pub(super) fn read_show(
    paths: &[PathBuf],
    options: &ExportOptions,
    bar: &indicatif::ProgressBar,
) -> Result<Show, ExportError> {
    let mut parts = Vec::new();
    for path in paths {
        bar.set_message(format!("reading {}", path.display()));
        parts.extend(Part::read(path, &options.episodes, options.transitions)?);
    }
    let Some(part0) = parts.first() else {
        return Err(ExportError::Option {
            option: "RUN.mcap",
            value: 0.0,
            expected: "at least one recording to export",
        });
    };
    if options.hold_s.len() > 1 && options.hold_s.len() != parts.len() {
        return Err(input(
            &part0.path,
            format!(
                "--hold gives {} holds for a show of {} parts: give one for every part, or one \
                 per part",
                options.hold_s.len(),
                parts.len()
            ),
        ));
    }
    let drones = part0.frames[0].len();
    if let Some(p) = parts.iter().find(|p| p.frames[0].len() != drones) {
        return Err(input(
            &p.path,
            format!(
                "{} drones, where {} has {drones}: the parts of one show fly the same swarm",
                p.frames[0].len(),
                part0.path.display()
            ),
        ));
    }
    let scale_m = options
        .scale_m
        .unwrap_or(f64::from(part0.config.metrics.scale_m));
    // The strictest part's κ holds for the whole show.
    let kappa_m = parts
        .iter()
        .map(|p| f64::from(p.config.metrics.kappa) * scale_m)
        .fold(0.0, f64::max);
    if options.transitions == TransitionSource::Recorded {
        bar.set_message("checking the recorded flights");
        check_recorded_flights(&mut parts, scale_m, kappa_m);
    }
    Ok(Show {
        parts,
        scale_m,
        kappa_m,
        drones,
    })
}

pub(super) fn input(path: &Path, message: String) -> ExportError {
    ExportError::Input {
        path: path.to_path_buf(),
        message,
    }
}

/// One recorded episode of the show, read and checked.
pub(crate) struct Part {
    /// The recording.
    pub(crate) path: PathBuf,
    /// The episode.
    pub(crate) episode: u64,
    /// The config the recording was made with.
    pub(crate) config: ShowConfig,
    /// Its frames (m, Z up), as recorded.
    pub(crate) frames: Vec<Vec<[f32; 3]>>,
    /// How the show reaches it from the part before it.
    pub(crate) arrival: Arrival,
}

/// How the show reaches a part from the one before it.
#[derive(Debug, Clone)]
pub(crate) enum Arrival {
    /// The navigator's recorded flight into the episode (transition mode's frames, m, Z up),
    /// which starts from the last frame of the part before it and ends at this part's first.
    Recorded(Vec<Vec<[f32; 3]>>),
    /// A flight of the export's own, and why not the recorded one (`None`: `--transitions
    /// flown` asked for it).
    Flown(Option<String>),
}

impl Part {
    /// Reads the chosen episodes of the recording at `path`, one part each, in order. A part
    /// keeps the recorded flight into it when `transitions` asks for it and its episode follows
    /// the part before it in the recording.
    pub(crate) fn read(
        path: &Path,
        episodes: &Episodes,
        transitions: TransitionSource,
    ) -> Result<Vec<Self>, ExportError> {
        // Only the chosen episodes keep their frames.
        let mut rec = read_recording_keeping(path, |index, episode| match episodes {
            Episodes::First => index == 0,
            Episodes::These(list) => list.contains(&episode),
            Episodes::All => true,
        })?;
        let config = ShowConfig::from_toml(
            rec.metadata.get("config_toml").map_or("", String::as_str),
            path,
        )
        .map_err(|e| input(path, format!("no usable show config in the metadata ({e})")))?;
        let chosen: Vec<Option<u64>> = match episodes {
            Episodes::First => vec![None],
            Episodes::These(list) => list.iter().copied().map(Some).collect(),
            Episodes::All => rec.episodes.iter().map(|e| Some(e.episode)).collect(),
        };
        let mut at = Vec::with_capacity(chosen.len());
        for e in chosen {
            let episode = whole_episode(path, &rec, &config, e)?.episode;
            let index = rec
                .episodes
                .iter()
                .position(|x| x.episode == episode)
                .expect("whole_episode found it");
            at.push((episode, index));
        }
        // Each episode's frames move out of the recording (which is dropped), on their first
        // use; an episode chosen twice is copied.
        let mut parts: Vec<Self> = Vec::with_capacity(at.len());
        for (n, &(episode, index)) in at.iter().enumerate() {
            let frames = match at[..n].iter().position(|&(_, i)| i == index) {
                Some(earlier) => parts[earlier].frames.clone(),
                None => std::mem::take(&mut rec.episodes[index].frames),
            };
            let approach = match (n.checked_sub(1).map(|m| at[m]), transitions) {
                (_, TransitionSource::Flown) => Arrival::Flown(None),
                (None, _) => {
                    Arrival::Flown(Some("the episodes are from different recordings".into()))
                }
                (Some((before, i)), _) if i + 1 != index => Arrival::Flown(Some(format!(
                    "episode {episode} does not follow episode {before} in the recording"
                ))),
                (Some(_), _) if rec.episodes[index].transition.is_empty() => {
                    Arrival::Flown(Some(format!(
                        "the recording holds no flight into episode {episode} (it was not flown \
                         in transition mode)"
                    )))
                }
                // Cloned: an episode chosen twice may follow the same episode twice.
                (Some(_), _) => Arrival::Recorded(rec.episodes[index].transition.clone()),
            };
            parts.push(Self {
                path: path.to_path_buf(),
                episode,
                frames,
                config: config.clone(),
                arrival: approach,
            });
        }
        Ok(parts)
    }

    /// What it shows: its episode's category, or the target flight.
    pub(crate) fn subject(&self) -> &str {
        self.config
            .field
            .category_of(self.episode)
            .unwrap_or("target flight")
    }
}

/// The episode asked for (default: the first), if it is a whole flight of finite positions
/// that a `.skyc` can hold.
pub(super) fn whole_episode<'a>(
    path: &Path,
    rec: &'a Recording,
    config: &ShowConfig,
    episode: Option<u64>,
) -> Result<&'a EpisodeFrames, ExportError> {
    let ep = match episode {
        None => &rec.episodes[0],
        Some(e) => rec
            .episodes
            .iter()
            .find(|x| x.episode == e)
            .ok_or_else(|| {
                let have: Vec<String> =
                    rec.episodes.iter().map(|x| x.episode.to_string()).collect();
                input(
                    path,
                    format!("no episode {e} (it holds {})", have.join(", ")),
                )
            })?,
    };
    let expected = config.steps as usize + 1;
    if ep.frames.len() != expected {
        let cut = if rec.truncated {
            " (the recording was cut short)"
        } else {
            ""
        };
        return Err(input(
            path,
            format!(
                "episode {} has {} of its {expected} frames{cut}: only a whole flight is exported",
                ep.episode,
                ep.frames.len()
            ),
        ));
    }
    let drones = ep.frames[0].len();
    if drones > skyc::MAX_DRONES {
        return Err(input(
            path,
            format!(
                "{drones} drones: a .skyc show holds at most {} (the Skybrush loader's limit)",
                skyc::MAX_DRONES
            ),
        ));
    }
    if let Some((k, fault)) = ep
        .frames
        .iter()
        .enumerate()
        .find_map(|(k, f)| frame_fault(f, drones).map(|fault| (k, fault)))
    {
        return Err(input(path, format!("frame {k} {fault}")));
    }
    Ok(ep)
}

/// What keeps a recorded frame out of a show: fewer or more than `drones` drones, or a
/// position that is not finite.
pub(crate) fn frame_fault(f: &[[f32; 3]], drones: usize) -> Option<String> {
    if f.len() != drones {
        return Some(format!("has {} of {drones} drones", f.len()));
    }
    let i = f.iter().position(|p| p.iter().any(|c| !c.is_finite()))?;
    Some(format!("has drone {i} at {:?}, not finite", f[i]))
}

/// Keeps each part's recorded flight where the export can play it: every frame holds every
/// drone at a finite position, and no frame of it, nor either formation it joins, has a pair
/// closer than κ at the show's scale. Elsewhere the export flies its own, and says why.
pub(crate) fn check_recorded_flights(parts: &mut [Part], scale_m: f64, kappa_m: f64) {
    let mut nn = NearestNeighbours::default();
    let mut d = Vec::new();
    for p in 1..parts.len() {
        let (before, rest) = parts.split_at_mut(p);
        let part = &mut rest[0];
        let Arrival::Recorded(flight) = &part.arrival else {
            continue;
        };
        let factor = scale_m / f64::from(part.config.metrics.scale_m);
        let from = before[p - 1]
            .frames
            .last()
            .expect("a part is a whole episode");
        let drones = from.len();
        let keypoints = flight.len() + 2;
        let frames = std::iter::once(from)
            .chain(flight)
            .chain(part.frames.first());
        let why = frames.enumerate().find_map(|(j, f)| {
            if let Some(fault) = frame_fault(f, drones) {
                return Some(format!("{fault} at its keypoint {j}"));
            }
            let scaled = f.iter().map(|q| q.map(|c| f64::from(c) * factor));
            let closest = closest_pair(&mut nn, &mut d, scaled);
            (closest < kappa_m).then(|| {
                format!(
                    "brings a pair to {closest:.2} m, closer than κ = {kappa_m:.2} m, at its \
                     keypoint {j} of {keypoints}"
                )
            })
        });
        if let Some(why) = why {
            part.arrival = Arrival::Flown(Some(format!("the recorded flight {why}")));
        }
    }
}
