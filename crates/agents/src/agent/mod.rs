//! The learning agent, the same for every method: it acts ε-greedily on batches of
//! [`ObservationBatch`] — which carry observations, goal inputs and "reached", and nothing
//! about the goal space — stores trajectories in its replay memory, samples a minibatch per
//! round, and runs its method's ([`crate::methods::GoalMethod`]) declared update steps in
//! order, each the losses of the step, its own backward pass and its Adam step.
//!
//! An agent is a group of S independent seeds trained as one computation (the seed axis of
//! [`crate::networks`]): each seed has its own environments' batches, replay memory,
//! generator, minibatches and initial weights, and computes what it would alone; their
//! networks and Adam are one. A single run is a group of one.

use burn::module::Module;
use burn::tensor::{Device, Gradients, Int, Tensor, TensorData};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use pigoal_envs::{EnvSpec, EpisodeRng, InputForm, InputRows, ObservationBatch};

use crate::augment::augment;
use crate::config::{AgentConfig, InvalidConfig};
use crate::inputs::Inputs;
use crate::methods::contract::{
    BuildContext, Draws, GoalMethod, GoalStatePairs, NamedLoss, Round, StepLosses,
};
use crate::methods::registry::Method;
use crate::networks::{Init, MIN_IMAGE_SIDE};
use crate::optimizer::Adam;
use crate::parameters::{OwnNetworks, ParameterStep, Trained};
use crate::q_learner::{QNets, Transitions};
use crate::replay::{GoalStateBatch, TrajectoryReplay, TransitionBatch};
use crate::target::{self, Target};
use crate::work::{self, RoundWork};

mod restore;

/// Errors in setting up an agent for an environment.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AgentError {
    #[error(
        "observations of {height}x{width} are too small for the convolutional encoder (accepted: at least {min}x{min})"
    )]
    ImageTooSmall { height: usize, width: usize, min: usize },
    #[error(transparent)]
    InvalidConfig(#[from] InvalidConfig),
    #[error("{method} has no state encoder ψ to pre-train (accepted: pi-goal and its variants)")]
    NoStateEncoder { method: Method },
    #[error("the agent was built for {expected} environments, the batch has {actual}")]
    NumEnvs { expected: usize, actual: usize },
    #[error("the agent trains {expected} seeds, {actual} batches were given")]
    Seeds { expected: usize, actual: usize },
}

/// The losses of one round of updates, by name, and the mean Q(s, a).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub losses: Vec<(&'static str, f32)>,
    pub q_mean: f32,
}

/// DQN agents with the goal-representation method `method`, one per seed of a group.
pub struct Agent {
    pub(crate) method: Method,
    pub(crate) config: AgentConfig,
    spec: EnvSpec,
    pub(crate) base_device: Device,
    device: Device,
    /// κ, φ and Q of every seed, which every method trains by the TD loss.
    pub(crate) online: Trained<QNets>,
    pub(crate) target: Target,
    /// What the method adds: its networks and the losses of its steps.
    pub(crate) goal_method: Box<dyn GoalMethod>,
    /// The Adams of the method's update steps (one per step, or one for all:
    /// [`crate::config::StepOptimizers`]), each over every trained network, with per-seed,
    /// per-tensor gradient clipping.
    pub(crate) optimizers: Vec<Adam>,
    /// What each seed has of its own.
    pub(crate) seeds: Vec<Seed>,
    pub(crate) num_envs: usize,
    pub(crate) env_steps: usize,
    pub(crate) updates: usize,
    pub(crate) total_steps: usize,
    /// What this process's rounds of updates have cost.
    work: RoundWork,
}

/// One seed's own state: its replay memory, its generator, its last actions and the buffers
/// its minibatches are sampled into.
pub(crate) struct Seed {
    pub(crate) replay: TrajectoryReplay,
    pub(crate) rng: EpisodeRng,
    pub(crate) actions: Vec<usize>,
    transitions: TransitionBatch,
    goal_states: GoalStateBatch,
}

