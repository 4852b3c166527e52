//! RAD [16]: reinforcement learning with augmented data. The TD loss sees an augmented view
//! of each goal input — random translation for an image goal, random amplitude scaling for a
//! vector goal (section V-B, [`crate::augment`]) — online and target alike, and nothing else
//! changes.

use super::dqn::{GoalSampling, td_loss};
use super::{BuildContext, GoalMethod, Round, RoundLosses};

pub struct Rad;

impl Rad {
    pub fn new(_context: &mut BuildContext<'_>) -> Self {
        Rad
    }
}

impl GoalMethod for Rad {
    fn loss_names(&self) -> &'static [&'static str] {
        &["td"]
    }

    fn round_losses(&self, round: &mut Round<'_>) -> RoundLosses {
        let view = round.draws.augmented_goals();
        let (td, q_mean) = td_loss(round, &view, GoalSampling::Mean);
        RoundLosses { losses: vec![td], q_mean }
    }
}
