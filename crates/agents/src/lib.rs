//! The learning agents of pigoal: DQN [43] with PI-Goal goal representations (sections III-B,
//! IV, Algorithm 1), the five baselines of section V-B and the ablations of V-C and V-E, on
//! burn 0.22.
//!
//! - [`networks`]: stochastic encoders κ, φ, ψ, the Q-network, decoders, critics;
//! - [`losses`]: KL, InfoNCE, Huber and the TD target;
//! - [`methods`]: one file per method, owning its networks and its round of updates, with the
//!   registry of methods and the contract each implements;
//! - [`q_learner`]: κ, φ and the Q-network that every method extends, and their minibatch;
//! - [`parameters`]: trained modules stepped in place, their parameters read and written by path;
//! - [`replay`]: trajectories stored once, serving the TD loss, Eq. (3) and Eq. (4);
//! - [`inputs`]: minibatches whose distinct inputs are encoded once;
//! - [`target`]: the target Q-learner, its encoders' means kept per distinct input;
//! - [`torso_op`]: the convolutional torso as one operation of burn-flex, forward and backward;
//! - [`optimizer`]: Adam over all of an agent's parameters as one flat computation;
//! - [`agent`]: acting and learning on batches of goal-conditioned environments;
//! - [`config`]: every hyper-parameter with its default and its reason;
//! - [`snapshot`]: an agent's whole state, for checkpoints that resume exactly.
//!
//! The agent sees what [`pigoal_envs::ObservationBatch`] carries — observations, goal inputs,
//! "reached" and "truncated" — and identifies goal states only of the goals it was commanded.

pub mod agent;
pub mod augment;
pub mod config;
mod flex_host;
pub mod inputs;
pub mod losses;
pub mod methods;
pub mod networks;
pub mod optimizer;
pub mod parameters;
pub mod q_learner;
pub mod replay;
pub mod snapshot;
pub mod target;
pub mod torso_op;
pub mod work;

pub use agent::{Agent, AgentError, UpdateStats};
pub use config::{AgentConfig, InvalidConfig};
pub use methods::registry::{Method, UnknownMethod};
pub use snapshot::{AgentSnapshot, NamedTensor, SnapshotError};
pub use work::{Flops, RoundWork};
