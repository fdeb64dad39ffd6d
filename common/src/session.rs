//! The episode handshake, written once for every process.
//!
//! ```text
//! generator, monitor                          navigator
//!   open ports, then every 100 ms: Ready ───►  waits until every required peer is Ready
//!                     ◄─── control: Start{episode, hash, config TOML}
//!   compare hash with own config: Accept / Refuse ───►  waits for every Accept
//!                     ◄─── state 0, field 0, state 1, … (lockstep)
//!                     ◄─── control: End{episode}   … next Start … Shutdown
//! ```
//! Peers announce themselves repeatedly, so the processes may start in any order. Every wait
//! is on a WaitSet with a deadline and returns on SIGINT/SIGTERM, and every wait for a known
//! peer also ends as soon as that peer's process is found gone ([`crate::liveness`]).

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::config::ShowConfig;
use crate::error::{Error, Result};
use crate::ipc::{IpcNode, IpcSettings, stop_requested};
use crate::liveness::{LOOK_AFTER, Lost, PeerWatch};
use crate::msg::{ControlHeader, ControlKind, PeerEvent, Role};
use crate::refusals::{Refusal, Refusals};
use crate::topic::{ControlPublisher, ControlSubscriber, PeerNotifier, Topics, drain_peer_events};

/// How often a waiting peer repeats its Ready announcement.
pub const READY_INTERVAL: Duration = Duration::from_millis(100);

/// Why a session ended without an error of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    Signal,
    /// The navigator announced the end of the run.
    Shutdown,
}

/// Errors of the handshake.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The episode's config differs from this process's config.
    #[error(
        "config hash mismatch: the navigator's episode config has hash {theirs:016x}, this \
         {role}'s has {ours:016x}; start all processes with the same --config and flags \
         (first difference: {difference})"
    )]
    HashMismatch {
        /// Role of the process that noticed.
        role: &'static str,
        /// Our hash.
        ours: u64,
        /// The navigator's hash.
        theirs: u64,
        /// The first differing setting, as far as it could be told.
        difference: String,
    },
    /// A peer refused the episode.
    #[error(
        "the {0} refused the episode config (its config hash differs): start all processes \
         with the same --config and flags"
    )]
    Refused(&'static str),
    /// A peer did not come up in time.
    #[error("no {role} answered within {waited:?}: is it running with --run-id {run_id}?")]
    PeerMissing {
        /// Missing role.
        role: &'static str,
        /// How long we waited.
        waited: Duration,
        /// The run id we used.
        run_id: String,
    },
    /// A peer announced itself but did not accept an episode in time (it stopped or died
    /// after its announcement).
    #[error(
        "the {role} announced itself but did not accept episode {episode} within {waited:?} \
         (ipc.startup_timeout_ms): it stopped or died"
    )]
    NoAcceptance {
        /// Silent role.
        role: &'static str,
        /// The episode it did not accept.
        episode: u64,
        /// How long we waited.
        waited: Duration,
    },
    /// A peer's process ended while this one waited for it.
    #[error("the {role} {lost} {during}")]
    PeerLost {
        /// The lost role.
        role: &'static str,
        /// How it was lost.
        lost: Lost,
        /// What this process was waiting for, for the message.
        during: String,
    },
    /// SIGINT or SIGTERM arrived while waiting.
    #[error("interrupted by a signal")]
    Interrupted,
    /// An underlying iceoryx2 or config error.
    #[error(transparent)]
    Common(#[from] Error),
}

/// What a peer learns from the control topic.
#[derive(Debug, Clone)]
pub enum ControlEvent {
    /// An episode starts (its config was checked against ours).
    Start {
        /// Episode id.
        episode: u64,
        /// Episode seed.
        seed: u64,
        /// The config, as sent.
        config: Box<ShowConfig>,
        /// The config's TOML text, as sent.
        config_text: String,
        /// Whether it flies a live cue (the show's config with another `[field]`).
        cued: bool,
    },
    /// The episode ended.
    End {
        /// Episode id.
        episode: u64,
        /// The state frames its trajectory had, X_T to its final frame (K + 1 in lockstep).
        ticks: u32,
    },
    /// The run is over.
    Shutdown,
}

