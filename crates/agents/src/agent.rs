//! The learning agent, the same for every method: it acts ε-greedily on batches of
//! [`ObservationBatch`] — which carry observations, goal inputs and "reached", and nothing
//! about the goal space — stores trajectories in its replay memory, samples a minibatch per
//! round, asks its method ([`crate::methods::GoalMethod`]) for the round's losses, and takes
//! one backward pass and one Adam step over all of them (methods/mod.rs says why one).

use burn::module::Module;
use burn::tensor::{Device, Gradients, Int, Tensor, TensorData};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use pigoal_envs::{EnvSpec, EpisodeRng, GoalBatch, GoalForm, ObservationBatch};

use crate::augment::augment;
use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::methods::dqn::{QNets, Transitions};
use crate::methods::{
    BuildContext, Draws, GoalMethod, Method, NamedLoss, OwnNetworks, Round, RoundLosses, Trained,
};
use crate::networks::MIN_IMAGE_SIDE;
use crate::optimizer::Adam;
use crate::replay::{GoalStateBatch, TrajectoryReplay, TransitionBatch};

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

/// The losses of one round of updates, by name, and the mean Q(s, a).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub losses: Vec<(&'static str, f32)>,
    pub q_mean: f32,
}

/// A DQN agent with the goal-representation method `method`.
pub struct Agent {
    pub(crate) method: Method,
    pub(crate) config: AgentConfig,
    spec: EnvSpec,
    pub(crate) base_device: Device,
    device: Device,
    /// κ, φ and Q, which every method trains by the TD loss.
    pub(crate) online: Trained<QNets>,
    pub(crate) target: QNets,
    /// What the method adds: its networks and the losses of its round.
    pub(crate) goal_method: Box<dyn GoalMethod>,
    /// One Adam over every trained network, with per-tensor gradient clipping.
    pub(crate) optimizer: Adam,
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
        check_image_sizes(&spec)?;
        let device = base_device.clone().autodiff();
        let (online, goal_method) = {
            // burn's generator is one per process: seeding and initialising under one lock
            // keeps the initial weights a function of `seed` when agents are built in parallel.
            let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            base_device.seed(seed);
            let online = QNets::new(&spec, config.latent_dim, &device);
            let context = BuildContext {
                config: &config,
                spec: Some(&spec),
                online: Some(&online),
                device: Some(&device),
            };
            let goal_method = method.build(&context);
            (online, goal_method)
        };
        let target = online.valid();
        let optimizer = Adam::new(&config, 1);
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
            online: Trained::new(online),
            target,
            goal_method,
            optimizer,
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
        let goals = self.goal_inputs(batch.goal_inputs(), device);
        self.online.get().valid().greedy_actions(&observations, &goals)
    }

    /// φ(g) of each goal input of `goals` (one row each): the means and the standard
    /// deviations, `rows × d_z` each, for plots of the learned goal representations (Fig. 4).
    pub fn goal_representations(&self, goals: &GoalBatch) -> (Vec<f32>, Vec<f32>) {
        let goals = self.goal_inputs(goals, &self.base_device);
        let phi = goals.encode(&self.online.get().valid().goal_encoder_phi);
        let read = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32 outputs");
        (read(phi.mean), read(phi.std))
    }

    fn goal_inputs(&self, goals: &GoalBatch, device: &Device) -> Inputs {
        match goals {
            GoalBatch::Images(pixels) => Inputs::from_pixels(pixels, self.spec.goal.len(), device),
            GoalBatch::Vectors(values) => Inputs::new(values, self.spec.goal.len(), device),
        }
    }

    /// Records the step just taken with the last [`Self::act`] actions, whose results are in
    /// `batch`, and runs the rounds of updates that are due. Returns the last round's stats.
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
            self.target = self.online.get().valid();
        }
        stats
    }

    /// One round of updates on a fresh minibatch: the method's losses, one backward pass of
    /// their sum, one Adam step of every trained network.
    pub fn update(&mut self) -> UpdateStats {
        self.replay.sample(self.config.batch_size, &mut self.rng, &mut self.transitions);
        let batch = self.transition_tensors();
        let RoundLosses { losses, q_mean } = {
            let Self {
                online,
                target,
                goal_method,
                config,
                spec,
                device,
                replay,
                rng,
                transitions,
                goal_states,
                ..
            } = self;
            let mut draws = AgentDraws { rng, replay, transitions, goal_states, spec, config, device };
            let mut round = Round { online: online.get(), target, batch: &batch, config, draws: &mut draws };
            goal_method.round_losses(&mut round)
        };
        let q_mean = q_mean.into_scalar::<f32>();
        let losses = self.step(losses);
        self.goal_method.after_step(self.online.get());
        self.updates += 1;
        UpdateStats { losses, q_mean }
    }

    /// One update of ψ (and its critic) by Eq. (3) alone on the adjacent frames `states[i]` →
    /// `next_states[i]` (`u8` pixels, one row each): pre-training on pre-collected
    /// trajectories before reinforcement learning (section IV-D). Returns the losses.
    pub fn pretrain_state_encoder(
        &mut self,
        states: &[u8],
        next_states: &[u8],
    ) -> Result<Vec<(&'static str, f32)>, AgentError> {
        let frames =
            Inputs::from_pixels(&[states, next_states].concat(), self.spec.observation.len(), &self.device);
        let losses = {
            let Self {
                online, goal_method, config, spec, device, replay, rng, transitions, goal_states, ..
            } = self;
            let mut draws = AgentDraws { rng, replay, transitions, goal_states, spec, config, device };
            goal_method.pretraining_losses(online.get(), &frames, config, &mut draws)
        };
        let losses = losses.ok_or_else(|| {
            AgentError::Config(format!(
                "{} has no state encoder ψ to pre-train (accepted: pi-goal and its variants)",
                self.method
            ))
        })?;
        Ok(self.step(losses))
    }

    /// The sum of `losses`, one backward pass, one Adam step of the Q-learner and of the
    /// method's own networks. Returns the losses' values.
    fn step(&mut self, losses: Vec<NamedLoss>) -> Vec<(&'static str, f32)> {
        let total = losses.iter().map(|l| l.value.clone()).reduce(|a, b| a + b).expect("a round has losses");
        let mut gradients: Gradients = total.backward();
        let values = losses.into_iter().map(|l| (l.name, l.value.into_scalar::<f32>())).collect();
        let mut parameters = Vec::new();
        self.online.parameters(&mut gradients, &mut parameters);
        if let Some(own) = self.goal_method.own_networks_ref() {
            own.parameters(&mut gradients, &mut parameters);
        }
        let mut updated = self.optimizer.step(self.config.learning_rate, parameters).into_iter();
        self.online.assign(&mut updated);
        if let Some(own) = self.goal_method.own_networks() {
            own.assign(&mut updated);
        }
        values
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
}

