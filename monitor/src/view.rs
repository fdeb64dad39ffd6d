//! The live view: the recording's channels, with the same names and schemas, served over the
//! Foxglove WebSocket protocol by the official SDK (`foxglove`), so the Foxglove app watches a
//! show as it flies (Open connection → Foxglove WebSocket → `ws://ADDR`).
//!
//! The recorder hands every message it writes to [`LiveView::log`] as well: one serialisation
//! feeds both sinks. A channel no client subscribes to costs nothing. A slow or stuck client
//! never slows the monitor: the SDK queues at most [`BACKLOG`] messages per client and drops the
//! oldest beyond them. A client may publish a cue on `/swarm/cue` (JSON, e.g.
//! `{"category": "chair"}`); it is forwarded to the generator like `generator cue`, and the
//! answer comes back to the clients as a status message.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam::channel::Sender;
use foxglove::websocket::{Capability, Client, ClientChannel, ServerListener, Status};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::record::mcap_sink::Topic;

/// Messages queued per client before the oldest are dropped (about 1.5 s of a 50 Hz show).
pub const BACKLOG: usize = 256;

/// The topic a client publishes cues on.
pub const CUE_TOPIC: &str = "/swarm/cue";

/// Errors of the live view.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address is taken (or not ours to bind).
    #[error(
        "the live view cannot listen on {addr}: {why} (--live ADDR:PORT for another address, --no-live for none)"
    )]
    Bind {
        /// The address.
        addr: String,
        /// The SDK's reason.
        why: String,
    },
}

/// A cue a client published, for the monitor's intake to send on.
#[derive(Debug, Clone)]
pub struct ClientCue {
    /// Its id (`foxglove-<client>-<n>`).
    pub id: String,
    /// The client, for the record.
    pub sender: String,
    /// The message as published.
    pub payload: Vec<u8>,
}

/// The server and one channel per recorded topic.
pub struct LiveView {
    /// The SDK's context the channels and the server live in (they hold it weakly).
    _ctx: Arc<Context>,
    server: foxglove::WebSocketServerHandle,
    channels: Vec<(Topic, Arc<RawChannel>)>,
    addr: SocketAddr,
    offered: AtomicU64,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("addr", &self.addr)
            .finish()
    }
}

struct Listener {
    cues: Sender<ClientCue>,
    count: AtomicU64,
}

impl ServerListener for Listener {
    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        if channel.topic != CUE_TOPIC {
            return;
        }
        let n = self.count.fetch_add(1, Ordering::Relaxed);
        let who = client.id();
        let _ = self.cues.try_send(ClientCue {
            id: format!("foxglove-{who:?}-{n}"),
            sender: format!("foxglove client {who:?}"),
            payload: payload.to_vec(),
        });
    }
}

impl LiveView {
    /// Serves `channels` (topic, schema name, JSON schema) on `addr` (`HOST:PORT`; port 0
    /// picks a free one); client cues go to `cues`.
    pub fn start(
        addr: &str,
        channels: &[(Topic, &'static str, &'static str)],
        cues: Sender<ClientCue>,
    ) -> Result<Self, ViewError> {
        let bind_err = |why: String| ViewError::Bind {
            addr: addr.to_string(),
            why,
        };
        let (host, port) = addr
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h.trim_matches(['[', ']']), p.parse::<u16>().ok()?)))
            .ok_or_else(|| bind_err("not HOST:PORT".into()))?;
        let ctx = Context::new();
        let built: Vec<(Topic, Arc<RawChannel>)> = channels
            .iter()
            .map(|(topic, schema_name, schema)| {
                ChannelBuilder::new(topic.name())
                    .message_encoding("json")
                    .schema(Schema::new(*schema_name, "jsonschema", schema.as_bytes()))
                    .context(&ctx)
                    .build_raw()
                    .map(|c| (*topic, c))
                    .map_err(|e| bind_err(e.to_string()))
            })
            .collect::<Result<_, _>>()?;
        let server = WebSocketServer::new()
            .name("genswarms")
            .bind(host, port)
            .context(&ctx)
            .capabilities([Capability::ClientPublish])
            .supported_encodings(["json"])
            .message_backlog_size(BACKLOG)
            .listener(Arc::new(Listener {
                cues,
                count: AtomicU64::new(0),
            }))
            .start_blocking()
            .map_err(|e| bind_err(e.to_string()))?;
        let ip = host
            .parse()
            .unwrap_or(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST));
        let addr = SocketAddr::new(ip, server.port());
        log::info!("live view on ws://{addr} (Foxglove: Open connection → Foxglove WebSocket)");
        Ok(Self {
            _ctx: ctx,
            server,
            channels: built,
            addr,
            offered: AtomicU64::new(0),
        })
    }

    /// The address it listens on (the port resolved).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Hands a message of `topic`, as recorded, to the clients subscribed to it.
    pub fn log(&self, topic: Topic, log_time_ns: u64, data: &[u8]) {
        if let Some((_, c)) = self.channels.iter().find(|(t, _)| *t == topic)
            && c.has_sinks()
        {
            c.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(log_time_ns),
                },
            );
            self.offered.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Messages handed to subscribed clients so far.
    pub fn offered(&self) -> u64 {
        self.offered.load(Ordering::Relaxed)
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    /// Tells every client what became of a cue.
    pub fn status(&self, accepted: bool, message: &str) {
        self.server.publish_status(if accepted {
            Status::info(message)
        } else {
            Status::error(message)
        });
    }

    /// Stops serving (clients are told).
    pub fn stop(self) {
        let _ = self.server.stop();
    }
}
