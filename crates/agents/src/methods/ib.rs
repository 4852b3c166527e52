//! IB [27]: the information bottleneck on the goal representation alone, with task information
//! from the sparse reward only: β KL(φ(g) ‖ N(0, I)) beside the TD loss, which trains φ on
//! sampled z.

use super::NamedLoss;
use crate::agent::AgentNets;
use crate::inputs::Inputs;
use crate::losses::kl_to_standard_normal;

pub fn goal_infomin(nets: &AgentNets, goals: &Inputs, beta: f32) -> NamedLoss {
    NamedLoss::new(
        "goal_infomin",
        kl_to_standard_normal(&goals.encode(&nets.goal_encoder_phi)).mul_scalar(beta),
    )
}
