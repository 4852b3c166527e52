//! IB [27]: an information bottleneck on the goal representation alone, whose task
//! information comes from the sparse reward only: L_TD(z ~ φ(g)) + β_IB KL(φ(g) ‖ N(0, I)),
//! the variational bound of I(z; g) [34] beside the TD loss: one objective, one step a round,
//! as the variational information bottleneck is one loss (Alemi et al., the VIB).
//!
//! β_IB is IB's own coefficient (`ib_beta`), not PI-Goal's β: PI-Goal's β weighs the infomin
//! term against an InfoNCE of about log B ≈ 3.5 nats, IB's against a Huber TD loss of 0/1
//! rewards, about 1e-3, so the same proportion is β_IB ≈ 3e-6. At PI-Goal's 0.01 the KL
//! outweighs the TD loss ten-fold at the start, φ collapses to the prior, and the policy
//! ignores its goal (`results/object-manipulation-small-seed0/ib.csv`; README, "The methods").

use super::contract::{BuildContext, Declaration, GoalMethod, NamedLoss, Round, StepLosses, UpdateStep};
use super::dqn::td_loss_at;
use crate::losses::kl_to_standard_normal;

/// IB: one step a round over the TD loss and β_IB KL on κ, φ and Q.
pub const DECLARATION: Declaration = Declaration {
    losses: &["td", "goal_infomin"],
    steps: &[UpdateStep { name: "td", losses: &["td", "goal_infomin"], trains: &["kappa", "phi", "q"] }],
    trains_goal_std: true,
    td_trains_goal_encoder: true,
    needs_goal_states: false,
    pretrains: None,
};

pub struct Ib;

impl Ib {
    pub fn new(_context: &mut BuildContext<'_>) -> Self {
        Ib
    }
}

impl GoalMethod for Ib {
    fn step_losses(&self, _step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        let goals = round.batch.goals.clone();
        // φ(g) once, for the TD loss's z ~ φ(g) and for the KL term.
        let phi = goals.encode(&round.online.goal_encoder_phi);
        let z = phi.sample(round.draws.normal(goals.batch_len()));
        let (td, q_mean) = td_loss_at(round, &goals, z);
        // β_IB I(z; g) ≤ β_IB KL(φ(g) ‖ N(0, I)).
        let infomin = kl_to_standard_normal(&phi).mul_scalar(round.config.ib_beta);
        Some(StepLosses::with_q_mean(vec![td, NamedLoss::new("goal_infomin", infomin)], q_mean))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution, Tensor};

    use crate::networks::Init;
    use pigoal_envs::InputForm;

    use crate::config::AgentConfig;
    use crate::losses::kl_to_standard_normal;
    use crate::networks::GaussianEncoder;

    /// The TD loss over the first 2,500 steps of DQN on Object Manipulation `small`
    /// (`results/object-manipulation-small-seed0/dqn.csv`); it falls below 1e-3 later.
    const EARLY_TD_LOSS: f32 = 5e-3;

    /// At initialisation β_IB KL(φ(g) ‖ N(0, I)) must be small beside the TD loss, or the
    /// bottleneck collapses φ before the reward can shape it: PI-Goal's β = 0.01, which IB used,
    /// made it ten times the TD loss, and φ reached the prior within 2,500 steps.
    #[test]
    fn the_default_bottleneck_is_small_beside_the_early_td_loss() {
        let config = AgentConfig::default();
        let device = Device::flex();
        device.seed(0);
        let phi = GaussianEncoder::new(
            InputForm::Vector { dim: 384 },
            config.latent_dim,
            &mut Init::new(&[0], &device),
        );
        let goals = Tensor::<3>::random([1, 32, 384], Distribution::Normal(0.0, 0.05), &device);
        let kl = kl_to_standard_normal(&phi.forward(goals)).into_scalar::<f32>();
        let infomin = config.ib_beta * kl;
        assert!(
            infomin <= EARLY_TD_LOSS / 5.0,
            "β_IB KL = {infomin} (KL {kl}) beside a TD loss of {EARLY_TD_LOSS}"
        );
        assert!(
            config.beta * kl > EARLY_TD_LOSS,
            "PI-Goal's β would outweigh it: the test measures what it says"
        );
    }
}
