//! Rounds of updates of each method on fixed inputs, for checking pigoal against an
//! independent implementation (`bench/reference/numerics.py`, PyTorch). Test support, in a
//! crate of its own so that the agents' library build carries none of it: its test
//! (tests/numerics.rs) compares against the committed fixture, its example writes the cases
//! the reference reads.
//!
//! A [`Case`] is a method, a goal form, the initial weights of a freshly seeded agent, one
//! minibatch (with repeated goals, so that the false-negative masks matter), Eq. (4)'s goal-
//! state pairs, and every random draw the rounds make (noise for the reparameterisation trick,
//! augmented views), recorded in the order the method draws them. [`Case::run`] runs the
//! first round step by step (each declared update step's losses, the gradient of their sum for
//! every trained parameter, then its Adam step, so that the next step's gradients are taken at
//! the parameters it left); [`Case::run_rounds`] runs [`ROUNDS`] rounds and gives every trained
//! parameter after the last. The reference reads the same weights, inputs and draws and must
//! agree on both.

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use pigoal_envs::{EnvSpec, EpisodeRng, ImageShape, InputForm};

use pigoal_agents::AgentConfig;
use pigoal_agents::agent::step_trained;
use pigoal_agents::augment::augment;
use pigoal_agents::inputs::Inputs;
use pigoal_agents::methods::contract::{
    BuildContext, Draws, GoalMethod, GoalStatePairs, NamedLoss, Round, StepLosses,
};
use pigoal_agents::methods::registry::Method;
use pigoal_agents::networks::Init;
use pigoal_agents::optimizer::Adam;
use pigoal_agents::parameters::{OwnNetworks, Trained};
use pigoal_agents::q_learner::{QNets, Transitions};
use pigoal_agents::snapshot::NamedTensor;
use pigoal_agents::target::Target;

/// Rows of the case's minibatch and of its goal-state pairs.
pub const BATCH: usize = 8;
/// The side of the case's square images.
pub const SIDE: usize = 36;
/// The dimension of the case's vector goals.
pub const GOAL_DIM: usize = 24;
const NUM_ACTIONS: usize = 6;
/// Rounds of [`Case::run_rounds`] in the check: enough for Adam's moments to differ from its
/// first step's (which moves every parameter by about the learning rate, whatever its
/// gradient's size), few enough that f32 rounding stays far below the tolerance.
pub const ROUNDS: usize = 2;
const LATENT_DIM: usize = 16;
/// The minibatch's goals: three distinct ones, repeated.
const GOAL_IDS: [usize; BATCH] = [0, 1, 2, 0, 1, 2, 0, 0];
/// The goal-state pairs: goal ids and goal-state ids, with repeats of both.
const PAIR_GOALS: [usize; BATCH] = [0, 1, 2, 0, 1, 0, 2, 1];
const PAIR_STATES: [usize; BATCH] = [0, 1, 2, 0, 3, 4, 2, 1];

/// The goal form of a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaseGoal {
    Image,
    Vector,
}

impl CaseGoal {
    pub const ALL: [CaseGoal; 2] = [CaseGoal::Image, CaseGoal::Vector];

    pub fn name(self) -> &'static str {
        match self {
            CaseGoal::Image => "image",
            CaseGoal::Vector => "vector",
        }
    }

    fn form(self) -> InputForm {
        match self {
            CaseGoal::Image => InputForm::Image(ImageShape::new(SIDE, SIDE)),
            CaseGoal::Vector => InputForm::Vector { dim: GOAL_DIM },
        }
    }
}

/// A named array of the case's inputs.
#[derive(Clone, Debug)]
pub struct CaseInput {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
}

/// The outcome of one update step: its name, each of its losses by name, and the gradient of
/// their sum.
#[derive(Clone, Debug)]
pub struct StepOutcome {
    pub step: &'static str,
    pub losses: Vec<(&'static str, f32)>,
    pub gradients: Vec<NamedTensor>,
}

/// One method's rounds on fixed inputs.
pub struct Case {
    pub method: Method,
    pub goal: CaseGoal,
    pub config: AgentConfig,
}

impl Case {
    pub fn new(method: Method, goal: CaseGoal) -> Self {
        // Adam's ε at 1e-6, not 1e-8: a gradient far below ε then moves its parameter by
        // far less than lr, where at 1e-8 its f32 rounding decided the sign of a step of about
        // lr (β·KL alone, `pi-goal-no-infomax`'s Eq. (4) step, moved κ's TD gradient by 5e-3 in
        // two rounds through φ). The check is of the arithmetic, which ε enters either way.
        let config = AgentConfig {
            latent_dim: LATENT_DIM,
            batch_size: BATCH,
            adam_epsilon: 1e-6,
            ..AgentConfig::default()
        };
        Self { method, goal, config }
    }

