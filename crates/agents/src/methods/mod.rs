//! The goal-representation methods of section V, one file each. Each file owns what makes its
//! method: the networks it adds to DQN, its [`Declaration`] (the update steps of a round, the
//! losses each computes, what it logs), the losses of each step with the equation numbers on
//! the lines that compute them, and its tests. The shared DQN — κ, φ, the Q-network, the TD
//! loss — is in [`dqn`]; the agent ([`crate::agent`]) acts, stores, samples, runs the declared
//! steps in order and steps their optimisers, and never asks which method it runs.
//!
//! # A round is the method's update steps, in order
//!
//! Each step computes its own losses on the parameters as the previous step left them, takes
//! its own backward pass and its own Adam step. PI-Goal has Algorithm 1's three: Eq. (3) for ψ
//! (line 5), Eq. (4) for φ (line 7, skipped until a commanded goal has been reached), the TD
//! loss for φ, κ and Q (line 9). CURL steps its contrastive loss after the TD step, as CURL's
//! code does; the VAE steps its evidence lower bound apart from the TD step, as RIG does; DQN,
//! RAD and IB have one step. `pi-goal-joint` keeps the first edition's one step over the sum
//! of all of PI-Goal's losses. docs/methods.md tabulates every method's steps with sources.
//!
//! # Adding a method
//!
//! One new file with a [`Declaration`] and a [`GoalMethod`] implementation (its networks and
//! the losses of each declared step), and one line in [`methods!`] below. Nothing else reads
//! a method's name.

pub mod curl;
pub mod dqn;
pub mod ib;
pub mod pi_goal;
pub mod rad;
pub mod vae;

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Gradients, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use pigoal_envs::EnvSpec;

use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::networks::Init;
use crate::snapshot::{NamedTensor, SnapshotError};
use crate::target::Target;
use dqn::{QNets, Transitions};

/// Declares the methods once: the [`Method`] enum, its names, declarations, what each is a
/// variant of, and how each is built.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident = $name:literal, $declaration:expr, variant of $base:expr
        => $build:expr,)+) => {
        /// The methods of section V: PI-Goal, the five baselines and the five variants.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum Method {
            $($(#[$doc])* $variant,)+
        }

        impl Method {
            pub const ALL: &[Method] = &[$(Method::$variant,)+];

            pub fn name(self) -> &'static str {
                match self {
                    $(Method::$variant => $name,)+
                }
            }

            /// What the method declares of itself: its update steps, its losses and what
            /// they reach.
            pub fn declaration(self) -> &'static Declaration {
                match self {
                    $(Method::$variant => &$declaration,)+
                }
            }

            /// The method this one is a variant of (Figs. 3b and 6 vary PI-Goal), if it is one.
            pub fn variant_of(self) -> Option<Method> {
                match self {
                    $(Method::$variant => $base,)+
                }
            }

            /// The method's own part of an agent: its networks and the losses of its steps.
            pub fn build(self, context: &mut BuildContext<'_>) -> Box<dyn GoalMethod> {
                match self {
                    $(Method::$variant => Box::new($build(context)),)+
                }
            }
        }
    };
}

