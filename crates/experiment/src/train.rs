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
use pigoal_envs::{
    EmptyPoolError, GoalMdp, GoalPool, GoalSchedule, ObservationBatch, RestoreError, ResumableEnv, VecEnv,
    VecEnvState, World,
};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::Checkpoint;
use crate::evaluate::{Evaluation, evaluate};
use crate::metrics::MetricsRow;
use crate::run_config::RunConfig;
use crate::trajectories::{Trajectories, TrajectoriesError};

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
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The checkpoint disagrees with itself or with this run, as the message says.
    #[error("cannot resume: {0}")]
    Resume(String),
    #[error("cannot resume: the training state does not decode")]
    StateDecode(#[source] postcard::Error),
    #[error("cannot resume the agent")]
    Snapshot(#[from] SnapshotError),
    #[error("cannot resume the environments")]
    Environments(#[from] RestoreError),
    #[error(transparent)]
    Trajectories(#[from] TrajectoriesError),
    /// The pre-training data are of another world.
    #[error("{0}")]
    Pretrain(String),
    #[error("{0}")]
    Group(String),
    #[error(
        "loss {loss} became {value} at step {step}: training stopped (the last good checkpoint is kept; try a lower learning_rate or max_grad_norm)"
    )]
    NonFinite { loss: String, value: f32, step: usize },
    #[error(
        "loss {loss} reached {value} at step {step}, beyond {DIVERGENCE_BOUND:e}: training diverged and stopped (the last good checkpoint is kept; try a lower learning_rate or max_grad_norm)"
    )]
    Diverged { loss: String, value: f32, step: usize },
    /// The observer asked the run to stop (a signal): it is between steps, at `step`.
    #[error("interrupted at step {step}")]
    Interrupted { step: usize },
}

/// The largest magnitude a loss or the mean Q value may reach before a run counts as diverged.
/// Rewards are 0 or 1, so |Q| ≤ 1/(1−γ) (100 at γ = 0.99) and every loss of the ten methods
/// stays within a few thousand (the VAE's summed reconstruction of a 64×64 image at most);
/// 10⁶ is far beyond both, and far below where f32 overflows.
pub const DIVERGENCE_BOUND: f32 = 1e6;

impl TrainError {
    /// Whether the error is a checkpoint that cannot be continued here.
    pub fn cannot_resume(&self) -> bool {
        matches!(
            self,
            TrainError::Resume(_)
                | TrainError::StateDecode(_)
                | TrainError::Snapshot(_)
                | TrainError::Environments(_)
        )
    }
}

