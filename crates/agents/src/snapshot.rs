//! An agent's whole state, so that a run can stop and continue exactly where it was: the
//! parameters of every network, each Adam's moments (by the path of their parameter) and step
//! counts, the replay memory, the generator and the counters.
//!
//! A snapshot is plain data (named `f32` tensors and byte strings); the experiment crate
//! writes it into a checkpoint file. Taking one and restoring one are
//! [`crate::Agent::snapshot`] and [`crate::Agent::restore`]: restoring builds the agent afresh for the same method,
//! configuration and environment, then overwrites everything that learning changed.

use crate::optimizer::AdamStateError;

/// One parameter tensor of a network, by its path ("nets.q_network.hidden.weight").
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
}

/// Everything an [`Agent`](crate::Agent) needs to continue learning as if it had never stopped.
#[derive(Clone, Debug)]
pub struct AgentSnapshot {
    /// The parameters of the online Q-learner (`nets.`), its target (`target.`) and the
    /// method's own networks (`method.`), and each Adam's first and second moments of every
    /// trained parameter once it has stepped: the first Adam's as `adam.moment_1.nets.…`, the
    /// k-th's (k ≥ 1, one per update step) as `adam{k}.moment_2.method.…`.
    pub tensors: Vec<NamedTensor>,
    /// The replay memory, the generator, Adam's step counts and the counters (postcard).
    pub state: Vec<u8>,
}

/// Why a snapshot cannot be restored into an agent.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The snapshot is of another agent: its method, configuration, seeds or memory disagree.
    #[error("{0}")]
    Mismatch(String),
    /// The agent's saved state (postcard) is not a state of this build's agents.
    #[error("the agent state does not decode")]
    Decode(#[source] postcard::Error),
    #[error(transparent)]
    Adam(#[from] AdamStateError),
}
