//! The learning agent: the networks of one method, its target networks, one optimiser per
//! update step of Algorithm 1, its replay memory and its random generator, acting on and
//! learning from batches of [`ObservationBatch`] — which carry observations, goal inputs and
//! "reached", and nothing about the goal space.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use pigoal_envs::{EnvSpec, EpisodeRng, GoalBatch, GoalForm, ObservationBatch};

use crate::augment::augment;
use crate::config::{AgentConfig, Method};
use crate::inputs::Inputs;
use crate::methods::dqn::{self, Sampling, Transitions};
use crate::methods::pi_goal::{self, Terms};
use crate::methods::{NamedLoss, curl, ib, rad, vae};
use crate::networks::{BilinearCritic, Decoder, GaussianEncoder, MIN_IMAGE_SIDE, QNetwork};
use crate::replay::{GoalStateBatch, TrajectoryReplay, TransitionBatch};

/// Every trained network of an agent; which optional ones exist depends on the method.
#[derive(Module, Debug)]
pub struct AgentNets {
    /// κ, the policy's state encoder; absent when the policy shares ψ (`pi-goal-shared`).
    pub state_encoder_kappa: Option<GaussianEncoder>,
    /// φ, the goal encoder.
    pub goal_encoder_phi: GaussianEncoder,
    pub q_network: QNetwork,
    /// ψ, PI-Goal's auxiliary state encoder, learned with Eq. (3).
    pub state_encoder_psi: Option<GaussianEncoder>,
    /// The InfoNCE critic of Eq. (3).
    pub state_critic: Option<BilinearCritic>,
    /// The InfoNCE critic of Eq. (4), or CURL's.
    pub goal_critic: Option<BilinearCritic>,
    /// The VAE's decoder.
    pub decoder: Option<Decoder>,
}

impl AgentNets {
    pub fn new(method: Method, spec: &EnvSpec, latent_dim: usize, device: &Device) -> Self {
        let observation = GoalForm::Image(spec.observation);
        let encoder = |form| GaussianEncoder::new(form, latent_dim, device);
        let critic = || BilinearCritic::new(latent_dim, device);
        let shared = method == Method::PiGoalShared;
        Self {
            state_encoder_kappa: (!shared).then(|| encoder(observation)),
            goal_encoder_phi: encoder(spec.goal),
            q_network: QNetwork::new(latent_dim, spec.num_actions, device),
            state_encoder_psi: method.is_pi_goal().then(|| encoder(observation)),
            state_critic: method.is_pi_goal().then(critic),
            goal_critic: (method.is_pi_goal() || method == Method::Curl).then(critic),
            decoder: (method == Method::Vae).then(|| Decoder::new(latent_dim, spec.goal, device)),
        }
    }

    /// The encoder whose z_s the Q-network takes: κ, or ψ when shared.
    pub fn policy_state_encoder(&self) -> &GaussianEncoder {
        self.state_encoder_kappa.as_ref().or(self.state_encoder_psi.as_ref()).expect("κ or ψ exists")
    }

    /// Greedy actions: argmax_a Q(μ_κ(s), μ_φ(g)), one batched forward pass.
    pub fn greedy_actions(&self, observations: &Inputs, goals: &Inputs) -> Vec<usize> {
        let z_s = observations.encode(self.policy_state_encoder()).mean;
        let z = goals.encode(&self.goal_encoder_phi).mean;
        let actions = self.q_network.forward(z_s, z).argmax(1).into_data();
        actions.iter::<i64>().map(|a| a as usize).collect()
    }
}

static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Errors in setting up an agent for an environment.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AgentError {
    #[error(
        "observations of {height}x{width} are too small for the convolutional encoder (accepted: at least {min}x{min})"
    )]
    ImageTooSmall { height: usize, width: usize, min: usize },
    #[error("{0}")]
    Config(String),
    #[error("the agent was built for {expected} environments, the batch has {actual}")]
    NumEnvs { expected: usize, actual: usize },
}

