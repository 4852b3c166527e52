//! CURL [15]: contrastive learning on two augmented views of the goal input. The query
//! q = φ(aug₁(g)) is scored against keys k = φ_key(aug₂(g)) of the whole minibatch with a
//! bilinear critic qᵀ W k; InfoNCE picks each query's own key. φ_key is a momentum copy of φ
//! and gets no gradient. The TD loss trains φ on the un-augmented goal inputs, as in CURL,
//! where the RL loss reads the anchor's encoder.
//!
//! Two steps a round, in the order of CURL's code (MishaLaskin/curl, `curl_sac.py`,
//! `CurlSacAgent.update`): the TD step on κ, φ and Q (`update_critic`); the momentum update
//! k ← (1 − τ) k + τ q of the key encoder from the φ that step left (`soft_update_params` of
//! the target encoder); then the contrastive step on φ and W (`update_cpc`, which CURL steps
//! with its own `encoder_optimizer` and `cpc_optimizer`).
//!
//! A minibatch of a few goals holds several copies of each goal input; their keys are
//! positives of the same goal, not negatives, and are masked out of each query's InfoNCE
//! ([`crate::losses::FalseNegatives`]). Scored as negatives they would make each query find its
//! own *shift* among views of its own goal, a reward for encoding the augmentation.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

use super::contract::{BuildContext, Declaration, GoalMethod, NamedLoss, Round, StepLosses, UpdateStep};
use super::dqn::{GoalSampling, td_loss};
use crate::losses::{FalseNegatives, info_nce};
use crate::networks::{BilinearCritic, GaussianEncoder};
use crate::parameters::{OwnNetworks, Trained};
use crate::q_learner::QNets;

/// The TD step, then the contrastive step.
pub const DECLARATION: Declaration = Declaration {
    losses: &["td", "curl_infonce"],
    steps: &[
        UpdateStep { name: "td", losses: &["td"], trains: &["kappa", "phi", "q"] },
        UpdateStep { name: "contrastive", losses: &["curl_infonce"], trains: &["phi", "critic"] },
    ],
    trains_goal_std: false,
    td_trains_goal_encoder: true,
    needs_goal_states: false,
    pretrains: None,
};

#[derive(Module, Debug)]
pub struct CurlNets {
    /// The bilinear critic W.
    critic: BilinearCritic,
    /// φ_key, the momentum key encoder (no gradient: its keys are detached).
    key_encoder: GaussianEncoder,
}

pub struct Curl {
    nets: Trained<CurlNets>,
    momentum: f32,
}

impl Curl {
    pub fn new(context: &mut BuildContext<'_>) -> Self {
        let d_z = context.config.latent_dim;
        // φ_key starts as a copy of φ, outside the autodiff graph.
        let nets = context.networks(|_, online, init| CurlNets {
            critic: BilinearCritic::new(d_z, init),
            key_encoder: online.goal_encoder_phi.valid(),
        });
        Self { nets, momentum: context.config.curl_momentum }
    }
}

impl GoalMethod for Curl {
    fn step_losses(&self, step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        if step.name == "td" {
            let goals = round.batch.goals.clone();
            let (td, q_mean) = td_loss(round, &goals, GoalSampling::Mean);
            return Some(StepLosses::with_q_mean(vec![td], q_mean));
        }
        let (query_view, key_view) = (round.draws.augmented_goals(), round.draws.augmented_goals());
        let nets = self.nets.get();
        let queries = query_view.encode_mean(&round.online.goal_encoder_phi);
        let keys = key_view.encode_mean(&nets.key_encoder).detach();
        let goal_ids = round.batch.goals.row_ids();
        let false_negatives = FalseNegatives::new(goal_ids, goal_ids);
        let contrastive = info_nce(&nets.critic, queries, keys, &false_negatives);
        Some(StepLosses::new(vec![NamedLoss::new("curl_infonce", contrastive)]))
    }

    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        Some(&mut self.nets)
    }

    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        Some(&self.nets)
    }

    /// The momentum update after the TD step, as CURL's `soft_update_params` follows
    /// `update_critic`.
    fn after_step(&mut self, step: &UpdateStep, online: &QNets) {
        if step.name != "td" {
            return;
        }
        let tau = self.momentum;
        let query = online.goal_encoder_phi.valid();
        self.nets
            .map(|nets| CurlNets { key_encoder: momentum_update(nets.key_encoder, &query, tau), ..nets });
    }
}

/// k ← (1 − τ) k + τ q, parameter by parameter (both encoders have the same structure), on
/// values outside the autodiff graph.
fn momentum_update(key: GaussianEncoder, query: &GaussianEncoder, tau: f32) -> GaussianEncoder {
    struct Collect(Vec<Tensor<1>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let value = param.val();
            let len = value.shape().num_elements();
            self.0.push(value.reshape([len]));
        }
    }
    struct Blend {
        queries: std::vec::IntoIter<Tensor<1>>,
        tau: f32,
    }
    impl ModuleMapper for Blend {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let query = self.queries.next().expect("same structure");
            let tau = self.tau;
            param.map(|key| {
                let dims = key.dims();
                key.mul_scalar(1.0 - tau) + query.reshape(dims).mul_scalar(tau)
            })
        }
    }
    let mut collect = Collect(Vec::new());
    query.visit(&mut collect);
    key.map(&mut Blend { queries: collect.0.into_iter(), tau })
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};
    use pigoal_envs::InputForm;

    use super::*;
    use crate::networks::Init;

    #[test]
    fn the_momentum_update_moves_the_key_encoder_part_way_to_the_query() {
        let device = Device::flex();
        let query = GaussianEncoder::new(InputForm::Vector { dim: 3 }, 2, &mut Init::new(&[1], &device));
        let key = GaussianEncoder::new(InputForm::Vector { dim: 3 }, 2, &mut Init::new(&[2], &device));
        let input = Tensor::<3>::from_data(TensorData::new(vec![0.5f32, -1.0, 2.0], [1, 1, 3]), &device);
        let (q, k) = (query.forward(input.clone()).mean, key.forward(input.clone()).mean);
        let same = momentum_update(key.clone(), &query, 1.0).forward(input.clone()).mean;
        let unchanged = momentum_update(key, &query, 0.0).forward(input).mean;
        let close = |a: Tensor<3>, b: Tensor<3>| (a - b).abs().max().into_scalar::<f32>() < 1e-6;
        assert!(close(same, q.clone()));
        assert!(close(unchanged, k.clone()));
        assert!(!close(q, k));
    }

    /// Every key of a minibatch of one goal is a positive of every query: masked, no
    /// negative is left and the loss is 0. Scored as negatives, the loss rewarded telling
    /// apart the shifts of one goal image.
    #[test]
    fn copies_of_the_same_goal_are_not_negatives() {
        let fixture = crate::methods::tests::Fixture::one_goal();
        let method = fixture.curl();
        let losses = fixture.step_losses(crate::Method::Curl, &method, "contrastive");
        let infonce = losses.iter().find(|l| l.name == "curl_infonce").unwrap().value.clone();
        assert!(infonce.into_scalar::<f32>().abs() < 1e-6);
    }
}
