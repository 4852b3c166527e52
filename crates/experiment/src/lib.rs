//! Training and evaluation: the loop of Algorithm 1 over vectorised environments, greedy
//! evaluation on fixed, seeded episodes, the metrics of a run, and the statistics that compare
//! runs over seeds ([`statistics`]).
//!
//! The agent gets only the agent-side [`pigoal_envs::ObservationBatch`]; episode records with
//! goal ids stay on this side, for success rates.

mod evaluate;
mod metrics;
pub mod statistics;
mod train;

pub use evaluate::{Evaluation, evaluate};
pub use metrics::{MetricsRow, MetricsWriter};
pub use train::{EVAL_SEED, TrainError, TrainSpec, train};