/// The losses of one gradient update, by name, and the mean Q(s, a).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub losses: Vec<(&'static str, f32)>,
    pub q_mean: f32,
}

/// A DQN agent with the goal-representation method `method`.
pub struct Agent {
    pub(crate) method: Method,
    config: AgentConfig,
    spec: EnvSpec,
    base_device: Device,
    device: Device,
    /// Taken out only while the optimiser steps, so it can update the weights in place.
    pub(crate) nets: Option<AgentNets>,
    pub(crate) target: AgentNets,
    pub(crate) curl_key_encoder: Option<GaussianEncoder>,
    /// One Adam per update step, in the order of Algorithm 1.
    pub(crate) optimizers: Vec<(UpdateStep, ModuleOptimizer)>,
    pub(crate) replay: TrajectoryReplay,
    pub(crate) rng: EpisodeRng,
    pub(crate) actions: Vec<usize>,
    pub(crate) num_envs: usize,
    pub(crate) env_steps: usize,
    pub(crate) updates: usize,
    pub(crate) total_steps: usize,
    transitions: TransitionBatch,
    goal_states: GoalStateBatch,
}

impl Agent {
    /// Builds the agent for environments of `spec`, to train for `total_steps` env steps.
    /// The networks are initialised from `seed` on `base_device`; every later random choice
    /// (exploration, replay sampling, noise, augmentation) draws from the agent's own
    /// generator, seeded from `seed` too.
    pub fn new(
        method: Method,
        config: AgentConfig,
        spec: EnvSpec,
        base_device: Device,
        seed: u64,
        total_steps: usize,
    ) -> Result<Self, AgentError> {
        config.validate().map_err(AgentError::Config)?;
        let too_small = |shape: pigoal_envs::ImageShape| shape.height.min(shape.width) < MIN_IMAGE_SIDE;
        for shape in std::iter::once(spec.observation).chain(match spec.goal {
            GoalForm::Image(shape) => Some(shape),
            GoalForm::Vector { .. } => None,
        }) {
            if too_small(shape) {
                return Err(AgentError::ImageTooSmall {
                    height: shape.height,
                    width: shape.width,
                    min: MIN_IMAGE_SIDE,
                });
            }
        }
        let device = base_device.clone().autodiff();
        let nets = {
            // burn's generator is one per process: seeding and initialising under one lock
            // keeps the initial weights a function of `seed` when agents are built in parallel.
            let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            base_device.seed(seed);
            AgentNets::new(method, &spec, config.latent_dim, &device)
        };
        let target = nets.valid();
        let curl_key_encoder = (method == Method::Curl).then(|| nets.goal_encoder_phi.valid());
        let adam = || {
            AdamConfig::new()
                .with_epsilon(config.adam_epsilon)
                .with_grad_clipping(Some(GradientClippingConfig::Norm(config.max_grad_norm)))
                .init()
        };
        let optimizers = UpdateStep::for_method(method).iter().map(|&step| (step, adam())).collect();
        let replay = TrajectoryReplay::new(
            spec.observation.len(),
            spec.goal,
            config.num_envs,
            config.replay_capacity,
            config.goal_state_capacity,
        );
        let mut rng = EpisodeRng::seed_from_u64(seed);
        rng.set_stream(0x5EED_A6E7);
        Ok(Self {
            method,
            num_envs: config.num_envs,
            actions: vec![0; config.num_envs],
            config,
            spec,
            base_device,
            device,
            nets: Some(nets),
            target,
            curl_key_encoder,
            optimizers,
            replay,
            rng,
            env_steps: 0,
            updates: 0,
            total_steps,
            transitions: TransitionBatch::default(),
            goal_states: GoalStateBatch::default(),
        })
    }

    pub fn method(&self) -> Method {
        self.method
    }

    pub fn nets(&self) -> &AgentNets {
        self.nets.as_ref().expect("the networks are back after each update")
    }

