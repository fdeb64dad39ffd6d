//! The episodes a realtime show flies, in order: its config's, until a live cue replaces the
//! rest with one episode of the cued field (docs/realtime.md, "Live cues"). Each episode
//! carries its own config, so its frames carry its own hash.

use genswarms_common::config::{FieldSource, ShowConfig};

/// One episode of the program.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    /// Its id.
    pub(crate) id: u64,
    /// Its config: the show's, or the show's with a cued `[field]`.
    pub(crate) config: ShowConfig,
    /// `config.hash()`.
    pub(crate) hash: u64,
    /// Whether it flies a cue.
    pub(crate) cued: bool,
}

impl Entry {
    fn new(id: u64, config: ShowConfig, cued: bool) -> Self {
        Self {
            id,
            hash: config.hash(),
            config,
            cued,
        }
    }
}

/// The show's episodes and the one under way.
#[derive(Debug)]
pub(crate) struct Program {
    base: ShowConfig,
    entries: Vec<Entry>,
    index: usize,
}

impl Program {
    /// The episodes of `config`.
    pub(crate) fn new(config: &ShowConfig) -> Self {
        Self {
            base: config.clone(),
            entries: config
                .episode_range()
                .map(|id| Entry::new(id, config.clone(), false))
                .collect(),
            index: 0,
        }
    }

    /// The episode under way (or being flown into).
    pub(crate) fn current(&self) -> &Entry {
        &self.entries[self.index]
    }

    /// The episode after it, if any.
    pub(crate) fn next(&self) -> Option<&Entry> {
        self.entries.get(self.index + 1)
    }

    /// Moves on to the next episode.
    pub(crate) fn advance(&mut self) {
        assert!(self.index + 1 < self.entries.len(), "a next episode exists");
        self.index += 1;
    }

    /// A cue during a formation or its hold: what follows is one episode of `field`, after
    /// the current one.
    pub(crate) fn cue_after(&mut self, field: FieldSource) -> &Entry {
        let id = self.current().id + 1;
        self.entries.truncate(self.index + 1);
        self.entries
            .push(Entry::new(id, self.base.with_field(field), true));
        &self.entries[self.index + 1]
    }

    /// A cue during the flight into the current episode (its X_T does not depend on the
    /// field): the current episode flies `field` instead, and is the last.
    pub(crate) fn cue_current(&mut self, field: FieldSource) -> &Entry {
        let id = self.current().id;
        self.entries.truncate(self.index);
        self.entries
            .push(Entry::new(id, self.base.with_field(field), true));
        &self.entries[self.index]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use genswarms_common::config::CategoryField;

    fn chair() -> FieldSource {
        FieldSource::Category(CategoryField::named("chair"))
    }

    #[test]
    fn a_cue_replaces_what_follows_with_one_episode_of_its_own_hash() {
        let config = ShowConfig {
            episodes: 3,
            ..ShowConfig::default()
        };
        let mut p = Program::new(&config);
        assert_eq!(p.current().id, 0);
        assert_eq!(p.next().map(|e| e.id), Some(1));
        let cued = p.cue_after(chair()).clone();
        assert_eq!(cued.id, 1);
        assert!(cued.cued);
        assert_ne!(cued.hash, config.hash());
        assert!(config.same_show(&cued.config));
        p.advance();
        assert!(p.next().is_none(), "the cue ends the program");
        // Cued again while flying into episode 1: episode 1 flies the new cue.
        let again = p.cue_current(FieldSource::default()).clone();
        assert_eq!(
            (again.id, again.hash),
            (1, config.with_field(FieldSource::default()).hash())
        );
        assert!(p.next().is_none());
    }
}