methods! {
    /// PI-Goal as Algorithm 1 states it: Eq. (3) for ψ, then Eq. (4) for φ, then DQN for φ, κ
    /// and Q, three steps a round.
    PiGoal = "pi-goal", pi_goal::ALGORITHM_1, variant of None
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Full),
    /// DQN alone: the goal encoder learns from the TD loss only.
    Dqn = "dqn", dqn::DECLARATION, variant of None => dqn::Dqn::new,
    /// VAE: the goal encoder is a VAE's, trained by its evidence lower bound (RIG).
    Vae = "vae", vae::DECLARATION, variant of None => vae::Vae::new,
    /// RAD: the goal input is augmented in the TD loss.
    Rad = "rad", rad::DECLARATION, variant of None => rad::Rad::new,
    /// CURL: InfoNCE between two augmented views of the goal input, momentum key encoder.
    Curl = "curl", curl::DECLARATION, variant of None => curl::Curl::new,
    /// IB: KL of the goal representation to N(0, I) beside the TD loss.
    Ib = "ib", ib::DECLARATION, variant of None => ib::Ib::new,
    /// PI-Goal with a shared state encoder: the policy uses ψ in place of κ (Fig. 3b).
    PiGoalShared = "pi-goal-shared", pi_goal::ALGORITHM_1, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::SharedStateEncoder),
    /// PI-Goal (mean): the policy takes the mean of φ(g) (Fig. 6).
    PiGoalMean = "pi-goal-mean", pi_goal::ALGORITHM_1, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Mean),
    /// PI-Goal without the infomin terms (β = 0) (Fig. 6).
    PiGoalNoInfomin = "pi-goal-no-infomin", pi_goal::NO_INFOMIN, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomin),
    /// PI-Goal without the infomax terms (no InfoNCE) (Fig. 6).
    PiGoalNoInfomax = "pi-goal-no-infomax", pi_goal::NO_INFOMAX, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomax),
    /// The first edition's PI-Goal: one step a round over the sum of the TD loss, Eq. (3) and
    /// Eq. (4), which Algorithm 1 does not describe.
    PiGoalJoint = "pi-goal-joint", pi_goal::JOINT, variant of Some(Method::PiGoal)
        => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Joint),
}

impl Method {
    /// Parses a method name; the error names the accepted ones.
    pub fn parse(name: &str) -> Result<Self, UnknownMethod> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == name)
            .ok_or_else(|| UnknownMethod { name: name.to_string() })
    }

    /// The names of the losses the method logs, in the order of metrics.csv's columns.
    pub fn loss_names(self) -> &'static [&'static str] {
        self.declaration().losses
    }

    /// Whether the method learns ψ by Eq. (3), which `--pretrain-psi` can pre-train.
    pub fn learns_state_encoder_psi(self) -> bool {
        self.declaration().pretrains.is_some()
    }

    /// Whether any loss of the method reaches σ of φ(g), so that φ(g) is a learned
    /// distribution rather than its mean and an untrained σ (Fig. 4 draws samples only then).
    pub fn trains_goal_std(self) -> bool {
        self.declaration().trains_goal_std
    }
}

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

/// A method name that is none of [`Method::ALL`]; the message lists them.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown method '{name}' (accepted: {})", Method::ALL.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "))]
pub struct UnknownMethod {
    pub name: String,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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
            (Some(spec), Some(online), Some(init)) => Trained(Some(build(spec, online, init))),
            _ => Trained(None),
        }
    }
}

/// One method's part of an agent: the networks it adds to DQN and the losses of its steps.
pub trait GoalMethod: Send {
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

/// A method's own trained networks (one burn module), stepped in place by the steps' Adams
/// and saved by parameter path in snapshots.
pub trait OwnNetworks {
    /// Replaces every trained parameter, in Adam's order, by `step` of its value (flat, without
    /// autodiff, in its own buffer) and of its gradient (flat), taken out of `gradients`: `None`
    /// where the step's losses did not reach it.
    fn step(&mut self, gradients: &mut Gradients, step: &mut ParameterStep<'_>);
    /// Every parameter, named `prefix.path`.
    fn save(&self, prefix: &str, out: &mut Vec<NamedTensor>);
    /// The parameters Adam steps (those of [`Self::parameters`]), named `prefix.path`.
    fn save_trained(&self, prefix: &str, out: &mut Vec<NamedTensor>);
    /// Overwrites every parameter with the tensor named `prefix.path`, which it removes.
    fn load(&mut self, prefix: &str, tensors: &mut HashMap<String, NamedTensor>)
    -> Result<(), SnapshotError>;
    /// Every parameter's gradient in `gradients`, named `prefix.path` (zeros where none).
    fn gradients(&self, prefix: &str, gradients: &mut Gradients, out: &mut Vec<NamedTensor>);
}

/// A burn module held so that the optimiser can update it in place. Empty only where a
/// [`BuildContext`] has no spec or networks, which never trains.
pub struct Trained<M>(Option<M>);

impl<M: Module> Trained<M> {
    pub fn new(module: M) -> Self {
        Self(Some(module))
    }

