//! The loss terms shared by the methods, each a plain function of tensors. Every input has
//! a leading seed axis ([S, rows, …], see [`crate::networks`]) and every loss is one value per
//! seed, [S]: the agent sums them over seeds for one backward pass, so that each seed's
//! gradients are its own.
//!
//! - the variational upper bound of an infomin term I(z; x): KL(N(μ, σ) ‖ N(0, I)) [34];
//! - the InfoNCE lower bound of an infomax term I(a; b) [35], with a bilinear critic and its
//!   false negatives masked;
//! - DQN's temporal-difference loss (Huber) and its target.

use burn::tensor::activation::log_softmax;
use burn::tensor::{Bool, Int, Tensor, TensorData};

use crate::networks::{BilinearCritic, Gaussian};

/// KL(N(μ, σ) ‖ N(0, I)), summed over dimensions and averaged over each seed's batch:
/// ½ Σ_d (μ² + σ² − 2 ln σ − 1).
pub fn kl_to_standard_normal(gaussian: &Gaussian) -> Tensor<1> {
    let Gaussian { mean, std } = gaussian.clone();
    let per_dim = mean.powi_scalar(2) + std.clone().powi_scalar(2) - std.log().mul_scalar(2.0) - 1.0;
    per_seed_mean(per_dim.sum_dim(2).squeeze_dim::<2>(2)).mul_scalar(0.5)
}

/// The mean over each seed's rows of [S, rows]: [S].
pub fn per_seed_mean(values: Tensor<2>) -> Tensor<1> {
    values.mean_dim(1).squeeze_dim::<1>(1)
}

/// The candidates of an InfoNCE batch that are positives in disguise: candidate j of anchor
/// i (j ≠ i) whose anchor input or positive input is the same as pair i's (equal bits, by the
/// rows' [`crate::inputs::Inputs::row_ids`]).
///
/// A minibatch of a few goals repeats its inputs: 32 pairs of 6 goals hold about five copies
/// of each. Scored as negatives, copies of the anchor's own goal (or of its goal state, or of
/// a frame's successor) would ask the critic to tell apart what is the same, rewarding
/// whatever differs between the copies — an augmentation, the sampling noise. Every InfoNCE
/// of pigoal (Eq. (3), Eq. (4), CURL) masks them out of the softmax, the same way, as
/// supervised contrastive learning removes same-label candidates.
pub struct FalseNegatives {
    /// Row-major [seeds × batch × batch], true where candidate j is masked for anchor i.
    mask: Vec<bool>,
    seeds: usize,
    batch: usize,
}

impl FalseNegatives {
    /// From each seed's row ids of the anchors and of the positives.
    pub fn new(anchor_ids: &[Vec<usize>], positive_ids: &[Vec<usize>]) -> Self {
        assert_eq!(anchor_ids.len(), positive_ids.len(), "the same seeds");
        let (seeds, batch) = (anchor_ids.len(), anchor_ids[0].len());
        let mut mask = Vec::with_capacity(seeds * batch * batch);
        for (anchors, positives) in anchor_ids.iter().zip(positive_ids) {
            assert!(anchors.len() == batch && positives.len() == batch, "one positive per anchor");
            for i in 0..batch {
                mask.extend(
                    (0..batch).map(|j| i != j && (anchors[i] == anchors[j] || positives[i] == positives[j])),
                );
            }
        }
        Self { mask, seeds, batch }
    }
}

/// The score given to masked candidates: exp(−1e9 − max) is 0 in f32, as exp(−∞), without
/// an infinity in the graph.
pub const MASKED_SCORE: f32 = -1e9;

/// The InfoNCE loss: for each anchor a_i, cross-entropy of picking its own b_i among the b_j
/// of the batch that are not false negatives, by the critic's scores. Minimising it maximises
/// the InfoNCE bound I(a; b) ≥ log B − loss.
pub fn info_nce(
    critic: &BilinearCritic,
    anchors: Tensor<3>,
    positives: Tensor<3>,
    false_negatives: &FalseNegatives,
) -> Tensor<1> {
    let [seeds, batch, _] = anchors.dims();
    assert_eq!(
        (seeds, batch),
        (false_negatives.seeds, false_negatives.batch),
        "the mask is of another batch"
    );
    let device = anchors.device();
    // Masked whether or not any candidate is, so that a seed's graph is the same alone as in
    // a group whose other seeds have false negatives.
    let mask = Tensor::<3, Bool>::from_data(
        TensorData::new(false_negatives.mask.clone(), [seeds, batch, batch]),
        &device,
    );
    let scores = critic.scores(anchors, positives).mask_fill(mask, MASKED_SCORE);
    let own = Tensor::<1, Int>::arange(0..batch as i64, &device).reshape([1, batch, 1]).repeat_dim(0, seeds);
    per_seed_mean(log_softmax(scores, 2).gather(2, own).squeeze_dim::<2>(2)).neg()
}