/// A generator's or monitor's side of the handshake.
#[derive(Debug)]
pub struct PeerSession {
    role: Role,
    config: ShowConfig,
    hash: u64,
    control: ControlSubscriber,
    peers: PeerNotifier,
    navigator: PeerWatch,
    /// The episode under way, once a navigator has started one (until then there is no
    /// navigator to lose).
    episode: Cell<Option<u64>>,
    /// When this peer opened, whether any navigator has spoken since, and how long one may
    /// take to (`ipc.startup_timeout_ms`): a peer started with no navigator fails, naming the
    /// run id, instead of waiting forever.
    opened: Instant,
    heard_any: Cell<bool>,
    startup: Duration,
    run_id: String,
    refusals: RefCell<Refusals>,
}

impl PeerSession {
    /// Opens the control subscriber and the peers notifier of `ipc`'s run for `role`, checking
    /// episodes against `config`.
    pub fn open(node: &IpcNode, ipc: &IpcSettings, role: Role, config: ShowConfig) -> Result<Self> {
        let topics = Topics::new(ipc);
        let control = topics.open_control(node)?.subscriber()?;
        let peers = topics.open_peers(node)?.notifier()?;
        let hash = config.hash();
        let config_startup_ms = config.ipc.startup_timeout_ms;
        Ok(Self {
            role,
            config,
            hash,
            control,
            peers,
            navigator: PeerWatch::new(ipc)?,
            episode: Cell::new(None),
            opened: Instant::now(),
            heard_any: Cell::new(false),
            startup: Duration::from_millis(config_startup_ms),
            run_id: ipc.run_id().to_string(),
            refusals: RefCell::default(),
        })
    }

    /// The navigator just spoke (a frame arrived): it is alive.
    pub fn heard_navigator(&self) {
        self.navigator.heard();
        self.heard_any.set(true);
    }

    /// What a peer does on every [`READY_INTERVAL`] tick of its wait: it announces itself
    /// while no episode is under way, and fails with [`SessionError::PeerLost`] once the
    /// navigator that started an episode has been quiet and its process is found gone.
    pub fn on_ready_interval(&self, in_episode: bool) -> std::result::Result<(), SessionError> {
        if !in_episode {
            let _ = self.announce_ready();
        }
        if !self.heard_any.get() && self.opened.elapsed() > self.startup {
            return Err(SessionError::PeerMissing {
                role: Role::Navigator.name(),
                waited: self.startup,
                run_id: self.run_id.clone(),
            });
        }
        let Some(episode) = self.episode.get() else {
            return Ok(());
        };
        lost(&self.navigator, &[Role::Navigator], || {
            format!(
                "during episode {episode}; this {} stops too",
                self.role.name()
            )
        })
    }