fn check_image_sizes(spec: &EnvSpec) -> Result<(), AgentError> {
    let goal_image = match spec.goal {
        GoalForm::Image(shape) => Some(shape),
        GoalForm::Vector { .. } => None,
    };
    for shape in std::iter::once(spec.observation).chain(goal_image) {
        if shape.height.min(shape.width) < MIN_IMAGE_SIDE {
            return Err(AgentError::ImageTooSmall {
                height: shape.height,
                width: shape.width,
                min: MIN_IMAGE_SIDE,
            });
        }
    }
    Ok(())
}

/// A round's random inputs in training: the agent's generator, its replay memory's
/// goal-state buffer, and the minibatch's goal inputs for augmentation.
struct AgentDraws<'a> {
    rng: &'a mut EpisodeRng,
    replay: &'a TrajectoryReplay,
    transitions: &'a TransitionBatch,
    goal_states: &'a mut GoalStateBatch,
    spec: &'a EnvSpec,
    config: &'a AgentConfig,
    device: &'a Device,
}

impl Draws for AgentDraws<'_> {
    fn normal(&mut self, rows: usize) -> Tensor<2> {
        standard_normal(self.rng, rows, self.config.latent_dim, self.device)
    }

    fn augmented_goals(&mut self) -> Inputs {
        let (shift, amplitude) = (self.config.augment_shift, self.config.augment_amplitude);
        let view = augment(&self.transitions.goals, self.spec.goal, shift, amplitude, self.rng);
        Inputs::new(&view, self.spec.goal.len(), self.device)
    }

    fn goal_state_pairs(&mut self) -> Option<(Inputs, Inputs)> {
        let buffer = self.replay.goal_state_buffer();
        if buffer.len() < 2 {
            return None;
        }
        buffer.sample(self.config.batch_size, self.rng, self.goal_states);
        let goals = Inputs::new(&self.goal_states.goals, self.spec.goal.len(), self.device);
        let states = Inputs::new(&self.goal_states.goal_states, self.spec.observation.len(), self.device);
        Some((goals, states))
    }
}

/// ε ~ N(0, I), drawn from the agent's own generator so that checkpoints can carry it.
fn standard_normal(rng: &mut EpisodeRng, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    let values: Vec<f32> = (0..rows * cols).map(|_| rng.sample(StandardNormal)).collect();
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

#[cfg(test)]
mod tests {
    use pigoal_envs::ImageShape;

    use super::*;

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

    #[test]
    fn pretraining_is_refused_for_methods_without_psi() {
        let shape = ImageShape::new(36, 36);
        let spec =
            EnvSpec { observation: shape, goal: GoalForm::Image(shape), num_actions: 6, max_steps: 10 };
        let mut agent =
            Agent::new(Method::Curl, AgentConfig::default(), spec, Device::flex(), 0, 100).unwrap();
        let frame = vec![0u8; shape.len()];
        let error = agent.pretrain_state_encoder(&frame, &frame).unwrap_err();
        assert_eq!(
            error.to_string(),
            "curl has no state encoder ψ to pre-train (accepted: pi-goal and its variants)"
        );
    }
}