/// What runs report as they go: each seed's metrics rows with their evaluations, and
/// checkpoints due. `seed` is the run's place in its group (0 for a single run).
pub trait Observer {
    /// A metrics row of seed `seed`, with the evaluations run for it (train goals first, then
    /// held-out).
    fn row(
        &mut self,
        seed: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()>;
    /// A checkpoint of seed `seed` is due: `training` is between steps, right after the rows
    /// just reported ([`Training::checkpoint`]).
    fn checkpoint<W: World>(&mut self, seed: usize, training: &Training<W>) -> std::io::Result<()>;
    /// The environment steps done so far, after every step (for a progress bar).
    fn progress(&mut self, _env_steps: usize) {}
    /// Whether the run should stop now (a signal came): asked between steps, after any rows
    /// and checkpoints due; the run then ends with [`TrainError::Interrupted`].
    fn stop_requested(&self) -> bool {
        false
    }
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
#[serde(bound = "P: Serialize + serde::de::DeserializeOwned")]
struct LoopState<P> {
    vec_env: VecEnvState<P>,
    recent: VecDeque<bool>,
    episodes: usize,
    last_checkpoint: usize,
    /// The step of the last evaluation.
    last_eval: usize,
    /// The logging interval's sums so far: a checkpoint between rows (a signal's) resumes
    /// to the rows it would have written.
    interval: IntervalSums,
}

/// Wall-clock rates of a process's part of a run, evaluations and checkpoints included.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Timings {
    pub seconds: f64,
    pub env_steps_per_second: f64,
    pub updates_per_second: f64,
    /// Mean time of one batched ε-greedy action selection for all environments.
    pub action_latency_ms: f64,
    /// What the rounds of updates cost (all seeds of a group together): FLOPs, Adam's bytes
    /// and the time of each part.
    #[serde(skip)]
    pub rounds: pigoal_agents::RoundWork,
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

/// Runs in progress: the agent of their seeds (one computation), and each seed's environments
/// and counters. A single run is a group of one. Generic over the [`World`]: a finite table
/// ([`GoalMdp`], what the command line trains on) or any world of the user's.
pub struct Training<W: World = GoalMdp> {
    world: Arc<W>,
    agent: Agent,
    runs: Vec<SeedRun<W::Env>>,
    timings: Clock,
    /// The step of the last evaluation (all seeds evaluate together).
    last_eval: usize,
}

/// One seed's run: its configuration, environments and counters.
struct SeedRun<E> {
    config: RunConfig,
    vec_env: VecEnv<E>,
    recent: VecDeque<bool>,
    episodes: usize,
    last_checkpoint: usize,
    interval: Interval,
}

impl<W: World> Training<W> {
    /// A fresh run of `config` on `world` (built from `config.env`, or the user's own: the
    /// run then ignores `config.env`).
    pub fn new(world: Arc<W>, config: RunConfig, device: Device) -> Result<Self, TrainError> {
        Self::group(world, vec![config], device)
    }

    /// Fresh runs of `configs`, which differ in their seed only, trained as one computation
    /// (the seed axis of pigoal-agents): each seed computes what it would alone.
    pub fn group(world: Arc<W>, configs: Vec<RunConfig>, device: Device) -> Result<Self, TrainError> {
        let first =
            configs.first().ok_or_else(|| TrainError::Group("a group needs at least one run".into()))?;
        for config in &configs[1..] {
            let same_but_seed = RunConfig { seed: first.seed, ..config.clone() };
            if let Some(difference) = first.first_difference(&same_but_seed) {
                return Err(TrainError::Group(format!(
                    "runs of one group differ in their seed only, seed {} differs in {difference}",
                    config.seed
                )));
            }
        }
        if configs.len() > 1 && first.pretrain.is_some() {
            return Err(TrainError::Group(
                "pre-training ψ trains one seed at a time (accepted: one seed)".into(),
            ));
        }
        let seeds: Vec<u64> = configs.iter().map(|c| c.seed).collect();
        let agent =
            Agent::new(first.method, first.agent.clone(), *world.spec(), device, &seeds, first.steps)?;
        let runs = configs
            .into_iter()
            .map(|config| {
                if world.goals(GoalPool::Train).is_empty() {
                    return Err(
                        EmptyPoolError { env: world.name().to_string(), pool: GoalPool::Train }.into()
                    );
                }
                let envs = (0..config.agent.num_envs)
                    .map(|_| W::env(&world, GoalSchedule::uniform(GoalPool::Train)))
                    .collect();
                let vec_env = VecEnv::new(envs, config.seed).expect("environments of one world share a spec");
                Ok(SeedRun {
                    interval: Interval::new(config.method, 0),
                    config,
                    vec_env,
                    recent: VecDeque::with_capacity(RECENT_EPISODES),
                    episodes: 0,
                    last_checkpoint: 0,
                })
            })
            .collect::<Result<Vec<_>, TrainError>>()?;
        let mut training = Self { world, timings: Clock::new(&agent), agent, runs, last_eval: 0 };
        let Self { agent, runs, .. } = &mut training;
        agent.begin(&runs.iter().map(|run| run.vec_env.batch()).collect::<Vec<_>>())?;
        Ok(training)
    }

    /// Continues the run saved in `checkpoint`, whose configuration must be `config`.
    pub fn resume(
        world: Arc<W>,
        config: RunConfig,
        device: Device,
        checkpoint: Checkpoint,
    ) -> Result<Self, TrainError> {
        Self::resume_group(world, vec![config], device, vec![checkpoint])
    }

    /// Continues the runs saved in `checkpoints`, one per configuration of `configs`, all at
    /// the same step.
    pub fn resume_group(
        world: Arc<W>,
        configs: Vec<RunConfig>,
        device: Device,
        checkpoints: Vec<Checkpoint>,
    ) -> Result<Self, TrainError> {
        let mut training = Self::group(world, configs, device)?;
        let step = checkpoints.first().map(|c| c.env_steps);
        if let Some(other) = checkpoints.iter().find(|c| Some(c.env_steps) != step) {
            return Err(TrainError::Resume(format!(
                "the group's checkpoints are of different steps ({} and {}): resume its runs one by one",
                step.unwrap_or(0),
                other.env_steps
            )));
        }
        let mut states = Vec::new();
        let mut snapshots = Vec::new();
        for checkpoint in checkpoints {
            let state: LoopState<<W::Env as ResumableEnv>::Episode> =
                postcard::from_bytes(&checkpoint.training).map_err(TrainError::StateDecode)?;
            states.push(state);
            snapshots.push(checkpoint.agent);
        }
        training.agent.restore(snapshots)?;
        for (run, state) in training.runs.iter_mut().zip(states) {
            run.vec_env.restore(state.vec_env)?;
            run.recent = state.recent;
            run.episodes = state.episodes;
            run.last_checkpoint = state.last_checkpoint;
            run.interval = Interval::new(run.config.method, training.agent.env_steps());
            if state.interval.sums.len() != run.interval.sums.sums.len()
                || state.last_eval > training.agent.env_steps()
            {
                return Err(TrainError::Resume("the training state is inconsistent".into()));
            }
            run.interval.sums = state.interval;
            training.last_eval = state.last_eval;
        }
        training.timings = Clock::new(&training.agent);
        if Some(training.agent.env_steps()) != step {
            return Err(TrainError::Resume("the agent and the checkpoint disagree on the step".into()));
        }
        Ok(training)
    }

    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// How many seeds the group trains.
    pub fn num_seeds(&self) -> usize {
        self.runs.len()
    }

    /// The configuration of seed `seed`'s run.
    pub fn config(&self, seed: usize) -> &RunConfig {
        &self.runs[seed].config
    }

    /// How fast this process has run: since it started or resumed the run.
    pub fn timings(&self) -> Timings {
        let seconds = self.timings.started.elapsed().as_secs_f64();
        Timings {
            seconds,
            env_steps_per_second: (self.agent.env_steps() - self.timings.start_steps) as f64 / seconds,
            updates_per_second: (self.agent.updates() - self.timings.start_updates) as f64 / seconds,
            action_latency_ms: 1e3 * self.timings.acting.as_secs_f64() / self.timings.act_calls.max(1) as f64,
            rounds: self.agent.round_work(),
        }
    }

    /// Pre-trains ψ as the configuration's `pretrain` says (nothing when it is absent), before
    /// the first step: each gradient step of Eq. (3) on `batch_size` adjacent pairs drawn from
    /// the trajectories with a generator of the run's seed.
    pub fn pretrain(&mut self) -> Result<Option<PretrainSummary>, TrainError> {
        let config = &self.runs[0].config;
        let Some(pretrain) = config.pretrain.clone() else { return Ok(None) };
        let data = Trajectories::read(&pretrain.data)?;
        if data.env != self.world.name()
            || data.layout_seed != self.world.layout_seed()
            || data.frame_len != self.world.spec().observation.len()
            || !data.frames.matches(&self.world.spec().observation)
        {
            let form = |images: bool| if images { "pixels" } else { "floats" };
            return Err(TrainError::Pretrain(format!(
                "trajectories {} are of {} (layout seed {}, {} {} a frame), not of this run's {} (layout seed {}, {} {})",
                pretrain.data.display(),
                data.env,
                data.layout_seed,
                data.frame_len,
                form(matches!(data.frames, pigoal_envs::InputRows::Images(_))),
                self.world.name(),
                self.world.layout_seed(),
                self.world.spec().observation.len(),
                form(self.world.spec().observation.image().is_some()),
            )));
        }
        let (seed, batch_size) = (config.seed, config.agent.batch_size);
        let mut rng = pigoal_envs::EpisodeRng::seed_from_u64(seed);
        rng.set_stream(0x09E7_4A10);
        let mut summary = PretrainSummary {
            steps: pretrain.steps,
            data_env_steps: data.env_steps(),
            data_policy: data.policy.clone(),
            first_losses: Vec::new(),
            last_losses: Vec::new(),
        };
        let starts = data.pair_starts();
        for step in 0..pretrain.steps {
            let (states, next) = data.sample_pairs(&starts, batch_size, &mut rng);
            let losses = self.agent.pretrain_state_encoder(&states, &next)?.swap_remove(0);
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
        self.agent.env_steps() >= self.runs[0].config.steps
    }

    /// Seed `seed`'s run's state now, with its configuration as `config.toml` holds it: the
    /// checkpoint it would have trained alone.
    pub fn checkpoint(&self, seed: usize) -> Checkpoint {
        let run = &self.runs[seed];
        let state = LoopState {
            vec_env: run.vec_env.state(),
            recent: run.recent.clone(),
            episodes: run.episodes,
            last_checkpoint: run.last_checkpoint,
            last_eval: self.last_eval,
            interval: run.interval.sums.clone(),
        };
        Checkpoint {
            env_steps: self.agent.env_steps(),
            config_toml: run.config.to_toml(),
            agent: self.agent.snapshot(seed),
            training: postcard::to_stdvec(&state).expect("the loop state serialises"),
        }
    }

    /// Trains until the configured number of steps, reporting each seed's rows and
    /// checkpoints to `observer`.
    pub fn run(&mut self, observer: &mut impl Observer) -> Result<(), TrainError> {
        let schedule = self.runs[0].config.schedule.clone();
        let (steps, num_envs) = (self.runs[0].config.steps, self.runs[0].config.agent.num_envs);
        while !self.is_finished() {
            let before = self.agent.env_steps();
            let acting = Instant::now();
            let batches: Vec<&ObservationBatch> = self.runs.iter().map(|run| run.vec_env.batch()).collect();
            self.agent.act(&batches);
            self.timings.acting += acting.elapsed();
            self.timings.act_calls += 1;
            for (seed, run) in self.runs.iter_mut().enumerate() {
                run.vec_env.step(self.agent.actions(seed));
            }
            let batches: Vec<&ObservationBatch> = self.runs.iter().map(|run| run.vec_env.batch()).collect();
            if let Some(all) = self.agent.observe(&batches) {
                let step = self.agent.env_steps();
                let grouped = self.runs.len() > 1;
                for (run, stats) in self.runs.iter_mut().zip(all) {
                    let q = [("q_mean", stats.q_mean)];
                    let out_of_bounds = |(_, v): &&(&str, f32)| !v.is_finite() || v.abs() > DIVERGENCE_BOUND;
                    if let Some((name, value)) = stats.losses.iter().chain(&q).find(out_of_bounds) {
                        let loss = if grouped {
                            format!("{name} of seed {}", run.config.seed)
                        } else {
                            name.to_string()
                        };
                        let value = *value;
                        return Err(if value.is_finite() {
                            TrainError::Diverged { loss, value, step }
                        } else {
                            TrainError::NonFinite { loss, value, step }
                        });
                    }
                    run.interval.add(&stats.losses, stats.q_mean);
                }
            }
            for run in &mut self.runs {
                for episode in run.vec_env.finished_episodes().iter().flatten() {
                    run.episodes += 1;
                    if run.recent.len() == RECENT_EPISODES {
                        run.recent.pop_front();
                    }
                    run.recent.push_back(episode.reached);
                }
            }
            let now = self.agent.env_steps();
            observer.progress(now);
            let (finished, crossed) =
                (now >= steps, |every: usize, since: usize| now / every > since / every);
            if !(crossed(schedule.log_interval, before) || finished) {
                if observer.stop_requested() {
                    return Err(TrainError::Interrupted { step: now });
                }
                continue;
            }
            let mut evaluations = vec![Vec::new(); self.runs.len()];
            if crossed(schedule.eval_interval, self.last_eval) || finished {
                self.last_eval = now;
                for pool in [GoalPool::Train, GoalPool::HeldOut] {
                    if !self.world.goals(pool).is_empty() {
                        let results = evaluate(
                            &self.agent,
                            &self.world,
                            pool,
                            schedule.eval_episodes,
                            num_envs,
                            EVAL_SEED,
                            schedule.eval_epsilon,
                        )?;
                        for (seed, evaluation) in results.into_iter().enumerate() {
                            evaluations[seed].push((pool, evaluation));
                        }
                    }
                }
            }
            let checkpoint_due =
                crossed(schedule.checkpoint_interval, self.runs[0].last_checkpoint) || finished;
            for (seed, evaluations) in evaluations.iter().enumerate() {
                let rate = |pool| evaluations.iter().find(|(p, _)| *p == pool).map(|(_, e)| e.success_rate());
                let run = &mut self.runs[seed];
                let row = run.interval.finish(
                    &self.agent,
                    run.episodes,
                    &run.recent,
                    rate(GoalPool::Train),
                    rate(GoalPool::HeldOut),
                );
                observer.row(seed, &row, evaluations)?;
            }
            if checkpoint_due {
                for seed in 0..self.runs.len() {
                    self.runs[seed].last_checkpoint = now;
                    observer.checkpoint(seed, self)?;
                }
            }
            if observer.stop_requested() && !self.is_finished() {
                return Err(TrainError::Interrupted { step: now });
            }
        }
        Ok(())
    }
}

/// The agent saved in `checkpoint` of a run of `config`, for evaluation or analysis.
pub fn load_agent(
    spec: &pigoal_envs::EnvSpec,
    config: &RunConfig,
    device: Device,
    checkpoint: Checkpoint,
) -> Result<Agent, TrainError> {
    let mut agent =
        Agent::new(config.method, config.agent.clone(), *spec, device, &[config.seed], config.steps)?;
    agent.restore(vec![checkpoint.agent])?;
    Ok(agent)
}

/// One logging interval: its sums, and the clock of its steps per second.
struct Interval {
    loss_names: &'static [&'static str],
    sums: IntervalSums,
    started: Instant,
    start_steps: usize,
}

/// Sums of the losses over the updates of one logging interval: what a checkpoint keeps of
/// it, so that a checkpoint between rows (a signal's) resumes to the rows it would have written.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct IntervalSums {
    sums: Vec<f64>,
    counts: Vec<usize>,
    q_sum: f64,
    updates: usize,
}

impl Interval {
    fn new(method: Method, start_steps: usize) -> Self {
        let loss_names = method.loss_names();
        let sums = IntervalSums {
            sums: vec![0.0; loss_names.len()],
            counts: vec![0; loss_names.len()],
            ..IntervalSums::default()
        };
        Self { loss_names, sums, started: Instant::now(), start_steps }
    }

    fn add(&mut self, losses: &[(&'static str, f32)], q_mean: f32) {
        let sums = &mut self.sums;
        for (name, value) in losses {
            if let Some(i) = self.loss_names.iter().position(|n| n == name) {
                sums.sums[i] += *value as f64;
                sums.counts[i] += 1;
            }
        }
        sums.q_sum += q_mean as f64;
        sums.updates += 1;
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
            // A loss no update of the interval computed (Eq. (4)'s before a commanded goal has
            // been reached, every loss before learning starts) is absent: an empty CSV cell
            // and no TensorBoard point, not NaN.
            losses: self
                .loss_names
                .iter()
                .enumerate()
                .filter(|&(i, _)| self.sums.counts[i] > 0)
                .map(|(i, name)| (*name, self.sums.sums[i] / self.sums.counts[i] as f64))
                .collect(),
            q_mean: self.sums.q_sum / self.sums.updates as f64,
            sps: (agent.env_steps() - self.start_steps) as f64 / elapsed,
        };
        *self = Self::new(agent.method(), agent.env_steps());
        row
    }
}
