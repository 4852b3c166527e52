//! The training loop of Algorithm 1 over N environments in lock step: act (one batched forward
//! pass), step, record the transitions, update every `train_frequency` environment steps; log
//! every `log_interval` steps, evaluate the greedy policy every `eval_interval` steps, and
//! checkpoint every `checkpoint_interval` steps, each at a logging row.
//!
//! A [`Training`] can be checkpointed and resumed: the agent's snapshot plus the
//! environments' generators and running episodes and the loop's recent successes. Resumed, it
//! produces the same rows as the run that never stopped, bit for bit on CPU (tested).

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use burn::tensor::Device;
use pigoal_agents::{Agent, AgentError, Method, SnapshotError};
use pigoal_envs::{EmptyPoolError, GoalMdp, GoalPool, TabularEnv, VecEnv, VecEnvState};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::Checkpoint;
use crate::evaluate::{Evaluation, evaluate};
use crate::metrics::MetricsRow;
use crate::run_config::RunConfig;
use crate::trajectories::Trajectories;

/// The seed of the evaluation episodes: one fixed set for every run, so runs compare.
pub const EVAL_SEED: u64 = 0x00E7_A15E;
/// Training success rate is over this many most recent episodes.
const RECENT_EPISODES: usize = 100;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Agent(#[from] AgentError),
    #[error(transparent)]
    EmptyPool(#[from] EmptyPoolError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("cannot resume: {0}")]
    Resume(String),
    #[error("{0}")]
    Pretrain(String),
    #[error(
        "loss {loss} became {value} at step {step}: training stopped (the last good checkpoint is kept; try a lower learning_rate or max_grad_norm)"
    )]
    NonFinite { loss: String, value: f32, step: usize },
}

impl From<SnapshotError> for TrainError {
    fn from(error: SnapshotError) -> Self {
        TrainError::Resume(error.0)
    }
}

/// What a run reports as it goes: metrics rows with their evaluations, and checkpoints due.
pub trait Observer {
    /// A metrics row, with the evaluations run for it (train goals first, then held-out).
    fn row(&mut self, row: &MetricsRow, evaluations: &[(GoalPool, Evaluation)]) -> std::io::Result<()>;
    /// A checkpoint is due: `training` is between steps, right after the row just reported.
    fn checkpoint(&mut self, training: &Training) -> std::io::Result<()>;
    /// The environment steps done so far, after every step (for a progress bar).
    fn progress(&mut self, _env_steps: usize) {}
}

/// What pre-training ψ did, for the run's record: the environment steps the data cost are
/// counted here, apart from the run's own.
#[derive(Clone, Debug, Serialize)]
pub struct PretrainSummary {
    pub steps: usize,
    pub data_env_steps: usize,
    pub data_policy: String,
    pub first_losses: Vec<(String, f32)>,
    pub last_losses: Vec<(String, f32)>,
}

/// The loop's own state beyond the agent, as saved in a checkpoint.
#[derive(Serialize, Deserialize)]
struct LoopState {
    vec_env: VecEnvState,
    recent: VecDeque<bool>,
    episodes: usize,
    last_checkpoint: usize,
}

/// Wall-clock rates of a process's part of a run, evaluations and checkpoints included.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Timings {
    pub seconds: f64,
    pub env_steps_per_second: f64,
    pub updates_per_second: f64,
    /// Mean time of one batched ε-greedy action selection for all environments.
    pub action_latency_ms: f64,
}

struct Clock {
    started: Instant,
    start_steps: usize,
    start_updates: usize,
    acting: std::time::Duration,
    act_calls: usize,
}

impl Clock {
    fn new(agent: &Agent) -> Self {
        Self {
            started: Instant::now(),
            start_steps: agent.env_steps(),
            start_updates: agent.updates(),
            acting: std::time::Duration::ZERO,
            act_calls: 0,
        }
    }
}

/// A run in progress: the agent, its environments and the loop's counters.
pub struct Training {
    world: Arc<GoalMdp>,
    config: RunConfig,
    agent: Agent,
    vec_env: VecEnv<TabularEnv>,
    recent: VecDeque<bool>,
    episodes: usize,
    last_checkpoint: usize,
    timings: Clock,
}

