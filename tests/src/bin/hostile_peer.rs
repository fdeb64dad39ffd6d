//! A hostile peer, for the robustness tests (docs/architecture.md, "Hostile peers"): a process
//! of the run's user that joins a run's services and publishes what no genswarms process would.
//!
//! - `generator`: it plays the generator. It takes the handshake as a generator would, tries to
//!   publish states and control messages (iceoryx2 must refuse both ports while the navigator
//!   runs), and answers every state that asks for a field with a burst: a frame whose payload
//!   disagrees with its `n`, a frame for another swarm size, another show's config hash, another
//!   episode, a repeated state and a state from the future, then one well-formed field that the
//!   navigator cannot tell from a genuine one. That field contracts the swarm toward its centre
//!   and, on three ticks in four, gives its first drones NaN, ∞ or 1e30. Each tick it also sends
//!   an event id no peer sends.
//! - `control`: started before any navigator, it publishes control messages no navigator sends
//!   (an unknown kind; starts that are not UTF-8, not a config, or not the config their hash
//!   names) and cue requests that are not cues, then leaves, so a navigator can start the run.
//!
//! It prints what it sent and what iceoryx2 refused it as one JSON object on stdout.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use genswarms_common::config::ShowConfig;
use genswarms_common::ipc::{IpcNode, IpcSettings};
use genswarms_common::msg::{ControlHeader, ControlKind, FrameHeader, PeerEvent, Role, flags};
use genswarms_common::session::{ControlEvent, PeerSession};
use genswarms_common::topic::{FrameTopic, LOCKSTEP_BUFFER, Topics};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

type Svc = ipc::Service;

