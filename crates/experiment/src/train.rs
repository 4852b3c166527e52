//! The training loop of Algorithm 1 over N environments in lock step: act (one batched forward
//! pass), step, record the transitions, update every `train_frequency` environment steps;
//! log every `log_interval` steps, evaluate the greedy policy every `eval_interval` steps.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use burn::tensor::Device;
use pigoal_agents::{Agent, AgentConfig, AgentError, Method};
use pigoal_envs::{EmptyPoolError, GoalMdp, GoalPool, TabularEnv, VecEnv};

use crate::evaluate::evaluate;
use crate::metrics::MetricsRow;

/// The seed of the evaluation episodes: one fixed set for every run, so runs compare.
pub const EVAL_SEED: u64 = 0x00E7_A15E;
/// Training success rate is over this many most recent episodes.
const RECENT_EPISODES: usize = 100;

/// What to train, for how long, and how often to log and evaluate.
#[derive(Clone, Debug)]
pub struct TrainSpec {
    pub method: Method,
    pub agent: AgentConfig,
    /// Seed of the networks, the agent's generator and the training episodes.
    pub seed: u64,
    /// Environment steps to train for.
    pub steps: usize,
    pub log_interval: usize,
    pub eval_interval: usize,
    pub eval_episodes: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Agent(#[from] AgentError),
    #[error(transparent)]
    EmptyPool(#[from] EmptyPoolError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// Trains an agent on `world`; `on_row` receives each metrics row as it is made.
pub fn train(
    world: &Arc<GoalMdp>,
    spec: &TrainSpec,
    device: Device,
    mut on_row: impl FnMut(&MetricsRow) -> std::io::Result<()>,
) -> Result<Agent, TrainError> {
    let num_envs = spec.agent.num_envs;
    let envs =
        (0..num_envs).map(|_| TabularEnv::new(world.clone(), GoalPool::Train)).collect::<Result<_, _>>()?;
    let mut vec_env = VecEnv::new(envs, spec.seed).expect("environments of one world share a spec");
    let mut agent =
        Agent::new(spec.method, spec.agent.clone(), *world.spec(), device, spec.seed, spec.steps)?;
    agent.begin(vec_env.batch())?;

    let mut recent = VecDeque::with_capacity(RECENT_EPISODES);
    let mut episodes = 0;
    let mut interval = Interval::new(spec.method);
    while agent.env_steps() < spec.steps {
        let before = agent.env_steps();
        let actions = agent.act(vec_env.batch());
        vec_env.step(actions);
        if let Some(stats) = agent.observe(vec_env.batch()) {
            interval.add(&stats.losses, stats.q_mean);
        }
        for episode in vec_env.finished_episodes().iter().flatten() {
            episodes += 1;
            if recent.len() == RECENT_EPISODES {
                recent.pop_front();
            }
            recent.push_back(episode.reached);
        }
        let now = agent.env_steps();
        let crossed = |every: usize| now / every > before / every || now >= spec.steps;
        if crossed(spec.log_interval) {
            let eval_success_rate = if crossed(spec.eval_interval) {
                Some(
                    evaluate(&agent, world, GoalPool::Train, spec.eval_episodes, num_envs, EVAL_SEED)?
                        .success_rate(),
                )
            } else {
                None
            };
            let row = interval.finish(&agent, episodes, &recent, eval_success_rate);
            on_row(&row)?;
        }
    }
    Ok(agent)
}

/// Sums of the losses over the updates of one logging interval.
struct Interval {
    loss_names: &'static [&'static str],
    sums: Vec<f64>,
    counts: Vec<usize>,
    q_sum: f64,
    updates: usize,
    started: Instant,
    start_steps: usize,
}

impl Interval {
    fn new(method: Method) -> Self {
        let loss_names = method.loss_names();
        Self {
            loss_names,
            sums: vec![0.0; loss_names.len()],
            counts: vec![0; loss_names.len()],
            q_sum: 0.0,
            updates: 0,
            started: Instant::now(),
            start_steps: 0,
        }
    }

    fn add(&mut self, losses: &[(&'static str, f32)], q_mean: f32) {
        for (name, value) in losses {
            if let Some(i) = self.loss_names.iter().position(|n| n == name) {
                self.sums[i] += *value as f64;
                self.counts[i] += 1;
            }
        }
        self.q_sum += q_mean as f64;
        self.updates += 1;
    }

    fn finish(
        &mut self,
        agent: &Agent,
        episodes: usize,
        recent: &VecDeque<bool>,
        eval: Option<f64>,
    ) -> MetricsRow {
        let elapsed = self.started.elapsed().as_secs_f64();
        let row = MetricsRow {
            env_steps: agent.env_steps(),
            episodes,
            train_success_rate: recent.iter().filter(|&&r| r).count() as f64 / recent.len().max(1) as f64,
            eval_success_rate: eval,
            epsilon: agent.exploration_rate(),
            losses: self
                .loss_names
                .iter()
                .enumerate()
                .map(|(i, name)| (*name, self.sums[i] / self.counts[i] as f64))
                .collect(),
            q_mean: self.q_sum / self.updates as f64,
            sps: (agent.env_steps() - self.start_steps) as f64 / elapsed,
        };
        *self = Self { start_steps: agent.env_steps(), ..Self::new(agent.method()) };
        row
    }
}
