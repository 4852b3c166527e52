//! CURL [15]: contrastive learning on two augmented views of the goal input. The query
//! q = φ(aug₁(g)) is scored against keys k = φ_key(aug₂(g)) of the whole batch with a bilinear
//! critic qᵀ W k; InfoNCE picks each query's own key. φ_key is a momentum copy of φ
//! (k ← (1 − τ) k + τ q after each update) and gets no gradient.

use burn::tensor::Tensor;

use super::NamedLoss;
use crate::agent::AgentNets;
use crate::losses::info_nce;
use crate::networks::GaussianEncoder;

pub fn contrastive(
    nets: &AgentNets,
    key_encoder: &GaussianEncoder,
    query_view: Tensor<2>,
    key_view: Tensor<2>,
) -> NamedLoss {
    let critic = nets.goal_critic.as_ref().expect("CURL has a critic");
    let queries = nets.goal_encoder_phi.forward(query_view).mean;
    let keys = key_encoder.forward(key_view).mean.detach();
    NamedLoss::new("curl_infonce", info_nce(critic, queries, keys))
}
