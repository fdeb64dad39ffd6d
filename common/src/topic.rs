//! Every service of the pipeline, in one place: its name under the run prefix, its header and
//! payload types, its QoS, and the ports that publish and receive on it.
//!
//! | service   | pattern             | from → to                      | payload                  |
//! |-----------|---------------------|--------------------------------|--------------------------|
//! | `state`   | pub-sub + event     | navigator → generator, monitor | [`FrameHeader`] + 6·n f32 (x, y, z, vx, vy, vz planes, metres and m per unit flow time) |
//! | `field`   | pub-sub + event     | generator → navigator, monitor | [`FrameHeader`] + 3·n f32 (desired velocity planes) |
//! | `control` | pub-sub + event     | navigator → generator, monitor | [`ControlHeader`] + config TOML bytes |
//! | `peers`   | event               | generator, monitor → navigator | [`PeerEvent`] ids        |
//! | `usage`   | pub-sub (polled)    | generator, navigator → monitor | [`ProcessUsage`] (CPU time, peak RSS, about 1 Hz and at the end) |
//! | `cue`     | pub-sub (polled)    | senders → generator            | [`crate::cue::CueRequest`] JSON |
//! | `cued`    | pub-sub (polled)    | generator → navigator, monitor, senders | [`crate::cue::CueReply`] JSON |
//!
//! The services enable safe overflow: a subscriber that falls its queue depth behind loses the
//! oldest frame instead of blocking the publisher. In lockstep the generator and navigator
//! consume every frame before the next is sent ([`LOCKSTEP_BUFFER`]); the monitor's queue is
//! `ipc.subscriber_buffer` frames deep, its slack against scheduling delays, and it counts any
//! frame it still loses from the gaps in [`FrameHeader::seq`].

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::event::PortFactory as EventService;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubService;

use crate::config::IpcConfig;
use crate::error::{Error, Result};
use crate::ipc::{IpcNode, IpcSettings};
use crate::msg::{ControlHeader, FrameHeader, PeerEvent};
use crate::usage::ProcessUsage;

/// Values per drone in a state frame (position and velocity planes).
pub const STATE_PLANES: usize = 6;
/// Values per drone in a field frame (velocity planes).
pub const FIELD_PLANES: usize = 3;
/// Queue depth of the lockstep subscribers (generator on `state`, navigator on `field`): they
/// consume each frame before the next is sent, so a few slots suffice.
pub const LOCKSTEP_BUFFER: usize = 4;
/// Subscribers a frame topic admits (its lockstep peer, the monitor, one spare for tools).
/// The publisher's shared memory is sized for this many full queues.
pub const MAX_FRAME_SUBSCRIBERS: usize = 3;
/// Largest config text an episode start can carry (bytes).
pub const MAX_CONFIG_BYTES: usize = 64 * 1024;

type Svc = ipc::Service;

/// The service names of one run.
#[derive(Debug, Clone)]
pub struct Topics {
    base: String,
}

/// One of the pipeline's frame topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameTopic {
    /// Swarm state, published by the navigator.
    State,
    /// Velocity field, published by the generator.
    Field,
}

impl FrameTopic {
    /// Short name, used in service names and messages.
    pub fn name(self) -> &'static str {
        match self {
            FrameTopic::State => "state",
            FrameTopic::Field => "field",
        }
    }

    /// Publishers the topic admits. One navigator publishes states; a field may come from a
    /// restarted generator while the killed one's port is still registered, so two. A port
    /// beyond these is refused by iceoryx2, so no other process can publish states while the
    /// navigator runs (docs/architecture.md, "Hostile peers").
    pub fn max_publishers(self) -> usize {
        match self {
            FrameTopic::State => 1,
            FrameTopic::Field => 2,
        }
    }

    /// f32 values per drone in a frame of this topic.
    pub fn planes(self) -> usize {
        match self {
            FrameTopic::State => STATE_PLANES,
            FrameTopic::Field => FIELD_PLANES,
        }
    }
}

/// A frame topic's pub-sub service and its wake-up event service.
#[derive(Debug)]
pub struct FrameService {
    topic: FrameTopic,
    pubsub: PubSubService<Svc, [f32], FrameHeader>,
    event: EventService<Svc>,
}

/// The control topic's pub-sub and event services.
#[derive(Debug)]
pub struct ControlService {
    pubsub: PubSubService<Svc, [u8], ControlHeader>,
    event: EventService<Svc>,
}