    pub fn get(&self) -> &M {
        self.0.as_ref().expect("the networks are built and back after each step")
    }

    /// Replaces the module by `f` of it (a momentum update, a load).
    pub fn map(&mut self, f: impl FnOnce(M) -> M) {
        let module = self.0.take().expect("the networks are built and back after each step");
        self.0 = Some(f(module));
    }
}

impl<M: Module> OwnNetworks for Trained<M> {
    fn step(&mut self, gradients: &mut Gradients, step: &mut ParameterStep<'_>) {
        self.map(|module| module.map(&mut StepEach { gradients, step }));
    }

    fn save(&self, prefix: &str, out: &mut Vec<NamedTensor>) {
        self.get().visit(&mut Collect {
            path: vec![prefix.to_string()],
            out,
            gradients: None,
            trained_only: false,
        });
    }

    fn save_trained(&self, prefix: &str, out: &mut Vec<NamedTensor>) {
        self.get().visit(&mut Collect {
            path: vec![prefix.to_string()],
            out,
            gradients: None,
            trained_only: true,
        });
    }

    fn load(
        &mut self,
        prefix: &str,
        tensors: &mut HashMap<String, NamedTensor>,
    ) -> Result<(), SnapshotError> {
        let mut error = None;
        self.map(|module| {
            let mut mapper = Load { path: vec![prefix.to_string()], tensors, error: None };
            let module = module.map(&mut mapper);
            error = mapper.error;
            module
        });
        error.map_or(Ok(()), |e| Err(SnapshotError(e)))
    }

    fn gradients(&self, prefix: &str, gradients: &mut Gradients, out: &mut Vec<NamedTensor>) {
        let grads = GradientsParams::from_module(gradients, self.get());
        let mut collect =
            Collect { path: vec![prefix.to_string()], out, gradients: Some(&grads), trained_only: false };
        self.get().visit(&mut collect);
    }
}

/// What an optimiser does to one trained parameter: its new value (flat) from its value and
/// gradient (flat, `None` where the step's losses did not reach it).
pub type ParameterStep<'a> = dyn FnMut(Tensor<1>, Option<Tensor<1>>) -> Tensor<1> + 'a;

/// Replaces every trained parameter (one that requires a gradient: not CURL's key encoder) by
/// its step. The value is taken out of the module, not cloned, so that where nothing else holds
/// its buffer the step writes it in place.
struct StepEach<'a, 'b> {
    gradients: &'a mut Gradients,
    step: &'a mut ParameterStep<'b>,
}

impl ModuleMapper for StepEach<'_, '_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if !param.val().is_require_grad() {
            return param;
        }
        let (id, value, mapper) = param.consume();
        let shape = value.shape();
        let length = shape.num_elements();
        let gradient = value.grad_remove(self.gradients).map(|g| g.reshape([length]));
        let stepped = (self.step)(value.inner().reshape([length]), gradient);
        Param::from_mapped_value(id, Tensor::from_inner(stepped.reshape(shape)).require_grad(), mapper)
    }
}

/// Collects parameters (or, given `gradients`, their gradients) by path.
struct Collect<'a> {
    path: Vec<String>,
    out: &'a mut Vec<NamedTensor>,
    gradients: Option<&'a GradientsParams>,
    /// Only the parameters that require a gradient.
    trained_only: bool,
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        if self.trained_only && !value.is_require_grad() {
            return;
        }
        let shape = value.dims().to_vec();
        let values = match self.gradients {
            None => value.into_data(),
            Some(gradients) => match gradients.get::<D>(param.id) {
                Some(gradient) => gradient.into_data(),
                None => value.zeros_like().into_data(),
            },
        };
        self.out.push(NamedTensor {
            name: self.path.join("."),
            shape,
            values: values.try_to_vec::<f32>().expect("parameters are f32"),
        });
    }
}

