//! Reading a show recording back: the config from the file's metadata and, per episode, the
//! drones' positions at every tick (from `/swarm/points`, paired with `/swarm/metrics` for the
//! episode and tick). A truncated file (a killed monitor) is read up to its last whole record.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use base64::Engine;

/// One episode's frames, in tick order.
#[derive(Debug, Clone, Default)]
pub struct EpisodeFrames {
    /// Episode number.
    pub episode: u64,
    /// Ticks, one per frame.
    pub ticks: Vec<u64>,
    /// Positions per frame (show frame, metres).
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Transition mode's flight into the episode, step by step, before tick 0 (method-spec
    /// §5.5); empty without one.
    pub transition: Vec<Vec<[f32; 3]>>,
}

/// Where a recorded frame belongs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Transition,
    Trajectory,
    Hold,
}

/// A recording, decoded.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The `genswarms` metadata (config_toml, config_hash, genswarms_version, git_revision).
    pub metadata: BTreeMap<String, String>,
    /// Episodes in recording order.
    pub episodes: Vec<EpisodeFrames>,
    /// Whether the file was cut short: its tail could not be read, or it ends without the
    /// footer that a finished recording has.
    pub truncated: bool,
}

/// Errors of reading a recording.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

fn err(path: &Path, message: impl std::fmt::Display) -> ReadError {
    ReadError {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Decodes a `foxglove.PointCloud` JSON message into positions (x, y, z are its first fields).
fn decode_points(doc: &serde_json::Value) -> Option<Vec<[f32; 3]>> {
    let stride = doc["point_stride"].as_u64()? as usize;
    let data = base64::engine::general_purpose::STANDARD
        .decode(doc["data"].as_str()?)
        .ok()?;
    if stride < 12 || !data.len().is_multiple_of(stride) {
        return None;
    }
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    Some(
        data.chunks_exact(stride)
            .map(|p| [f(&p[0..4]), f(&p[4..8]), f(&p[8..12])])
            .collect(),
    )
}

/// Collects what a report needs from a stream of records.
struct Decoder<'p> {
    path: &'p Path,
    channels: BTreeMap<u16, String>,
    clouds: Vec<Vec<[f32; 3]>>,
    /// Episode, tick and the part of the show it belongs to, per metrics message.
    ticks: Vec<(u64, u64, Part)>,
    metadata: BTreeMap<String, String>,
    /// Whether the file's footer was read: a recording without one was cut short.
    footer: bool,
}

impl Decoder<'_> {
    fn message(&mut self, channel: u16, data: &[u8]) -> Result<(), ReadError> {
        let Some(topic) = self.channels.get(&channel) else {
            return Ok(());
        };
        let points = match topic.as_str() {
            "/swarm/points" => true,
            "/swarm/metrics" => false,
            _ => return Ok(()),
        };
        let doc: serde_json::Value = serde_json::from_slice(data)
            .map_err(|e| err(self.path, format!("a {topic} message is not JSON ({e})")))?;
        if points {
            let cloud = decode_points(&doc).ok_or_else(|| {
                err(
                    self.path,
                    "a /swarm/points message is not a valid point cloud",
                )
            })?;
            self.clouds.push(cloud);
        } else {
            let (Some(e), Some(t)) = (doc["episode"].as_u64(), doc["tick"].as_u64()) else {
                return Err(err(
                    self.path,
                    "a /swarm/metrics message lacks episode/tick",
                ));
            };
            // Recordings from before transition mode (or its hold) lack the flags.
            let flag = |name: &str| doc[name].as_bool().unwrap_or(false);
            let part = if flag("transition") {
                Part::Transition
            } else if flag("hold") {
                Part::Hold
            } else {
                Part::Trajectory
            };
            self.ticks.push((e, t, part));
        }
        Ok(())
    }

    /// Handles one record (the reader opens the chunks and hands over what they hold).
    fn record(&mut self, record: mcap::records::Record<'_>) -> Result<(), ReadError> {
        use mcap::records::Record;
        match record {
            Record::Channel(c) => {
                self.channels.insert(c.id, c.topic.clone());
            }
            Record::Message { header, data } => self.message(header.channel_id, &data)?,
            Record::Metadata(m) if m.name == "genswarms" => self.metadata = m.metadata,
            Record::Footer(_) => self.footer = true,
            _ => {}
        }
        Ok(())
    }
}

/// Reads `path`, streaming: the file is read a block at a time (mcap's sans-io reader), so
/// memory holds the decoded frames, not the file.
pub fn read_recording(path: &Path) -> Result<Recording, ReadError> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;

    let mut file = std::fs::File::open(path).map_err(|e| err(path, e))?;
    // A recording cut short (a killed monitor) lacks the end magic.
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_skip_end_magic(true));
    let mut d = Decoder {
        path,
        channels: BTreeMap::new(),
        clouds: Vec::new(),
        ticks: Vec::new(),
        metadata: BTreeMap::new(),
        footer: false,
    };
    let mut truncated = false;
    let mut records = 0usize;
    while let Some(event) = reader.next_event() {
        let whole = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = file.read(reader.insert(need)).map_err(|e| err(path, e))?;
                reader.notify_read(n);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                records += 1;
                match mcap::parse_record(opcode, data) {
                    Ok(r) => {
                        d.record(r)?;
                        true
                    }
                    Err(_) => false,
                }
            }
            // Not even the magic and the header: not a recording.
            Err(e) if records == 0 => return Err(err(path, format!("not an MCAP file ({e})"))),
            Err(_) => false,
        };
        if !whole {
            truncated = true;
            break;
        }
    }
    // A file cut between two records (a monitor killed right after a flush) reads to its end
    // without an error, but lacks the footer.
    let mut rec = Recording {
        path: path.to_path_buf(),
        metadata: std::mem::take(&mut d.metadata),
        episodes: Vec::new(),
        truncated: truncated || !d.footer,
    };
    // A cloud is complete with its metrics message (written right after it).
    let n = d.clouds.len().min(d.ticks.len());
    for (cloud, (episode, tick, part)) in d.clouds.into_iter().take(n).zip(d.ticks) {
        if rec.episodes.last().is_none_or(|e| e.episode != episode) {
            rec.episodes.push(EpisodeFrames {
                episode,
                ..EpisodeFrames::default()
            });
        }
        let ep = rec.episodes.last_mut().expect("pushed above");
        match part {
            Part::Transition => ep.transition.push(cloud),
            // Copies of the last frame: nothing a reader needs that `frames` lacks.
            Part::Hold => {}
            Part::Trajectory => {
                ep.ticks.push(tick);
                ep.frames.push(cloud);
            }
        }
    }
    if rec.episodes.is_empty() {
        return Err(err(path, "the recording holds no complete frame"));
    }
    Ok(rec)
}