    /// "pi-goal-image", the file stem of the case.
    pub fn name(&self) -> String {
        format!("{}-{}", self.method.name(), self.goal.name())
    }

    /// Runs the first round: the initial weights (`nets.`, `method.`), the inputs and draws it
    /// read, and the outcome of each of its steps.
    pub fn run(&self) -> (Vec<NamedTensor>, Vec<CaseInput>, Vec<StepOutcome>) {
        self.run_on(Device::flex())
    }

    /// [`Case::run`] on another device: the same weights, inputs and draws, for checking a
    /// backend against burn-flex.
    pub fn run_on(&self, device: Device) -> (Vec<NamedTensor>, Vec<CaseInput>, Vec<StepOutcome>) {
        let spec = self.spec();
        let device = device.autodiff();
        let mut setup = Setup::new(self, &spec, &device);
        let steps = setup.round(true);
        let (weights, inputs) = setup.finish();
        (weights, inputs, steps)
    }

    /// Runs `rounds` rounds on the case's minibatch as [`pigoal_agents::Agent::update`] runs them: each
    /// declared step's losses, one backward pass of their sum, one Adam step of every trained
    /// network it reaches (each tensor's gradient clipped), then the method's after-step (CURL's
    /// momentum update). The draws continue from round to round and are all recorded; the
    /// target networks stay the initial ones. This checks what one round's gradients cannot:
    /// the optimisers, the parameters a method leaves without a gradient, and the after-step.
    pub fn run_rounds(&self, rounds: usize) -> (Vec<NamedTensor>, Vec<CaseInput>, Rounds) {
        let spec = self.spec();
        let device = Device::flex().autodiff();
        let mut setup = Setup::new(self, &spec, &device);
        let losses = (0..rounds)
            .map(|_| setup.round(false).into_iter().flat_map(|step| step.losses).collect())
            .collect();
        let mut trained = Vec::new();
        setup.online.save_trained("nets", &mut trained);
        if let Some(own) = setup.method.own_networks_ref() {
            own.save_trained("method", &mut trained);
        }
        without_seed_axis(&mut trained);
        let (weights, inputs) = setup.finish();
        (weights, inputs, Rounds { losses, trained })
    }

    fn spec(&self) -> EnvSpec {
        EnvSpec {
            observation: InputForm::Image(ImageShape::new(SIDE, SIDE)),
            goal: self.goal.form(),
            num_actions: NUM_ACTIONS,
            max_steps: 10,
        }
    }
}

/// The outcome of several rounds: each round's losses by name, and every trained parameter
/// after the last round's step.
#[derive(Clone, Debug)]
pub struct Rounds {
    pub losses: Vec<Vec<(&'static str, f32)>>,
    pub trained: Vec<NamedTensor>,
}

/// One seed's tensors without their seed axis, as PyTorch's parameters are.
fn without_seed_axis(tensors: &mut [NamedTensor]) {
    for tensor in tensors {
        tensor.shape.remove(0);
    }
}

/// A freshly seeded agent's networks and optimisers, the case's minibatch and its recording
/// draws.
struct Setup<'a> {
    config: &'a AgentConfig,
    method_name: Method,
    online: Trained<QNets>,
    target: Target,
    method: Box<dyn GoalMethod>,
    optimizers: Vec<Adam>,
    inputs: MinibatchValues,
    batch: Transitions,
    draws: RecordingDraws<'a>,
    weights: Vec<NamedTensor>,
    spec: &'a EnvSpec,
}

impl<'a> Setup<'a> {
    fn new(case: &'a Case, spec: &'a EnvSpec, device: &'a Device) -> Self {
        let mut init = Init::new(&[11], device);
        let online = QNets::new(spec, LATENT_DIM, &mut init);
        let mut context = BuildContext {
            config: &case.config,
            spec: Some(spec),
            online: Some(&online),
            init: Some(&mut init),
        };
        let method = case.method.build(&mut context);
        let online = Trained::new(online);
        let target = Target::new(online.get().valid(), case.config.batch_size);
        let mut weights = Vec::new();
        online.save("nets", &mut weights);
        if let Some(own) = method.own_networks_ref() {
            own.save("method", &mut weights);
        }
        without_seed_axis(&mut weights);
        let inputs = MinibatchValues::new(spec);
        let batch = inputs.transitions(device);
        let draws = RecordingDraws {
            rng: EpisodeRng::seed_from_u64(5),
            goals: inputs.goals.clone(),
            pairs: (inputs.pair_goals.clone(), inputs.pair_states.clone()),
            spec,
            config: &case.config,
            device,
            recorded: Vec::new(),
        };
        let steps = case.method.declaration().steps.len();
        let optimizers =
            (0..case.config.step_optimizers.count(steps)).map(|_| Adam::new(&case.config, 1)).collect();
        Self {
            config: &case.config,
            method_name: case.method,
            online,
            target,
            method,
            optimizers,
            inputs,
            batch,
            draws,
            weights,
            spec,
        }
    }