impl Agent {
    /// Builds the agents of `seeds` for environments of `spec`, to train for `total_steps`
    /// env steps each. Each seed's networks are initialised from its seed on `base_device`;
    /// every later random choice (exploration, replay sampling, noise, augmentation) draws from
    /// the seed's own generator, seeded from its seed too.
    pub fn new(
        method: Method,
        config: AgentConfig,
        spec: EnvSpec,
        base_device: Device,
        seeds: &[u64],
        total_steps: usize,
    ) -> Result<Self, AgentError> {
        config.validate()?;
        check_image_sizes(&spec)?;
        if seeds.is_empty() {
            return Err(AgentError::Seeds { expected: 1, actual: 0 });
        }
        let device = base_device.clone().autodiff();
        let mut init = Init::new(seeds, &device);
        let online = QNets::new(&spec, config.latent_dim, &mut init);
        let mut context =
            BuildContext { config: &config, spec: Some(&spec), online: Some(&online), init: Some(&mut init) };
        let goal_method = method.build(&mut context);
        let target = Target::new(online.valid(), target::BLOCK_ROWS);
        let steps = method.declaration().steps.len();
        let optimizers =
            (0..config.step_optimizers.count(steps)).map(|_| Adam::new(&config, seeds.len())).collect();
        let seeds = seeds
            .iter()
            .map(|&seed| {
                let mut rng = EpisodeRng::seed_from_u64(seed);
                rng.set_stream(0x5EED_A6E7);
                Seed {
                    replay: TrajectoryReplay::new(
                        spec.observation,
                        spec.goal,
                        config.num_envs,
                        config.replay_capacity,
                        config.goal_state_capacity,
                    ),
                    rng,
                    actions: vec![0; config.num_envs],
                    transitions: TransitionBatch::default(),
                    goal_states: GoalStateBatch::default(),
                }
            })
            .collect();
        Ok(Self {
            method,
            num_envs: config.num_envs,
            config,
            spec,
            base_device,
            device,
            online: Trained::new(online),
            target,
            goal_method,
            optimizers,
            seeds,
            env_steps: 0,
            updates: 0,
            total_steps,
            work: RoundWork::default(),
        })
    }