fn service_name(full: &str) -> Result<ServiceName> {
    ServiceName::new(full).map_err(|e| Error::ipc(format!("service name {full}"), e))
}

fn open_event(node: &IpcNode, full: &str) -> Result<EventService<Svc>> {
    node.service_builder(&service_name(full)?)
        .event()
        .max_notifiers(8)
        .max_listeners(8)
        .open_or_create()
        .map_err(|e| Error::ipc(format!("open event service {full}"), e))
}

impl Topics {
    /// The names of the run `ipc` (`genswarms/<run>/…`).
    pub fn new(ipc: &IpcSettings) -> Self {
        Self {
            base: format!("genswarms/{}", ipc.run_id()),
        }
    }

    /// Full service name of `leaf` in this run.
    pub fn name(&self, leaf: &str) -> String {
        format!("{}/{leaf}", self.base)
    }

    /// Opens (or creates) a frame topic's services with the pipeline's QoS.
    pub fn open_frames(
        &self,
        node: &IpcNode,
        topic: FrameTopic,
        qos: &IpcConfig,
    ) -> Result<FrameService> {
        let full = self.name(topic.name());
        let pubsub = node
            .service_builder(&service_name(&full)?)
            .publish_subscribe::<[f32]>()
            .user_header::<FrameHeader>()
            .enable_safe_overflow(true)
            .history_size(0)
            .subscriber_max_buffer_size(qos.subscriber_buffer as usize)
            .subscriber_max_borrowed_samples(2)
            .max_subscribers(MAX_FRAME_SUBSCRIBERS)
            .max_publishers(topic.max_publishers())
            .open_or_create()
            .map_err(|e| Error::ipc(format!("open service {full}"), e))?;
        let event = open_event(node, &full)?;
        Ok(FrameService {
            topic,
            pubsub,
            event,
        })
    }

    /// Opens (or creates) the episode-control services.
    pub fn open_control(&self, node: &IpcNode) -> Result<ControlService> {
        let full = self.name("control");
        let pubsub = node
            .service_builder(&service_name(&full)?)
            .publish_subscribe::<[u8]>()
            .user_header::<ControlHeader>()
            .enable_safe_overflow(false)
            .history_size(0)
            .subscriber_max_buffer_size(8)
            .max_subscribers(8)
            // The navigator alone: no other process can start, end or shut down an episode
            // while it runs.
            .max_publishers(1)
            .open_or_create()
            .map_err(|e| Error::ipc(format!("open service {full}"), e))?;
        let event = open_event(node, &full)?;
        Ok(ControlService { pubsub, event })
    }

    /// Opens (or creates) the usage service. It has no wake-up event: the monitor takes what
    /// arrived whenever it wakes for a frame or its ready interval.
    pub fn open_usage(&self, node: &IpcNode) -> Result<UsageService> {
        let full = self.name("usage");
        let pubsub = node
            .service_builder(&service_name(&full)?)
            .publish_subscribe::<ProcessUsage>()
            .enable_safe_overflow(true)
            .history_size(0)
            .subscriber_max_buffer_size(USAGE_BUFFER)
            .max_subscribers(4)
            .max_publishers(8)
            .open_or_create()
            .map_err(|e| Error::ipc(format!("open service {full}"), e))?;
        Ok(UsageService { pubsub })
    }

    /// Opens (or creates) the `cue` (requests) and `cued` (replies) services of live cues.
    /// Polled: the generator looks at every state, the navigator every tick, a sender every
    /// few milliseconds.
    pub fn open_cues(&self, node: &IpcNode) -> Result<CueServices> {
        let open = |leaf: &str| -> Result<PubSubService<Svc, [u8], ()>> {
            let full = self.name(leaf);
            node.service_builder(&service_name(&full)?)
                .publish_subscribe::<[u8]>()
                .enable_safe_overflow(true)
                .history_size(0)
                .subscriber_max_buffer_size(CUE_BUFFER)
                .max_subscribers(16)
                .max_publishers(16)
                .open_or_create()
                .map_err(|e| Error::ipc(format!("open service {full}"), e))
        };
        Ok(CueServices {
            requests: open("cue")?,
            replies: open("cued")?,
        })
    }

    /// Opens (or creates) the peers' event service.
    pub fn open_peers(&self, node: &IpcNode) -> Result<PeerService> {
        Ok(PeerService {
            event: open_event(node, &self.name("peers"))?,
        })
    }
}