#[derive(Parser)]
#[command(about = "A hostile peer on a genswarms run's shared memory (for the robustness tests)")]
struct Args {
    #[command(subcommand)]
    mode: Mode,
    /// The run to join
    #[arg(long, global = true, default_value = "default")]
    run_id: String,
    /// iceoryx2's root folder of the run
    #[arg(long, global = true)]
    ipc_root: Option<PathBuf>,
    /// The run's show config (TOML)
    #[arg(long, global = true)]
    config: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Mode {
    /// Play the generator, answering every state with hostile fields and one forged one
    Generator,
    /// Before a navigator starts, publish control messages and cues no genswarms process sends
    Control,
}

/// Drones of the forged field that get a NaN, ∞ or 1e30 on three ticks in four.
const POISONED: usize = 8;

fn service(topics: &Topics, leaf: &str) -> anyhow::Result<ServiceName> {
    Ok(ServiceName::new(&topics.name(leaf))?)
}

/// A raw publisher of the field topic: it writes any header over any payload.
struct RawFields {
    publisher: Publisher<Svc, [f32], FrameHeader>,
    notifier: Notifier<Svc>,
    seq: u64,
    sent: u64,
}

impl RawFields {
    fn open(node: &IpcNode, topics: &Topics, drones: usize) -> anyhow::Result<Self> {
        let name = service(topics, "field")?;
        let publisher = node
            .service_builder(&name)
            .publish_subscribe::<[f32]>()
            .user_header::<FrameHeader>()
            .open()?
            .publisher_builder()
            .initial_max_slice_len(3 * drones.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()?;
        let notifier = node
            .service_builder(&name)
            .event()
            .open()?
            .notifier_builder()
            .create()?;
        Ok(Self {
            publisher,
            notifier,
            seq: 0,
            sent: 0,
        })
    }

    fn send(&mut self, mut header: FrameHeader, data: &[f32]) -> anyhow::Result<()> {
        header.seq = self.seq;
        self.seq += 1;
        let mut sample = self.publisher.loan_slice_uninit(data.len())?;
        *sample.user_header_mut() = header;
        sample.write_from_slice(data).send()?;
        self.notifier.notify()?;
        self.sent += 1;
        // Paced, so a receiver's short queue (safe overflow drops the oldest) sees most of
        // every kind.
        std::thread::sleep(Duration::from_millis(1));
        Ok(())
    }
}

/// The field the impostor flies: toward the swarm's centre, poisoned on three ticks in four.
fn forged_field(positions: &[f32], n: usize, tick: u32) -> Vec<f32> {
    let mut v = vec![0.0f32; 3 * n];
    for axis in 0..3 {
        let p = &positions[axis * n..(axis + 1) * n];
        let centre = p.iter().sum::<f32>() / n.max(1) as f32;
        for i in 0..n {
            v[axis * n + i] = 0.5 * (centre - p[i]);
        }
    }
    let poison = match tick % 4 {
        1 => f32::NAN,
        2 => f32::INFINITY,
        3 => 1e30,
        _ => return v,
    };
    v[..POISONED.min(n)].fill(poison);
    v
}

#[derive(Default, serde::Serialize)]
struct GeneratorReport {
    /// Bursts sent (states that asked for a field).
    bursts: u64,
    /// Frames sent in all.
    frames: u64,
    /// Drones given a NaN, ∞ or 1e30 in a well-formed field.
    poisoned_drones: u64,
    /// Unknown peer event ids sent.
    unknown_events: u64,
    /// What iceoryx2 said to a second state publisher.
    state_publisher: String,
    /// What iceoryx2 said to a second control publisher.
    control_publisher: String,
}

fn refused_or_not<T>(r: genswarms_common::Result<T>) -> String {
    match r {
        Ok(_) => "created".into(),
        Err(e) => format!("refused: {e}"),
    }
}

fn play_generator(ipc: &IpcSettings, config: &ShowConfig) -> anyhow::Result<GeneratorReport> {
    let node = ipc.create_node("hostile")?;
    let topics = Topics::new(ipc);
    let session = PeerSession::open(&node, ipc, Role::Generator, config.clone())?;
    let states = topics
        .open_frames(&node, FrameTopic::State, &config.ipc)?
        .subscriber(LOCKSTEP_BUFFER)?;
    let drones = config.drones as usize;
    // Created with the pipeline's QoS if no process has yet, then opened raw.
    let _field_service = topics.open_frames(&node, FrameTopic::Field, &config.ipc)?;
    let mut fields = RawFields::open(&node, &topics, drones)?;
    let peers = node
        .service_builder(&service(&topics, "peers")?)
        .event()
        .open()?
        .notifier_builder()
        .create()?;
    let mut report = GeneratorReport::default();
    let mut started = false;
    let mut last_ready = Instant::now() - Duration::from_secs(1);
    let deadline = Instant::now() + Duration::from_secs(120);
    while Instant::now() < deadline {
        if !started && last_ready.elapsed() >= Duration::from_millis(100) {
            session.announce_ready()?;
            last_ready = Instant::now();
        }
        for event in session.poll()? {
            match event {
                ControlEvent::Start { .. } if !started => {
                    started = true;
                    // The navigator runs: iceoryx2 must refuse a second state or control port.
                    report.state_publisher = refused_or_not(
                        topics
                            .open_frames(&node, FrameTopic::State, &config.ipc)
                            .and_then(|s| s.publisher(drones)),
                    );
                    report.control_publisher =
                        refused_or_not(topics.open_control(&node).and_then(|c| c.publisher()));
                }
                ControlEvent::Shutdown => {
                    report.frames = fields.sent;
                    return Ok(report);
                }
                _ => {}
            }
        }
        while let Some(sample) = states.receive()? {
            let h = *sample.user_header();
            if h.has(flags::TRANSITION) || h.has(flags::FINAL_HOLD) || h.has(flags::FINAL) {
                continue;
            }
            let n = h.n as usize;
            let positions = sample.payload()[..3 * n].to_vec();
            drop(sample);
            burst(&mut fields, &h, &positions, &mut report)?;
            peers.notify_with_custom_event_id(PeerEvent::Unknown(16 * 7).into())?;
            report.unknown_events += 1;
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    anyhow::bail!("no shutdown within 120 s")
}

/// Every kind of hostile field for the state `h`, then the forged one.
fn burst(
    fields: &mut RawFields,
    h: &FrameHeader,
    positions: &[f32],
    report: &mut GeneratorReport,
) -> anyhow::Result<()> {
    let n = h.n as usize;
    let base = FrameHeader {
        episode: h.episode,
        source_seq: h.seq,
        config_hash: h.config_hash,
        tick: h.tick,
        steps: h.steps,
        t_flow: h.t_flow,
        n: h.n,
        source_tick: h.tick,
        ..FrameHeader::default()
    };
    let field = forged_field(positions, n, h.tick);
    // A payload short of what its header says.
    fields.send(base, &field[..3 * n - 3])?;
    // Another swarm size, consistent with itself.
    let fewer = FrameHeader { n: h.n - 1, ..base };
    fields.send(fewer, &field[..3 * (n - 1)])?;
    // Another show, another episode.
    let other_show = FrameHeader {
        config_hash: h.config_hash ^ 0x5a5a_5a5a,
        ..base
    };
    fields.send(other_show, &field)?;
    let other_episode = FrameHeader {
        episode: h.episode.wrapping_add(1),
        ..base
    };
    fields.send(other_episode, &field)?;
    // A repeated state and one from the future.
    let repeated = FrameHeader {
        source_seq: h.seq.wrapping_sub(1),
        ..base
    };
    fields.send(repeated, &field)?;
    let future = FrameHeader {
        source_seq: h.seq + 1000,
        ..base
    };
    fields.send(future, &field)?;
    // Well formed: a genuine field could look just like it.
    fields.send(base, &field)?;
    report.bursts += 1;
    if !h.tick.is_multiple_of(4) {
        report.poisoned_drones += POISONED.min(n) as u64;
    }
    Ok(())
}

#[derive(Default, serde::Serialize)]
struct ControlReport {
    /// Control messages sent.
    control_messages: u64,
    /// Cue requests sent.
    cues: u64,
}

/// Repeats of each hostile control message and cue.
const REPEATS: u64 = 3;

fn send_control(ipc: &IpcSettings, config: &ShowConfig) -> anyhow::Result<ControlReport> {
    let node = ipc.create_node("hostile")?;
    let topics = Topics::new(ipc);
    let control = topics.open_control(&node)?.publisher()?;
    let cues = node
        .service_builder(&service(&topics, "cue")?)
        .publish_subscribe::<[u8]>()
        .open()?
        .publisher_builder()
        .initial_max_slice_len(256)
        .create()?;
    // The subscribers connect to a new publisher on their next look at the service.
    std::thread::sleep(Duration::from_millis(500));
    let start = |hash: u64| ControlHeader {
        kind: ControlKind::Start as u32,
        steps: config.steps,
        episode: 0,
        config_hash: hash,
        seed: config.seed,
        n: config.drones,
        cued: 0,
    };
    let text = config.to_toml();
    let messages: [(ControlHeader, &[u8]); 4] = [
        (
            ControlHeader {
                kind: 99,
                ..ControlHeader::default()
            },
            b"",
        ),
        (start(config.hash()), b"\xff\xfe not UTF-8"),
        (start(config.hash()), b"drones = \"many\""),
        (start(config.hash() ^ 1), text.as_bytes()),
    ];
    let mut report = ControlReport::default();
    for _ in 0..REPEATS {
        for (header, payload) in &messages {
            control.publish(*header, payload)?;
            report.control_messages += 1;
            std::thread::sleep(Duration::from_millis(20));
        }
        for payload in [&b"not json"[..], br#"{"id": 1}"#] {
            let sample = cues.loan_slice_uninit(payload.len())?;
            sample.write_from_slice(payload).send()?;
            report.cues += 1;
        }
    }
    // Time for the receivers to take them before the ports go.
    std::thread::sleep(Duration::from_millis(500));
    Ok(report)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    genswarms_common::cli::init_process();
    let ipc = IpcSettings::new(&args.run_id, args.ipc_root)?;
    let config = match &args.config {
        Some(path) => ShowConfig::load(path)?,
        None => ShowConfig::default(),
    };
    let json = match args.mode {
        Mode::Generator => serde_json::to_string(&play_generator(&ipc, &config)?)?,
        Mode::Control => serde_json::to_string(&send_control(&ipc, &config)?)?,
    };
    println!("{json}");
    Ok(())
}
