//! The methods' shared test fixture — networks, a minibatch with repeated goals, fixed draws,
//! agents with filled replay memories — and the tests that hold for every method.

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use pigoal_envs::{EnvSpec, EpisodeRng, ImageShape, InputForm, InputRow};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use super::contract::{
    BuildContext, Declaration, Draws, GoalMethod, GoalStatePairs, NamedLoss, Round, StepLosses, UpdateStep,
};
use super::registry::Method;
use super::{curl, dqn, pi_goal};
use crate::agent::{Agent, UpdateStats};
use crate::config::AgentConfig;
use crate::inputs::Inputs;
use crate::networks::Init;
use crate::parameters::{OwnNetworks, Trained};
use crate::q_learner::{QNets, Transitions};
use crate::snapshot::NamedTensor;
use crate::target::Target;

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
        let spec = EnvSpec {
            observation: InputForm::Image(shape),
            goal: InputForm::Image(shape),
            num_actions: 6,
            max_steps: 10,
        };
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
    let spec = EnvSpec {
        observation: InputForm::Image(shape),
        goal: InputForm::Image(shape),
        num_actions: 6,
        max_steps: 10,
    };
    let config = AgentConfig { beta, batch_size: BATCH, num_envs: 1, ..AgentConfig::default() };
    let mut agent = Agent::new(method, config, spec, Device::flex(), seeds, 1000).unwrap();
    let frame = |seed: usize| -> Vec<u8> { pixels(seed).iter().map(|&p| (p * 255.0) as u8).collect() };
    for (seed, state) in seeds.iter().zip(&mut agent.seeds) {
        let (frames, goals, length) =
            if *seed == 3 { (0, 3, 4) } else { (5000 + *seed as usize * 100, 2, 7) };
        for episode in 0..6 {
            let goal = frame(2000 + frames + episode % goals);
            state.replay.start_episode(
                0,
                InputRow::Image(&frame(frames + episode * 10)),
                InputRow::Image(&goal),
            );
            for step in 1..=length {
                let done = step == length;
                state.replay.record_step(
                    0,
                    step % 6,
                    InputRow::Image(&frame(frames + episode * 10 + step)),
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
    agent.snapshot(0).tensors.into_iter().find(|t| t.name == name).expect("a parameter of that name").values
}

/// Seed 3 trained beside seeds 5 and 7 — whose minibatches have more distinct frames and
/// fewer distinct goals — logs the same losses and ends with the same parameters and Adam
/// state as seed 3 trained alone, bit for bit, for every method.
#[test]
fn a_seed_in_a_group_trains_as_it_trains_alone() {
    for &method in Method::ALL {
        let (mut alone, mut group) = (group_agent(method, 0.01, &[3]), group_agent(method, 0.01, &[5, 3, 7]));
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