/// Publishes frames on one topic: loan, copy once into shared memory, send, notify.
#[derive(Debug)]
pub struct FramePublisher {
    topic: FrameTopic,
    publisher: Publisher<Svc, [f32], FrameHeader>,
    notifier: Notifier<Svc>,
    seq: u64,
}

impl FrameService {
    /// A publisher for frames of up to `max_drones` (it grows if a later frame is larger).
    pub fn publisher(&self, max_drones: usize) -> Result<FramePublisher> {
        let what = || format!("create {} publisher", self.topic.name());
        let publisher = self
            .pubsub
            .publisher_builder()
            .initial_max_slice_len(max_drones.max(1) * self.topic.planes())
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| Error::ipc(what(), e))?;
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| Error::ipc(what(), e))?;
        Ok(FramePublisher {
            topic: self.topic,
            publisher,
            notifier,
            seq: 0,
        })
    }

    /// A subscriber and its wake-up listener.
    pub fn subscriber(&self, buffer: usize) -> Result<FrameSubscriber> {
        let what = || format!("create {} subscriber", self.topic.name());
        let subscriber = self
            .pubsub
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| Error::ipc(what(), e))?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|e| Error::ipc(what(), e))?;
        Ok(FrameSubscriber {
            topic: self.topic,
            subscriber,
            listener,
        })
    }
}

impl FramePublisher {
    /// The `seq` the next frame will carry: every frame published so far has a smaller one.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    /// Sends one frame: `header` (its `seq` and `n` are filled in here) and `data`, which must
    /// hold exactly `planes · n` values. Returns the sequence number used.
    pub fn publish(&mut self, mut header: FrameHeader, data: &[f32]) -> Result<u64> {
        let planes = self.topic.planes();
        debug_assert_eq!(data.len() % planes, 0);
        header.n = (data.len() / planes) as u32;
        header.seq = self.seq;
        let mut sample = self
            .publisher
            .loan_slice_uninit(data.len())
            .map_err(|e| Error::ipc(format!("loan {} frame", self.topic.name()), e))?;
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(data);
        sample
            .send()
            .map_err(|e| Error::ipc(format!("send {} frame", self.topic.name()), e))?;
        self.notifier
            .notify()
            .map_err(|e| Error::ipc(format!("notify {} frame", self.topic.name()), e))?;
        self.seq += 1;
        Ok(header.seq)
    }
}

/// A received frame, validated: its payload holds exactly `planes · n` values.
pub type FrameSample = Sample<Svc, [f32], FrameHeader>;

/// Receives frames of one topic.
#[derive(Debug)]
pub struct FrameSubscriber {
    topic: FrameTopic,
    subscriber: Subscriber<Svc, [f32], FrameHeader>,
    listener: Listener<Svc>,
}

impl FrameSubscriber {
    /// The wake-up listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }

    /// Consumes pending wake-ups (call after the WaitSet reports this listener).
    pub fn clear_wakeups(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The next queued frame, if any. A frame whose payload disagrees with its header is
    /// rejected with [`Error::Frame`] (and dropped).
    pub fn receive(&self) -> Result<Option<FrameSample>> {
        let Some(sample) = self.receive_unchecked()? else {
            return Ok(None);
        };
        self.check(&sample)?;
        Ok(Some(sample))
    }

    /// The next queued frame, if any, as it arrived: a receiver that needs its header before
    /// [`check`](Self::check)ing it (the monitor counts every publisher's sequence numbers).
    pub fn receive_unchecked(&self) -> Result<Option<FrameSample>> {
        self.subscriber
            .receive()
            .map_err(|e| Error::ipc(format!("receive {} frame", self.topic.name()), e))
    }

    /// [`Error::Frame`] unless `sample`'s payload holds exactly `planes · n` values.
    pub fn check(&self, sample: &FrameSample) -> Result<()> {
        let n = sample.user_header().n as usize;
        let len = sample.payload().len();
        let expected = n.saturating_mul(self.topic.planes());
        if len != expected {
            return Err(Error::Frame {
                topic: self.topic.name(),
                message: format!(
                    "header says n = {n} but the payload holds {len} values (expected {expected})"
                ),
            });
        }
        Ok(())
    }
}

/// An episode-control message, as received.
pub type ControlSample = Sample<Svc, [u8], ControlHeader>;

/// Sends episode-control messages.
#[derive(Debug)]
pub struct ControlPublisher {
    publisher: Publisher<Svc, [u8], ControlHeader>,
    notifier: Notifier<Svc>,
}

/// Receives episode-control messages.
#[derive(Debug)]
pub struct ControlSubscriber {
    subscriber: Subscriber<Svc, [u8], ControlHeader>,
    listener: Listener<Svc>,
}

impl ControlService {
    /// The navigator's control publisher.
    pub fn publisher(&self) -> Result<ControlPublisher> {
        let publisher = self
            .pubsub
            .publisher_builder()
            .initial_max_slice_len(MAX_CONFIG_BYTES)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| Error::ipc("create control publisher", e))?;
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| Error::ipc("create control notifier", e))?;
        Ok(ControlPublisher {
            publisher,
            notifier,
        })
    }

    /// A peer's control subscriber.
    pub fn subscriber(&self) -> Result<ControlSubscriber> {
        let subscriber = self
            .pubsub
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| Error::ipc("create control subscriber", e))?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|e| Error::ipc("create control listener", e))?;
        Ok(ControlSubscriber {
            subscriber,
            listener,
        })
    }
}

