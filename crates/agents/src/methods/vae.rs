//! VAE [1]: the goal representation is also trained to reconstruct the goal input, by the
//! negative evidence lower bound of a β-VAE on the goal inputs of the minibatch:
//!
//!   −E_{z ~ φ(g)} log p(g | z) + β_vae KL(φ(g) ‖ N(0, I)),  summed over the input's dimensions.
//!
//! The likelihood p(g | z) = N(dec(z), σ² I) is summed over the input's dimensions, as RIG
//! and β-VAE weigh it against the KL, with σ² the decoder's calibrated variance: the
//! minibatch's mean squared error, held fixed (σ-VAE, "optimal σ", Rybkin et al. 2021). A
//! fixed σ = 1 would leave the reconstruction worth less than the KL of telling the goals
//! apart whenever they differ by little — the SBERT goal vectors differ by about 0.002 per
//! dimension — and the optimum would be a constant code. With the calibrated σ the
//! likelihood is invariant to the scale of the input, for pixels and sentence vectors alike.
//! β_vae = 1 is the evidence lower bound itself.
//!
//! Two steps a round, as RIG trains its VAE (rail-berkeley/rlkit, `OnlineVaeAlgorithm`): the
//! TD step on κ and Q, reading φ's mean as a fixed input, so that the RL gradient does not
//! reach the VAE's encoder (rlkit's `VAEWrappedEnv` hands the policy the VAE's latent means);
//! then the VAE's own step, the negative ELBO on φ and the decoder, with its own Adam
//! (rlkit's `ConvVAETrainer`).

use burn::module::Module;
use burn::tensor::Tensor;

use super::contract::{BuildContext, Declaration, GoalMethod, NamedLoss, Round, StepLosses, UpdateStep};
use super::dqn::{GoalSampling, td_loss};
use crate::losses::{kl_to_standard_normal, per_seed_mean};
use crate::networks::{Decoder, Gaussian};
use crate::parameters::{OwnNetworks, Trained};

/// The floor of the decoder's variance σ², so that a perfect reconstruction stays finite.
const MIN_VARIANCE: f64 = 1e-8;

/// The TD step on κ and Q (φ's mean held fixed), then the ELBO on φ and the decoder.
pub const DECLARATION: Declaration = Declaration {
    losses: &["td", "reconstruction", "vae_kl"],
    steps: &[
        UpdateStep { name: "td", losses: &["td"], trains: &["kappa", "q"] },
        UpdateStep { name: "elbo", losses: &["reconstruction", "vae_kl"], trains: &["phi", "decoder"] },
    ],
    // The decoder reads a sample of the posterior φ(g), and the KL is on it.
    trains_goal_std: true,
    td_trains_goal_encoder: false,
    needs_goal_states: false,
    pretrains: None,
};

#[derive(Module, Debug)]
pub struct VaeNets {
    decoder: Decoder,
}

pub struct Vae {
    nets: Trained<VaeNets>,
}

impl Vae {
    pub fn new(context: &mut BuildContext<'_>) -> Self {
        let d_z = context.config.latent_dim;
        Self {
            nets: context.networks(|spec, _, init| VaeNets { decoder: Decoder::new(d_z, spec.goal, init) }),
        }
    }
}

/// The two terms of the negative ELBO of a minibatch: the Gaussian negative log-likelihood of
/// `goals` under `reconstructed` with the calibrated variance (each seed's own), summed over
/// dimensions and averaged over the batch; and β_vae KL(posterior ‖ N(0, I)).
pub fn negative_elbo(
    reconstructed: Tensor<3>,
    goals: Tensor<3>,
    posterior: &Gaussian,
    vae_beta: f32,
) -> [NamedLoss; 2] {
    let [_, _, dims] = goals.dims();
    let squared_error = (reconstructed - goals).powi_scalar(2);
    let per_row = squared_error.sum_dim(2).squeeze_dim::<2>(2);
    // Each seed's mean over its rows and dimensions: the mean of its rows' sums, over dims.
    let variance = per_seed_mean(per_row.clone()).div_scalar(dims as f32).detach().clamp_min(MIN_VARIANCE);
    let log_normaliser = variance.clone().mul_scalar(2.0 * std::f32::consts::PI).log().mul_scalar(0.5);
    let nll = (per_seed_mean(per_row) / variance.mul_scalar(2.0)) + log_normaliser.mul_scalar(dims as f32);
    [
        NamedLoss::new("reconstruction", nll),
        NamedLoss::new("vae_kl", kl_to_standard_normal(posterior).mul_scalar(vae_beta)),
    ]
}