impl Training {
    /// A fresh run of `config` on `world` (built from `config.env`).
    pub fn new(world: Arc<GoalMdp>, config: RunConfig, device: Device) -> Result<Self, TrainError> {
        let num_envs = config.agent.num_envs;
        let envs = (0..num_envs)
            .map(|_| TabularEnv::new(world.clone(), GoalPool::Train))
            .collect::<Result<_, _>>()?;
        let vec_env = VecEnv::new(envs, config.seed).expect("environments of one world share a spec");
        let mut agent = Agent::new(
            config.method,
            config.agent.clone(),
            *world.spec(),
            device,
            config.seed,
            config.steps,
        )?;
        agent.begin(vec_env.batch())?;
        Ok(Self {
            world,
            config,
            timings: Clock::new(&agent),
            agent,
            vec_env,
            recent: VecDeque::with_capacity(RECENT_EPISODES),
            episodes: 0,
            last_checkpoint: 0,
        })
    }

    /// Continues the run saved in `checkpoint`, whose configuration must be `config`.
    pub fn resume(
        world: Arc<GoalMdp>,
        config: RunConfig,
        device: Device,
        checkpoint: Checkpoint,
    ) -> Result<Self, TrainError> {
        let mut training = Self::new(world, config, device)?;
        training.agent.restore(checkpoint.agent)?;
        let state: LoopState = postcard::from_bytes(&checkpoint.training)
            .map_err(|e| TrainError::Resume(format!("the training state does not decode: {e}")))?;
        training.vec_env.restore(state.vec_env).map_err(TrainError::Resume)?;
        training.recent = state.recent;
        training.episodes = state.episodes;
        training.last_checkpoint = state.last_checkpoint;
        training.timings = Clock::new(&training.agent);
        if training.agent.env_steps() != checkpoint.env_steps {
            return Err(TrainError::Resume("the agent and the checkpoint disagree on the step".into()));
        }
        Ok(training)
    }

    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// How fast this process has run: since it started or resumed the run.
    pub fn timings(&self) -> Timings {
        let seconds = self.timings.started.elapsed().as_secs_f64();
        Timings {
            seconds,
            env_steps_per_second: (self.agent.env_steps() - self.timings.start_steps) as f64 / seconds,
            updates_per_second: (self.agent.updates() - self.timings.start_updates) as f64 / seconds,
            action_latency_ms: 1e3 * self.timings.acting.as_secs_f64() / self.timings.act_calls.max(1) as f64,
        }
    }

    /// Pre-trains ψ as the configuration's `pretrain` says (nothing when it is absent), before
    /// the first step: each gradient step of Eq. (3) on `batch_size` adjacent pairs drawn from
    /// the trajectories with a generator of the run's seed.
    pub fn pretrain(&mut self) -> Result<Option<PretrainSummary>, TrainError> {
        let Some(pretrain) = self.config.pretrain.clone() else { return Ok(None) };
        let data = Trajectories::read(&pretrain.data).map_err(TrainError::Pretrain)?;
        if data.env != self.world.name()
            || data.layout_seed != self.world.layout_seed()
            || data.frame_len != self.world.spec().observation.len()
        {
            return Err(TrainError::Pretrain(format!(
                "trajectories {} are of {} (layout seed {}, {} pixels a frame), not of this run's {} (layout seed {}, {} pixels)",
                pretrain.data.display(),
                data.env,
                data.layout_seed,
                data.frame_len,
                self.world.name(),
                self.world.layout_seed(),
                self.world.spec().observation.len()
            )));
        }
        let mut rng = pigoal_envs::EpisodeRng::seed_from_u64(self.config.seed);
        rng.set_stream(0x09E7_4A10);
        let (mut states, mut next) = (Vec::new(), Vec::new());
        let mut summary = PretrainSummary {
            steps: pretrain.steps,
            data_env_steps: data.env_steps(),
            data_policy: data.policy.clone(),
            first_losses: Vec::new(),
            last_losses: Vec::new(),
        };
        let starts = data.pair_starts();
        for step in 0..pretrain.steps {
            data.sample_pairs(&starts, self.config.agent.batch_size, &mut rng, &mut states, &mut next);
            let losses = self.agent.pretrain_state_encoder(&states, &next)?;
            if let Some((name, value)) = losses.iter().find(|(_, v)| !v.is_finite()) {
                return Err(TrainError::NonFinite {
                    loss: format!("{name} (pre-training)"),
                    value: *value,
                    step,
                });
            }
            let losses: Vec<(String, f32)> = losses.into_iter().map(|(n, v)| (n.to_string(), v)).collect();
            if step == 0 {
                summary.first_losses = losses.clone();
            }
            summary.last_losses = losses;
        }
        Ok(Some(summary))
    }

    pub fn env_steps(&self) -> usize {
        self.agent.env_steps()
    }

    pub fn is_finished(&self) -> bool {
        self.agent.env_steps() >= self.config.steps
    }