    /// One round, step by step, each with its Adam step and after-step; with `gradients`, each
    /// step's gradients are kept (zeros for a parameter the step does not reach).
    fn round(&mut self, gradients: bool) -> Vec<StepOutcome> {
        let mut outcomes = Vec::new();
        for (index, step) in self.method_name.declaration().steps.iter().enumerate() {
            let mut round = Round {
                online: self.online.get(),
                target: &self.target,
                batch: &self.batch,
                config: self.config,
                draws: &mut self.draws,
            };
            let Some(StepLosses { losses, seeds, .. }) = self.method.step_losses(step, &mut round) else {
                continue;
            };
            let mut backward = NamedLoss::total(&losses).backward();
            let mut names = Vec::new();
            if gradients {
                self.online.save_trained("nets", &mut names);
                if let Some(own) = self.method.own_networks_ref() {
                    own.save_trained("method", &mut names);
                }
            }
            let losses = losses.into_iter().map(|l| (l.name, l.value.into_scalar::<f32>())).collect();
            let optimizer = &mut self.optimizers[self.config.step_optimizers.of_step(index)];
            let mut pass = optimizer.begin(self.config.learning_rate, seeds.as_deref());
            let mut stepped_gradients = Vec::new();
            step_trained(&mut self.online, self.method.as_mut(), &mut backward, &mut |value, gradient| {
                if gradients {
                    stepped_gradients.push(match &gradient {
                        Some(gradient) => gradient.clone().into_data().try_to_vec::<f32>().expect("f32"),
                        None => vec![0.0; value.dims()[0]],
                    });
                }
                pass.next(value, gradient)
            });
            drop(pass);
            let mut kept: Vec<NamedTensor> = names
                .into_iter()
                .zip(stepped_gradients)
                .map(|(named, values)| NamedTensor { values, ..named })
                .collect();
            without_seed_axis(&mut kept);
            self.method.after_step(step, self.online.get());
            outcomes.push(StepOutcome { step: step.name, losses, gradients: kept });
        }
        outcomes
    }

    /// The initial weights, and the inputs with every draw made.
    fn finish(self) -> (Vec<NamedTensor>, Vec<CaseInput>) {
        let mut inputs = self.inputs.named(self.spec);
        inputs.extend(self.draws.recorded);
        (self.weights, inputs)
    }
}

/// The case's minibatch and goal-state pairs as host values.
struct MinibatchValues {
    states: Vec<f32>,
    next_states: Vec<f32>,
    goals: Vec<f32>,
    actions: Vec<i64>,
    rewards: Vec<f32>,
    pair_goals: Vec<f32>,
    pair_states: Vec<f32>,
}

/// Deterministic values in [0, 1) for input `seed`, of `len` elements.
fn values(seed: usize, len: usize) -> Vec<f32> {
    (0..len).map(|i| ((i * 7919 + seed * 104_729 + (i * i) % 31) % 256) as f32 / 255.0).collect()
}

impl MinibatchValues {
    fn new(spec: &EnvSpec) -> Self {
        let (obs, goal) = (spec.observation.len(), spec.goal.len());
        let goal_row = |id: usize| -> Vec<f32> {
            match spec.goal {
                InputForm::Image(_) => values(1000 + id, goal),
                // Sentence-vector-like: centred, small.
                InputForm::Vector { .. } => values(1000 + id, goal).iter().map(|v| (v - 0.5) * 0.2).collect(),
            }
        };
        // Frames repeat too: pair i's next state is pair i + 1's state for the first half.
        let states: Vec<f32> = (0..BATCH).flat_map(|i| values(i % 6, obs)).collect();
        let next_states: Vec<f32> =
            (0..BATCH).flat_map(|i| values((i + 1) % 6 + if i < 4 { 0 } else { 10 }, obs)).collect();
        let rewards: Vec<f32> = (0..BATCH).map(|i| if i % 3 == 0 { 1.0 } else { 0.0 }).collect();
        Self {
            states,
            next_states,
            goals: GOAL_IDS.iter().flat_map(|&g| goal_row(g)).collect(),
            actions: (0..BATCH as i64).map(|i| (i * 5) % NUM_ACTIONS as i64).collect(),
            rewards,
            pair_goals: PAIR_GOALS.iter().flat_map(|&g| goal_row(g)).collect(),
            pair_states: PAIR_STATES.iter().flat_map(|&s| values(2000 + s, obs)).collect(),
        }
    }

