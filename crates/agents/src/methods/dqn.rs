//! DQN [43], shared by every method: the TD loss trains φ, κ and Q (Algorithm 1, line 9).
//!
//! Q(s, a; g) = Q(z_s, z), z_s from κ (or ψ for the shared-encoder variant) and z from φ. The
//! target is r + γ (1 − terminal) max_a' Q_target(s', a'; g), or with double DQN the online
//! network's argmax valued by the target network; Huber loss. Target values use the target
//! encoders' means.

use burn::tensor::{Int, Tensor};

use crate::agent::AgentNets;
use crate::inputs::Inputs;
use crate::losses::{huber, td_target};
use crate::networks::Gaussian;

/// Whether the policy's representations are samples z ~ N(μ, σ) or the means μ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sampling {
    pub state: bool,
    pub goal: bool,
}

/// One minibatch of transitions as tensors.
#[derive(Clone)]
pub struct Transitions {
    pub states: Inputs,
    pub next_states: Inputs,
    pub goals: Inputs,
    pub actions: Tensor<2, Int>,
    pub rewards: Tensor<1>,
    pub terminal: Tensor<1>,
}

/// The representation a Gaussian gives the policy: a sample with the given noise, or its mean.
pub fn represent(gaussian: Gaussian, sample: bool, noise: impl FnOnce() -> Tensor<2>) -> Tensor<2> {
    if sample { gaussian.sample(noise()) } else { gaussian.mean }
}

/// The TD loss of a minibatch, and the mean Q(s, a) for logging.
pub fn td_loss(
    online: &AgentNets,
    target: &AgentNets,
    batch: &Transitions,
    sampling: Sampling,
    gamma: f32,
    double_dqn: bool,
    mut noise: impl FnMut() -> Tensor<2>,
) -> (Tensor<1>, Tensor<1>) {
    let z_s = represent(batch.states.encode(online.policy_state_encoder()), sampling.state, &mut noise);
    let z = represent(batch.goals.encode(&online.goal_encoder_phi), sampling.goal, &mut noise);
    let q_taken =
        online.q_network.forward(z_s, z.clone()).gather(1, batch.actions.clone()).squeeze_dim::<1>(1);

    let next_values = {
        let goals = batch.goals.detach();
        let next_states = batch.next_states.detach();
        let target_q = target.q_network.forward(
            next_states.encode(target.policy_state_encoder()).mean,
            goals.encode(&target.goal_encoder_phi).mean,
        );
        let values = if double_dqn {
            let online_q = online.q_network.forward(
                next_states.encode(online.policy_state_encoder()).mean,
                goals.encode(&online.goal_encoder_phi).mean,
            );
            target_q.gather(1, online_q.argmax(1))
        } else {
            target_q.max_dim(1)
        };
        values.squeeze_dim::<1>(1).detach()
    };
    let target_values = td_target(batch.rewards.clone(), batch.terminal.clone(), next_values, gamma);
    let q_mean = q_taken.clone().detach().mean();
    (huber(q_taken, target_values), q_mean)
}