    pub fn env_steps(&self) -> usize {
        self.env_steps
    }

    /// Rounds of gradient updates so far.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// The current exploration rate ε.
    pub fn exploration_rate(&self) -> f64 {
        self.config.exploration_rate(self.env_steps, self.total_steps)
    }

    /// Starts the trajectories of a freshly reset batch.
    pub fn begin(&mut self, batch: &ObservationBatch) -> Result<(), AgentError> {
        if batch.num_envs() != self.num_envs {
            return Err(AgentError::NumEnvs { expected: self.num_envs, actual: batch.num_envs() });
        }
        for env in 0..self.num_envs {
            self.replay.start_episode(env, batch.observation(env), batch.goal_input(env));
        }
        Ok(())
    }

    /// ε-greedy actions for the batch: one batched forward pass for the greedy ones.
    pub fn act(&mut self, batch: &ObservationBatch) -> &[usize] {
        let epsilon = self.exploration_rate();
        let greedy = self.greedy(batch);
        for (action, greedy) in self.actions.iter_mut().zip(greedy) {
            *action = if self.rng.random_bool(epsilon) {
                self.rng.random_range(0..self.spec.num_actions)
            } else {
                greedy
            };
        }
        &self.actions
    }

    /// Greedy actions for a batch (evaluation).
    pub fn greedy(&self, batch: &ObservationBatch) -> Vec<usize> {
        let device = &self.base_device;
        let observations = Inputs::from_pixels(batch.observations(), self.spec.observation.len(), device);
        let goals = match batch.goal_inputs() {
            GoalBatch::Images(pixels) => Inputs::from_pixels(pixels, self.spec.goal.len(), device),
            GoalBatch::Vectors(values) => Inputs::new(values, self.spec.goal.len(), device),
        };
        self.nets().valid().greedy_actions(&observations, &goals)
    }

    /// φ(g) of each goal input of `goals` (one row each): the means and the standard
    /// deviations, `rows × d_z` each, for plots of the learned goal representations (Fig. 4).
    pub fn goal_representations(&self, goals: &GoalBatch, rows: usize) -> (Vec<f32>, Vec<f32>) {
        let goals = match goals {
            GoalBatch::Images(pixels) => pixels_to_tensor(pixels, rows, &self.base_device),
            GoalBatch::Vectors(values) => {
                floats(values.clone(), rows, self.spec.goal.len(), &self.base_device)
            }
        };
        let phi = self.nets().valid().goal_encoder_phi.forward(goals);
        let read = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32 outputs");
        (read(phi.mean), read(phi.std))
    }

    /// Records the step just taken with the last [`Self::act`] actions, whose results are in
    /// `batch`, and runs the gradient updates that are due. Returns the last update's stats.
    pub fn observe(&mut self, batch: &ObservationBatch) -> Option<UpdateStats> {
        for env in 0..self.num_envs {
            let done = batch.done(env);
            let next = if done { batch.final_observation(env) } else { batch.observation(env) };
            self.replay.record_step(env, self.actions[env], next, batch.reached(env), done);
            if done {
                self.replay.start_episode(env, batch.observation(env), batch.goal_input(env));
            }
        }
        let before = self.env_steps;
        self.env_steps += self.num_envs;
        let mut stats = None;
        let trained_steps = self.env_steps.saturating_sub(self.config.learning_starts);
        while self.updates < trained_steps / self.config.train_frequency {
            stats = Some(self.update());
        }
        if self.env_steps / self.config.target_update_interval > before / self.config.target_update_interval {
            self.target = self.nets().valid();
        }
        stats
    }

