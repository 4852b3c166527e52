//! PI-Goal (section IV): goal representations that keep only the predictive information of
//! the goal state, and its four variants (Fig. 3b, Fig. 6).
//!
//! - Eq. (3), the PIB for the auxiliary state encoder ψ on temporally adjacent pairs
//!   (s_t, s_{t+1}) of the trajectories:  β I(z_s; s) − I(z_s; z_{s+}),
//!   bounded by  β KL(ψ(s) ‖ N(0, I)) + InfoNCE(z_s, z_{s+}).
//! - Eq. (4), for the goal encoder φ on (g, s_g) pairs of episodes that reached their commanded
//!   goal:  β I(z; g) − I(z; z_{s_g}),  z = φ(g), z_{s_g} = ψ(s_g) with ψ held fixed,
//!   bounded by  β KL(φ(g) ‖ N(0, I)) + InfoNCE(z, z_{s_g}).
//! - DQN on φ, κ and Q, with z ~ φ(g) sampled (Algorithm 1, line 9).
//!
//! Each InfoNCE masks its false negatives: candidates whose anchor or positive input equals
//! the anchor's own ([`crate::losses::FalseNegatives`]).

use burn::module::Module;

use super::dqn::{GoalSampling, QNets, td_loss};
use super::{
    BuildContext, Draws, GoalMethod, GoalStatePairs, NamedLoss, OwnNetworks, Round, RoundLosses, Trained,
};
use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::losses::{FalseNegatives, info_nce, kl_to_standard_normal};
use crate::networks::{BilinearCritic, GaussianEncoder};
use pigoal_envs::GoalForm;

/// PI-Goal and the variants of section V.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Algorithm 1 as written.
    Full,
    /// The policy uses ψ in place of κ: the TD loss trains ψ beside Eq. (3) (Fig. 3b).
    SharedStateEncoder,
    /// The policy takes φ(g)'s mean, not a sample (Fig. 6, "mean").
    Mean,
    /// Both infomin terms removed (Fig. 6, "no infomin").
    NoInfomin,
    /// Both infomax terms removed (Fig. 6, "no infomax").
    NoInfomax,
}

/// ψ and the two InfoNCE critics.
#[derive(Module, Debug)]
pub struct PiGoalNets {
    /// ψ; `None` where the policy shares it, as the Q-learner's state encoder.
    state_encoder_psi: Option<GaussianEncoder>,
    /// The critic of Eq. (3)'s InfoNCE.
    state_critic: BilinearCritic,
    /// The critic of Eq. (4)'s InfoNCE.
    goal_critic: BilinearCritic,
}

pub struct PiGoal {
    variant: Variant,
    nets: Trained<PiGoalNets>,
}

/// Which terms of Eq. (3) and (4) a variant keeps: the infomin weight β, if any, and whether
/// the infomax term is on.
#[derive(Clone, Copy, Debug)]
struct Terms {
    infomin: Option<f32>,
    infomax: bool,
}

impl PiGoal {
    pub fn new(context: &mut BuildContext<'_>, variant: Variant) -> Self {
        let d_z = context.config.latent_dim;
        let nets = context.networks(|spec, _, init| PiGoalNets {
            state_encoder_psi: (variant != Variant::SharedStateEncoder)
                .then(|| GaussianEncoder::new(GoalForm::Image(spec.observation), d_z, init)),
            state_critic: BilinearCritic::new(d_z, init),
            goal_critic: BilinearCritic::new(d_z, init),
        });
        Self { variant, nets }
    }

    fn terms(&self, beta: f32) -> Terms {
        Terms {
            infomin: (self.variant != Variant::NoInfomin).then_some(beta),
            infomax: self.variant != Variant::NoInfomax,
        }
    }

    fn psi<'a>(&'a self, online: &'a QNets) -> &'a GaussianEncoder {
        self.nets.get().state_encoder_psi.as_ref().unwrap_or(&online.state_encoder)
    }

    /// Eq. (3) on the pairs (s_t, s_{t+1}): trains ψ and its critic. `frames` holds every
    /// pair's s_t and then every pair's s_{t+1}, so that ψ encodes each distinct frame once.
    fn state_bottleneck(
        &self,
        online: &QNets,
        frames: &Inputs,
        terms: Terms,
        draws: &mut dyn Draws,
    ) -> Vec<NamedLoss> {
        let pairs = frames.batch_len() / 2;
        let encoded = frames.encode(self.psi(online));
        let current = encoded.rows(0, pairs);
        let mut losses = Vec::new();
        if let Some(beta) = terms.infomin {
            // Eq. (3), state infomin: β I(z_s; s) ≤ β KL(ψ(s) ‖ N(0, I)).
            losses.push(NamedLoss::new("state_infomin", kl_to_standard_normal(&current).mul_scalar(beta)));
        }
        if terms.infomax {
            let z_s = current.sample(draws.normal(pairs));
            let z_next = encoded.rows(pairs, pairs).sample(draws.normal(pairs));
            let (current_ids, next_ids): (Vec<Vec<usize>>, Vec<Vec<usize>>) =
                frames.row_ids().iter().map(|ids| (ids[..pairs].to_vec(), ids[pairs..].to_vec())).unzip();
            let false_negatives = FalseNegatives::new(&current_ids, &next_ids);
            // Eq. (3), state infomax: −I(z_s; z_{s+}) ≤ InfoNCE(z_s, z_{s+}) − log B.
            let infomax = info_nce(&self.nets.get().state_critic, z_s, z_next, &false_negatives);
            losses.push(NamedLoss::new("state_infomax", infomax));
        }
        losses
    }

