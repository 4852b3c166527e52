//! The goal-representation methods of section V, one file each. Each file owns what makes its
//! method: the networks it adds to DQN, the losses of its round of updates (with the equation
//! numbers on the lines that compute them), its loss names and its tests. The shared DQN —
//! κ, φ, the Q-network, the TD loss — is in [`dqn`]; the agent ([`crate::agent`]) acts,
//! stores, samples and steps the optimiser, and never asks which method it runs.
//!
//! Adding a method is one new file with a [`GoalMethod`] implementation and one line in
//! [`methods!`] below.
//!
//! # One backward pass and one Adam step per round, for every method
//!
//! A round sums all of a method's losses, takes one backward pass and one Adam step (each
//! parameter tensor's gradient clipped to `max_grad_norm`). Adam normalises each parameter by
//! its own gradient statistics, so losses that train disjoint networks (Eq. (3) on ψ, the
//! critics) are stepped exactly as by separate Adams; where losses share a network (φ under
//! the TD loss and an auxiliary loss), the sum makes every coefficient a real weight:
//! - a loss that would stand alone in its own Adam is scale-free: `pi-goal-no-infomax`'s
//!   β·KL(φ(g) ‖ N(0, I)) would pull φ to the prior at the full learning rate whatever β is;
//! - every network gets exactly one Adam step per round in every method, where separate steps
//!   would give φ two in PI-Goal, VAE and CURL and one in DQN, RAD and IB.
//!
//! Algorithm 1's lines 5, 7 and 9 are then one update of their joint objective: Eq. (4) and
//! the TD loss see ψ and φ as they were at the start of the round, not after line 5's step.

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
use crate::optimizer::FlatParameter;
use crate::snapshot::{NamedTensor, SnapshotError};
use dqn::{QNets, Transitions};

/// Declares the methods once: the [`Method`] enum, its names, and how each is built.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident = $name:literal => $build:expr,)+) => {
        /// The methods of section V: PI-Goal, the five baselines and the four ablations.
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

            /// The method's own part of an agent: its networks and its round of losses.
            pub fn build(self, context: &mut BuildContext<'_>) -> Box<dyn GoalMethod> {
                match self {
                    $(Method::$variant => Box::new($build(context)),)+
                }
            }
        }
    };
}

methods! {
    /// PI-Goal: Eq. (3) for ψ, Eq. (4) for φ, DQN for φ, κ and Q (Algorithm 1).
    PiGoal = "pi-goal" => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Full),
    /// DQN alone: the goal encoder learns from the TD loss only.
    Dqn = "dqn" => dqn::Dqn::new,
    /// VAE: the goal representation also reconstructs the goal input.
    Vae = "vae" => vae::Vae::new,
    /// RAD: the goal input is augmented in the TD loss.
    Rad = "rad" => rad::Rad::new,
    /// CURL: InfoNCE between two augmented views of the goal input, momentum key encoder.
    Curl = "curl" => curl::Curl::new,
    /// IB: KL of the goal representation to N(0, I) beside the TD loss.
    Ib = "ib" => ib::Ib::new,
    /// PI-Goal with a shared state encoder: the policy uses ψ in place of κ (Fig. 3b).
    PiGoalShared = "pi-goal-shared" => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::SharedStateEncoder),
    /// PI-Goal (mean): the policy takes the mean of φ(g) (Fig. 6).
    PiGoalMean = "pi-goal-mean" => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::Mean),
    /// PI-Goal without the infomin terms (β = 0) (Fig. 6).
    PiGoalNoInfomin = "pi-goal-no-infomin" => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomin),
    /// PI-Goal without the infomax terms (no InfoNCE) (Fig. 6).
    PiGoalNoInfomax = "pi-goal-no-infomax" => |c| pi_goal::PiGoal::new(c, pi_goal::Variant::NoInfomax),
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

    /// The method this one is a variant of (Figs. 3b and 6 vary PI-Goal), if it is one.
    pub fn variant_of(self) -> Option<Method> {
        match self {
            Method::PiGoalShared | Method::PiGoalMean | Method::PiGoalNoInfomin | Method::PiGoalNoInfomax => {
                Some(Method::PiGoal)
            }
            Method::PiGoal | Method::Dqn | Method::Vae | Method::Rad | Method::Curl | Method::Ib => None,
        }
    }

    /// The names of the losses the method logs, in order.
    pub fn loss_names(self) -> &'static [&'static str] {
        self.build(&mut BuildContext::probe()).loss_names()
    }

    /// Whether the method learns ψ by Eq. (3), which `--pretrain-psi` can pre-train.
    pub fn learns_state_encoder_psi(self) -> bool {
        self.build(&mut BuildContext::probe()).learns_state_encoder_psi()
    }

    /// Whether any loss of the method reaches σ of φ(g), so that φ(g) is a learned
    /// distribution rather than its mean and an untrained σ (Fig. 4 draws samples only then).
    pub fn trains_goal_std(self) -> bool {
        self.build(&mut BuildContext::probe()).trains_goal_std()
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
/// device of the trained networks). Without a spec and networks ([`BuildContext::probe`]) a
/// method builds no networks: only its loss names are asked for.
pub struct BuildContext<'a> {
    pub config: &'a AgentConfig,
    pub spec: Option<&'a EnvSpec>,
    pub online: Option<&'a QNets>,
    pub init: Option<&'a mut Init>,
}