    /// The control listener, to attach to the peer's WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        self.control.listener()
    }

    /// Announces that this peer is ready (repeat every [`READY_INTERVAL`] until a start).
    pub fn announce_ready(&self) -> Result<()> {
        self.peers.send(PeerEvent::Ready(self.role)).map(|_| ())
    }

    /// Tells the navigator that every frame of the ended episode has been taken out of shared
    /// memory (best effort).
    pub fn drained(&self) {
        let _ = self.peers.send(PeerEvent::Drained(self.role));
    }

    /// Tells the navigator that this peer is alive and busy (best effort; see
    /// [`PeerEvent::Working`]).
    pub fn working(&self) {
        let _ = self.peers.send(PeerEvent::Working(self.role));
    }

    /// Runs `work` on a scoped thread and says [`working`](Self::working) every
    /// [`READY_INTERVAL`] until it returns, so that a navigator waiting for this peer's next
    /// frame does not take long work for a hung process.
    pub fn while_working<T: Send>(&self, work: impl FnOnce() -> T + Send) -> T {
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        std::thread::scope(|s| {
            let handle = s.spawn(move || {
                let v = work();
                let _ = done_tx.send(());
                v
            });
            // Woken the moment the work is done (the sender's send or its drop on a panic),
            // and at every interval until then to say so.
            self.working();
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                done_rx.recv_timeout(READY_INTERVAL)
            {
                self.working();
            }
            match handle.join() {
                Ok(v) => v,
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    }

    /// Says goodbye to the navigator (best effort).
    pub fn bye(&self) {
        let _ = self.peers.send(PeerEvent::Bye(self.role));
    }

    /// Drains the control topic. A start whose config hash differs from ours is refused (the
    /// navigator is told) and returned as [`SessionError::HashMismatch`]. A message no
    /// navigator sends (an unknown kind; a start that is not UTF-8, not a config, or not the
    /// config its hash names) is refused and counted ([`refusals`](Self::refusals)), and does
    /// not count as hearing from the navigator.
    pub fn poll(&self) -> std::result::Result<Vec<ControlEvent>, SessionError> {
        self.control.clear_wakeups();
        let mut events = Vec::new();
        while let Some(sample) = self.control.receive()? {
            let h = *sample.user_header();
            let event = match ControlKind::from_wire(h.kind) {
                Some(ControlKind::Start) => match parse_start(&h, sample.payload()) {
                    Ok((config, text)) => {
                        // A live cue's episode is the show with another field.
                        let cue_of_ours = h.cued == 1 && self.config.same_show(&config);
                        if h.config_hash != self.hash && !cue_of_ours {
                            let _ = self.peers.send(PeerEvent::Refuse(self.role));
                            return Err(SessionError::HashMismatch {
                                role: self.role.name(),
                                ours: self.hash,
                                theirs: h.config_hash,
                                difference: crate::config::diff::first_difference(
                                    &self.config,
                                    &config,
                                ),
                            });
                        }
                        self.peers.send(PeerEvent::Accept(self.role))?;
                        self.episode.set(Some(h.episode));
                        ControlEvent::Start {
                            episode: h.episode,
                            seed: h.seed,
                            config: Box::new(config),
                            config_text: text,
                            cued: cue_of_ours,
                        }
                    }
                    Err(why) => {
                        self.refuse(|| format!("a start of episode {}: {why}", h.episode));
                        continue;
                    }
                },
                Some(ControlKind::End) => ControlEvent::End {
                    episode: h.episode,
                    ticks: h.steps,
                },
                Some(ControlKind::Shutdown) => ControlEvent::Shutdown,
                None => {
                    self.refuse(|| format!("a message of unknown kind {}", h.kind));
                    continue;
                }
            };
            self.heard_navigator();
            events.push(event);
        }
        Ok(events)
    }

    fn refuse(&self, detail: impl FnOnce() -> String) {
        self.refusals
            .borrow_mut()
            .refuse(Refusal::BadControl, "a control message", detail);
    }

    /// The control messages refused so far, by kind.
    pub fn refusals(&self) -> Refusals {
        self.refusals.borrow().clone()
    }
}

/// The config a start carries, checked against the hash sent with it.
fn parse_start(
    h: &ControlHeader,
    payload: &[u8],
) -> std::result::Result<(ShowConfig, String), String> {
    let text = std::str::from_utf8(payload).map_err(|_| "its config is not UTF-8".to_string())?;
    let config = ShowConfig::from_toml(text, std::path::Path::new("<episode>"))
        .map_err(|e| format!("its config is invalid: {e}"))?;
    if config.hash() != h.config_hash {
        return Err("its config text does not match the hash sent with it".into());
    }
    Ok((config, text.to_string()))
}

/// The navigator's side of the handshake.
#[derive(Debug)]
pub struct NavigatorSession {
    control: ControlPublisher,
    peers: Listener<ipc::Service>,
    run_id: String,
    required: Vec<Role>,
    watch: PeerWatch,
}

impl NavigatorSession {
    /// Opens the control publisher and the peers listener of `ipc`'s run; `required` are the
    /// roles that must accept every episode.
    pub fn open(node: &IpcNode, ipc: &IpcSettings, required: Vec<Role>) -> Result<Self> {
        let topics = Topics::new(ipc);
        Ok(Self {
            control: topics.open_control(node)?.publisher()?,
            peers: topics.open_peers(node)?.listener()?,
            run_id: ipc.run_id().to_string(),
            required,
            watch: PeerWatch::new(ipc)?,
        })
    }

    /// The start of a wait for a peer (or a frame from it): the peer counts as quiet from now.
    pub fn heard(&self) {
        self.watch.heard();
    }

    /// Fails with [`SessionError::PeerLost`] once one of `roles` has been quiet since the last
    /// [`heard`](Self::heard) and its process is found gone; `during` says what was awaited.
    pub fn check_peers(
        &self,
        roles: &[Role],
        during: impl FnOnce() -> String,
    ) -> std::result::Result<(), SessionError> {
        lost(&self.watch, roles, during)
    }

    /// Waits on the peers listener until `on_event` says done or `timeout` passes (`false`),
    /// failing early when one of `watched` is lost.
    fn wait_for(
        &self,
        timeout: Duration,
        watched: &[Role],
        during: &str,
        mut on_event: impl FnMut(PeerEvent) -> std::result::Result<bool, SessionError>,
    ) -> std::result::Result<bool, SessionError> {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| Error::ipc("create waitset", e))?;
        let _guard = waitset
            .attach_notification(&self.peers)
            .map_err(|e| Error::ipc("attach peers listener", e))?;
        let start = Instant::now();
        self.watch.heard();
        loop {
            let mut done = false;
            let mut failure = None;
            drain_peer_events(&self.peers, |e| match on_event(e) {
                Ok(true) => done = true,
                Ok(false) => {}
                Err(err) => failure = Some(err),
            })?;
            if let Some(err) = failure {
                return Err(err);
            }
            if done {
                return Ok(true);
            }
            self.check_peers(watched, || during.to_string())?;
            let Some(left) = timeout.checked_sub(start.elapsed()) else {
                return Ok(false);
            };
            let r = waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    left.min(LOOK_AFTER),
                )
                .map_err(|e| Error::ipc("wait for peers", e))?;
            if stop_requested(r) {
                return Err(SessionError::Interrupted);
            }
        }
    }

    /// The first required role not in `seen`, after a wait that timed out.
    fn first_missing(&self, seen: &[Role]) -> &'static str {
        self.required
            .iter()
            .find(|r| !seen.contains(r))
            .expect("a timeout means some required role is missing")
            .name()
    }

    /// Waits until every required peer has announced itself.
    pub fn wait_for_peers(&self, timeout: Duration) -> std::result::Result<(), SessionError> {
        let mut ready: Vec<Role> = Vec::new();
        let required = self.required.clone();
        let ok = self.wait_for(timeout, &[], "", |e| {
            if let PeerEvent::Ready(r) = e
                && !ready.contains(&r)
            {
                log::info!("{} is ready", r.name());
                ready.push(r);
            }
            Ok(required.iter().all(|r| ready.contains(r)))
        })?;
        if ok {
            Ok(())
        } else {
            Err(SessionError::PeerMissing {
                role: self.first_missing(&ready),
                waited: timeout,
                run_id: self.run_id.clone(),
            })
        }
    }

    /// Announces episode `episode` without waiting for the peers: a realtime show does not
    /// stop for them (a peer that refuses says so on the peers listener, which the control
    /// loop drains every tick; one that joins late learns the episode from its frames).
    /// `cued`: the episode flies a live cue, its config the show's with another `[field]`.
    pub fn announce_episode(
        &self,
        config: &ShowConfig,
        episode: u64,
        seed: u64,
        cued: bool,
    ) -> std::result::Result<(), SessionError> {
        let text = config.to_toml();
        let header = ControlHeader {
            kind: ControlKind::Start as u32,
            steps: config.steps,
            episode,
            config_hash: config.hash(),
            seed,
            n: config.drones,
            cued: u32::from(cued),
        };
        self.control.publish(header, text.as_bytes())?;
        Ok(())
    }

    /// Announces the end of episode `episode` without waiting for the monitor's drain (a
    /// realtime show between two episodes of a continuous show).
    pub fn announce_end(&self, episode: u64, ticks: u32) -> Result<()> {
        self.send_kind(ControlKind::End, episode, ticks)
    }

    /// Announces episode `episode` and waits until every required peer accepts it.
    pub fn start_episode(
        &self,
        config: &ShowConfig,
        episode: u64,
        seed: u64,
        timeout: Duration,
    ) -> std::result::Result<(), SessionError> {
        let text = config.to_toml();
        let header = ControlHeader {
            kind: ControlKind::Start as u32,
            steps: config.steps,
            episode,
            config_hash: config.hash(),
            seed,
            n: config.drones,
            cued: 0,
        };
        self.control.publish(header, text.as_bytes())?;
        let mut accepted: Vec<Role> = Vec::new();
        let required = self.required.clone();
        let during = format!("before accepting episode {episode}");
        let ok = self.wait_for(timeout, &required, &during, |e| match e {
            PeerEvent::Accept(r) => {
                if !accepted.contains(&r) {
                    accepted.push(r);
                }
                Ok(required.iter().all(|r| accepted.contains(r)))
            }
            PeerEvent::Refuse(r) => Err(SessionError::Refused(r.name())),
            _ => Ok(false),
        })?;
        if ok {
            Ok(())
        } else {
            Err(SessionError::NoAcceptance {
                role: self.first_missing(&accepted),
                episode,
                waited: timeout,
            })
        }
    }

    /// Announces the end of episode `episode`, whose trajectory had `ticks` state frames, and,
    /// when a monitor is required, waits (up to `timeout`) until it has taken every frame out
    /// of shared memory, so that no publisher can go away under frames still queued for it.
    /// Returns whether the monitor confirmed.
    pub fn end_episode(
        &self,
        episode: u64,
        ticks: u32,
        timeout: Duration,
    ) -> std::result::Result<bool, SessionError> {
        self.send_kind(ControlKind::End, episode, ticks)?;
        if !self.required.contains(&Role::Monitor) {
            return Ok(true);
        }
        let during = format!("before confirming the end of episode {episode}");
        let confirmed = match self.wait_for(timeout, &[Role::Monitor], &during, |e| {
            Ok(e == PeerEvent::Drained(Role::Monitor))
        }) {
            // The show goes on without its recording; a next episode's start reports it.
            Err(e @ SessionError::PeerLost { .. }) => {
                log::warn!("{e}");
                return Ok(false);
            }
            other => other?,
        };
        if !confirmed {
            log::warn!(
                "the monitor did not confirm the end of episode {episode} within {timeout:?}"
            );
        }
        Ok(confirmed)
    }

    /// Announces the end of the run.
    pub fn shutdown(&self) -> Result<()> {
        self.send_kind(ControlKind::Shutdown, 0, 0)
    }

    fn send_kind(&self, kind: ControlKind, episode: u64, steps: u32) -> Result<()> {
        let header = ControlHeader {
            kind: kind as u32,
            episode,
            steps,
            ..ControlHeader::default()
        };
        self.control.publish(header, &[])
    }

    /// The peers listener, to attach to the navigator's tick WaitSet (so a departing peer is
    /// noticed at once).
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.peers
    }

    /// Drains pending peer events without waiting, returning any `Bye` roles.
    pub fn departed(&self) -> Result<Vec<Role>> {
        let mut gone = Vec::new();
        drain_peer_events(&self.peers, |e| {
            if let PeerEvent::Bye(r) = e {
                gone.push(r);
            }
        })?;
        Ok(gone)
    }
}

