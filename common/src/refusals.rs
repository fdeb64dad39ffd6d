//! What a receiver refuses off the shared memory, counted by kind and logged once per kind.
//!
//! Any process of the run's user can join its services (docs/architecture.md, "Hostile
//! peers"), so every frame and message is checked before it is used. A refused one is counted
//! under its [`Refusal`] kind; the first of each kind is logged with what was wrong, the rest
//! only counted, so a peer that floods the topic cannot flood the log. The counts go into the
//! process's summary.

use std::collections::BTreeMap;

/// Why a frame or message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Refusal {
    /// The payload does not hold the values its header's `n` says.
    Malformed,
    /// A well-formed frame for another number of drones than the swarm's.
    WrongSize,
    /// A frame of another show (its config hash is not the episode's).
    WrongConfig,
    /// A frame of another episode than the one under way.
    WrongEpisode,
    /// A field for a state other than the one awaited (lockstep), or not newer than the one in
    /// use (realtime): repeated, out of order, or late.
    Stale,
    /// A control message that cannot be from a navigator: an unknown kind, a start whose text
    /// is not UTF-8, not a valid config, or not the config its hash names.
    BadControl,
    /// An event id on the peers service that no peer sends.
    UnknownEvent,
    /// A cue request that is not a cue (not JSON of a [`crate::cue::CueRequest`]).
    BadCue,
}

impl Refusal {
    /// Name in summaries and logs.
    pub fn name(self) -> &'static str {
        match self {
            Refusal::Malformed => "malformed",
            Refusal::WrongSize => "wrong_size",
            Refusal::WrongConfig => "wrong_config",
            Refusal::WrongEpisode => "wrong_episode",
            Refusal::Stale => "stale",
            Refusal::BadControl => "bad_control",
            Refusal::UnknownEvent => "unknown_event",
            Refusal::BadCue => "bad_cue",
        }
    }
}

/// Refusals of one receiver, by kind.
#[derive(Debug, Default, Clone)]
pub struct Refusals {
    counts: BTreeMap<Refusal, u64>,
}

impl Refusals {
    /// Counts one refusal of `kind`; the first of its kind is logged as a warning saying `what`
    /// was refused and why (`detail`, built only then, and only if warnings are logged).
    pub fn refuse(&mut self, kind: Refusal, what: &str, detail: impl FnOnce() -> String) {
        let count = self.counts.entry(kind).or_insert(0);
        *count += 1;
        if *count == 1 {
            log::warn!(
                "refusing {what} ({}): {}; further {} refusals are counted, not logged",
                kind.name(),
                detail(),
                kind.name()
            );
        }
    }

    /// Adds `other`'s counts to these (what another part of the process refused).
    pub fn merge(&mut self, other: &Refusals) {
        for (&k, &v) in &other.counts {
            *self.counts.entry(k).or_insert(0) += v;
        }
    }

    /// Whether nothing was refused.
    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }

    /// How many of `kind` were refused.
    pub fn count(&self, kind: Refusal) -> u64 {
        self.counts.get(&kind).copied().unwrap_or(0)
    }

    /// Refusals in all.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// The counts by kind name, for a summary (kinds never seen are left out).
    pub fn by_name(&self) -> BTreeMap<String, u64> {
        self.counts
            .iter()
            .map(|(k, &v)| (k.name().to_string(), v))
            .collect()
    }

    /// One line for a summary: `wrong_config 3, stale 1`, or `none`.
    pub fn line(&self) -> String {
        if self.counts.is_empty() {
            return "none".into();
        }
        self.counts
            .iter()
            .map(|(k, v)| format!("{} {v}", k.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Serialised as the counts by kind name.
impl serde::Serialize for Refusals {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.by_name().serialize(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_every_refusal_and_builds_the_detail_once_per_kind() {
        let mut r = Refusals::default();
        let mut built = 0;
        for _ in 0..5 {
            r.refuse(Refusal::Stale, "a field", || {
                built += 1;
                "old".into()
            });
        }
        r.refuse(Refusal::WrongConfig, "a field", || "hash".into());
        assert!(built <= 1, "built only for the first, and only when logged");
        assert_eq!(r.count(Refusal::Stale), 5);
        assert_eq!(r.total(), 6);
        assert_eq!(r.line(), "wrong_config 1, stale 5");
        assert_eq!(r.by_name()["stale"], 5);
        assert_eq!(Refusals::default().line(), "none");
    }
}
