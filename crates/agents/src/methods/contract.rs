//! The method contract: what a method declares of itself ([`Declaration`], its [`UpdateStep`]s)
//! and what it implements ([`GoalMethod`]: the losses of each step), with the types those
//! losses read and return. The agent runs any method through this contract alone.

use burn::module::Module;
use burn::tensor::{Tensor, TensorData};

use pigoal_envs::EnvSpec;

use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::networks::Init;
use crate::parameters::{OwnNetworks, Trained};
use crate::q_learner::{QNets, Transitions};
use crate::target::Target;

/// What a method declares of itself, in its own file: the agent, the training loop and the
/// reports read this and never a method's name.
#[derive(Debug, PartialEq, Eq)]
pub struct Declaration {
    /// The losses it logs, in the order of metrics.csv's columns ("td" first).
    pub losses: &'static [&'static str],
    /// The update steps of one round, in order.
    pub steps: &'static [UpdateStep],
    /// Whether a loss reaches σ of φ(g): a sampled goal code z ~ φ(g) or a KL on φ(g). Where
    /// none does, σ keeps its initial value and the goal code is φ's mean alone.
    pub trains_goal_std: bool,
    /// Whether the TD loss's gradient reaches φ.
    pub td_trains_goal_encoder: bool,
    /// Whether a step reads (g, s_g) pairs of the goal-state buffer (Eq. (4)).
    pub needs_goal_states: bool,
    /// The step whose losses pre-training ψ runs alone (Eq. (3), section IV-D), if any.
    pub pretrains: Option<usize>,
}

/// One update step of a round: its losses, one backward pass of their sum, one Adam step of
/// what they reach.
#[derive(Debug, PartialEq, Eq)]
pub struct UpdateStep {
    /// The step's name, which the method's file matches on.
    pub name: &'static str,
    /// The losses it sums, by name.
    pub losses: &'static [&'static str],
    /// The networks it trains, for the docs and the tests ("phi", "kappa", "q", and the
    /// method's own networks by their field names).
    pub trains: &'static [&'static str],
}

impl Declaration {
    /// The index of the step named `name`.
    pub fn step(&self, name: &str) -> Option<usize> {
        self.steps.iter().position(|s| s.name == name)
    }
}

/// What a method's constructor may read: the environment's spec, the configuration, the
/// Q-learner's online networks, and the generators of the group's initial weights (on the
/// device of the trained networks).
pub struct BuildContext<'a> {
    pub config: &'a AgentConfig,
    pub spec: Option<&'a EnvSpec>,
    pub online: Option<&'a QNets>,
    pub init: Option<&'a mut Init>,
}

impl BuildContext<'_> {
    /// Builds the method's networks with `build` (spec, online Q-learner, initialisation),
    /// where this context can.
    pub fn networks<M: Module>(
        &mut self,
        build: impl FnOnce(&EnvSpec, &QNets, &mut Init) -> M,
    ) -> Trained<M> {
        match (self.spec, self.online, self.init.as_deref_mut()) {
            (Some(spec), Some(online), Some(init)) => Trained::new(build(spec, online, init)),
            _ => Trained::unbuilt(),
        }
    }
}

/// One method's part of an agent: the networks it adds to DQN and the losses of its steps.
pub trait GoalMethod: Send + Sync {
    /// The losses of `step` (one of its [`Declaration::steps`]) on the minibatch of `round`,
    /// at the parameters as the previous step left them; `None` where the step has nothing
    /// to train on this round (Eq. (4) before any commanded goal has been reached).
    fn step_losses(&self, step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses>;

    /// The networks the method adds to DQN; `None` if it adds none.
    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        None
    }

    /// Read-only view of [`Self::own_networks`], for snapshots and gradients.
    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        None
    }

    /// After `step`'s optimiser step: CURL moves its key encoder towards φ.
    fn after_step(&mut self, _step: &UpdateStep, _online: &QNets) {}

    /// Eq. (3) alone on adjacent frames (`frames`: every s_t, then every s_{t+1}), for
    /// pre-training ψ (section IV-D); `None` for methods without ψ.
    fn pretraining_losses(
        &self,
        _online: &QNets,
        _frames: &Inputs,
        _config: &AgentConfig,
        _draws: &mut dyn Draws,
    ) -> Option<Vec<NamedLoss>> {
        None
    }
}

