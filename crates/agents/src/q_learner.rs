//! The Q-learner every method shares (DQN [43]): the state encoder κ, the goal encoder φ and
//! the Q-network, online and target alike, and the minibatch of transitions they learn from.
//! Its own file, apart from the TD loss in [`crate::methods::dqn`], because the method
//! contract, the target networks and the agent all name these types and none of them
//! should need a method's file to do so.

use burn::module::Module;
use burn::tensor::{Int, Tensor};

use pigoal_envs::EnvSpec;

use crate::inputs::Inputs;
use crate::networks::{GaussianEncoder, Init, QNetwork};

/// The networks of every method's Q-learner, online and target alike.
#[derive(Module, Debug)]
pub struct QNets {
    /// The policy's state encoder: κ, or ψ itself in `pi-goal-shared`, where Eq. (3) trains
    /// it too.
    pub state_encoder: GaussianEncoder,
    /// φ, the goal encoder.
    pub goal_encoder_phi: GaussianEncoder,
    pub q_network: QNetwork,
}

impl QNets {
    pub fn new(spec: &EnvSpec, latent_dim: usize, init: &mut Init) -> Self {
        Self {
            state_encoder: GaussianEncoder::new(spec.observation, latent_dim, init),
            goal_encoder_phi: GaussianEncoder::new(spec.goal, latent_dim, init),
            q_network: QNetwork::new(latent_dim, spec.num_actions, init),
        }
    }

    /// Greedy actions: argmax_a Q(μ_κ(s), μ_φ(g)), one batched forward pass; seed by seed,
    /// row by row.
    pub fn greedy_actions(&self, observations: &Inputs, goals: &Inputs) -> Vec<usize> {
        let z_s = observations.encode_mean(&self.state_encoder);
        let z = goals.encode_mean(&self.goal_encoder_phi);
        let actions = self.q_network.forward(z_s, z).argmax(2).into_data();
        actions.iter::<i64>().map(|a| a as usize).collect()
    }
}

/// One minibatch of transitions per seed as tensors: actions [S, rows, 1], rewards and
/// terminal flags [S, rows].
#[derive(Clone)]
pub struct Transitions {
    pub states: Inputs,
    pub next_states: Inputs,
    pub goals: Inputs,
    pub actions: Tensor<3, Int>,
    pub rewards: Tensor<2>,
    pub terminal: Tensor<2>,
}
