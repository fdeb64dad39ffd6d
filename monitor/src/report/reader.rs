//! Reading a show recording back: the config from the file's metadata and, per episode, the
//! drones' positions at every tick (from `/swarm/points`, paired with `/swarm/metrics` for the
//! episode and tick). A truncated file (a killed monitor) is read up to its last whole record.

use std::collections::{BTreeMap, VecDeque};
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
    /// Transition mode's flight into the episode, step by step, before tick 0 (docs/method.md
    /// §5.5); empty without one.
    pub transition: Vec<Vec<[f32; 3]>>,
    /// Whether the recording holds the episode's end (its `/swarm/episode` end event): an
    /// episode without one was cut mid-flight, and its last frame is no final frame.
    pub ended: bool,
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

/// Turns a stream of records into episodes, handing each one over as soon as a frame of the
/// next episode (or the end of the file) shows it is complete.
struct Decoder<'p> {
    path: &'p Path,
    channels: BTreeMap<u16, String>,
    /// Clouds and metrics messages not yet paired: a cloud is complete with its metrics
    /// message (written after it, in a chunk of its own), so the n-th of each belong together.
    clouds: VecDeque<Vec<[f32; 3]>>,
    /// Episode, tick and the part of the show it belongs to, per metrics message.
    ticks: VecDeque<(u64, u64, Part)>,
    /// The episode being read.
    current: Option<EpisodeFrames>,
    /// Episodes read whole, not yet handed over.
    done: Vec<EpisodeFrames>,
    metadata: BTreeMap<String, String>,
    /// Whether a `genswarms` metadata record was read: episodes wait for it.
    has_metadata: bool,
}

impl Decoder<'_> {
    fn message(&mut self, channel: u16, data: &[u8]) -> Result<(), ReadError> {
        let Some(topic) = self.channels.get(&channel) else {
            return Ok(());
        };
        let points = match topic.as_str() {
            "/swarm/points" => true,
            "/swarm/metrics" => false,
            "/swarm/episode" => {
                // Written after the episode's last frame, before the next episode's first.
                let doc: serde_json::Value = serde_json::from_slice(data).map_err(|e| {
                    err(
                        self.path,
                        format!("a /swarm/episode message is not JSON ({e})"),
                    )
                })?;
                if doc["event"] == "end"
                    && let Some(ep) = self.current.as_mut()
                    && doc["episode"].as_u64() == Some(ep.episode)
                {
                    ep.ended = true;
                }
                return Ok(());
            }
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
            self.clouds.push_back(cloud);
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
            self.ticks.push_back((e, t, part));
        }
        while !self.clouds.is_empty() && !self.ticks.is_empty() {
            let cloud = self.clouds.pop_front().expect("not empty");
            let tick = self.ticks.pop_front().expect("not empty");
            self.frame(cloud, tick);
        }
        Ok(())
    }

    /// Files one complete frame under its episode.
    fn frame(&mut self, cloud: Vec<[f32; 3]>, (episode, tick, part): (u64, u64, Part)) {
        if self.current.as_ref().is_some_and(|e| e.episode != episode) {
            self.done.extend(self.current.take());
        }
        let ep = self.current.get_or_insert_with(|| EpisodeFrames {
            episode,
            ..EpisodeFrames::default()
        });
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

    /// Handles one record (the reader opens the chunks and hands over what they hold).
    fn record(&mut self, record: mcap::records::Record<'_>) -> Result<(), ReadError> {
        use mcap::records::Record;
        match record {
            Record::Channel(c) => {
                self.channels.insert(c.id, c.topic.clone());
            }
            Record::Message { header, data } => self.message(header.channel_id, &data)?,
            Record::Metadata(m) if m.name == "genswarms" => {
                self.metadata = m.metadata;
                self.has_metadata = true;
            }
            _ => {}
        }
        Ok(())
    }
}

/// What a recording holds besides its frames.
#[derive(Debug, Clone, Default)]
pub struct RecordingInfo {
    /// The file.
    pub path: PathBuf,
    /// The `genswarms` metadata (config_toml, config_hash, genswarms_version, git_revision).
    pub metadata: BTreeMap<String, String>,
    /// Episodes read (whole or, the last of a file cut short, in part).
    pub episodes: usize,
    /// Whether the file was cut short: its tail could not be read, or it ends without the
    /// footer that a finished recording has.
    pub truncated: bool,
}

/// The longest record (or decompressed chunk) a recording may hold: the largest genswarms
/// writes, a tick of 100 000 drones' clouds, is about 5 MB, so anything over this is damage, and
/// is never allocated.
pub const RECORD_LIMIT: usize = 256 << 20;

/// Hands over the messages of one chunk record (`bytes`: opcode and length included), in
/// order, as `(channel id, log time, data)`, read as [`stream_records`] reads a file: no
/// record over [`RECORD_LIMIT`] and every field checked, so a damaged chunk is never allocated
/// by what it claims (`mcap`'s own chunk reader has no limit). `false` when it is damaged.
pub fn chunk_messages(bytes: &[u8], mut on_message: impl FnMut(u16, u64, &[u8])) -> bool {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut at = 0;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(bytes.len() - at);
                reader.insert(need)[..n].copy_from_slice(&bytes[at..at + n]);
                reader.notify_read(n);
                at += n;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if !super::record_check::fits(opcode, data) {
                    return false;
                }
                if opcode == 0x05 {
                    match mcap::parse_record(opcode, data) {
                        Ok(mcap::records::Record::Message { header, data }) => {
                            on_message(header.channel_id, header.log_time, &data)
                        }
                        _ => return false,
                    }
                }
            }
            Err(_) => return false,
        }
    }
    true
}

