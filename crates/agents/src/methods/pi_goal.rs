//! PI-Goal (section IV): goal representations that keep only the predictive information of
//! the goal state.
//!
//! - Eq. (3), the PIB for the auxiliary state encoder ψ on temporally adjacent pairs
//!   (s_t, s_{t+1}) of the trajectories:  β I(z_s; s) − I(z_s; z_{s+}),
//!   bounded by  β KL(ψ(s) ‖ N(0, I)) + InfoNCE(z_s, z_{s+}).
//! - Eq. (4), for the goal encoder φ on (g, s_g) pairs of episodes that reached their commanded
//!   goal:  β I(z; g) − I(z; z_{s_g}),  z = φ(g), z_{s_g} = ψ(s_g) with ψ held fixed,
//!   bounded by  β KL(φ(g) ‖ N(0, I)) + InfoNCE(z, z_{s_g}).
//!
//! The variants: β = 0 removes both infomin terms; "no infomax" removes both InfoNCE terms.

use burn::tensor::Tensor;

use super::NamedLoss;
use crate::agent::AgentNets;
use crate::inputs::Inputs;
use crate::losses::{info_nce, kl_to_standard_normal};

/// Which terms of Eq. (3) and (4) are on.
#[derive(Clone, Copy, Debug)]
pub struct Terms {
    pub beta: f32,
    pub infomax: bool,
}

/// Eq. (3) on the pairs (s_t, s_{t+1}): trains ψ and its critic. `frames` holds every pair's
/// s_t and then every pair's s_{t+1}, so that ψ encodes each distinct frame once.
pub fn state_bottleneck(
    nets: &AgentNets,
    frames: &Inputs,
    terms: Terms,
    mut noise: impl FnMut() -> Tensor<2>,
) -> Vec<NamedLoss> {
    let psi = nets.state_encoder_psi.as_ref().expect("PI-Goal has ψ");
    let encoded = frames.encode(psi);
    let pairs = frames.batch_len() / 2;
    let current = encoded.rows(0, pairs);
    let mut losses =
        vec![NamedLoss::new("state_infomin", kl_to_standard_normal(&current).mul_scalar(terms.beta))];
    if terms.infomax {
        let critic = nets.state_critic.as_ref().expect("PI-Goal has a state critic");
        let z_s = current.sample(noise());
        let z_next = encoded.rows(pairs, pairs).sample(noise());
        losses.push(NamedLoss::new("state_infomax", info_nce(critic, z_s, z_next)));
    }
    losses
}

/// Eq. (4) on the pairs (g, s_g): trains φ and its critic; ψ(s_g) is held fixed.
pub fn goal_bottleneck(
    nets: &AgentNets,
    goals: &Inputs,
    goal_states: &Inputs,
    terms: Terms,
    mut noise: impl FnMut() -> Tensor<2>,
) -> Vec<NamedLoss> {
    let goal = goals.encode(&nets.goal_encoder_phi);
    let mut losses =
        vec![NamedLoss::new("goal_infomin", kl_to_standard_normal(&goal).mul_scalar(terms.beta))];
    if terms.infomax {
        let psi = nets.state_encoder_psi.as_ref().expect("PI-Goal has ψ");
        let critic = nets.goal_critic.as_ref().expect("PI-Goal has a goal critic");
        let z = goal.sample(noise());
        let z_goal_state = goal_states.encode(psi).sample(noise()).detach();
        losses.push(NamedLoss::new("goal_infomax", info_nce(critic, z, z_goal_state)));
    }
    losses
}