    /// Eq. (4) on the pairs (g, s_g): trains φ and its critic; ψ(s_g) is held fixed.
    fn goal_bottleneck(
        &self,
        online: &QNets,
        pairs: &GoalStatePairs,
        terms: Terms,
        draws: &mut dyn Draws,
    ) -> Vec<NamedLoss> {
        let GoalStatePairs { goals, goal_states, .. } = pairs;
        let rows = goals.batch_len();
        let goal = goals.encode(&online.goal_encoder_phi);
        let mut losses = Vec::new();
        if let Some(beta) = terms.infomin {
            // Eq. (4), goal infomin: β I(z; g) ≤ β KL(φ(g) ‖ N(0, I)).
            let infomin = kl_to_standard_normal(&goal).mul_scalar(beta);
            losses.push(NamedLoss::of_pairs("goal_infomin", infomin, pairs));
        }
        if terms.infomax {
            let z = goal.sample(draws.normal(rows));
            let z_goal_state = goal_states.encode(self.psi(online)).sample(draws.normal(rows)).detach();
            let false_negatives = FalseNegatives::new(goals.row_ids(), goal_states.row_ids());
            // Eq. (4), goal infomax: −I(z; z_{s_g}) ≤ InfoNCE(z, z_{s_g}) − log B.
            let infomax = info_nce(&self.nets.get().goal_critic, z, z_goal_state, &false_negatives);
            losses.push(NamedLoss::of_pairs("goal_infomax", infomax, pairs));
        }
        losses
    }
}