    /// One round of Algorithm 1's updates (lines 4–9) on a fresh minibatch: each step of
    /// [`UpdateStep::for_method`] in order, each its own loss, backward pass and Adam.
    pub fn update(&mut self) -> UpdateStats {
        self.replay.sample(self.config.batch_size, &mut self.rng, &mut self.transitions);
        let batch = self.transition_tensors();
        let mut stats = UpdateStats::default();
        for index in 0..self.optimizers.len() {
            let (losses, q_mean) = self.step_losses(self.optimizers[index].0, &batch);
            let Some(total) = losses.iter().map(|l| l.value.clone()).reduce(|a, b| a + b) else {
                continue; // Eq. (4) before the first two commanded goals are reached
            };
            let gradients = GradientsParams::from_grads(total.backward(), self.nets());
            stats.losses.extend(losses.into_iter().map(|l| (l.name, l.value.into_scalar::<f32>())));
            if let Some(q_mean) = q_mean {
                stats.q_mean = q_mean.into_scalar::<f32>();
            }
            let nets = self.nets.take().expect("the networks are back after each update");
            self.nets = Some(self.optimizers[index].1.step(self.config.learning_rate, nets, gradients));
        }
        if let Some(key) = self.curl_key_encoder.take() {
            self.curl_key_encoder =
                Some(momentum_update(key, &self.nets().goal_encoder_phi.valid(), self.config.curl_momentum));
        }
        self.updates += 1;
        stats
    }

    /// One update of ψ (and its critic) by Eq. (3) on the adjacent frames `states[i]` →
    /// `next_states[i]` (`u8` pixels, one row each): pre-training on pre-collected
    /// trajectories before reinforcement learning (section IV-D). Returns the losses.
    pub fn pretrain_state_encoder(
        &mut self,
        states: &[u8],
        next_states: &[u8],
    ) -> Result<Vec<(&'static str, f32)>, AgentError> {
        let Some(index) = self.optimizers.iter().position(|(step, _)| *step == UpdateStep::StateBottleneck)
        else {
            return Err(AgentError::Config(format!(
                "{} has no state encoder ψ to pre-train (accepted: pi-goal and its variants)",
                self.method
            )));
        };
        let rows = states.len() / self.spec.observation.len();
        let frames =
            Inputs::from_pixels(&[states, next_states].concat(), self.spec.observation.len(), &self.device);
        let terms = Terms {
            beta: if self.method == Method::PiGoalNoInfomin { 0.0 } else { self.config.beta },
            infomax: self.method != Method::PiGoalNoInfomax,
        };
        let Self { nets, rng, device, config, .. } = self;
        let nets = nets.as_ref().expect("the networks are back after each update");
        let d_z = config.latent_dim;
        let losses =
            pi_goal::state_bottleneck(nets, &frames, terms, || standard_normal(rng, rows, d_z, device));
        let total = losses.iter().map(|l| l.value.clone()).reduce(|a, b| a + b).expect("Eq. (3) has terms");
        let gradients = GradientsParams::from_grads(total.backward(), self.nets());
        let values = losses.into_iter().map(|l| (l.name, l.value.into_scalar::<f32>())).collect();
        let nets = self.nets.take().expect("the networks are back after each update");
        self.nets = Some(self.optimizers[index].1.step(self.config.learning_rate, nets, gradients));
        Ok(values)
    }

    /// The sampled minibatch as tensors, with the goal inputs as stored.
    fn transition_tensors(&self) -> Transitions {
        let (rows, device, t) = (self.config.batch_size, &self.device, &self.transitions);
        Transitions {
            states: Inputs::new(&t.states, self.spec.observation.len(), device),
            next_states: Inputs::new(&t.next_states, self.spec.observation.len(), device),
            goals: Inputs::new(&t.goals, self.spec.goal.len(), device),
            actions: Tensor::<2, Int>::from_data(TensorData::new(t.actions.clone(), [rows, 1]), device),
            rewards: Tensor::from_data(TensorData::new(t.rewards.clone(), [rows]), device),
            terminal: Tensor::from_data(TensorData::new(t.terminal.clone(), [rows]), device),
        }
    }