static PROBE_CONFIG: std::sync::LazyLock<AgentConfig> = std::sync::LazyLock::new(AgentConfig::default);

impl BuildContext<'static> {
    fn probe() -> Self {
        Self { config: &PROBE_CONFIG, spec: None, online: None, init: None }
    }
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

/// One method's part of an agent: the networks it adds to DQN and the losses of its round.
pub trait GoalMethod: Send {
    /// The names of the losses it logs, in order ("td" first).
    fn loss_names(&self) -> &'static [&'static str];

    /// The losses of one round of updates on the minibatch of `round` (Algorithm 1, lines
    /// 4–9, for PI-Goal); the agent sums them, takes one backward pass and one Adam step.
    fn round_losses(&self, round: &mut Round<'_>) -> RoundLosses;

    /// The networks the method adds to DQN, trained by the same Adam; `None` if it adds none.
    fn own_networks(&mut self) -> Option<&mut dyn OwnNetworks> {
        None
    }

    /// Read-only view of [`Self::own_networks`], for snapshots and gradients.
    fn own_networks_ref(&self) -> Option<&dyn OwnNetworks> {
        None
    }

    /// After each optimiser step: CURL moves its key encoder towards φ.
    fn after_step(&mut self, _online: &QNets) {}

    /// Whether the method learns ψ by Eq. (3) (and so has [`Self::pretraining_losses`]).
    fn learns_state_encoder_psi(&self) -> bool {
        false
    }

    /// Whether a loss reaches σ of φ(g): a sampled goal code z ~ φ(g) or a KL on φ(g). Where
    /// none does, σ keeps its initial value and the goal code is φ's mean alone.
    fn trains_goal_std(&self) -> bool {
        false
    }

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

/// What one round's losses read: the online and target Q-learners, the minibatch, the
/// configuration, and the source of its random draws.
pub struct Round<'a> {
    pub online: &'a QNets,
    pub target: &'a QNets,
    pub batch: &'a Transitions,
    pub config: &'a AgentConfig,
    pub draws: &'a mut dyn Draws,
}

/// A round's losses and each seed's mean Q(s, a) of its minibatch, [S], for logging.
pub struct RoundLosses {
    pub losses: Vec<NamedLoss>,
    pub q_mean: Tensor<1>,
}

/// The random inputs of a round: the agent's generator and replay memory in training,
/// recorded values in the check against the PyTorch reference. Methods draw in the order in
/// which their losses read, and the reference draws in the same order.
pub trait Draws {
    /// ε ~ N(0, I), [S, `rows`, d_z], for one reparameterised sample per seed.
    fn normal(&mut self, rows: usize) -> Tensor<3>;
    /// A fresh augmented view of the minibatch's goal inputs (section V-B's augmentations).
    fn augmented_goals(&mut self) -> Inputs;
    /// A minibatch of Eq. (4)'s (g, s_g) pairs per seed from its goal-state buffer.
    fn goal_state_pairs(&mut self) -> GoalStatePairs;
}

/// Eq. (4)'s (g, s_g) pairs of every seed: the goal inputs and their goal states.
///
/// A seed has pairs once two of its commanded goals have been reached. Until then it gets
/// stand-in pairs (its minibatch's goals and next states) whose losses are weighted 0, so that
/// its Eq. (4) networks get a zero gradient, the same whether the seed trains alone or in a
/// group beside seeds that have pairs: Adam then steps every parameter of every seed in every
/// round (a zero gradient leaves a parameter where it is).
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
}

