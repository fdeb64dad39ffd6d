//! Per-run iceoryx2 settings: the run id that prefixes every service and shared-memory file,
//! and an optional root directory, so parallel runs and tests never see each other.

use std::fmt::Debug;
use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetRunError, WaitSetRunResult};
use iceoryx2_bb_posix::signal::SignalHandler;

use crate::error::{Error, Result};

/// The iceoryx2 node type every process uses (inter-process, shared memory).
pub type IpcNode = Node<ipc::Service>;

/// Whether a [`WaitSet`] woke because SIGINT or SIGTERM arrived, so the process should stop.
///
/// iceoryx2 reports every interrupted wait as [`WaitSetRunResult::Interrupt`], whatever the
/// signal, and Linux interrupts `epoll_wait` when a stopped process is continued (SIGCONT after
/// SIGSTOP, or Ctrl-Z and `fg`) even with no handler installed (signal(7)). So an `Interrupt`
/// counts only when iceoryx2's handler saw SIGINT or SIGTERM; otherwise the caller waits again.
pub fn stop_requested(woke: WaitSetRunResult) -> bool {
    match woke {
        WaitSetRunResult::TerminationRequest => true,
        WaitSetRunResult::Interrupt => SignalHandler::termination_requested(),
        WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => false,
    }
}

/// Whether SIGINT or SIGTERM has arrived (iceoryx2's handler, which every node installs): for
/// a loop that sleeps on a clock instead of a WaitSet.
pub fn termination_requested() -> bool {
    SignalHandler::termination_requested()
}

/// Runs `waitset`'s event loop ([`WaitSet::wait_and_process`]) until `on_event` returns
/// [`CallbackProgression::Stop`] or SIGINT or SIGTERM arrives; a wake-up by any other signal
/// ([`stop_requested`]) goes back to waiting.
pub fn process_until_stopped<S: iceoryx2::service::Service>(
    waitset: &WaitSet<S>,
    mut on_event: impl FnMut(WaitSetAttachmentId<S>) -> CallbackProgression,
) -> std::result::Result<WaitSetRunResult, WaitSetRunError> {
    loop {
        let woke = waitset.wait_and_process(&mut on_event)?;
        if woke != WaitSetRunResult::Interrupt || stop_requested(woke) {
            return Ok(woke);
        }
        log::debug!("a signal other than SIGINT or SIGTERM interrupted the wait; waiting again");
    }
}

/// How long a listener may stay quiet before its owner drains it anyway ([`attach_polled`]).
///
/// iceoryx2 0.10 coalesces wake-ups: a notifier skips the socket write while the listener's
/// shared state says "notified". A notification that lands between the listener's reset of that
/// state and its emptying of the socket leaves the state "notified" with the socket empty, and
/// every later notification is then skipped: a WaitSet never wakes for that listener again.
/// It is the likely cause of a CI show that stalled for a minute (the generator never heard a
/// state while the navigator held position). Draining the listener resets the state, so a lost wake-up costs at most this
/// long, well inside the smallest field deadline the tests use (100 ms).
pub const POLL_QUIET_LISTENER: Duration = Duration::from_millis(50);

/// Attaches `listener` to `waitset` so that its owner hears of it when it is notified *and*
/// whenever it has been quiet for [`POLL_QUIET_LISTENER`]; [`due`] tells either apart from
/// other wake-ups. An event loop that only drains a listener on its notifications can hang
/// for good on a lost one (see [`POLL_QUIET_LISTENER`]).
pub fn attach_polled<'w, 'a, S: Service, T: SynchronousMultiplexing + Debug + ?Sized>(
    waitset: &'w WaitSet<S>,
    listener: &'a T,
    what: &str,
) -> Result<WaitSetGuard<'w, 'a, S>> {
    waitset
        .attach_deadline(listener, POLL_QUIET_LISTENER)
        .map_err(|e| Error::ipc(format!("attach {what} listener"), e))
}