    /// The losses of one update step on the current networks, and for the RL step the mean
    /// Q(s, a).
    fn step_losses(&mut self, step: UpdateStep, batch: &Transitions) -> (Vec<NamedLoss>, Option<Tensor<1>>) {
        let (batch_size, d_z) = (self.config.batch_size, self.config.latent_dim);
        let Self { nets, target, curl_key_encoder, replay, rng, transitions, goal_states, device, .. } = self;
        let (config, spec, method) = (&self.config, &self.spec, self.method);
        let nets = nets.as_ref().expect("the networks are back after each update");
        let goal_len = spec.goal.len();
        let noise = |rng: &mut EpisodeRng, rows: usize| standard_normal(rng, rows, d_z, device);
        let terms = Terms {
            beta: if method == Method::PiGoalNoInfomin { 0.0 } else { config.beta },
            infomax: method != Method::PiGoalNoInfomax,
        };
        match step {
            UpdateStep::StateBottleneck => {
                let adjacent = [&transitions.states[..], &transitions.next_states[..]].concat();
                let frames = Inputs::new(&adjacent, spec.observation.len(), device);
                (pi_goal::state_bottleneck(nets, &frames, terms, || noise(rng, batch_size)), None)
            }
            UpdateStep::GoalBottleneck => {
                if replay.goal_state_buffer().len() < 2 {
                    return (Vec::new(), None);
                }
                replay.goal_state_buffer().sample(batch_size, rng, goal_states);
                let pairs = goal_states.goal_states.len() / spec.observation.len();
                let goals = Inputs::new(&goal_states.goals, goal_len, device);
                let states = Inputs::new(&goal_states.goal_states, spec.observation.len(), device);
                (pi_goal::goal_bottleneck(nets, &goals, &states, terms, || noise(rng, pairs)), None)
            }
            UpdateStep::Auxiliary if method == Method::Vae => {
                let losses = vae::reconstruction(nets, &batch.goals, config.vae_beta, noise(rng, batch_size));
                (losses, None)
            }
            UpdateStep::Auxiliary => {
                let view = |rng: &mut EpisodeRng| {
                    let pixels = augment(
                        &transitions.goals,
                        spec.goal,
                        config.augment_shift,
                        config.augment_amplitude,
                        rng,
                    );
                    floats(pixels, batch_size, goal_len, device)
                };
                let (query, key) = (view(rng), view(rng));
                let key_encoder = curl_key_encoder.as_ref().expect("CURL has a key encoder");
                (vec![curl::contrastive(nets, key_encoder, query, key)], None)
            }
            UpdateStep::Reinforcement => {
                let rad_batch;
                let batch = if method == Method::Rad {
                    let view = rad::td_goal_view(&transitions.goals, spec.goal, config, rng);
                    rad_batch = Transitions { goals: Inputs::new(&view, goal_len, device), ..batch.clone() };
                    &rad_batch
                } else {
                    batch
                };
                // The policy's z_s is κ's mean: the methods differ in the goal representation,
                // and noise in z_s would only slow the TD loss. z is sampled where the method's
                // goal representation is stochastic by design (PI-Goal and its variants but
                // "mean", IB).
                let sampling = match method {
                    Method::Dqn | Method::Vae | Method::Rad | Method::Curl | Method::PiGoalMean => {
                        Sampling { state: false, goal: false }
                    }
                    _ => Sampling { state: false, goal: true },
                };
                let (td, q_mean) =
                    dqn::td_loss(nets, target, batch, sampling, config.gamma, config.double_dqn, || {
                        noise(rng, batch_size)
                    });
                let mut losses = vec![NamedLoss::new("td", td)];
                if method == Method::Ib {
                    losses.push(ib::goal_infomin(nets, &batch.goals, config.beta));
                }
                (losses, Some(q_mean))
            }
        }
    }
}

