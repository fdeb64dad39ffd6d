//! `[transition]`: transition mode (docs/method.md §5.5; off in both profiles). Every episode
//! after a run's first starts where the one before it ended: the drones fly from there to the
//! episode's own X_T (goal-directed, through the avoidance stage) before the field takes over,
//! instead of jumping to it, and every episode's final frame is held after it.
//!
//! The section is left out of the config text and hash while it is off and at its defaults,
//! so configs and recordings from before the mode keep their hashes.

use serde::{Deserialize, Serialize};

use super::{Assignment, bad, positive};
use crate::error::Result;

/// The transition tolerance of docs/method.md §5.5.
pub const TRANSITION_TOLERANCE: f32 = 5.0;
/// The default cap on a transition's steps: 20 units of flow time at K = 100, seven times
/// what an unobstructed 2048-drone transition takes.
pub const TRANSITION_MAX_STEPS: u32 = 2000;
/// Copies of the final frame after each episode in transition mode (docs/method.md §5.5).
pub const TRANSITION_HOLD: u32 = 20;
/// The default patience of a transition: two units of flow time at K = 100, in which an
/// unobstructed flight (unit gain) closes 86 % of its gap.
pub const TRANSITION_PATIENCE: u32 = 200;

/// Transition mode's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransitionConfig {
    /// Whether the mode is on.
    pub enabled: bool,
    /// The flight ends once ‖g − X‖_F ≤ this, over all M × 3 coordinates in model units
    /// (docs/method.md §5.5: 5).
    pub tolerance: f32,
    /// Most steps a flight may take (a jammed swarm stops there, apart, and the episode starts
    /// from where it is).
    pub max_steps: u32,
    /// A flight whose ‖g − X‖_F has not fallen 1 % below its best for this many steps is
    /// jammed and ends there, as at the step cap (0: never). A dense swarm can jam for good
    /// long before the cap, and every step it flies there is a frame of milling drones.
    pub patience: u32,
    /// Copies of each episode's final frame the navigator publishes after its last tick
    /// (docs/method.md §5.5: 20), so that a continuous show holds every shape before it flies
    /// on. They are flagged as a hold and count in no episode metric.
    pub hold: u32,
    /// Which drone flies to which point of the next X_T: `index` (drone i to point i, the rule
    /// gⁱ − xⁱ of docs/method.md §5.5) or `optimal` (the least total squared distance). X_T is
    /// the same cloud either way (its points are independent draws), so the episode is the
    /// same in distribution, and the optimal pairing's flight is far shorter. A pairing that
    /// takes over 10 s falls back to index, with a warning.
    pub assignment: Assignment,
}

impl Default for TransitionConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            tolerance: TRANSITION_TOLERANCE,
            max_steps: TRANSITION_MAX_STEPS,
            patience: TRANSITION_PATIENCE,
            hold: TRANSITION_HOLD,
            assignment: Assignment::Index,
        }
    }
}

impl TransitionConfig {
    /// Whether the section says nothing a default one would not (it is then left out of the
    /// config text and hash).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the section.
    pub fn validate(&self) -> Result<()> {
        positive("transition.tolerance", self.tolerance)?;
        if self.max_steps == 0 {
            return Err(bad("transition.max_steps", 0, "must be ≥ 1"));
        }
        if self.hold > 100_000 {
            return Err(bad("transition.hold", self.hold, "must be in 0..=100000"));
        }
        Ok(())
    }
}