impl GoalMethod for Vae {
    fn step_losses(&self, step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        let goals = round.batch.goals.clone();
        if step.name == "td" {
            let (td, q_mean) = td_loss(round, &goals, GoalSampling::DetachedMean);
            return Some(StepLosses::with_q_mean(vec![td], q_mean));
        }
        let posterior = goals.encode(&round.online.goal_encoder_phi);
        let z = posterior.sample(round.draws.normal(goals.batch_len()));
        let reconstructed = self.nets.get().decoder.forward(z);
        let elbo = negative_elbo(reconstructed, goals.batch(), &posterior, round.config.vae_beta);
        Some(StepLosses::new(elbo.into()))
    }

    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        Some(&mut self.nets)
    }

    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        Some(&self.nets)
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;

    /// One seed's rows.
    fn matrix(values: Vec<f32>, cols: usize) -> Tensor<3> {
        let rows = values.len() / cols;
        Tensor::from_data(TensorData::new(values, [1, rows, cols]), &Device::flex())
    }

    fn total(terms: [NamedLoss; 2]) -> f32 {
        terms.into_iter().map(|t| t.value.into_scalar::<f32>()).sum()
    }

    /// Six sentence vectors that differ by 0.002 per dimension, as the shipped SBERT goals do:
    /// a code that tells them apart and reconstructs them must beat the constant code that
    /// reconstructs their mean. A mean squared error beside 0.01·KL preferred the constant.
    #[test]
    fn telling_close_goals_apart_beats_a_constant_code() {
        let (goals, dims, d_z) = (6, 384, 8);
        let values: Vec<f32> = (0..goals * dims)
            .map(|i| 0.05 + if (i * 7919 + i / dims * 104_729) % 3 == 0 { 0.002 } else { -0.002 })
            .collect();
        let mean: Vec<f32> =
            (0..dims).map(|d| (0..goals).map(|g| values[g * dims + d]).sum::<f32>() / goals as f32).collect();
        let nearly: Vec<f32> =
            values.iter().enumerate().map(|(i, v)| v + if i % 2 == 0 { 1e-5 } else { -1e-5 }).collect();

        // Informative: goal k at μ = 2 e_k with σ 0.3 on that dimension; KL ≈ 2.75 nats each.
        let (mut mu, mut sigma) = (vec![0.0; goals * d_z], vec![1.0; goals * d_z]);
        for k in 0..goals {
            mu[k * d_z + k] = 2.0;
            sigma[k * d_z + k] = 0.3;
        }
        let informative = Gaussian { mean: matrix(mu, d_z), std: matrix(sigma, d_z) };
        let prior =
            Gaussian { mean: matrix(vec![0.0; goals * d_z], d_z), std: matrix(vec![1.0; goals * d_z], d_z) };
        let constant = mean.repeat(goals);

        let telling_apart =
            total(negative_elbo(matrix(nearly, dims), matrix(values.clone(), dims), &informative, 1.0));
        let collapsed = total(negative_elbo(matrix(constant, dims), matrix(values, dims), &prior, 1.0));
        assert!(telling_apart < collapsed, "informative {telling_apart} vs constant {collapsed}");
    }

    #[test]
    fn the_likelihood_is_a_gaussian_one_summed_over_dimensions() {
        // Errors ±0.1 in 4 dimensions: σ² = 0.01, NLL = 4 · (½ + ½ ln(2π · 0.01)).
        let goals = matrix(vec![0.0; 8], 4);
        let reconstructed = matrix(vec![0.1, -0.1, 0.1, -0.1, -0.1, 0.1, -0.1, 0.1], 4);
        let prior = Gaussian { mean: matrix(vec![0.0; 4], 2), std: matrix(vec![1.0; 4], 2) };
        let [nll, kl] = negative_elbo(reconstructed, goals, &prior, 1.0);
        let expected = 4.0 * (0.5 + 0.5 * (2.0 * std::f32::consts::PI * 0.01).ln());
        assert!((nll.value.into_scalar::<f32>() - expected).abs() < 1e-4);
        assert!(kl.value.into_scalar::<f32>().abs() < 1e-6);
    }
}