/// What one step's losses read: the online and target Q-learners, the minibatch, the
/// configuration, and the source of its random draws.
pub struct Round<'a> {
    pub online: &'a QNets,
    pub target: &'a Target,
    pub batch: &'a Transitions,
    pub config: &'a AgentConfig,
    pub draws: &'a mut dyn Draws,
}

/// A step's losses, each seed's mean Q(s, a) of its minibatch [S] where the step has the TD
/// loss, and the seeds it trains (`None`: all).
pub struct StepLosses {
    pub losses: Vec<NamedLoss>,
    pub q_mean: Option<Tensor<1>>,
    /// Where `Some`, a seed marked false gets no optimiser step (its Adam state stays as it
    /// was), as if the step were skipped for it alone.
    pub seeds: Option<Vec<bool>>,
}

impl StepLosses {
    /// Losses that train every seed.
    pub fn new(losses: Vec<NamedLoss>) -> Self {
        Self { losses, q_mean: None, seeds: None }
    }

    /// Losses with the TD loss's mean Q(s, a).
    pub fn with_q_mean(losses: Vec<NamedLoss>, q_mean: Tensor<1>) -> Self {
        Self { losses, q_mean: Some(q_mean), seeds: None }
    }
}

/// The random inputs of a round: the agent's generator and replay memory in training,
/// recorded values in the check against the PyTorch reference. Methods draw in the order in
/// which their losses read, and the reference draws in the same order.
pub trait Draws {
    /// ε ~ N(0, I), [S, `rows`, d_z], for one reparameterised sample per seed.
    fn normal(&mut self, rows: usize) -> Tensor<3>;
    /// As [`Self::normal`], drawn only for the seeds marked in `seeds` (zeros for the others,
    /// whose generators are left as they were).
    fn normal_for(&mut self, rows: usize, seeds: &[bool]) -> Tensor<3>;
    /// A fresh augmented view of the minibatch's goal inputs (section V-B's augmentations).
    fn augmented_goals(&mut self) -> Inputs;
    /// A minibatch of Eq. (4)'s (g, s_g) pairs per seed from its goal-state buffer.
    fn goal_state_pairs(&mut self) -> GoalStatePairs;
}

/// Eq. (4)'s (g, s_g) pairs of every seed: the goal inputs and their goal states.
///
/// A seed has pairs once two of its commanded goals have been reached. Until then it gets
/// stand-in pairs (its minibatch's goals and next states), which draw nothing from its
/// generator. Algorithm 1's Eq. (4) step leaves such a seed out (no noise drawn, no Adam
/// step); `pi-goal-joint` weighs its losses 0 inside the round's one step.
pub struct GoalStatePairs {
    pub goals: Inputs,
    pub goal_states: Inputs,
    /// For each seed, whether its pairs are real.
    pub real: Vec<bool>,
}

impl GoalStatePairs {
    /// Each seed's `loss` [S] where its pairs are real, 0 where they stand in. Weighed
    /// whether or not any pair stands in, so that a seed's graph — and the order in which its
    /// gradients add up — is the same alone as in any group.
    pub fn weigh(&self, loss: Tensor<1>) -> Tensor<1> {
        let weights: Vec<f32> = self.real.iter().map(|&r| f32::from(u8::from(r))).collect();
        let seeds = weights.len();
        loss.clone() * Tensor::from_data(TensorData::new(weights, [seeds]), &loss.device())
    }

    /// Whether any seed has real pairs.
    pub fn any_real(&self) -> bool {
        self.real.iter().any(|&r| r)
    }
}

/// A named loss, one value per seed ([S]); the agent sums a step's, and logs each by name.
pub struct NamedLoss {
    pub name: &'static str,
    pub value: Tensor<1>,
    /// The seeds for which the loss is logged; `None`: all. Eq. (4)'s losses are not logged
    /// for seeds whose pairs stand in.
    pub logged: Option<Vec<bool>>,
}

impl NamedLoss {
    pub fn new(name: &'static str, value: Tensor<1>) -> Self {
        Self { name, value, logged: None }
    }

    /// The sum of `losses` over losses and seeds: what a step's backward pass differentiates.
    pub fn total(losses: &[NamedLoss]) -> Tensor<1> {
        losses.iter().map(|l| l.value.clone()).reduce(|a, b| a + b).expect("a step has losses").sum()
    }

    /// The loss, weighed and logged only for the seeds of `pairs` whose pairs are real.
    pub fn of_pairs(name: &'static str, value: Tensor<1>, pairs: &GoalStatePairs) -> Self {
        Self { name, value: pairs.weigh(value), logged: Some(pairs.real.clone()) }
    }
}