/// The separate updates of one round of Algorithm 1, each with its own Adam, as the paper's
/// lines 5, 7 and 9 (and CURL's separate encoder update) are separate: one Adam over the sum
/// would scale the small TD gradients of φ by the much larger ones of the auxiliary losses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateStep {
    /// Line 5: ψ (and its critic) by Eq. (3).
    StateBottleneck,
    /// Line 7: φ (and its critic) by Eq. (4), once goal states of commanded goals are stored.
    GoalBottleneck,
    /// The baseline's own representation loss: VAE's reconstruction, CURL's InfoNCE.
    Auxiliary,
    /// Line 9: φ, κ and Q by the TD loss (with IB's KL, part of IB's objective).
    Reinforcement,
}

impl UpdateStep {
    pub fn for_method(method: Method) -> &'static [UpdateStep] {
        use UpdateStep::*;
        match method {
            Method::Dqn | Method::Rad | Method::Ib => &[Reinforcement],
            Method::Vae | Method::Curl => &[Auxiliary, Reinforcement],
            _ => &[StateBottleneck, GoalBottleneck, Reinforcement],
        }
    }
}

fn floats(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

fn pixels_to_tensor(pixels: &[u8], rows: usize, device: &Device) -> Tensor<2> {
    let values: Vec<f32> = pixels.iter().map(|&p| p as f32 / 255.0).collect();
    let cols = values.len() / rows;
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

/// ε ~ N(0, I), drawn from the agent's own generator so that checkpoints can carry it.
fn standard_normal(rng: &mut EpisodeRng, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    let values: Vec<f32> = (0..rows * cols).map(|_| rng.sample(StandardNormal)).collect();
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

/// k ← (1 − τ) k + τ q, parameter by parameter (both encoders have the same structure).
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
    use burn::optim::GradientsParams;
    use burn::tensor::{Distribution, Tensor};
    use pigoal_envs::ImageShape;

    use super::*;

    const BATCH: usize = 4;

    fn spec() -> EnvSpec {
        let shape = ImageShape::new(36, 36);
        EnvSpec { observation: shape, goal: GoalForm::Image(shape), num_actions: 6, max_steps: 10 }
    }

    fn device() -> Device {
        let device = Device::flex();
        device.seed(0);
        device.autodiff()
    }

    fn uniform(rows: usize, cols: usize, device: &Device) -> Tensor<2> {
        Tensor::random([rows, cols], Distribution::Uniform(0.0, 1.0), device)
    }

    fn uniform_inputs(rows: usize, cols: usize, device: &Device) -> Inputs {
        let values = uniform(rows, cols, device).into_data().try_to_vec::<f32>().unwrap();
        Inputs::new(&values, cols, device)
    }

    fn transitions(device: &Device) -> Transitions {
        let pixels = 36 * 36;
        Transitions {
            states: uniform_inputs(BATCH, pixels, device),
            next_states: uniform_inputs(BATCH, pixels, device),
            goals: uniform_inputs(BATCH, pixels, device),
            actions: Tensor::<2, Int>::from_data(TensorData::new(vec![0i64, 1, 2, 3], [BATCH, 1]), device),
            rewards: Tensor::from_data(TensorData::new(vec![1.0f32, 0.0, 0.0, 0.0], [BATCH]), device),
            terminal: Tensor::from_data(TensorData::new(vec![1.0f32, 0.0, 0.0, 0.0], [BATCH]), device),
        }
    }

    /// Which of the networks get a gradient from `loss`.
    fn trained_by(nets: &AgentNets, loss: Tensor<1>) -> Vec<&'static str> {
        let mut grads = loss.backward();
        let mut trained = Vec::new();
        let mut check = |name: &'static str, count: usize| {
            if count > 0 {
                trained.push(name);
            }
        };
        if let Some(kappa) = &nets.state_encoder_kappa {
            check("kappa", GradientsParams::from_module(&mut grads, kappa).len());
        }
        check("phi", GradientsParams::from_module(&mut grads, &nets.goal_encoder_phi).len());
        check("q", GradientsParams::from_module(&mut grads, &nets.q_network).len());
        if let Some(psi) = &nets.state_encoder_psi {
            check("psi", GradientsParams::from_module(&mut grads, psi).len());
        }
        trained
    }

    fn noise(device: &Device) -> impl FnMut() -> Tensor<2> + '_ {
        move || Tensor::random([BATCH, 8], Distribution::Normal(0.0, 1.0), device)
    }

    fn sum(losses: Vec<NamedLoss>) -> Tensor<1> {
        losses.into_iter().map(|l| l.value).reduce(|a, b| a + b).unwrap()
    }

    #[test]
    fn eq3_trains_only_psi() {
        let device = device();
        let nets = AgentNets::new(Method::PiGoal, &spec(), 8, &device);
        let terms = Terms { beta: 0.01, infomax: true };
        let frames = uniform_inputs(2 * BATCH, 36 * 36, &device);
        let loss = sum(pi_goal::state_bottleneck(&nets, &frames, terms, noise(&device)));
        assert_eq!(trained_by(&nets, loss), ["psi"]);
    }

    /// Eq. (3) on one batch of frames (the s_t, then the s_{t+1}) is the loss of encoding
    /// each half apart: every s_t meets its own successor, also where frames repeat.
    #[test]
    fn eq3_pairs_each_frame_with_its_own_successor() {
        let device = device();
        let nets = AgentNets::new(Method::PiGoal, &spec(), 8, &device);
        let pixels = 36 * 36;
        // One trajectory of five frames: pair i is (frame i, frame i + 1), so frames repeat.
        let trajectory = uniform(BATCH + 1, pixels, &device);
        let (states, next) = (trajectory.clone().narrow(0, 0, BATCH), trajectory.narrow(0, 1, BATCH));
        let values =
            Tensor::cat(vec![states.clone(), next.clone()], 0).into_data().try_to_vec::<f32>().unwrap();
        let frames = Inputs::new(&values, pixels, &device);
        assert_eq!(frames.distinct_len(), BATCH + 1);

        let noises = [uniform(BATCH, 8, &device), uniform(BATCH, 8, &device)];
        let mut drawn = noises.iter().cloned();
        let terms = Terms { beta: 0.01, infomax: true };
        let losses = pi_goal::state_bottleneck(&nets, &frames, terms, || drawn.next().unwrap());

        let psi = nets.state_encoder_psi.as_ref().unwrap();
        let current = psi.forward(states);
        let expected = [
            crate::losses::kl_to_standard_normal(&current).mul_scalar(0.01),
            crate::losses::info_nce(
                nets.state_critic.as_ref().unwrap(),
                current.sample(noises[0].clone()),
                psi.forward(next).sample(noises[1].clone()),
            ),
        ];
        for (loss, expected) in losses.into_iter().zip(expected) {
            let (ours, theirs) = (loss.value.into_scalar::<f32>(), expected.into_scalar::<f32>());
            assert!((ours - theirs).abs() < 1e-5, "{}: {ours} vs {theirs}", loss.name);
        }
    }

    #[test]
    fn eq4_trains_only_phi_with_psi_held_fixed() {
        let device = device();
        let nets = AgentNets::new(Method::PiGoal, &spec(), 8, &device);
        let batch = transitions(&device);
        let terms = Terms { beta: 0.01, infomax: true };
        let loss = sum(pi_goal::goal_bottleneck(&nets, &batch.goals, &batch.states, terms, noise(&device)));
        assert_eq!(trained_by(&nets, loss), ["phi"]);
    }

    #[test]
    fn the_td_loss_trains_phi_kappa_and_q_but_not_psi() {
        let device = device();
        let nets = AgentNets::new(Method::PiGoal, &spec(), 8, &device);
        let target = nets.valid();
        let sampling = Sampling { state: true, goal: true };
        let (loss, _) =
            dqn::td_loss(&nets, &target, &transitions(&device), sampling, 0.99, false, noise(&device));
        assert_eq!(trained_by(&nets, loss), ["kappa", "phi", "q"]);
    }

    #[test]
    fn with_a_shared_state_encoder_the_td_loss_trains_psi_in_place_of_kappa() {
        let device = device();
        let nets = AgentNets::new(Method::PiGoalShared, &spec(), 8, &device);
        assert!(nets.state_encoder_kappa.is_none());
        let target = nets.valid();
        let sampling = Sampling { state: true, goal: true };
        let (loss, _) =
            dqn::td_loss(&nets, &target, &transitions(&device), sampling, 0.99, true, noise(&device));
        assert_eq!(trained_by(&nets, loss), ["phi", "q", "psi"]);
    }

    #[test]
    fn each_method_builds_the_networks_it_needs_and_no_others() {
        let device = device();
        let has = |method| {
            let nets = AgentNets::new(method, &spec(), 8, &device);
            (
                nets.state_encoder_psi.is_some(),
                nets.state_critic.is_some(),
                nets.goal_critic.is_some(),
                nets.decoder.is_some(),
            )
        };
        assert_eq!(has(Method::PiGoal), (true, true, true, false));
        assert_eq!(has(Method::Dqn), (false, false, false, false));
        assert_eq!(has(Method::Vae), (false, false, false, true));
        assert_eq!(has(Method::Curl), (false, false, true, false));
        assert_eq!(has(Method::Ib), (false, false, false, false));
    }

    #[test]
    fn update_rounds_follow_algorithm_1_with_one_adam_per_step() {
        use UpdateStep::*;
        for method in Method::ALL {
            let steps = UpdateStep::for_method(method);
            assert_eq!(steps.last(), Some(&Reinforcement), "{method}: the TD step comes last");
            let agent = Agent::new(method, AgentConfig::default(), spec(), Device::flex(), 0, 100).unwrap();
            let order: Vec<UpdateStep> = agent.optimizers.iter().map(|(step, _)| *step).collect();
            assert_eq!(order, steps, "{method}");
        }
        assert_eq!(UpdateStep::for_method(Method::PiGoal), [StateBottleneck, GoalBottleneck, Reinforcement]);
        assert_eq!(UpdateStep::for_method(Method::Curl), [Auxiliary, Reinforcement]);
        assert_eq!(UpdateStep::for_method(Method::Ib), [Reinforcement]);
    }

    #[test]
    fn the_momentum_update_moves_the_key_encoder_part_way_to_the_query() {
        let device = Device::flex();
        device.seed(1);
        let query = GaussianEncoder::new(GoalForm::Vector { dim: 3 }, 2, &device);
        device.seed(2);
        let key = GaussianEncoder::new(GoalForm::Vector { dim: 3 }, 2, &device);
        let input = Tensor::<2>::from_data(TensorData::new(vec![0.5f32, -1.0, 2.0], [1, 3]), &device);
        let (q, k) = (query.forward(input.clone()).mean, key.forward(input.clone()).mean);
        let same = momentum_update(key.clone(), &query, 1.0).forward(input.clone()).mean;
        let unchanged = momentum_update(key, &query, 0.0).forward(input).mean;
        let close = |a: Tensor<2>, b: Tensor<2>| (a - b).abs().max().into_scalar::<f32>() < 1e-6;
        assert!(close(same, q.clone()));
        assert!(close(unchanged, k.clone()));
        assert!(!close(q, k));
    }

    #[test]
    fn tiny_images_are_refused_with_the_minimum() {
        let shape = ImageShape::new(24, 24);
        let spec =
            EnvSpec { observation: shape, goal: GoalForm::Image(shape), num_actions: 6, max_steps: 10 };
        let error =
            Agent::new(Method::Dqn, AgentConfig::default(), spec, Device::flex(), 0, 100).err().unwrap();
        assert_eq!(
            error.to_string(),
            "observations of 24x24 are too small for the convolutional encoder (accepted: at least 36x36)"
        );
    }
}