impl ControlPublisher {
    /// Sends `header` with `payload` (the config text for a start, empty otherwise).
    pub fn publish(&self, header: ControlHeader, payload: &[u8]) -> Result<()> {
        if payload.len() > MAX_CONFIG_BYTES {
            return Err(Error::Frame {
                topic: "control",
                message: format!(
                    "config of {} bytes exceeds {MAX_CONFIG_BYTES}",
                    payload.len()
                ),
            });
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(payload.len())
            .map_err(|e| Error::ipc("loan control message", e))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(payload)
            .send()
            .map_err(|e| Error::ipc("send control message", e))?;
        self.notifier
            .notify()
            .map_err(|e| Error::ipc("notify control message", e))?;
        Ok(())
    }
}

impl ControlSubscriber {
    /// The wake-up listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }

    /// Consumes pending wake-ups.
    pub fn clear_wakeups(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The next control message, if any.
    pub fn receive(&self) -> Result<Option<ControlSample>> {
        self.subscriber
            .receive()
            .map_err(|e| Error::ipc("receive control message", e))
    }
}

/// The peers' event service (generator and monitor → navigator).
#[derive(Debug)]
pub struct PeerService {
    event: EventService<Svc>,
}

/// Sends [`PeerEvent`]s.
#[derive(Debug)]
pub struct PeerNotifier {
    notifier: Notifier<Svc>,
}

impl PeerService {
    /// A peer's notifier.
    pub fn notifier(&self) -> Result<PeerNotifier> {
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| Error::ipc("create peers notifier", e))?;
        Ok(PeerNotifier { notifier })
    }

    /// The navigator's listener.
    pub fn listener(&self) -> Result<Listener<Svc>> {
        self.event
            .listener_builder()
            .create()
            .map_err(|e| Error::ipc("create peers listener", e))
    }
}

impl PeerNotifier {
    /// Sends `event`; returns how many listeners received it (0: the navigator is not up).
    pub fn send(&self, event: PeerEvent) -> Result<usize> {
        self.notifier
            .notify_with_custom_event_id(event.into())
            .map_err(|e| Error::ipc("notify peers", e))
    }
}

/// Drains a listener and decodes every pending [`PeerEvent`].
pub fn drain_peer_events(listener: &Listener<Svc>, mut f: impl FnMut(PeerEvent)) -> Result<()> {
    listener
        .try_wait(|activation| f(PeerEvent::from(activation.id)))
        .map_err(|e| Error::ipc("wait on peers listener", e))?;
    Ok(())
}

/// Queue depth of the usage subscriber: a few seconds of reports from every process.
const USAGE_BUFFER: usize = 16;

/// The usage service (generator, navigator → monitor).
#[derive(Debug)]
pub struct UsageService {
    pubsub: PubSubService<Svc, ProcessUsage, ()>,
}

/// Sends a process's [`ProcessUsage`].
#[derive(Debug)]
pub struct UsagePublisher {
    publisher: Publisher<Svc, ProcessUsage, ()>,
}

/// Receives every process's [`ProcessUsage`].
#[derive(Debug)]
pub struct UsageSubscriber {
    subscriber: Subscriber<Svc, ProcessUsage, ()>,
}

impl UsageService {
    /// A process's usage publisher.
    pub fn publisher(&self) -> Result<UsagePublisher> {
        let publisher = self
            .pubsub
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| Error::ipc("create usage publisher", e))?;
        Ok(UsagePublisher { publisher })
    }