/// A named loss, one value per seed ([S]); the agent sums them, and logs each by name.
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

    /// The sum of `losses` over losses and seeds: what a round's one backward pass
    /// differentiates.
    pub fn total(losses: &[NamedLoss]) -> Tensor<1> {
        losses.iter().map(|l| l.value.clone()).reduce(|a, b| a + b).expect("a round has losses").sum()
    }

    /// The loss, logged only for the seeds of `pairs` whose pairs are real.
    pub fn of_pairs(name: &'static str, value: Tensor<1>, pairs: &GoalStatePairs) -> Self {
        Self { name, value: pairs.weigh(value), logged: Some(pairs.real.clone()) }
    }
}

/// A method's own trained networks (one burn module), stepped in place by the round's Adam
/// and saved by parameter path in snapshots.
pub trait OwnNetworks {
    /// Every parameter, flattened, with its gradient taken out of `gradients`, in the order in
    /// which [`Self::assign`] takes them back.
    fn parameters(&self, gradients: &mut Gradients, out: &mut Vec<FlatParameter>);
    /// Replaces every parameter by the next of `values` (flat, as [`Self::parameters`] gave).
    fn assign(&mut self, values: &mut dyn Iterator<Item = Tensor<1>>);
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

/// A burn module held so that the optimiser can update it in place. Empty only in a
/// [`BuildContext::probe`] build, which never trains.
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
    fn parameters(&self, gradients: &mut Gradients, out: &mut Vec<FlatParameter>) {
        self.get().visit(&mut Flatten { gradients, out });
    }

    fn assign(&mut self, values: &mut dyn Iterator<Item = Tensor<1>>) {
        self.map(|module| module.map(&mut Assign { values }));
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

/// Collects every trained parameter (one that requires a gradient: not CURL's key encoder),
/// flat and without autodiff, with its gradient.
struct Flatten<'a> {
    gradients: &'a mut Gradients,
    out: &'a mut Vec<FlatParameter>,
}

impl ModuleVisitor for Flatten<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        if !value.is_require_grad() {
            return;
        }
        let length = value.shape().num_elements();
        let gradient = value.grad_remove(self.gradients).map(|g| g.reshape([length]));
        self.out.push(FlatParameter { value: value.inner().reshape([length]), gradient });
    }
}

/// Replaces every trained parameter, in visiting order, by the next flat value, as a trained
/// leaf.
struct Assign<'a> {
    values: &'a mut dyn Iterator<Item = Tensor<1>>,
}

impl ModuleMapper for Assign<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if !param.val().is_require_grad() {
            return param;
        }
        let (id, tensor, mapper) = param.consume();
        let value = self.values.next().expect("one value per parameter");
        let updated = Tensor::from_inner(value.reshape(tensor.shape())).require_grad();
        Param::from_mapped_value(id, updated, mapper)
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
        pub target: QNets,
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
            let target = online.valid();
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

        pub fn round_losses(&self, method: &dyn GoalMethod) -> Vec<NamedLoss> {
            let mut draws = self.draws();
            let mut round = Round {
                online: &self.online,
                target: &self.target,
                batch: &self.batch,
                config: &self.config,
                draws: &mut draws,
            };
            method.round_losses(&mut round).losses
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
                    let reached = step == length;
                    state.replay.record_step(
                        0,
                        step % 6,
                        &frame(frames + episode * 10 + step),
                        reached,
                        reached,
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
    /// gradient exactly in the methods that claim to train it (PI-Goal, its variants, VAE, IB).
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
                "pi-goal-no-infomax"
            ]
        );
        for &method in Method::ALL {
            let (_, _, outcome) = Case::new(method, CaseGoal::Vector).run();
            let bias = outcome
                .gradients
                .iter()
                .find(|g| g.name == "nets.goal_encoder_phi.head.bias")
                .expect("φ's head");
            let sigma_half = &bias.values[bias.values.len() / 2..];
            let reached = sigma_half.iter().any(|g| *g != 0.0);
            assert_eq!(reached, method.trains_goal_std(), "{method}: σ's gradient {sigma_half:?}");
        }
    }
}