/// The Huber loss (δ = 1, as SB3's DQN) between Q(s, a) and the TD target, [S, rows] each.
pub fn huber(prediction: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    let residual = (prediction - target).abs();
    let quadratic = residual.clone().clamp_max(1.0);
    let linear = residual - quadratic.clone();
    per_seed_mean(quadratic.powi_scalar(2).mul_scalar(0.5) + linear)
}

/// The TD target r + γ (1 − terminal) Q'(s', a*), where `next_values` = Q'(s', a*) are given.
/// A truncated step is not terminal: it bootstraps like any other.
pub fn td_target(rewards: Tensor<2>, terminal: Tensor<2>, next_values: Tensor<2>, gamma: f32) -> Tensor<2> {
    rewards + (terminal.neg() + 1.0) * next_values.mul_scalar(gamma)
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Tensor, TensorData};

    use super::*;
    use crate::networks::{BilinearCritic, Init};

    fn device() -> Device {
        Device::flex()
    }

    /// One seed's rows.
    fn matrix(values: &[f32], rows: usize) -> Tensor<3> {
        Tensor::from_data(TensorData::new(values.to_vec(), [1, rows, values.len() / rows]), &device())
    }

    /// One seed's values.
    fn vector(values: &[f32]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values.to_vec(), [1, values.len()]), &device())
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

    /// InfoNCE of three pairs under an identity critic: scores = a bᵀ =
    /// [[1,0,0],[0,1,0],[1,1,0]], the positives on the diagonal (1, 1 and 0).
    fn info_nce_of_three_pairs(false_negatives: &FalseNegatives) -> f64 {
        let anchors = matrix(&[1.0, 0.0, 0.0, 1.0, 1.0, 1.0], 3);
        let positives = matrix(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0], 3);
        let critic = BilinearCritic::new(2, &mut Init::new(&[0], &device()));
        scalar(info_nce(&critic, anchors, positives, false_negatives))
    }

    #[test]
    fn info_nce_on_a_three_by_three_batch() {
        let e = std::f64::consts::E;
        let expected = (2.0 * ((e + 2.0).ln() - 1.0) + (2.0 * e + 1.0).ln()) / 3.0;
        let distinct = FalseNegatives::new(&[vec![0, 1, 2]], &[vec![0, 1, 2]]);
        assert!((info_nce_of_three_pairs(&distinct) - expected).abs() < 1e-6);
    }

    #[test]
    fn info_nce_leaves_copies_of_the_anchors_input_out_of_its_negatives() {
        // Pairs 0 and 2 share their anchor input: for anchor 0 the candidate b_2 is dropped,
        // and for anchor 2 the candidate b_0. Row 0: scores (1, 0, ·) → ln(e + 1) − 1; row 1:
        // (0, 1, 0) → ln(e + 2) − 1; row 2: (·, 1, 0) → ln(e + 1).
        let e = std::f64::consts::E;
        let expected = ((e + 1.0).ln() - 1.0 + (e + 2.0).ln() - 1.0 + (e + 1.0).ln()) / 3.0;
        let copies = FalseNegatives::new(&[vec![0, 1, 0]], &[vec![0, 1, 2]]);
        assert!((info_nce_of_three_pairs(&copies) - expected).abs() < 1e-6);
    }

    #[test]
    fn false_negatives_are_candidates_sharing_the_anchor_or_the_positive_input() {
        let mask = FalseNegatives::new(&[vec![0, 0, 1, 2]], &[vec![5, 6, 7, 7]]).mask;
        #[rustfmt::skip]
        let expected = [
            false, true,  false, false,
            true,  false, false, false,
            false, false, false, true,
            false, false, true,  false,
        ];
        assert_eq!(mask, expected);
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