/// Whether the wake-up `id` asks its owner to drain the listener behind `guard` (attached with
/// [`attach_polled`]): it was notified, or it has been quiet for [`POLL_QUIET_LISTENER`].
pub fn due<S: Service>(id: &WaitSetAttachmentId<S>, guard: &WaitSetGuard<S>) -> bool {
    id.has_event_from(guard) || id.has_missed_deadline(guard)
}

/// Longest root path plus file prefix that leaves room for iceoryx2's socket names.
pub const MAX_ROOT_AND_PREFIX: usize = 64;

/// Where one run's services live.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcSettings {
    run_id: String,
    root: Option<PathBuf>,
}

impl IpcSettings {
    /// `run_id`: 1–32 characters of `[A-Za-z0-9_-]`; `root`: iceoryx2's root directory (its
    /// default when `None`).
    ///
    /// iceoryx2 names Unix sockets `<root>/<prefix><40-character id>`, and a socket path holds
    /// at most 107 bytes, so the root and the run id together must stay within
    /// [`MAX_ROOT_AND_PREFIX`] characters; longer ones are refused here rather than failing
    /// later with an opaque resource error.
    pub fn new(run_id: &str, root: Option<PathBuf>) -> Result<Self> {
        let ok = !run_id.is_empty()
            && run_id.len() <= 32
            && run_id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok {
            return Err(Error::Config {
                field: "run-id",
                value: run_id.to_string(),
                expected: "1–32 characters of A–Z, a–z, 0–9, '_' or '-'",
            });
        }
        if let Some(root) = &root {
            let len = root.as_os_str().len() + Self::prefix_for(run_id).len();
            if len > MAX_ROOT_AND_PREFIX {
                return Err(Error::Config {
                    field: "ipc-root",
                    value: root.display().to_string(),
                    expected: "too long for iceoryx2's Unix socket paths: keep --ipc-root and \
                               --run-id within 64 characters together",
                });
            }
        }
        Ok(Self {
            run_id: run_id.to_string(),
            root,
        })
    }

    fn prefix_for(run_id: &str) -> String {
        format!("gs_{run_id}_")
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The iceoryx2 root directory, when one was set.
    pub fn root(&self) -> Option<&std::path::Path> {
        self.root.as_deref()
    }

    /// The iceoryx2 configuration of this run: its file prefix and root path.
    pub fn iceoryx_config(&self) -> Result<Config> {
        let mut config = Config::default();
        let prefix = Self::prefix_for(&self.run_id);
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| Error::ipc(format!("file prefix {prefix:?}"), e))?;
        if let Some(root) = &self.root {
            std::fs::create_dir_all(root).map_err(|source| Error::Io {
                action: "creating iceoryx2 root",
                path: root.clone(),
                source,
            })?;
            let text = root.to_string_lossy();
            let path = Path::new(text.as_bytes())
                .map_err(|e| Error::ipc(format!("root path {text:?}"), e))?;
            config.global.set_root_path(&path);
        }
        Ok(config)
    }

    /// The name of the node that the process of `role` registers for this run.
    pub fn node_name(&self, role: &str) -> String {
        format!("{role}-{}", self.run_id)
    }

