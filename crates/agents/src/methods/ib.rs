//! IB [27]: the information bottleneck on the goal representation alone, with task information
//! from the sparse reward only: β KL(φ(g) ‖ N(0, I)) beside the TD loss, which trains φ on
//! sampled z.

use burn::tensor::Tensor;

use super::NamedLoss;
use crate::agent::AgentNets;
use crate::losses::kl_to_standard_normal;

pub fn goal_infomin(nets: &AgentNets, goals: Tensor<2>, beta: f32) -> NamedLoss {
    NamedLoss::new(
        "goal_infomin",
        kl_to_standard_normal(&nets.goal_encoder_phi.forward(goals)).mul_scalar(beta),
    )
}
