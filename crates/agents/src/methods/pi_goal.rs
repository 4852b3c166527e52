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
//! A round is Algorithm 1's three steps, in its order, each with its own backward pass and
//! Adam step on the parameters as the step before left them: Eq. (3) on ψ and its critic
//! (line 5); Eq. (4) on φ and its critic (line 7), only for seeds that have reached a
//! commanded goal (line 6); the TD loss on φ, κ and Q (line 9). So PI-SAC orders its own
//! (google-research/pisac, `train_pisac.py`: the critic's step, then the predictive-information
//! loss with its own optimiser), with the critic's gradient reaching the encoder.
//! `pi-goal-joint` is the first edition's variant: one step over the sum of all five losses.
//!
//! Within its own step a term has no other loss to be weighed against: β weighs KL against
//! the InfoNCE of the same equation, as the paper's β = 0.01 (PI-SAC's `ceb_beta`). Without
//! the infomax terms (`pi-goal-no-infomax`), each bottleneck step is β·KL alone, which Adam
//! makes scale-free: β no longer matters there, and φ and ψ are pulled to the prior at the
//! learning rate. That is what Algorithm 1 without its infomax term is.
//!
//! Each InfoNCE masks its false negatives: candidates whose anchor or positive input equals
//! the anchor's own ([`crate::losses::FalseNegatives`]).

use burn::module::Module;
use burn::tensor::Tensor;

use super::contract::{
    BuildContext, Declaration, Draws, GoalMethod, GoalStatePairs, NamedLoss, Round, StepLosses, UpdateStep,
};
use super::dqn::{GoalSampling, td_loss};
use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::losses::{FalseNegatives, info_nce, kl_to_standard_normal};
use crate::networks::{BilinearCritic, GaussianEncoder};
use crate::parameters::{OwnNetworks, Trained};
use crate::q_learner::QNets;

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
    /// The first edition's one step over the sum of all five losses (`pi-goal-joint`).
    Joint,
}

const TD: UpdateStep = UpdateStep { name: "td", losses: &["td"], trains: &["kappa", "phi", "q"] };
const ALL_LOSSES: &[&str] = &["td", "state_infomin", "state_infomax", "goal_infomin", "goal_infomax"];

/// Algorithm 1: Eq. (3), Eq. (4), then the TD loss (`pi-goal`, `-shared`, `-mean`).
pub const ALGORITHM_1: Declaration = Declaration {
    losses: ALL_LOSSES,
    steps: &[
        UpdateStep {
            name: "eq3",
            losses: &["state_infomin", "state_infomax"],
            trains: &["psi", "state_critic"],
        },
        UpdateStep {
            name: "eq4",
            losses: &["goal_infomin", "goal_infomax"],
            trains: &["phi", "goal_critic"],
        },
        TD,
    ],
    trains_goal_std: true,
    td_trains_goal_encoder: true,
    needs_goal_states: true,
    pretrains: Some(0),
};

/// Algorithm 1 without the KL terms.
pub const NO_INFOMIN: Declaration = Declaration {
    losses: &["td", "state_infomax", "goal_infomax"],
    steps: &[
        UpdateStep { name: "eq3", losses: &["state_infomax"], trains: &["psi", "state_critic"] },
        UpdateStep { name: "eq4", losses: &["goal_infomax"], trains: &["phi", "goal_critic"] },
        TD,
    ],
    ..ALGORITHM_1
};

/// Algorithm 1 without the InfoNCE terms: each bottleneck step is β·KL alone.
pub const NO_INFOMAX: Declaration = Declaration {
    losses: &["td", "state_infomin", "goal_infomin"],
    steps: &[
        UpdateStep { name: "eq3", losses: &["state_infomin"], trains: &["psi"] },
        UpdateStep { name: "eq4", losses: &["goal_infomin"], trains: &["phi"] },
        TD,
    ],
    ..ALGORITHM_1
};

/// The first edition's update: one step over the sum of the TD loss, Eq. (3) and Eq. (4).
pub const JOINT: Declaration = Declaration {
    steps: &[UpdateStep {
        name: "joint",
        losses: ALL_LOSSES,
        trains: &["kappa", "phi", "q", "psi", "state_critic", "goal_critic"],
    }],
    ..ALGORITHM_1
};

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
                .then(|| GaussianEncoder::new(spec.observation, d_z, init)),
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

    /// Eq. (4) on the pairs (g, s_g): trains φ and its critic; ψ(s_g) is held fixed. Its
    /// noise is drawn for the seeds with real pairs alone, except in the joint variant, which
    /// draws it for every seed, as the first edition did.
    fn goal_bottleneck(
        &self,
        online: &QNets,
        pairs: &GoalStatePairs,
        terms: Terms,
        draws: &mut dyn Draws,
    ) -> Vec<NamedLoss> {
        let noise = |draws: &mut dyn Draws, rows: usize| -> Tensor<3> {
            if self.variant == Variant::Joint {
                draws.normal(rows)
            } else {
                draws.normal_for(rows, &pairs.real)
            }
        };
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
            let z = goal.sample(noise(draws, rows));
            // Outside the autodiff graph: ψ(s_g) is held fixed.
            let z_goal_state = goal_states.encode(&self.psi(online).valid()).sample(noise(draws, rows));
            let false_negatives = FalseNegatives::new(goals.row_ids(), goal_states.row_ids());
            // Eq. (4), goal infomax: −I(z; z_{s_g}) ≤ InfoNCE(z, z_{s_g}) − log B.
            let infomax = info_nce(&self.nets.get().goal_critic, z, z_goal_state, &false_negatives);
            losses.push(NamedLoss::of_pairs("goal_infomax", infomax, pairs));
        }
        losses
    }
}

