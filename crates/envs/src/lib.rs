//! Goal-conditioned environments whose goal space is unknown to the agent, and the benchmarks
//! of PI-Goal (paper, sections III-A and V-A).
//!
//! Each episode an environment commands one goal uniformly from its goal set; the agent gets
//! the goal input and its observations (each a grey image or a vector), takes discrete actions, and learns
//! only whether the *commanded* goal is reached: reward 1 and the end of the episode exactly
//! then (Eq. 1), truncation after T steps otherwise.
//!
//! The split between what the agent may know and what only the world knows is in the types:
//! - agent side: [`GoalEnv`] (spec, reset, step, observation, goal input), [`VecEnv`] stepping N
//!   of them into an [`ObservationBatch`] — no goal ids, no goal set, no test of other goals;
//! - world side: [`GoalMdp`], the whole finite MDP with its goal states, used to build
//!   environments, to check benchmarks ([`analysis`]) and to draw them ([`contact_sheet`]);
//!   [`EpisodeRecord`]s, reached through [`EpisodeLog`], name the commanded goal for evaluation.
//!
//! This crate has no neural-network dependency and compiles in seconds.
//!
//! # What an agent can and cannot reach
//!
//! An agent given environments or batches can read observations, goal inputs and outcomes:
//!
//! ```
//! use pigoal_envs::{GoalEnv, InputRow, ObservationBatch, StepOutcome};
//! fn agent_view(env: &mut dyn GoalEnv, batch: &ObservationBatch) -> (StepOutcome, usize) {
//!     let seen = batch.observation(0).len() + batch.goal_input(0).len() + env.observation().len();
//!     (env.step(0), seen + batch.reached(0) as usize)
//! }
//! ```
//!
//! but not the world behind an environment,
//!
//! ```compile_fail
//! fn goal_count(env: &pigoal_envs::TabularEnv) -> usize {
//!     env.mdp.num_goals() // error: field `mdp` is private
//! }
//! ```
//!
//! nor which goal is commanded, through the agent-side trait or the batch:
//!
//! ```compile_fail
//! fn commanded(env: &dyn pigoal_envs::GoalEnv) -> pigoal_envs::EpisodeRecord {
//!     env.episode_record() // error: no method `episode_record` on `dyn GoalEnv`
//! }
//! ```
//!
//! ```compile_fail
//! fn commanded(batch: &pigoal_envs::ObservationBatch) -> pigoal_envs::GoalId {
//!     batch.goal(0) // error: no method `goal` on `ObservationBatch`
//! }
//! ```
//!
//! ```
//! use pigoal_envs::{EnvConfig, GoalPool, TabularEnv, VecEnv};
//!
//! let world = EnvConfig::preset("object-manipulation", "tiny")?.build()?;
//! let envs = (0..4).map(|_| TabularEnv::new(world.clone(), GoalPool::Train)).collect::<Result<_, _>>()?;
//! let mut vec_env = VecEnv::new(envs, 7)?;
//! let batch = vec_env.step(&[0, 1, 2, 3]);
//! assert_eq!(batch.observations().values(), 4 * 48 * 48);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod analysis;
pub mod apartment;
pub mod benchmark;
mod cause;
pub mod contact_sheet;
mod env;
mod error;
pub mod goal_vectors;
pub mod input_rows;
pub mod object_manipulation;
mod registry;
mod spec;
mod tabular;
mod tabular_env;
#[cfg(test)]
mod toy_benchmark;
mod vec_env;
pub mod world_file;

pub use benchmark::{Benchmark, Colour, Shown};
pub use cause::{Cause, with_causes};
pub use env::{
    EpisodeLog, EpisodeRecord, EpisodeRng, GoalEnv, GoalId, GoalPool, GoalSchedule, InputRow, RestoreError,
    ResumableEnv, World,
};
pub use error::ConfigError;
pub use input_rows::InputRows;
pub use registry::{EnvConfig, env_names};
pub use spec::{EnvSpec, ImageShape, InputForm, StepOutcome};
pub use tabular::{GoalMdp, MAX_WORLD_BYTES, MdpError, MdpParts};
pub use tabular_env::{EmptyPoolError, Episode, TabularEnv};
pub use vec_env::{
    BatchError, BatchParts, FinishedEpisode, ObservationBatch, VecEnv, VecEnvError, VecEnvState,
};