    /// How many seeds the agent trains.
    pub fn num_seeds(&self) -> usize {
        self.seeds.len()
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

    /// What this process's rounds of updates have cost so far (since the agent was built or
    /// restored), all seeds together; pre-training ψ is not a round and is left out.
    pub fn round_work(&self) -> RoundWork {
        self.work
    }

    /// The current exploration rate ε.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The step count the exploration schedule runs to.
    pub fn total_steps(&self) -> usize {
        self.total_steps
    }

    /// Sets the step count the exploration schedule runs to (`total_steps` of [`Self::new`]):
    /// a library caller that learns in several calls names each call's end.
    pub fn set_total_steps(&mut self, total_steps: usize) {
        self.total_steps = total_steps;
    }

    pub fn exploration_rate(&self) -> f64 {
        self.config.exploration_rate(self.env_steps, self.total_steps)
    }

    fn check_batches(&self, batches: &[&ObservationBatch]) -> Result<(), AgentError> {
        if batches.len() != self.seeds.len() {
            return Err(AgentError::Seeds { expected: self.seeds.len(), actual: batches.len() });
        }
        match batches.iter().find(|b| b.num_envs() != self.num_envs) {
            Some(batch) => Err(AgentError::NumEnvs { expected: self.num_envs, actual: batch.num_envs() }),
            None => Ok(()),
        }
    }

    /// Starts the trajectories of freshly reset batches, one per seed.
    pub fn begin(&mut self, batches: &[&ObservationBatch]) -> Result<(), AgentError> {
        self.check_batches(batches)?;
        for (seed, batch) in self.seeds.iter_mut().zip(batches) {
            for env in 0..self.num_envs {
                seed.replay.start_episode(env, batch.observation(env), batch.goal_input(env));
            }
        }
        Ok(())
    }

    /// ε-greedy actions for each seed's batch: one batched forward pass for the greedy ones.
    /// Each seed's actions are then [`Self::actions`].
    pub fn act(&mut self, batches: &[&ObservationBatch]) {
        let epsilon = self.exploration_rate();
        let greedy = self.greedy(batches);
        let num_actions = self.spec.num_actions;
        for (seed, greedy) in self.seeds.iter_mut().zip(greedy) {
            for (action, greedy) in seed.actions.iter_mut().zip(greedy) {
                *action = if seed.rng.random_bool(epsilon) {
                    seed.rng.random_range(0..num_actions)
                } else {
                    greedy
                };
            }
        }
    }

    /// Seed `seed`'s actions of the last [`Self::act`].
    pub fn actions(&self, seed: usize) -> &[usize] {
        &self.seeds[seed].actions
    }

    /// Each seed's greedy actions for its batch (evaluation): one batched forward pass.
    pub fn greedy(&self, batches: &[&ObservationBatch]) -> Vec<Vec<usize>> {
        let device = &self.base_device;
        let observations =
            Inputs::from_rows(batches.iter().map(|b| b.observations()), self.spec.observation.len(), device);
        let goals = Inputs::from_rows(batches.iter().map(|b| b.goal_inputs()), self.spec.goal.len(), device);
        let actions = self.online.get().valid().greedy_actions(&observations, &goals);
        actions.chunks_exact(actions.len() / batches.len()).map(<[usize]>::to_vec).collect()
    }

    /// φ(g) of seed `seed` for each goal input of `goals` (one row each): the means and the
    /// standard deviations, `rows × d_z` each, for plots of the learned goal representations
    /// (Fig. 4).
    pub fn goal_representations(&self, seed: usize, goals: &InputRows) -> (Vec<f32>, Vec<f32>) {
        let goals = Inputs::from_rows(
            std::iter::repeat_n(goals, self.seeds.len()),
            self.spec.goal.len(),
            &self.base_device,
        );
        let phi = goals.encode(&self.online.get().valid().goal_encoder_phi);
        let read = |t: Tensor<3>| t.narrow(0, seed, 1).into_data().try_to_vec::<f32>().expect("f32 outputs");
        (read(phi.mean), read(phi.std))
    }

    /// Records the step just taken with the last [`Self::act`] actions, whose results are in
    /// each seed's batch, and runs the rounds of updates that are due. Returns the last
    /// round's stats, one per seed.
    pub fn observe(&mut self, batches: &[&ObservationBatch]) -> Option<Vec<UpdateStats>> {
        for (seed, batch) in self.seeds.iter_mut().zip(batches) {
            for env in 0..self.num_envs {
                let done = batch.done(env);
                let next = if done { batch.final_observation(env) } else { batch.observation(env) };
                seed.replay.record_step(env, seed.actions[env], next, batch.reached(env), done);
                if done {
                    seed.replay.start_episode(env, batch.observation(env), batch.goal_input(env));
                }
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
            self.target.replace(self.online.get().valid());
        }
        stats
    }

    /// One round of updates on a fresh minibatch per seed: the method's declared steps in
    /// order, each its losses at the parameters the step before left, its backward pass and
    /// its Adam step. Returns each seed's stats, the losses in the declared column order.
    pub fn update(&mut self) -> Vec<UpdateStats> {
        let (flops, mut lap) = (work::matmul_flops(), std::time::Instant::now());
        for seed in &mut self.seeds {
            seed.replay.sample(self.config.batch_size, &mut seed.rng, &mut seed.transitions);
        }
        let batch = self.transition_tensors();
        let declaration = self.method.declaration();
        let mut logged: Vec<Vec<(&'static str, f32)>> = vec![Vec::new(); self.seeds.len()];
        let mut q_mean = vec![0.0; self.seeds.len()];
        for (index, step) in declaration.steps.iter().enumerate() {
            let losses = {
                let Self { online, target, goal_method, config, spec, device, seeds, .. } = self;
                let mut draws = AgentDraws { seeds, spec, config, device };
                let mut round =
                    Round { online: online.get(), target, batch: &batch, config, draws: &mut draws };
                goal_method.step_losses(step, &mut round)
            };
            lap = RoundWork::lap(&mut self.work.losses, lap);
            let Some(StepLosses { losses, q_mean: step_q_mean, seeds }) = losses else { continue };
            if let Some(values) = step_q_mean {
                q_mean = values.into_data().try_to_vec::<f32>().expect("f32 values");
            }
            let optimizer = self.config.step_optimizers.of_step(index);
            for (all, values) in logged.iter_mut().zip(self.step(optimizer, losses, seeds.as_deref())) {
                all.extend(values);
            }
            lap = std::time::Instant::now();
            self.goal_method.after_step(step, self.online.get());
        }
        RoundWork::lap(&mut self.work.losses, lap);
        let now = work::matmul_flops();
        self.work.flops.forward += now.forward - flops.forward;
        self.work.flops.backward += now.backward - flops.backward;
        self.work.rounds += 1;
        self.updates += 1;
        let in_column_order = |losses: Vec<(&'static str, f32)>| {
            let position = |name: &str| declaration.losses.iter().position(|n| *n == name);
            let mut losses = losses;
            losses.sort_by_key(|(name, _)| position(name));
            losses
        };
        logged
            .into_iter()
            .zip(q_mean)
            .map(|(losses, q_mean)| UpdateStats { losses: in_column_order(losses), q_mean })
            .collect()
    }

    /// One update of ψ (and its critic) by Eq. (3) alone on the adjacent frames `states[i]` →
    /// `next_states[i]` (observations, one row each), the same for every seed: pre-training on
    /// pre-collected trajectories before reinforcement learning (section IV-D), by the Adam of
    /// the step that trains Eq. (3) in a round. Returns each seed's losses.
    pub fn pretrain_state_encoder(
        &mut self,
        states: &InputRows,
        next_states: &InputRows,
    ) -> Result<Vec<Vec<(&'static str, f32)>>, AgentError> {
        let step =
            self.method.declaration().pretrains.ok_or(AgentError::NoStateEncoder { method: self.method })?;
        let mut frames = InputRows::with_capacity(self.spec.observation, 0);
        for rows in [states, next_states] {
            frames.extend(rows);
        }
        let frames = Inputs::from_rows(
            std::iter::repeat_n(&frames, self.seeds.len()),
            self.spec.observation.len(),
            &self.device,
        );
        let losses = {
            let Self { online, goal_method, config, spec, device, seeds, .. } = self;
            let mut draws = AgentDraws { seeds, spec, config, device };
            goal_method.pretraining_losses(online.get(), &frames, config, &mut draws)
        };
        let losses = losses.ok_or(AgentError::NoStateEncoder { method: self.method })?;
        let round_work = self.work;
        let losses = self.step(self.config.step_optimizers.of_step(step), losses, None);
        self.work = round_work;
        Ok(losses)
    }

    /// The sum of `losses` over losses and seeds, one backward pass, one step of Adam
    /// `optimizer` over the Q-learner and the method's own networks (leaving out the seeds
    /// marked false in `seeds`). Returns each seed's logged losses.
    fn step(
        &mut self,
        optimizer: usize,
        losses: Vec<NamedLoss>,
        seeds: Option<&[bool]>,
    ) -> Vec<Vec<(&'static str, f32)>> {
        let start = std::time::Instant::now();
        let mut gradients: Gradients = NamedLoss::total(&losses).backward();
        let mut values = vec![Vec::with_capacity(losses.len()); self.seeds.len()];
        for loss in losses {
            let per_seed = loss.value.into_data().try_to_vec::<f32>().expect("f32 losses");
            for (seed, value) in per_seed.into_iter().enumerate() {
                if loss.logged.as_ref().is_none_or(|logged| logged[seed]) {
                    values[seed].push((loss.name, value));
                }
            }
        }
        let start = RoundWork::lap(&mut self.work.backward, start);
        let stepped_before = self.optimizers[optimizer].stepped_values();
        let learning_rate = self.config.learning_rate;
        adam_step(
            &mut self.optimizers[optimizer],
            learning_rate,
            &mut self.online,
            self.goal_method.as_mut(),
            &mut gradients,
            seeds,
        );
        RoundWork::lap(&mut self.work.adam, start);
        let stepped = self.optimizers[optimizer].stepped_values() - stepped_before;
        self.work.adam_bytes += work::adam_bytes(stepped);
        values
    }

    /// Every seed's sampled minibatch as tensors, with the goal inputs as stored.
    fn transition_tensors(&self) -> Transitions {
        let (rows, seeds, device) = (self.config.batch_size, self.seeds.len(), &self.device);
        let joined = |part: fn(&TransitionBatch) -> &[f32]| -> Vec<f32> {
            self.seeds.iter().flat_map(|seed| part(&seed.transitions).iter().copied()).collect()
        };
        let actions: Vec<i64> =
            self.seeds.iter().flat_map(|seed| seed.transitions.actions.iter().copied()).collect();
        let (observation, goal) = (self.spec.observation.len(), self.spec.goal.len());
        Transitions {
            states: Inputs::new(&joined(|t| &t.states), observation, seeds, device),
            next_states: Inputs::new(&joined(|t| &t.next_states), observation, seeds, device),
            goals: Inputs::new(&joined(|t| &t.goals), goal, seeds, device),
            actions: Tensor::<3, Int>::from_data(TensorData::new(actions, [seeds, rows, 1]), device),
            rewards: Tensor::from_data(TensorData::new(joined(|t| &t.rewards), [seeds, rows]), device),
            terminal: Tensor::from_data(TensorData::new(joined(|t| &t.terminal), [seeds, rows]), device),
        }
    }
}

/// One Adam step of the Q-learner's online networks and of `method`'s own networks, on the
/// gradients of a step's backward pass, for the seeds marked in `seeds` (all where `None`).
/// The numerics check against PyTorch (the `pigoal-numerics` crate) steps through
/// [`step_trained`] as well.
pub(crate) fn adam_step(
    optimizer: &mut Adam,
    learning_rate: f64,
    online: &mut Trained<QNets>,
    method: &mut dyn GoalMethod,
    gradients: &mut Gradients,
    seeds: Option<&[bool]>,
) {
    let mut pass = optimizer.begin(learning_rate, seeds);
    step_trained(online, method, gradients, &mut |value, gradient| pass.next(value, gradient));
}

/// Every trained parameter replaced by `step` of it and its gradient (taken out of
/// `gradients`): the online Q-learner's, then the method's own, in Adam's order. Public for
/// the numerics check, which steps the same parameters in the same order with the recorded
/// Adam of a case.
pub fn step_trained(
    online: &mut Trained<QNets>,
    method: &mut dyn GoalMethod,
    gradients: &mut Gradients,
    step: &mut ParameterStep<'_>,
) {
    online.step(gradients, step);
    if let Some(own) = method.own_networks() {
        own.step(gradients, step);
    }
}

fn check_image_sizes(spec: &EnvSpec) -> Result<(), AgentError> {
    for shape in [spec.observation, spec.goal].iter().filter_map(InputForm::image) {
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

/// A round's random inputs in training: each seed's generator, its replay memory's
/// goal-state buffer, and its minibatch's goal inputs for augmentation.
struct AgentDraws<'a> {
    seeds: &'a mut [Seed],
    spec: &'a EnvSpec,
    config: &'a AgentConfig,
    device: &'a Device,
}

impl Draws for AgentDraws<'_> {
    /// ε ~ N(0, I), each seed's from its own generator, so that checkpoints can carry it.
    fn normal(&mut self, rows: usize) -> Tensor<3> {
        let cols = self.config.latent_dim;
        let values: Vec<f32> = self
            .seeds
            .iter_mut()
            .flat_map(|seed| (0..rows * cols).map(|_| seed.rng.sample(StandardNormal)).collect::<Vec<f32>>())
            .collect();
        Tensor::from_data(TensorData::new(values, [self.seeds.len(), rows, cols]), self.device)
    }

    fn normal_for(&mut self, rows: usize, drawn: &[bool]) -> Tensor<3> {
        let cols = self.config.latent_dim;
        let values: Vec<f32> = self
            .seeds
            .iter_mut()
            .zip(drawn)
            .flat_map(|(seed, &drawn)| {
                (0..rows * cols)
                    .map(|_| if drawn { seed.rng.sample(StandardNormal) } else { 0.0 })
                    .collect::<Vec<f32>>()
            })
            .collect();
        Tensor::from_data(TensorData::new(values, [self.seeds.len(), rows, cols]), self.device)
    }

    fn augmented_goals(&mut self) -> Inputs {
        let (shift, amplitude) = (self.config.augment_shift, self.config.augment_amplitude);
        let views: Vec<f32> = self
            .seeds
            .iter_mut()
            .flat_map(|seed| {
                augment(&seed.transitions.goals, self.spec.goal, shift, amplitude, &mut seed.rng)
            })
            .collect();
        Inputs::new(&views, self.spec.goal.len(), self.seeds.len(), self.device)
    }

    fn goal_state_pairs(&mut self) -> GoalStatePairs {
        let (mut goals, mut goal_states, mut real) = (Vec::new(), Vec::new(), Vec::new());
        for seed in self.seeds.iter_mut() {
            let buffer = seed.replay.goal_state_buffer();
            if buffer.len() >= 2 {
                buffer.sample(self.config.batch_size, &mut seed.rng, &mut seed.goal_states);
                goals.extend_from_slice(&seed.goal_states.goals);
                goal_states.extend_from_slice(&seed.goal_states.goal_states);
            } else {
                goals.extend_from_slice(&seed.transitions.goals);
                goal_states.extend_from_slice(&seed.transitions.next_states);
            }
            real.push(buffer.len() >= 2);
        }
        let seeds = self.seeds.len();
        GoalStatePairs {
            goals: Inputs::new(&goals, self.spec.goal.len(), seeds, self.device),
            goal_states: Inputs::new(&goal_states, self.spec.observation.len(), seeds, self.device),
            real,
        }
    }
}

#[cfg(test)]
mod tests {
    use pigoal_envs::ImageShape;

    use super::*;

    #[test]
    fn tiny_images_are_refused_with_the_minimum() {
        let shape = ImageShape::new(24, 24);
        let spec = EnvSpec {
            observation: InputForm::Image(shape),
            goal: InputForm::Image(shape),
            num_actions: 6,
            max_steps: 10,
        };
        let error =
            Agent::new(Method::Dqn, AgentConfig::default(), spec, Device::flex(), &[0], 100).err().unwrap();
        assert_eq!(
            error.to_string(),
            "observations of 24x24 are too small for the convolutional encoder (accepted: at least 36x36)"
        );
    }

    #[test]
    fn pretraining_is_refused_for_methods_without_psi() {
        let shape = ImageShape::new(36, 36);
        let spec = EnvSpec {
            observation: InputForm::Image(shape),
            goal: InputForm::Image(shape),
            num_actions: 6,
            max_steps: 10,
        };
        let mut agent =
            Agent::new(Method::Curl, AgentConfig::default(), spec, Device::flex(), &[0], 100).unwrap();
        let frame = InputRows::Images(vec![0u8; shape.len()]);
        let error = agent.pretrain_state_encoder(&frame, &frame).unwrap_err();
        assert_eq!(
            error.to_string(),
            "curl has no state encoder ψ to pre-train (accepted: pi-goal and its variants)"
        );
    }
}