impl PiGoal {
    /// The first edition's round, one step: Algorithm 1's lines 4–9 as one objective, at the
    /// parameters of the round's start.
    fn joint_losses(&self, round: &mut Round<'_>) -> StepLosses {
        let terms = self.terms(round.config.beta);
        let frames = Inputs::concat(&round.batch.states, &round.batch.next_states);
        let mut losses = self.state_bottleneck(round.online, &frames, terms, round.draws);
        let pairs = round.draws.goal_state_pairs();
        losses.extend(self.goal_bottleneck(round.online, &pairs, terms, round.draws));
        let goals = round.batch.goals.clone();
        let (td, q_mean) = td_loss(round, &goals, GoalSampling::Sample);
        losses.insert(0, td);
        StepLosses::with_q_mean(losses, q_mean)
    }
}

impl GoalMethod for PiGoal {
    /// Algorithm 1, lines 4–9, one step at a time on one minibatch; lines 1–3 (goal, start,
    /// roll-out) are the training loop's, which stores the trajectories that the minibatch is
    /// sampled from.
    fn step_losses(&self, step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
        let terms = self.terms(round.config.beta);
        match step.name {
            "joint" => Some(self.joint_losses(round)),
            "eq3" => {
                // Line 4: temporally adjacent pairs (s_t, s_{t+1}) of the stored trajectories.
                let frames = Inputs::concat(&round.batch.states, &round.batch.next_states);
                // Line 5: ψ via Eq. (3).
                Some(StepLosses::new(self.state_bottleneck(round.online, &frames, terms, round.draws)))
            }
            "eq4" => {
                // Lines 6–8: φ via Eq. (4), for the seeds whose commanded goals have been reached.
                let pairs = round.draws.goal_state_pairs();
                if !pairs.any_real() {
                    return None;
                }
                let losses = self.goal_bottleneck(round.online, &pairs, terms, round.draws);
                Some(StepLosses { losses, q_mean: None, seeds: Some(pairs.real) })
            }
            _ => {
                // Line 9: φ, π and κ by DQN, on z ~ φ(g) (its mean for the "mean" variant).
                let sampling =
                    if self.variant == Variant::Mean { GoalSampling::Mean } else { GoalSampling::Sample };
                let goals = round.batch.goals.clone();
                let (td, q_mean) = td_loss(round, &goals, sampling);
                Some(StepLosses::with_q_mean(vec![td], q_mean))
            }
        }
    }

    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        Some(&mut self.nets)
    }

    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        Some(&self.nets)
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
    fn the_td_step_trains_kappa_phi_and_q_alone() {
        let fixture = Fixture::new();
        let method = fixture.pi_goal(Variant::Full);
        let td = fixture.step_losses(crate::Method::PiGoal, &method, "td");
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
        assert_eq!(NO_INFOMIN.losses, ["td", "state_infomax", "goal_infomax"]);
        assert_eq!(NO_INFOMAX.losses, ["td", "state_infomin", "goal_infomin"]);
        assert_eq!(ALGORITHM_1.losses.len(), 5);
        assert_eq!(JOINT.losses, ALGORITHM_1.losses);
    }

    /// Without infomax, Algorithm 1's Eq. (4) step is β·KL(φ(g) ‖ N(0, I)) alone under an
    /// Adam of its own, which is scale-free: Adam's step is lr·m/√v whatever β is, so φ after
    /// two rounds is the same under β 0.01 and 0.02 but where a gradient is as small as Adam's
    /// ε. Under `shared` optimisers the TD step's moments mix in, and β matters.
    #[test]
    fn without_infomax_beta_is_scale_free_under_per_step_adams() {
        use crate::config::StepOptimizers;
        let phi_after_one_round = |beta: f32, optimizers: StepOptimizers| {
            let mut agent = crate::methods::tests::filled_agent(crate::Method::PiGoalNoInfomax, beta);
            agent.config.step_optimizers = optimizers;
            agent.optimizers =
                (0..optimizers.count(3)).map(|_| crate::optimizer::Adam::new(&agent.config, 1)).collect();
            agent.update();
            agent.update();
            crate::methods::tests::parameter(&agent, "nets.goal_encoder_phi.head.weight")
        };
        // The mean difference: where a gradient is as small as ε (1e-8) ε decides, not β.
        let mean_difference = |optimizers| {
            let (small, large) =
                (phi_after_one_round(0.01, optimizers), phi_after_one_round(0.02, optimizers));
            small.iter().zip(&large).map(|(a, b)| (a - b).abs()).sum::<f32>() / small.len() as f32
        };
        let per_step = mean_difference(StepOptimizers::PerStep);
        let shared = mean_difference(StepOptimizers::Shared);
        eprintln!("mean |Δφ| between β 0.01 and 0.02: per-step {per_step:e}, shared {shared:e}");
        assert!(per_step * 10.0 < shared, "per-step {per_step:e}, shared {shared:e}");
    }
}