/// Replaces each parameter by the saved tensor of the same path.
struct Load<'a> {
    path: Vec<String>,
    tensors: &'a mut HashMap<String, NamedTensor>,
    error: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let name = self.path.join(".");
        let expected = param.lazy_shape().to_vec();
        match self.tensors.remove(&name) {
            Some(saved) if saved.shape == expected => {
                let device = param.lazy_device();
                let tensor = Tensor::from_data(TensorData::new(saved.values, saved.shape), &device);
                let id = param.id;
                param.transform_for_load(tensor, id)
            }
            found => {
                if self.error.is_none() {
                    self.error = Some(match found {
                        Some(saved) => format!(
                            "parameter '{name}' has shape {:?} in the snapshot, {expected:?} in this agent",
                            saved.shape
                        ),
                        None => format!("the snapshot lacks parameter '{name}'"),
                    });
                }
                param
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use burn::tensor::{Device, Int};
    use pigoal_envs::{EpisodeRng, GoalForm, GoalInput, ImageShape};
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    use super::*;
    use crate::agent::{Agent, UpdateStats};

    const BATCH: usize = 8;
    const D_Z: usize = 8;
    const SIDE: usize = 36;

    fn pixels(seed: usize) -> Vec<f32> {
        (0..SIDE * SIDE).map(|i| ((i * 7919 + seed * 104_729) % 256) as f32 / 255.0).collect()
    }

    /// Networks and a minibatch of image observations and image goals in which goals repeat,
    /// for the methods' tests.
    pub struct Fixture {
        pub spec: EnvSpec,
        pub config: AgentConfig,
        pub device: Device,
        init: std::cell::RefCell<Init>,
        pub online: QNets,
        pub target: Target,
        pub batch: Transitions,
        goal_values: Vec<f32>,
    }

    impl Fixture {
        /// Three goals, repeated over a minibatch of eight.
        pub fn new() -> Self {
            Self::with_goals(&[0, 1, 2, 0, 1, 2, 0, 0])
        }

        /// One goal for the whole minibatch.
        pub fn one_goal() -> Self {
            Self::with_goals(&[0; BATCH])
        }

        fn with_goals(goal_ids: &[usize; BATCH]) -> Self {
            let shape = ImageShape::new(SIDE, SIDE);
            let spec =
                EnvSpec { observation: shape, goal: GoalForm::Image(shape), num_actions: 6, max_steps: 10 };
            let config = AgentConfig { latent_dim: D_Z, batch_size: BATCH, ..AgentConfig::default() };
            let device = Device::flex().autodiff();
            let mut init = Init::new(&[0], &device);
            let online = QNets::new(&spec, D_Z, &mut init);
            let target = Target::new(online.valid(), BATCH);
            let goal_values: Vec<f32> = goal_ids.iter().flat_map(|&g| pixels(1000 + g)).collect();
            let states: Vec<f32> = (0..BATCH).flat_map(pixels).collect();
            let next_states: Vec<f32> = (1..=BATCH).flat_map(pixels).collect();
            let cols = shape.len();
            let vector = |values: Vec<f32>| Tensor::from_data(TensorData::new(values, [1, BATCH]), &device);
            let rewards = vector((0..BATCH).map(|i| if i % 4 == 0 { 1.0 } else { 0.0 }).collect());
            let batch = Transitions {
                states: Inputs::new(&states, cols, 1, &device),
                next_states: Inputs::new(&next_states, cols, 1, &device),
                goals: Inputs::new(&goal_values, cols, 1, &device),
                actions: Tensor::<3, Int>::from_data(
                    TensorData::new((0..BATCH as i64).map(|a| a % 6).collect::<Vec<_>>(), [1, BATCH, 1]),
                    &device,
                ),
                terminal: rewards.clone(),
                rewards,
            };
            let init = std::cell::RefCell::new(init);
            Self { spec, config, device, init, online, target, batch, goal_values }
        }

        fn build<M>(&self, build: impl FnOnce(&mut BuildContext<'_>) -> M) -> M {
            let mut init = self.init.borrow_mut();
            let mut context = BuildContext {
                config: &self.config,
                spec: Some(&self.spec),
                online: Some(&self.online),
                init: Some(&mut init),
            };
            build(&mut context)
        }

        pub fn pi_goal(&self, variant: pi_goal::Variant) -> pi_goal::PiGoal {
            self.build(|context| pi_goal::PiGoal::new(context, variant))
        }

        pub fn curl(&self) -> curl::Curl {
            self.build(curl::Curl::new)
        }

        /// A fixed source of noise and views; Eq. (4)'s pairs are the minibatch's goals with
        /// its next states as their goal states.
        pub fn draws(&self) -> FixtureDraws<'_> {
            FixtureDraws { fixture: self, rng: EpisodeRng::seed_from_u64(7) }
        }

        /// `count` distinct frames.
        pub fn frames(&self, count: usize) -> Vec<Vec<f32>> {
            (0..count).map(|i| pixels(500 + i)).collect()
        }

        pub fn inputs(&self, rows: &[Vec<f32>]) -> Inputs {
            Inputs::new(&rows.concat(), self.spec.observation.len(), 1, &self.device)
        }

        /// The losses of `method`'s step named `step`, at the fixture's initial parameters.
        pub fn step_losses(&self, method: Method, built: &dyn GoalMethod, step: &str) -> Vec<NamedLoss> {
            let declaration = method.declaration();
            let step = &declaration.steps[declaration.step(step).expect("a declared step")];
            let mut draws = self.draws();
            let mut round = Round {
                online: &self.online,
                target: &self.target,
                batch: &self.batch,
                config: &self.config,
                draws: &mut draws,
            };
            built.step_losses(step, &mut round).expect("the fixture's pairs are real").losses
        }
    }

    pub struct FixtureDraws<'a> {
        fixture: &'a Fixture,
        rng: EpisodeRng,
    }

    impl Draws for FixtureDraws<'_> {
        fn normal(&mut self, rows: usize) -> Tensor<3> {
            let values: Vec<f32> = (0..rows * D_Z).map(|_| self.rng.sample(StandardNormal)).collect();
            Tensor::from_data(TensorData::new(values, [1, rows, D_Z]), &self.fixture.device)
        }

        fn normal_for(&mut self, rows: usize, seeds: &[bool]) -> Tensor<3> {
            assert_eq!(seeds, [true]);
            self.normal(rows)
        }

        fn augmented_goals(&mut self) -> Inputs {
            let f = self.fixture;
            let view = crate::augment::augment(&f.goal_values, f.spec.goal, 4, (0.6, 1.4), &mut self.rng);
            Inputs::new(&view, f.spec.goal.len(), 1, &f.device)
        }

        fn goal_state_pairs(&mut self) -> GoalStatePairs {
            GoalStatePairs {
                goals: self.fixture.batch.goals.clone(),
                goal_states: self.fixture.batch.next_states.clone(),
                real: vec![true],
            }
        }
    }

    /// Which networks get a gradient from the sum of `losses`: "kappa", "phi" and "q" of the
    /// Q-learner, and the method's own networks by their field names ("psi" for ψ).
    pub fn trained_by<M: Module>(online: &QNets, own: &Trained<M>, losses: Vec<NamedLoss>) -> Vec<String> {
        let mut gradients = NamedLoss::total(&losses).backward();
        let mut named = Vec::new();
        Trained::new(online.clone()).gradients("q", &mut gradients, &mut named);
        own.gradients("m", &mut gradients, &mut named);
        let mut trained: Vec<String> = Vec::new();
        for tensor in named.into_iter().filter(|t| t.values.iter().any(|&v| v != 0.0)) {
            let field = tensor.name.split('.').nth(1).expect("a path").to_string();
            let field = match field.as_str() {
                "state_encoder" => "kappa".to_string(),
                "goal_encoder_phi" => "phi".to_string(),
                "q_network" => "q".to_string(),
                "state_encoder_psi" => "psi".to_string(),
                _ => field,
            };
            if !trained.contains(&field) {
                trained.push(field);
            }
        }
        trained
    }

    /// An agent of `method` with β = `beta`, its replay memory holding trajectories that
    /// reached their goals, ready for [`Agent::update`].
    pub fn filled_agent(method: Method, beta: f32) -> Agent {
        group_agent(method, beta, &[3])
    }

    /// A group of `seeds`; the replay memory of seed 3 holds what [`filled_agent`]'s does, the
    /// others' hold other frames, with fewer goals and more distinct frames.
    pub fn group_agent(method: Method, beta: f32, seeds: &[u64]) -> Agent {
        agent_with_episodes(method, beta, seeds, true)
    }

    /// [`group_agent`]'s, with episodes that reach their goals or, where `reach` is false,
    /// end at the same steps by truncation, leaving the goal-state buffer empty.
    pub fn agent_with_episodes(method: Method, beta: f32, seeds: &[u64], reach: bool) -> Agent {
        let shape = ImageShape::new(SIDE, SIDE);
        let spec =
            EnvSpec { observation: shape, goal: GoalForm::Image(shape), num_actions: 6, max_steps: 10 };
        let config = AgentConfig { beta, batch_size: BATCH, num_envs: 1, ..AgentConfig::default() };
        let mut agent = Agent::new(method, config, spec, Device::flex(), seeds, 1000).unwrap();
        let frame = |seed: usize| -> Vec<u8> { pixels(seed).iter().map(|&p| (p * 255.0) as u8).collect() };
        for (seed, state) in seeds.iter().zip(&mut agent.seeds) {
            let (frames, goals, length) =
                if *seed == 3 { (0, 3, 4) } else { (5000 + *seed as usize * 100, 2, 7) };
            for episode in 0..6 {
                let goal = frame(2000 + frames + episode % goals);
                state.replay.start_episode(0, &frame(frames + episode * 10), GoalInput::Image(&goal));
                for step in 1..=length {
                    let done = step == length;
                    state.replay.record_step(
                        0,
                        step % 6,
                        &frame(frames + episode * 10 + step),
                        done && reach,
                        done,
                    );
                }
            }
        }
        agent
    }

    /// The value of the parameter `name` of the agent, from its snapshot.
    pub fn parameter(agent: &Agent, name: &str) -> Vec<f32> {
        agent
            .snapshot(0)
            .tensors
            .into_iter()
            .find(|t| t.name == name)
            .expect("a parameter of that name")
            .values
    }

    #[test]
    fn method_names_round_trip_and_unknown_ones_list_the_accepted() {
        for &method in Method::ALL {
            assert_eq!(Method::parse(method.name()), Ok(method));
        }
        let error = Method::parse("sac").unwrap_err().to_string();
        assert!(
            error.starts_with(
                "unknown method 'sac' (accepted: pi-goal, dqn, vae, rad, curl, ib, pi-goal-shared"
            ),
            "{error}"
        );
    }

    /// Seed 3 trained beside seeds 5 and 7 — whose minibatches have more distinct frames and
    /// fewer distinct goals — logs the same losses and ends with the same parameters and Adam
    /// state as seed 3 trained alone, bit for bit, for every method.
    #[test]
    fn a_seed_in_a_group_trains_as_it_trains_alone() {
        for &method in Method::ALL {
            let (mut alone, mut group) =
                (group_agent(method, 0.01, &[3]), group_agent(method, 0.01, &[5, 3, 7]));
            for round in 0..3 {
                let (alone_stats, group_stats) = (alone.update(), group.update());
                assert_eq!(alone_stats[0], group_stats[1], "{method}, round {round}");
            }
            let (a, g) = (alone.snapshot(0), group.snapshot(1));
            for (a, g) in a.tensors.iter().zip(&g.tensors) {
                assert_eq!(a.name, g.name);
                let bits = |t: &NamedTensor| t.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert!(bits(a) == bits(g), "{method}: {} differs", a.name);
            }
            assert_eq!(a.state, g.state, "{method}: the generator, replay or counters differ");
        }
    }

    /// Every method's round runs on a filled replay memory, logs the losses it names, in
    /// order, and steps every network once.
    #[test]
    fn every_method_logs_the_losses_it_names() {
        for &method in Method::ALL {
            let mut agent = filled_agent(method, 0.01);
            let [stats] = <[UpdateStats; 1]>::try_from(agent.update()).expect("one seed");
            let names: Vec<&str> = stats.losses.iter().map(|(name, _)| *name).collect();
            assert_eq!(names, method.loss_names(), "{method}");
            assert!(stats.losses.iter().all(|(_, v)| v.is_finite()), "{method}: {:?}", stats.losses);
        }
    }

    /// `trains_goal_std` says what the round does: φ's σ half of its output layer gets a
    /// gradient exactly in the methods that declare that they train it (PI-Goal, its variants,
    /// VAE, IB).
    #[test]
    fn the_goal_std_gets_a_gradient_exactly_where_the_method_says_it_trains_it() {
        use crate::numerics::{Case, CaseGoal};
        let trained: Vec<&str> =
            Method::ALL.iter().filter(|m| m.trains_goal_std()).map(|m| m.name()).collect();
        assert_eq!(
            trained,
            [
                "pi-goal",
                "vae",
                "ib",
                "pi-goal-shared",
                "pi-goal-mean",
                "pi-goal-no-infomin",
                "pi-goal-no-infomax",
                "pi-goal-joint"
            ]
        );
        for &method in Method::ALL {
            let (_, _, steps) = Case::new(method, CaseGoal::Vector).run();
            let reached = steps.iter().any(|step| {
                let bias = step
                    .gradients
                    .iter()
                    .find(|g| g.name == "nets.goal_encoder_phi.head.bias")
                    .expect("φ's head");
                bias.values[bias.values.len() / 2..].iter().any(|g| *g != 0.0)
            });
            assert_eq!(reached, method.trains_goal_std(), "{method}");
        }
    }

    /// Each declared step trains what it declares, and the TD loss reaches φ exactly where the
    /// method says so: the docs' table of steps is read from these declarations.
    #[test]
    fn every_step_trains_the_networks_it_declares() {
        use crate::numerics::{Case, CaseGoal};
        for &method in Method::ALL {
            let declaration = method.declaration();
            let (_, _, steps) = Case::new(method, CaseGoal::Image).run();
            assert_eq!(steps.len(), declaration.steps.len(), "{method}");
            for (outcome, step) in steps.iter().zip(declaration.steps) {
                let mut trained: Vec<String> = Vec::new();
                for gradient in outcome.gradients.iter().filter(|g| g.values.iter().any(|&v| v != 0.0)) {
                    let field = gradient.name.split('.').nth(1).expect("a path");
                    let field = match field {
                        "state_encoder" if method == Method::PiGoalShared => "psi",
                        "state_encoder" => "kappa",
                        "goal_encoder_phi" => "phi",
                        "q_network" => "q",
                        "state_encoder_psi" => "psi",
                        other => other,
                    };
                    if !trained.iter().any(|t| t == field) {
                        trained.push(field.to_string());
                    }
                }
                let mut declared: Vec<&str> = step.trains.to_vec();
                if method == Method::PiGoalShared {
                    // The policy's state encoder is ψ: the TD loss trains it as κ.
                    declared = declared.iter().map(|&t| if t == "kappa" { "psi" } else { t }).collect();
                    declared.dedup();
                }
                trained.sort();
                declared.sort();
                declared.dedup();
                assert_eq!(trained, declared, "{method}, step {}", step.name);
                let losses: Vec<&str> = outcome.losses.iter().map(|(name, _)| *name).collect();
                assert_eq!(losses, step.losses, "{method}, step {}", step.name);
            }
            let td = declaration.steps.iter().position(|s| s.losses.contains(&"td")).expect("a TD step");
            assert_eq!(
                declaration.steps[td].trains.contains(&"phi"),
                declaration.td_trains_goal_encoder,
                "{method}"
            );
            let mut logged: Vec<&str> =
                declaration.steps.iter().flat_map(|s| s.losses.iter().copied()).collect();
            let mut columns = declaration.losses.to_vec();
            logged.sort();
            columns.sort();
            assert_eq!(logged, columns, "{method}: every step's losses are logged, once");
        }
    }

    /// Algorithm 1: each step sees the parameters as the step before left them. ψ after a
    /// round of `pi-goal` differs from ψ after `pi-goal-joint`'s one step, and Eq. (4)'s
    /// losses are computed on a φ that Eq. (3)'s step did not move (it trains ψ alone), while
    /// the TD loss is computed on the φ that Eq. (4)'s step moved.
    #[test]
    fn algorithm_1_takes_three_steps_each_at_the_parameters_the_one_before_left() {
        let mut agent = filled_agent(Method::PiGoal, 0.01);
        let declaration = Method::PiGoal.declaration();
        assert_eq!(declaration.steps.iter().map(|s| s.name).collect::<Vec<_>>(), ["eq3", "eq4", "td"]);
        let phi_before = parameter(&agent, "nets.goal_encoder_phi.head.weight");
        let stats = agent.update();
        let names: Vec<&str> = stats[0].losses.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, Method::PiGoal.loss_names());
        // Three Adams, one step each; φ is stepped by Eq. (4)'s and by the TD step's.
        let steps: Vec<usize> = agent.optimizers.iter().map(|a| a.state().unwrap().steps.len()).collect();
        assert_eq!(steps.len(), 3);
        let phi_after = parameter(&agent, "nets.goal_encoder_phi.head.weight");
        assert_ne!(phi_before, phi_after);
        let mut joint = filled_agent(Method::PiGoalJoint, 0.01);
        joint.update();
        assert_eq!(joint.optimizers.len(), 1);
        assert_ne!(parameter(&joint, "nets.goal_encoder_phi.head.weight"), phi_after);
    }

    /// Until a commanded goal has been reached Eq. (4)'s step is skipped: its losses are
    /// absent, not NaN, and φ's critic keeps its initial weights and an empty Adam state.
    #[test]
    fn before_any_goal_is_reached_the_eq4_step_is_skipped() {
        let mut agent = agent_with_episodes(Method::PiGoal, 0.01, &[3], false);
        let critic = parameter(&agent, "method.goal_critic.weight");
        let stats = agent.update();
        let names: Vec<&str> = stats[0].losses.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["td", "state_infomin", "state_infomax"]);
        assert_eq!(parameter(&agent, "method.goal_critic.weight"), critic);
        assert!(agent.optimizers[1].state().is_none(), "Eq. (4)'s Adam has not stepped");
    }

    /// A toy eleventh method with a schedule of its own: a file's worth of declaration and
    /// losses, built as the table builds the others', runs through the agent's steps.
    #[test]
    fn a_new_method_with_a_schedule_of_its_own_needs_only_its_declaration_and_losses() {
        /// Two TD steps a round: the second at the parameters the first left.
        const TWICE: Declaration = Declaration {
            losses: &["td"],
            steps: &[
                UpdateStep { name: "first", losses: &["td"], trains: &["kappa", "phi", "q"] },
                UpdateStep { name: "second", losses: &["td"], trains: &["kappa", "phi", "q"] },
            ],
            trains_goal_std: false,
            td_trains_goal_encoder: true,
            needs_goal_states: false,
            pretrains: None,
        };
        struct Twice;
        impl GoalMethod for Twice {
            fn step_losses(&self, _step: &UpdateStep, round: &mut Round<'_>) -> Option<StepLosses> {
                let goals = round.batch.goals.clone();
                let (td, q_mean) = dqn::td_loss(round, &goals, dqn::GoalSampling::Mean);
                Some(StepLosses::with_q_mean(vec![td], q_mean))
            }
        }
        let fixture = Fixture::new();
        let method = Twice;
        let mut online = Trained::new(fixture.online.clone());
        let mut optimizers: Vec<crate::optimizer::Adam> =
            (0..2).map(|_| crate::optimizer::Adam::new(&fixture.config, 1)).collect();
        let mut td = Vec::new();
        let mut built: Box<dyn GoalMethod> = Box::new(method);
        for (index, step) in TWICE.steps.iter().enumerate() {
            let mut draws = fixture.draws();
            let mut round = Round {
                online: online.get(),
                target: &fixture.target,
                batch: &fixture.batch,
                config: &fixture.config,
                draws: &mut draws,
            };
            let losses = built.step_losses(step, &mut round).unwrap().losses;
            td.push(losses[0].value.clone().into_scalar::<f32>());
            let mut gradients = NamedLoss::total(&losses).backward();
            crate::agent::adam_step(
                &mut optimizers[index],
                3e-4,
                &mut online,
                built.as_mut(),
                &mut gradients,
                None,
            );
        }
        assert_ne!(td[0], td[1], "the second step saw the parameters the first left");
    }
}