impl GoalMethod for PiGoal {
    fn loss_names(&self) -> &'static [&'static str] {
        match self.variant {
            Variant::NoInfomin => &["td", "state_infomax", "goal_infomax"],
            Variant::NoInfomax => &["td", "state_infomin", "goal_infomin"],
            _ => &["td", "state_infomin", "state_infomax", "goal_infomin", "goal_infomax"],
        }
    }

    /// Algorithm 1, lines 4–9, on one minibatch; lines 1–3 (goal, start, roll-out) are the
    /// training loop's, which stores the trajectories that the minibatch is sampled from.
    fn round_losses(&self, round: &mut Round<'_>) -> RoundLosses {
        let terms = self.terms(round.config.beta);
        // Line 4: temporally adjacent pairs (s_t, s_{t+1}) of the stored trajectories.
        let frames = Inputs::concat(&round.batch.states, &round.batch.next_states);
        // Line 5: ψ via Eq. (3).
        let mut losses = self.state_bottleneck(round.online, &frames, terms, round.draws);
        // Lines 6–8: φ via Eq. (4), once goal states of commanded goals have been reached.
        let pairs = round.draws.goal_state_pairs();
        losses.extend(self.goal_bottleneck(round.online, &pairs, terms, round.draws));
        // Line 9: φ, π and κ by DQN, on z ~ φ(g) (its mean for the "mean" variant).
        let sampling = if self.variant == Variant::Mean { GoalSampling::Mean } else { GoalSampling::Sample };
        let goals = round.batch.goals.clone();
        let (td, q_mean) = td_loss(round, &goals, sampling);
        losses.insert(0, td);
        RoundLosses { losses, q_mean }
    }

    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        Some(&mut self.nets)
    }

    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        Some(&self.nets)
    }

    fn learns_state_encoder_psi(&self) -> bool {
        true
    }

    /// Every variant keeps Eq. (4)'s KL or the sampled z of Eq. (5), or both.
    fn trains_goal_std(&self) -> bool {
        true
    }

    fn pretraining_losses(
        &self,
        online: &QNets,
        frames: &Inputs,
        config: &AgentConfig,
        draws: &mut dyn Draws,
    ) -> Option<Vec<NamedLoss>> {
        Some(self.state_bottleneck(online, frames, self.terms(config.beta), draws))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::methods::tests::{Fixture, trained_by};

    #[test]
    fn eq3_trains_only_psi_and_its_critic() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::Full);
        let frames = Inputs::concat(&fixture.batch.states, &fixture.batch.next_states);
        let losses =
            method.state_bottleneck(&fixture.online, &frames, method.terms(0.01), &mut fixture.draws());
        assert_eq!(trained_by(&fixture.online, &method.nets, losses), ["psi", "state_critic"]);
    }

    /// Eq. (3) on one batch of frames (the s_t, then the s_{t+1}) is the loss of encoding
    /// each half apart: every s_t meets its own successor, also where frames repeat.
    #[test]
    fn eq3_pairs_each_frame_with_its_own_successor() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::Full);
        // One trajectory of five frames: pair i is (frame i, frame i + 1), so frames repeat.
        let trajectory = fixture.frames(5);
        let (states, next) = (&trajectory[..4], &trajectory[1..]);
        let frames = Inputs::concat(&fixture.inputs(states), &fixture.inputs(next));
        assert_eq!(frames.distinct_len(), 5);

        let mut draws = fixture.draws();
        let losses = method.state_bottleneck(&fixture.online, &frames, method.terms(0.01), &mut draws);

        let mut draws = fixture.draws();
        let psi = method.nets.get().state_encoder_psi.as_ref().unwrap();
        let current = fixture.inputs(states).encode(psi);
        let no_repeats = FalseNegatives::new(&[vec![0, 1, 2, 3]], &[vec![0, 1, 2, 3]]);
        let expected = [
            kl_to_standard_normal(&current).mul_scalar(0.01),
            info_nce(
                &method.nets.get().state_critic,
                current.sample(draws.normal(4)),
                fixture.inputs(next).encode(psi).sample(draws.normal(4)),
                &no_repeats,
            ),
        ];
        for (loss, expected) in losses.into_iter().zip(expected) {
            let (ours, theirs) = (loss.value.into_scalar::<f32>(), expected.into_scalar::<f32>());
            assert!((ours - theirs).abs() < 1e-5, "{}: {ours} vs {theirs}", loss.name);
        }
    }

    #[test]
    fn eq4_trains_only_phi_and_its_critic_with_psi_held_fixed() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::Full);
        let pairs = fixture.draws().goal_state_pairs();
        let losses =
            method.goal_bottleneck(&fixture.online, &pairs, method.terms(0.01), &mut fixture.draws());
        assert_eq!(trained_by(&fixture.online, &method.nets, losses), ["phi", "goal_critic"]);
    }

    #[test]
    fn the_round_trains_kappa_by_td_alone_and_psi_by_eq3_alone() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::Full);
        let losses = fixture.round_losses(&method);
        let td: Vec<NamedLoss> = losses.into_iter().filter(|l| l.name == "td").collect();
        assert_eq!(trained_by(&fixture.online, &method.nets, td), ["kappa", "phi", "q"]);
    }

    #[test]
    fn with_a_shared_state_encoder_the_td_loss_trains_psi_in_place_of_kappa() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::SharedStateEncoder);
        assert!(method.nets.get().state_encoder_psi.is_none());
        let frames = Inputs::concat(&fixture.batch.states, &fixture.batch.next_states);
        let eq3 = method.state_bottleneck(&fixture.online, &frames, method.terms(0.01), &mut fixture.draws());
        // ψ is the policy's state encoder ("kappa" in the Q-learner) and Eq. (3) trains it.
        assert_eq!(trained_by(&fixture.online, &method.nets, eq3), ["kappa", "state_critic"]);
    }

    #[test]
    fn the_variants_log_only_the_terms_they_keep() {
        let names = |variant| Fixture::new().pi_goal(variant).loss_names();
        assert_eq!(names(Variant::NoInfomin), ["td", "state_infomax", "goal_infomax"]);
        assert_eq!(names(Variant::NoInfomax), ["td", "state_infomin", "goal_infomin"]);
        assert_eq!(names(Variant::Mean).len(), 5);
    }

    /// The ablation without infomax keeps β·KL(φ(g) ‖ N(0, I)) beside the TD loss under one
    /// Adam, so that β weighs the infomin term against the TD loss. With an Adam of its own
    /// the term would be scale-free: Adam's first step is lr·sign(g) whatever β is.
    #[test]
    fn without_infomax_beta_changes_the_goal_encoders_update() {
        let phi_after_one_round = |beta: f32| {
            let mut agent = crate::methods::tests::filled_agent(crate::Method::PiGoalNoInfomax, beta);
            agent.update();
            crate::methods::tests::parameter(&agent, "nets.goal_encoder_phi.head.weight")
        };
        let (small, large) = (phi_after_one_round(0.01), phi_after_one_round(0.02));
        let moved = small.iter().zip(&large).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(moved > 1e-7, "φ moved the same under β 0.01 and 0.02 (largest difference {moved})");
    }
}