/// Reads the records of `path` in file order, streaming, and hands each one (a chunk's
/// messages opened) to `on_record`, and the bytes read so far to `on_read`. The file is read
/// a block at a time (mcap's sans-io reader), so memory holds one chunk, not the file.
/// Returns whether the file was cut short: a damaged or missing tail, or no footer (a
/// finished recording has one). A file that is not even an MCAP header is an error.
pub fn stream_records<E: From<ReadError>>(
    path: &Path,
    mut on_record: impl FnMut(mcap::records::Record<'_>) -> Result<(), E>,
    mut on_read: impl FnMut(u64),
) -> Result<bool, E> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;

    let mut file = std::fs::File::open(path).map_err(|e| err(path, e))?;
    let size = file.metadata().map_err(|e| err(path, e))?.len();
    // A recording cut short (a killed monitor) lacks the end magic.
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut records = 0usize;
    let mut bytes = 0u64;
    let mut footer = false;
    while let Some(event) = reader.next_event() {
        let whole = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // A record whose length runs past the end of the file is a damaged tail:
                // never allocate what a corrupt length claims.
                if need as u64 > size.saturating_sub(bytes) {
                    if records == 0 {
                        return Err(err(path, "not an MCAP file (it ends in its header)").into());
                    }
                    return Ok(true);
                }
                let n = file.read(reader.insert(need)).map_err(|e| err(path, e))?;
                reader.notify_read(n);
                bytes += n as u64;
                on_read(bytes);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                records += 1;
                if !super::record_check::fits(opcode, data) {
                    return Ok(true); // damage: a field claims more than its record holds
                }
                match mcap::parse_record(opcode, data) {
                    Ok(r) => {
                        footer |= matches!(r, mcap::records::Record::Footer(_));
                        on_record(r)?;
                        true
                    }
                    Err(_) => false,
                }
            }
            // Not even the magic and the header: not a recording.
            Err(e) if records == 0 => {
                return Err(err(path, format!("not an MCAP file ({e})")).into());
            }
            Err(_) => false,
        };
        if !whole {
            return Ok(true);
        }
    }
    // A file cut between two records (a monitor killed right after a flush) reads to its end
    // without an error, but lacks the footer.
    Ok(!footer)
}

/// Reads `path`, streaming, and hands `visit` each episode, in recording order, with the
/// recording's metadata, as soon as the episode is read whole ([`stream_records`]), so memory
/// holds one episode's frames, not the file or the recording: a 607-episode recording reads in
/// the memory of one episode. An episode read before the metadata record (every genswarms
/// recording writes it first) waits for it, or for the end of the file. The last episode of a
/// file cut short is handed over as far as it was recorded. A file with no complete frame is
/// an error.
pub fn read_episodes<E: From<ReadError>>(
    path: &Path,
    mut visit: impl FnMut(&BTreeMap<String, String>, EpisodeFrames) -> Result<(), E>,
) -> Result<RecordingInfo, E> {
    let mut d = Decoder {
        path,
        channels: BTreeMap::new(),
        clouds: VecDeque::new(),
        ticks: VecDeque::new(),
        current: None,
        done: Vec::new(),
        metadata: BTreeMap::new(),
        has_metadata: false,
    };
    let mut episodes = 0usize;
    let truncated = stream_records(
        path,
        |r| -> Result<(), E> {
            d.record(r)?;
            if d.has_metadata {
                for ep in d.done.drain(..) {
                    episodes += 1;
                    visit(&d.metadata, ep)?;
                }
            }
            Ok(())
        },
        |_| {},
    )?;
    // The episode being read at the end (a cloud without its metrics message was cut off and
    // is left out).
    d.done.extend(d.current.take());
    for ep in d.done.drain(..) {
        episodes += 1;
        visit(&d.metadata, ep)?;
    }
    if episodes == 0 {
        return Err(err(path, "the recording holds no complete frame").into());
    }
    Ok(RecordingInfo {
        path: path.to_path_buf(),
        metadata: d.metadata,
        episodes,
        truncated,
    })
}

/// Reads every episode of `path` into memory (see [`read_episodes`], which reads one at a
/// time).
pub fn read_recording(path: &Path) -> Result<Recording, ReadError> {
    read_recording_keeping(path, |_, _| true)
}

/// [`read_recording`], keeping the frames of only the episodes `keep` picks, by their position
/// in the recording and their number: every other episode keeps just its number (for the
/// recording's order and for errors), so memory holds the chosen episodes only.
pub fn read_recording_keeping(
    path: &Path,
    mut keep: impl FnMut(usize, u64) -> bool,
) -> Result<Recording, ReadError> {
    let mut episodes = Vec::new();
    let info = read_episodes(path, |_, ep| {
        episodes.push(if keep(episodes.len(), ep.episode) {
            ep
        } else {
            EpisodeFrames {
                episode: ep.episode,
                ..EpisodeFrames::default()
            }
        });
        Ok::<_, ReadError>(())
    })?;
    Ok(Recording {
        path: info.path,
        metadata: info.metadata,
        episodes,
        truncated: info.truncated,
    })
}