    fn transitions(&self, device: &Device) -> Transitions {
        let vector = |values: &[f32]| Tensor::from_data(TensorData::new(values.to_vec(), [1, BATCH]), device);
        let (obs, goal) = (self.states.len() / BATCH, self.goals.len() / BATCH);
        Transitions {
            states: Inputs::new(&self.states, obs, 1, device),
            next_states: Inputs::new(&self.next_states, obs, 1, device),
            goals: Inputs::new(&self.goals, goal, 1, device),
            actions: Tensor::<3, Int>::from_data(
                TensorData::new(self.actions.clone(), [1, BATCH, 1]),
                device,
            ),
            rewards: vector(&self.rewards),
            terminal: vector(&self.rewards),
        }
    }

    fn named(&self, spec: &EnvSpec) -> Vec<CaseInput> {
        let (obs, goal) = (spec.observation.len(), spec.goal.len());
        let input = |name: &str, cols: usize, values: &[f32]| CaseInput {
            name: name.to_string(),
            shape: if cols == 1 { vec![values.len()] } else { vec![values.len() / cols, cols] },
            values: values.to_vec(),
        };
        let actions: Vec<f32> = self.actions.iter().map(|&a| a as f32).collect();
        vec![
            input("batch.states", obs, &self.states),
            input("batch.next_states", obs, &self.next_states),
            input("batch.goals", goal, &self.goals),
            input("batch.actions", 1, &actions),
            input("batch.rewards", 1, &self.rewards),
            input("batch.terminal", 1, &self.rewards),
            input("pairs.goals", goal, &self.pair_goals),
            input("pairs.goal_states", obs, &self.pair_states),
        ]
    }
}

/// Draws from a fixed generator, recorded as `draw.N.normal` / `draw.N.augmented_goals` in
/// the order they are made.
struct RecordingDraws<'a> {
    rng: EpisodeRng,
    goals: Vec<f32>,
    pairs: (Vec<f32>, Vec<f32>),
    spec: &'a EnvSpec,
    config: &'a AgentConfig,
    device: &'a Device,
    recorded: Vec<CaseInput>,
}

impl RecordingDraws<'_> {
    fn record(&mut self, kind: &str, cols: usize, values: &[f32]) {
        let name = format!("draw.{}.{kind}", self.recorded.len());
        self.recorded.push(CaseInput {
            name,
            shape: vec![values.len() / cols, cols],
            values: values.to_vec(),
        });
    }
}

impl Draws for RecordingDraws<'_> {
    fn normal(&mut self, rows: usize) -> Tensor<3> {
        let cols = self.config.latent_dim;
        let values: Vec<f32> = (0..rows * cols).map(|_| self.rng.sample(StandardNormal)).collect();
        self.record("normal", cols, &values);
        Tensor::from_data(TensorData::new(values, [1, rows, cols]), self.device)
    }

    fn normal_for(&mut self, rows: usize, seeds: &[bool]) -> Tensor<3> {
        assert_eq!(seeds, [true], "the case's one seed has its pairs");
        self.normal(rows)
    }

    fn augmented_goals(&mut self) -> Inputs {
        let (shift, amplitude) = (self.config.augment_shift, self.config.augment_amplitude);
        let view = augment(&self.goals, self.spec.goal, shift, amplitude, &mut self.rng);
        self.record("augmented_goals", self.spec.goal.len(), &view);
        Inputs::new(&view, self.spec.goal.len(), 1, self.device)
    }

    fn goal_state_pairs(&mut self) -> GoalStatePairs {
        let (goals, states) = &self.pairs;
        GoalStatePairs {
            goals: Inputs::new(goals, self.spec.goal.len(), 1, self.device),
            goal_states: Inputs::new(states, self.spec.observation.len(), 1, self.device),
            real: vec![true],
        }
    }
}
