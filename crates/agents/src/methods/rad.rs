//! RAD [16]: reinforcement learning with augmented data. The goal input of the TD loss is
//! augmented — random translation for an image goal, random amplitude scaling for a vector
//! goal (section V-B) — and nothing else changes.

use pigoal_envs::{EpisodeRng, GoalForm};

use crate::augment::augment;
use crate::config::AgentConfig;

/// The goal inputs the TD loss sees: one augmented view per transition.
pub fn td_goal_view(goals: &[f32], form: GoalForm, config: &AgentConfig, rng: &mut EpisodeRng) -> Vec<f32> {
    augment(goals, form, config.augment_shift, config.augment_amplitude, rng)
}