    /// The monitor's usage subscriber.
    pub fn subscriber(&self) -> Result<UsageSubscriber> {
        let subscriber = self
            .pubsub
            .subscriber_builder()
            .buffer_size(USAGE_BUFFER)
            .create()
            .map_err(|e| Error::ipc("create usage subscriber", e))?;
        Ok(UsageSubscriber { subscriber })
    }
}

impl UsagePublisher {
    /// Sends `usage`.
    pub fn publish(&self, usage: ProcessUsage) -> Result<()> {
        self.publisher
            .send_copy(usage)
            .map_err(|e| Error::ipc("send usage", e))?;
        Ok(())
    }
}

impl UsageSubscriber {
    /// The next report, if any.
    pub fn receive(&self) -> Result<Option<ProcessUsage>> {
        Ok(self
            .subscriber
            .receive()
            .map_err(|e| Error::ipc("receive usage", e))?
            .map(|s| *s.payload()))
    }
}

/// Queue depth of the cue subscribers.
const CUE_BUFFER: usize = 16;

/// The live cues' services: requests (`cue`) and replies (`cued`).
#[derive(Debug)]
pub struct CueServices {
    requests: PubSubService<Svc, [u8], ()>,
    replies: PubSubService<Svc, [u8], ()>,
}

/// Sends JSON messages on a cue service.
#[derive(Debug)]
pub struct JsonPublisher {
    publisher: Publisher<Svc, [u8], ()>,
    what: &'static str,
}

/// Receives JSON messages from a cue service.
#[derive(Debug)]
pub struct JsonSubscriber {
    subscriber: Subscriber<Svc, [u8], ()>,
    what: &'static str,
}

fn json_publisher(s: &PubSubService<Svc, [u8], ()>, what: &'static str) -> Result<JsonPublisher> {
    let publisher = s
        .publisher_builder()
        .initial_max_slice_len(crate::cue::MAX_CUE_BYTES)
        .max_loaned_samples(2)
        .create()
        .map_err(|e| Error::ipc(format!("create {what} publisher"), e))?;
    Ok(JsonPublisher { publisher, what })
}

fn json_subscriber(s: &PubSubService<Svc, [u8], ()>, what: &'static str) -> Result<JsonSubscriber> {
    let subscriber = s
        .subscriber_builder()
        .buffer_size(CUE_BUFFER)
        .create()
        .map_err(|e| Error::ipc(format!("create {what} subscriber"), e))?;
    Ok(JsonSubscriber { subscriber, what })
}

impl CueServices {
    /// A sender's request publisher.
    pub fn request_publisher(&self) -> Result<JsonPublisher> {
        json_publisher(&self.requests, "cue")
    }

    /// The generator's request subscriber.
    pub fn request_subscriber(&self) -> Result<JsonSubscriber> {
        json_subscriber(&self.requests, "cue")
    }

    /// The generator's reply publisher.
    pub fn reply_publisher(&self) -> Result<JsonPublisher> {
        json_publisher(&self.replies, "cued")
    }

    /// A reply subscriber (navigator, monitor, senders).
    pub fn reply_subscriber(&self) -> Result<JsonSubscriber> {
        json_subscriber(&self.replies, "cued")
    }
}

impl JsonPublisher {
    /// Sends `value` as JSON.
    pub fn send(&self, value: &impl serde::Serialize) -> Result<()> {
        let text = serde_json::to_vec(value).expect("cue messages serialise");
        if text.len() > crate::cue::MAX_CUE_BYTES {
            return Err(Error::Frame {
                topic: self.what,
                message: format!("{} bytes exceed {}", text.len(), crate::cue::MAX_CUE_BYTES),
            });
        }
        let sample = self
            .publisher
            .loan_slice_uninit(text.len())
            .map_err(|e| Error::ipc(format!("loan {} message", self.what), e))?;
        sample
            .write_from_slice(&text)
            .send()
            .map_err(|e| Error::ipc(format!("send {} message", self.what), e))?;
        Ok(())
    }
}

impl JsonSubscriber {
    /// The next message, if any; one that is not the JSON of `T` is an
    /// [`Error::Frame`] (the caller skips it and goes on).
    pub fn receive<T: serde::de::DeserializeOwned>(&self) -> Result<Option<T>> {
        let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| Error::ipc(format!("receive {} message", self.what), e))?
        else {
            return Ok(None);
        };
        serde_json::from_slice(sample.payload())
            .map(Some)
            .map_err(|e| Error::Frame {
                topic: self.what,
                message: format!("not a {} message ({e})", self.what),
            })
    }
}
