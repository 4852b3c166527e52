//! RAD [16]: reinforcement learning with augmented data. The TD loss sees an augmented view
//! of each goal input — random translation for an image goal, random amplitude scaling for a
//! vector goal (section V-B, [`crate::augment`]) — online and target alike, and nothing else
//! changes.

use super::contract::{BuildContext, Declaration, GoalMethod, Round, StepLosses, UpdateStep};
use super::dqn::{GoalSampling, td_loss};

/// RAD: DQN's one TD step, as RAD's code trains its SAC critic on the augmented observations
/// and nothing else (MishaLaskin/rad, `update_critic`).
pub const DECLARATION: Declaration = super::dqn::DECLARATION;

pub struct Rad;

impl Rad {
    pub fn new(_context: &mut BuildContext<'_>) -> Self {
        Rad
    }
}

impl GoalMethod for Rad {
    fn step_losses(&self, _step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        let view = round.draws.augmented_goals();
        let (td, q_mean) = td_loss(round, &view, GoalSampling::Mean);
        Some(StepLosses::with_q_mean(vec![td], q_mean))
    }
}
