//! Running experiments: one run from start to finish ([`run`]: its directories claimed, checked
//! and written, its training watched, finished or interrupted), the configuration of a run
//! ([`run_config`]), the training loop of
//! Algorithm 1 over vectorised environments ([`Training`]), greedy evaluation on fixed,
//! seeded episodes, checkpoints that resume exactly ([`checkpoint`]), the files of a run
//! directory ([`run_dir`]), sweeps of many runs ([`sweep`]) run here ([`launcher`]) or as a
//! Slurm job array ([`slurm`]), and the statistics that compare
//! runs over seeds ([`statistics`]); and collected trajectories to pre-train ψ on
//! ([`trajectories`]).
//!
//! The agent gets only the agent-side [`pigoal_envs::ObservationBatch`]; episode records with
//! goal ids stay on this side, for success rates.

pub mod checkpoint;
mod evaluate;
mod file_error;
pub mod launcher;
mod metrics;
pub mod overrides;
pub mod run;
pub mod run_config;
pub mod run_dir;
pub mod slurm;
pub mod statistics;
pub mod sweep;
pub mod tensorboard;
mod train;
pub mod trajectories;

pub use checkpoint::{Checkpoint, CheckpointError, ResumeError};
pub use evaluate::{Evaluation, GoalResult, episodes_covering, evaluate};
pub use file_error::FileError;
pub use metrics::{MetricsError, MetricsRow, MetricsTable, MetricsWriter, metrics_header};
pub use pigoal_agents::{Method, UnknownMethod};
pub use run::{Ended, Opened, Origin, Run, RunError, RunRequest, RunWatcher, Unwatched};
pub use run_config::{Choices, Pretrain, RunConfig, RunConfigError, Schedule};
pub use run_dir::{RunDir, RunFilesError, RunState, Status};
pub use train::{EVAL_SEED, Observer, PretrainSummary, Timings, TrainError, Training, load_agent};