/// [`SessionError::PeerLost`] for the first of `roles` that `watch` finds lost.
fn lost(
    watch: &PeerWatch,
    roles: &[Role],
    during: impl FnOnce() -> String,
) -> std::result::Result<(), SessionError> {
    match watch.poll(roles)? {
        None => Ok(()),
        Some((role, lost)) => Err(SessionError::PeerLost {
            role: role.name(),
            lost,
            during: during(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipc::IpcSettings;

    /// A run of its own under a private iceoryx2 root (created with the first node), removed
    /// on drop.
    struct Run {
        ipc: IpcSettings,
    }

    impl Run {
        fn new(name: &str) -> Self {
            let run_id = format!("{name}-{}", std::process::id());
            let root = format!("/tmp/gs-session-{run_id}");
            let ipc = IpcSettings::new(&run_id, Some(root.into())).expect("settings");
            Self { ipc }
        }

        fn navigator(&self) -> (IpcNode, NavigatorSession) {
            let node = self.ipc.create_node("navigator").expect("navigator node");
            let session = NavigatorSession::open(&node, &self.ipc, vec![Role::Generator])
                .expect("navigator session");
            (node, session)
        }

        fn generator(&self) -> (IpcNode, PeerSession) {
            let node = self.ipc.create_node("generator").expect("generator node");
            let session =
                PeerSession::open(&node, &self.ipc, Role::Generator, ShowConfig::default())
                    .expect("peer session");
            (node, session)
        }
    }

    impl Drop for Run {
        fn drop(&mut self) {
            if let Some(root) = self.ipc.root() {
                let _ = std::fs::remove_dir_all(root);
            }
        }
    }

    #[test]
    fn a_peer_that_announced_itself_but_never_accepts_is_named_as_such() {
        let run = Run::new("no-accept");
        let (_nav_node, nav) = run.navigator();
        let (_gen_node, peer) = run.generator();
        let wait = Duration::from_millis(300);
        peer.announce_ready().expect("announce");
        nav.wait_for_peers(wait)
            .expect("the generator announced itself");
        // The peer never polls the control topic, as if it died after its announcement.
        let e = nav
            .start_episode(&ShowConfig::default(), 7, 1, wait)
            .expect_err("nobody accepts");
        assert!(
            matches!(
                e,
                SessionError::NoAcceptance {
                    role: "generator",
                    episode: 7,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("did not accept episode 7"), "{e}");
    }

    #[test]
    fn a_peer_that_exits_after_announcing_itself_is_reported_lost_before_the_timeout() {
        let run = Run::new("lost");
        let (_nav_node, nav) = run.navigator();
        let (gen_node, peer) = run.generator();
        peer.announce_ready().expect("announce");
        nav.wait_for_peers(Duration::from_secs(10))
            .expect("the generator announced itself");
        drop((peer, gen_node));
        let timeout = Duration::from_secs(20);
        let started = Instant::now();
        let e = nav
            .start_episode(&ShowConfig::default(), 2, 1, timeout)
            .expect_err("nobody accepts");
        assert!(
            matches!(
                e,
                SessionError::PeerLost {
                    role: "generator",
                    lost: Lost::Exited,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string().contains("is gone without saying goodbye")
                && e.to_string().ends_with("before accepting episode 2"),
            "{e}"
        );
        assert!(started.elapsed() < timeout / 2, "{:?}", started.elapsed());
    }

    #[test]
    fn a_silent_peer_is_reported_missing_with_the_run_id() {
        let run = Run::new("missing");
        let (_nav_node, nav) = run.navigator();
        let e = nav
            .wait_for_peers(Duration::from_millis(200))
            .expect_err("nobody announced itself");
        assert!(
            matches!(
                e,
                SessionError::PeerMissing {
                    role: "generator",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("--run-id missing-"), "{e}");
    }

    #[test]
    fn an_accepting_peer_completes_the_handshake() {
        let run = Run::new("accept");
        let (_nav_node, nav) = run.navigator();
        let accepted = std::thread::scope(|s| {
            // The peer lives on its own thread with its own node, as in its own process.
            let peer = s.spawn(|| {
                let (_node, peer) = run.generator();
                let deadline = Instant::now() + Duration::from_secs(10);
                while Instant::now() < deadline {
                    peer.announce_ready().expect("announce");
                    for event in peer.poll().expect("poll") {
                        if let ControlEvent::Start { episode, .. } = event {
                            return Some(episode);
                        }
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                None
            });
            nav.wait_for_peers(Duration::from_secs(10)).expect("ready");
            nav.start_episode(&ShowConfig::default(), 3, 1, Duration::from_secs(10))
                .expect("accepted");
            peer.join().expect("peer thread")
        });
        assert_eq!(accepted, Some(3));
    }
}