    /// Creates this process's node, named after its role. The node handles SIGINT and SIGTERM
    /// by making every WaitSet return, so a process can shut down cleanly.
    pub fn create_node(&self, role: &str) -> Result<IpcNode> {
        let config = self.iceoryx_config()?;
        let name = NodeName::new(&self.node_name(role)).map_err(|e| Error::ipc("node name", e))?;
        NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| Error::ipc(format!("create node {role}"), e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::IpcConfig;
    use crate::msg::FrameHeader;
    use crate::topic::{FrameTopic, LOCKSTEP_BUFFER, Topics};

    /// The lost wake-up of [`POLL_QUIET_LISTENER`], made on purpose: after a notification the
    /// listener's datagram is taken off its socket behind iceoryx2's back, as the racing
    /// listener does, so its shared state still says "notified" with the socket empty.
    #[test]
    fn a_listener_whose_wake_up_was_lost_is_drained_when_quiet_and_heals() {
        let run_id = format!("lost-wake-{}", std::process::id());
        let root = PathBuf::from(format!("/tmp/gs-ipc-{run_id}"));
        let ipc = IpcSettings::new(&run_id, Some(root.clone())).expect("settings");
        let node = ipc.create_node("test").expect("node");
        let frames = Topics::new(&ipc)
            .open_frames(&node, FrameTopic::State, &IpcConfig::default())
            .expect("state service");
        let mut publisher = frames.publisher(1).expect("publisher");
        let subscriber = frames.subscriber(LOCKSTEP_BUFFER).expect("subscriber");
        let state = [0.0f32; 6];
        let publish = |publisher: &mut crate::topic::FramePublisher, tick| {
            let header = FrameHeader {
                tick,
                ..FrameHeader::default()
            };
            publisher.publish(header, &state).expect("publish");
        };

        publish(&mut publisher, 0);
        // SAFETY: the fd is the listener's open socket; recv(2) writes at most `buf.len()` bytes.
        let taken = unsafe {
            let fd = subscriber.listener().file_descriptor().native_handle();
            let mut buf = [0u8; 16];
            libc::recv(fd, buf.as_mut_ptr().cast(), buf.len(), libc::MSG_DONTWAIT)
        };
        assert_eq!(taken, 1, "one wake-up datagram was queued");
        publish(&mut publisher, 1);

        // Waiting on notifications alone sleeps through both frames.
        let plain = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .expect("waitset");
        let plain_guard = plain
            .attach_notification(subscriber.listener())
            .expect("attach");
        let mut woke = false;
        let wait = Duration::from_secs(1);
        let once = |w: &WaitSet<ipc::Service>,
                    f: &mut dyn FnMut(WaitSetAttachmentId<ipc::Service>)| {
            w.wait_and_process_once_with_timeout(
                |id| {
                    f(id);
                    CallbackProgression::Continue
                },
                wait,
            )
            .expect("wait")
        };
        once(&plain, &mut |_| woke = true);
        assert!(
            !woke,
            "iceoryx2 delivered the skipped wake-up: the workaround of POLL_QUIET_LISTENER may \
             no longer be needed"
        );

        // Attached polled, the quiet listener is drained within one wait, and that heals it.
        let polled = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .expect("waitset");
        let guard = attach_polled(&polled, subscriber.listener(), "state").expect("attach");
        let mut ticks = Vec::new();
        once(&polled, &mut |id| {
            if due(&id, &guard) {
                subscriber.clear_wakeups();
                while let Some(sample) = subscriber.receive().expect("receive") {
                    ticks.push(sample.user_header().tick);
                }
            }
        });
        assert_eq!(ticks, [0, 1]);
        publish(&mut publisher, 2);
        once(&plain, &mut |_| woke = true);
        assert!(
            woke,
            "after a drain, a notification wakes the listener again"
        );
        drop((guard, plain_guard));
        drop((subscriber, publisher, frames, node));
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn run_ids_are_restricted_to_safe_characters() {
        assert!(IpcSettings::new("test-1_a", None).is_ok());
        for bad in ["", "a/b", "white space", &"x".repeat(33)] {
            let e = IpcSettings::new(bad, None).unwrap_err().to_string();
            assert!(e.starts_with("run-id = "), "{e}");
        }
        let long_root = Some(PathBuf::from(format!("/tmp/{}", "d".repeat(60))));
        let e = IpcSettings::new("run", long_root).unwrap_err().to_string();
        assert!(
            e.starts_with("ipc-root = ") && e.contains("64 characters"),
            "{e}"
        );
        assert!(IpcSettings::new("run", Some("/tmp/gs".into())).is_ok());
    }
}