    /// The run's state now, with its configuration as `config.toml` holds it.
    pub fn checkpoint(&self) -> Checkpoint {
        let state = LoopState {
            vec_env: self.vec_env.state(),
            recent: self.recent.clone(),
            episodes: self.episodes,
            last_checkpoint: self.agent.env_steps(),
        };
        Checkpoint {
            env_steps: self.agent.env_steps(),
            config_toml: self.config.to_toml(),
            agent: self.agent.snapshot(),
            training: postcard::to_stdvec(&state).expect("the loop state serialises"),
        }
    }

    /// Trains until the configured number of steps, reporting to `observer`.
    pub fn run(&mut self, observer: &mut impl Observer) -> Result<(), TrainError> {
        let schedule = self.config.schedule.clone();
        let num_envs = self.config.agent.num_envs;
        let mut interval = Interval::new(self.config.method, self.agent.env_steps());
        let mut last_eval = self.agent.env_steps();
        while !self.is_finished() {
            let before = self.agent.env_steps();
            let acting = Instant::now();
            let actions = self.agent.act(self.vec_env.batch());
            self.timings.acting += acting.elapsed();
            self.timings.act_calls += 1;
            self.vec_env.step(actions);
            if let Some(stats) = self.agent.observe(self.vec_env.batch()) {
                let step = self.agent.env_steps();
                let q = [("q_mean", stats.q_mean)];
                if let Some((name, value)) = stats.losses.iter().chain(&q).find(|(_, v)| !v.is_finite()) {
                    return Err(TrainError::NonFinite { loss: name.to_string(), value: *value, step });
                }
                interval.add(&stats.losses, stats.q_mean);
            }
            for episode in self.vec_env.finished_episodes().iter().flatten() {
                self.episodes += 1;
                if self.recent.len() == RECENT_EPISODES {
                    self.recent.pop_front();
                }
                self.recent.push_back(episode.reached);
            }
            let now = self.agent.env_steps();
            observer.progress(now);
            let (finished, crossed) =
                (now >= self.config.steps, |every: usize, since: usize| now / every > since / every);
            if !(crossed(schedule.log_interval, before) || finished) {
                continue;
            }
            let mut evaluations = Vec::new();
            if crossed(schedule.eval_interval, last_eval) || finished {
                last_eval = now;
                for pool in [GoalPool::Train, GoalPool::HeldOut] {
                    if !self.world.goals(pool).is_empty() {
                        let evaluation = evaluate(
                            &self.agent,
                            &self.world,
                            pool,
                            schedule.eval_episodes,
                            num_envs,
                            EVAL_SEED,
                            schedule.eval_epsilon,
                        )?;
                        evaluations.push((pool, evaluation));
                    }
                }
            }
            let rate = |pool| evaluations.iter().find(|(p, _)| *p == pool).map(|(_, e)| e.success_rate());
            let row = interval.finish(
                &self.agent,
                self.episodes,
                &self.recent,
                rate(GoalPool::Train),
                rate(GoalPool::HeldOut),
            );
            observer.row(&row, &evaluations)?;
            if crossed(schedule.checkpoint_interval, self.last_checkpoint) || finished {
                self.last_checkpoint = now;
                observer.checkpoint(self)?;
            }
        }
        Ok(())
    }
}

/// The agent saved in `checkpoint` of a run of `config`, for evaluation or analysis.
pub fn load_agent(
    world: &GoalMdp,
    config: &RunConfig,
    device: Device,
    checkpoint: Checkpoint,
) -> Result<Agent, TrainError> {
    let mut agent =
        Agent::new(config.method, config.agent.clone(), *world.spec(), device, config.seed, config.steps)?;
    agent.restore(checkpoint.agent)?;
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
    fn new(method: Method, start_steps: usize) -> Self {
        let loss_names = method.loss_names();
        Self {
            loss_names,
            sums: vec![0.0; loss_names.len()],
            counts: vec![0; loss_names.len()],
            q_sum: 0.0,
            updates: 0,
            started: Instant::now(),
            start_steps,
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
        held_out: Option<f64>,
    ) -> MetricsRow {
        let elapsed = self.started.elapsed().as_secs_f64();
        let row = MetricsRow {
            env_steps: agent.env_steps(),
            episodes,
            train_success_rate: recent.iter().filter(|&&r| r).count() as f64 / recent.len().max(1) as f64,
            eval_success_rate: eval,
            held_out_success_rate: held_out,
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
        *self = Self::new(agent.method(), agent.env_steps());
        row
    }
}
