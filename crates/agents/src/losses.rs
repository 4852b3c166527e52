//! The loss terms shared by the methods, each a plain function of tensors.
//!
//! - the variational upper bound of an infomin term I(z; x): KL(N(μ, σ) ‖ N(0, I)) [34];
//! - the InfoNCE lower bound of an infomax term I(a; b) [35], with a bilinear critic;
//! - DQN's temporal-difference loss (Huber) and its target.

use burn::tensor::activation::log_softmax;
use burn::tensor::{Int, Tensor};

use crate::networks::{BilinearCritic, Gaussian};

/// KL(N(μ, σ) ‖ N(0, I)), summed over dimensions and averaged over the batch:
/// ½ Σ_d (μ² + σ² − 2 ln σ − 1).
pub fn kl_to_standard_normal(gaussian: &Gaussian) -> Tensor<1> {
    let Gaussian { mean, std } = gaussian.clone();
    let per_dim = mean.powi_scalar(2) + std.clone().powi_scalar(2) - std.log().mul_scalar(2.0) - 1.0;
    per_dim.sum_dim(1).mean().mul_scalar(0.5)
}

/// The InfoNCE loss: for each anchor a_i, cross-entropy of picking its own b_i among all b_j of
/// the batch by the critic's scores. Minimising it maximises the InfoNCE bound
/// I(a; b) ≥ log B − loss.
pub fn info_nce(critic: &BilinearCritic, anchors: Tensor<2>, positives: Tensor<2>) -> Tensor<1> {
    let [batch, _] = anchors.dims();
    let device = anchors.device();
    let scores = critic.scores(anchors, positives);
    let own = Tensor::<1, Int>::arange(0..batch as i64, &device).reshape([batch, 1]);
    log_softmax(scores, 1).gather(1, own).mean().neg()
}

/// The Huber loss (δ = 1, as SB3's DQN) between Q(s, a) and the TD target.
pub fn huber(prediction: Tensor<1>, target: Tensor<1>) -> Tensor<1> {
    let residual = (prediction - target).abs();
    let quadratic = residual.clone().clamp_max(1.0);
    let linear = residual - quadratic.clone();
    (quadratic.powi_scalar(2).mul_scalar(0.5) + linear).mean()
}

/// The TD target r + γ (1 − terminal) Q'(s', a*), where `next_values` = Q'(s', a*) are given.
/// A truncated step is not terminal: it bootstraps like any other.
pub fn td_target(rewards: Tensor<1>, terminal: Tensor<1>, next_values: Tensor<1>, gamma: f32) -> Tensor<1> {
    rewards + (terminal.neg() + 1.0) * next_values.mul_scalar(gamma)
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Tensor, TensorData};

    use super::*;
    use crate::networks::BilinearCritic;

    fn device() -> Device {
        Device::flex()
    }

    fn matrix(values: &[f32], rows: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values.to_vec(), [rows, values.len() / rows]), &device())
    }

    fn vector(values: &[f32]) -> Tensor<1> {
        Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), &device())
    }

    fn scalar(t: Tensor<1>) -> f64 {
        t.into_scalar::<f32>() as f64
    }

    #[test]
    fn kl_of_a_known_gaussian() {
        // μ = (1, 0), σ = (1, 2): ½(1 + 1 − 0 − 1) + ½(0 + 4 − 2 ln 2 − 1) = 0.5 + 1.5 − ln 2.
        let gaussian = Gaussian { mean: matrix(&[1.0, 0.0], 1), std: matrix(&[1.0, 2.0], 1) };
        let expected = 2.0 - 2f64.ln();
        assert!((scalar(kl_to_standard_normal(&gaussian)) - expected).abs() < 1e-6);
        let standard = Gaussian { mean: matrix(&[0.0; 4], 2), std: matrix(&[1.0; 4], 2) };
        assert!(scalar(kl_to_standard_normal(&standard)).abs() < 1e-7);
    }

    #[test]
    fn info_nce_on_a_three_by_three_batch() {
        // Identity critic: scores = a bᵀ = [[1,0,0],[0,1,0],[1,1,0]]; the positives sit on the
        // diagonal: 1, 1 and 0.
        let anchors = matrix(&[1.0, 0.0, 0.0, 1.0, 1.0, 1.0], 3);
        let positives = matrix(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0], 3);
        let critic = BilinearCritic::new(2, &device());
        let e = std::f64::consts::E;
        let expected = (2.0 * ((e + 2.0).ln() - 1.0) + (2.0 * e + 1.0).ln()) / 3.0;
        assert!((scalar(info_nce(&critic, anchors, positives)) - expected).abs() < 1e-6);
    }

    #[test]
    fn td_target_bootstraps_truncated_steps_but_not_terminal_ones() {
        // Step 0 reached the goal (terminal), step 1 is ordinary, step 2 was truncated.
        let target =
            td_target(vector(&[1.0, 0.0, 0.0]), vector(&[1.0, 0.0, 0.0]), vector(&[5.0, 2.0, 3.0]), 0.9);
        let values: Vec<f32> = target.into_data().iter::<f32>().collect();
        for (value, expected) in values.iter().zip([1.0, 1.8, 2.7]) {
            assert!((value - expected).abs() < 1e-6, "{values:?}");
        }
    }

    #[test]
    fn huber_is_quadratic_near_zero_and_linear_beyond_one() {
        let loss = huber(vector(&[0.5, 3.0]), vector(&[0.0, 1.0]));
        assert!((scalar(loss) - (0.125 + 1.5) / 2.0).abs() < 1e-6);
    }
}
