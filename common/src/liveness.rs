//! Whether a peer process is still there, from iceoryx2's node registry.
//!
//! Every process registers a node named after its role and run ([`IpcSettings::node_name`]).
//! A process that exits removes its node; one that is killed or crashes leaves it behind, and
//! iceoryx2 can tell that its owner is dead. So a process that waits for a peer can notice a
//! lost peer within a fraction of a second instead of after its timeout. Looking costs a scan
//! of the registry, so a waiter looks only once the peer has been quiet for [`LOOK_AFTER`], and
//! calls a peer lost only when two looks at least [`LOOK_AFTER`] apart agree: a goodbye or a
//! shutdown sent just before a clean exit is always read first.

use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::error::{Error, Result};
use crate::ipc::IpcSettings;
use crate::msg::Role;

/// How long a peer must be quiet before it is looked for, and the least time between looks.
pub const LOOK_AFTER: Duration = Duration::from_millis(200);

/// What the registry says about a peer that is not known to be alive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lost {
    /// Its node is there but its process is dead: it was killed or it crashed.
    Died,
    /// Its node is gone: it exited without a goodbye, or it died and another process of the
    /// run cleaned up after it (iceoryx2 does so when a node is dropped).
    Exited,
}

impl std::fmt::Display for Lost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Lost::Died => "died (its process was killed or crashed)",
            Lost::Exited => {
                "is gone without saying goodbye (it exited, or died and was cleaned up)"
            }
        })
    }
}

/// Watches peers of one run. A waiter calls [`heard`](Self::heard) whenever a peer speaks and
/// [`poll`](Self::poll) whenever its wait wakes up.
#[derive(Debug)]
pub struct PeerWatch {
    /// The node name each role registers in this run, indexed by `Role as usize` (the roles in
    /// their declaration order).
    names: [String; 3],
    config: Config,
    quiet_since: Cell<Instant>,
    lost_since: Cell<Option<Instant>>,
}

impl PeerWatch {
    /// A watch over the peers of `ipc`'s run; quiet from now.
    pub fn new(ipc: &IpcSettings) -> Result<Self> {
        let names = [Role::Generator, Role::Navigator, Role::Monitor]
            .map(|role| ipc.node_name(role.name()));
        Ok(Self {
            names,
            config: ipc.iceoryx_config()?,
            quiet_since: Cell::new(Instant::now()),
            lost_since: Cell::new(None),
        })
    }

    /// A watched peer spoke: it is alive, and the next look waits for it to be quiet again.
    pub fn heard(&self) {
        self.quiet_since.set(Instant::now());
        self.lost_since.set(None);
    }

    /// The first of `roles` that is lost, once it has been quiet long enough to look and two
    /// looks agree; `None` while every one may still be alive.
    pub fn poll(&self, roles: &[Role]) -> Result<Option<(Role, Lost)>> {
        if roles.is_empty() || self.quiet_since.get().elapsed() < LOOK_AFTER {
            return Ok(None);
        }
        self.quiet_since.set(Instant::now());
        let lost = self.look(roles)?;
        match (lost, self.lost_since.get()) {
            (None, _) => {
                self.lost_since.set(None);
                Ok(None)
            }
            (Some(_), None) => {
                self.lost_since.set(Some(Instant::now()));
                Ok(None)
            }
            (Some(l), Some(since)) if since.elapsed() >= LOOK_AFTER => Ok(Some(l)),
            (Some(_), Some(_)) => Ok(None),
        }
    }

    /// One look at the registry: the first of `roles` with no live node, and why. A node whose
    /// owner cannot be told (no permission, or half created) counts as alive.
    pub fn look(&self, roles: &[Role]) -> Result<Option<(Role, Lost)>> {
        let names: Vec<&str> = roles
            .iter()
            .map(|&r| self.names[r as usize].as_str())
            .collect();
        let mut alive = vec![false; roles.len()];
        let mut dead = vec![false; roles.len()];
        let mut unknown = false;
        Node::<ipc::Service>::list(&self.config, |state| {
            let (view, live) = match &state {
                NodeState::Alive(v) => (v.details(), true),
                NodeState::Dead(v) => (v.details(), false),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {
                    unknown = true;
                    return CallbackProgression::Continue;
                }
            };
            let Some(details) = view else {
                unknown = true;
                return CallbackProgression::Continue;
            };
            if let Some(i) = names.iter().position(|n| *n == details.name().as_str()) {
                if live {
                    alive[i] = true;
                } else {
                    dead[i] = true;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| Error::ipc("list iceoryx2 nodes", e))?;
        if unknown {
            return Ok(None);
        }
        Ok(roles
            .iter()
            .zip(alive.iter().zip(&dead))
            .find(|(_, (alive, _))| !**alive)
            .map(|(&role, (_, &dead))| (role, if dead { Lost::Died } else { Lost::Exited })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_live_node_is_alive_and_a_dropped_one_has_exited() {
        let run_id = format!("watch-{}", std::process::id());
        let root = std::path::PathBuf::from(format!("/tmp/gs-watch-{run_id}"));
        let ipc = IpcSettings::new(&run_id, Some(root.clone())).expect("settings");
        let watch = PeerWatch::new(&ipc).expect("watch");
        let node = ipc.create_node(Role::Generator.name()).expect("node");
        assert_eq!(watch.look(&[Role::Generator]).expect("look"), None);
        assert_eq!(
            watch.look(&[Role::Generator, Role::Monitor]).expect("look"),
            Some((Role::Monitor, Lost::Exited))
        );
        drop(node);
        assert_eq!(
            watch.look(&[Role::Generator]).expect("look"),
            Some((Role::Generator, Lost::Exited))
        );
        // poll waits for quiet and for a second look before it calls the peer lost.
        watch.heard();
        assert_eq!(watch.poll(&[Role::Generator]).expect("poll"), None);
        let started = Instant::now();
        let lost = loop {
            if let Some(l) = watch.poll(&[Role::Generator]).expect("poll") {
                break l;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        assert_eq!(lost, (Role::Generator, Lost::Exited));
        assert!(
            started.elapsed() >= 2 * LOOK_AFTER,
            "{:?}",
            started.elapsed()
        );
        let _ = std::fs::remove_dir_all(root);
    }
}
