//! DQN [43], which every method extends: the TD loss (Algorithm 1, line 9) that trains the
//! state encoder κ, the goal encoder φ and the Q-network ([`crate::q_learner`]); and the `dqn`
//! method itself, whose goal encoder learns from the TD loss alone.
//!
//! Q(s, a; g) = Q(z_s, z), z_s from κ (ψ for `pi-goal-shared`) and z from φ. The target is
//! r + γ (1 − terminal) max_a' Q_target(s', a'; g), or with double DQN the online network's
//! argmax valued by the target network; Huber loss. Target values use the target encoders'
//! means.

use burn::module::Module;
use burn::tensor::Tensor;

use super::contract::{BuildContext, Declaration, GoalMethod, NamedLoss, Round, StepLosses, UpdateStep};
use crate::inputs::Inputs;
use crate::losses::{huber, per_seed_mean, td_target};
use crate::networks::GaussianEncoder;

/// Whether the policy's goal representation in the TD loss is a sample z ~ N(μ, σ) or the
/// mean μ. The state representation is always κ's mean: the methods differ in the goal
/// representation, and noise in z_s would only slow the TD loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalSampling {
    Mean,
    Sample,
    /// φ's mean as a fixed input: the TD loss's gradient stops there (the VAE, as RIG).
    DetachedMean,
}

/// The TD loss of `round`'s minibatch with the goal inputs `goals` (the minibatch's own, or
/// RAD's augmented view), named "td", and each seed's mean Q(s, a) for logging.
pub fn td_loss(round: &mut Round<'_>, goals: &Inputs, sampling: GoalSampling) -> (NamedLoss, Tensor<1>) {
    let phi = &round.online.goal_encoder_phi;
    let z = match sampling {
        GoalSampling::Mean => goals.encode_mean(phi),
        GoalSampling::DetachedMean => goals.encode_mean(&phi.valid()),
        GoalSampling::Sample => goals.encode(phi).sample(round.draws.normal(goals.batch_len())),
    };
    td_loss_at(round, goals, z)
}

/// [`td_loss`] with the goal representation `z` of `goals` given: for a method whose objective
/// uses φ(g) twice (IB's KL term), which then encodes the goals once.
pub fn td_loss_at(round: &mut Round<'_>, goals: &Inputs, z: Tensor<3>) -> (NamedLoss, Tensor<1>) {
    let Round { online, target, batch, config, .. } = round;
    let z_s = batch.states.encode_mean(&online.state_encoder);
    let q_taken = online.q_network.forward(z_s, z).gather(2, batch.actions.clone()).squeeze_dim::<2>(2);

    let next_values = {
        let target_q =
            target.nets().q_network.forward(target.state_means(&batch.next_states), target.goal_means(goals));
        let values = if config.double_dqn {
            // Outside the autodiff graph: the argmax takes no gradient.
            let mean = |encoder: &GaussianEncoder, inputs: &Inputs| inputs.encode_mean(encoder);
            let online = online.valid();
            let online_q = online.q_network.forward(
                mean(&online.state_encoder, &batch.next_states),
                mean(&online.goal_encoder_phi, goals),
            );
            target_q.gather(2, online_q.argmax(2))
        } else {
            target_q.max_dim(2)
        };
        values.squeeze_dim::<2>(2).detach()
    };
    let target_values = td_target(batch.rewards.clone(), batch.terminal.clone(), next_values, config.gamma);
    let q_mean = per_seed_mean(q_taken.clone().detach());
    (NamedLoss::new("td", huber(q_taken, target_values)), q_mean)
}

/// The one step of DQN, RAD and IB: the TD loss (Algorithm 1, line 9) and whatever the
/// method adds to the same objective.
pub const TD_STEP: UpdateStep = UpdateStep { name: "td", losses: &["td"], trains: &["kappa", "phi", "q"] };

/// DQN: one step a round, the TD loss on κ, φ and Q.
pub const DECLARATION: Declaration = Declaration {
    losses: &["td"],
    steps: &[TD_STEP],
    trains_goal_std: false,
    td_trains_goal_encoder: true,
    needs_goal_states: false,
    pretrains: None,
};

/// DQN: the TD loss on the minibatch as sampled, with φ's mean.
pub struct Dqn;

impl Dqn {
    pub fn new(_context: &mut BuildContext<'_>) -> Self {
        Dqn
    }
}

impl GoalMethod for Dqn {
    fn step_losses(&self, _step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        let goals = round.batch.goals.clone();
        let (td, q_mean) = td_loss(round, &goals, GoalSampling::Mean);
        Some(StepLosses::with_q_mean(vec![td], q_mean))
    }
}
