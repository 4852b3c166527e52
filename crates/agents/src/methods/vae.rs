//! VAE [1]: the goal representation is also trained to reconstruct the goal input:
//! ‖dec(z) − g‖² (mean over the input) + β_vae KL(φ(g) ‖ N(0, I)), z ~ φ(g).

use burn::tensor::Tensor;

use super::NamedLoss;
use crate::agent::AgentNets;
use crate::inputs::Inputs;
use crate::losses::kl_to_standard_normal;

pub fn reconstruction(nets: &AgentNets, goals: &Inputs, vae_beta: f32, noise: Tensor<2>) -> Vec<NamedLoss> {
    let decoder = nets.decoder.as_ref().expect("VAE has a decoder");
    let posterior = goals.encode(&nets.goal_encoder_phi);
    let reconstructed = decoder.forward(posterior.sample(noise));
    vec![
        NamedLoss::new("reconstruction", (reconstructed - goals.batch()).powi_scalar(2).mean()),
        NamedLoss::new("vae_kl", kl_to_standard_normal(&posterior).mul_scalar(vae_beta)),
    ]
}
