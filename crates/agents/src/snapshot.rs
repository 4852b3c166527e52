//! An agent's whole state, so that a run can stop and continue exactly where it was: the
//! parameters of every network (with the ids that Adam's state is keyed by), Adam's state,
//! the replay memory, the generator and the counters.
//!
//! A snapshot is plain data (named `f32` tensors and byte strings); the experiment crate
//! writes it into a checkpoint file. Restoring builds the agent afresh for the same method,
//! configuration and environment, then overwrites everything that learning changed.

use std::collections::HashMap;

use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use pigoal_envs::EpisodeRng;

use crate::agent::Agent;
use crate::methods::{Method, OwnNetworks, Trained};
use crate::replay::TrajectoryReplay;

/// One parameter tensor of a network, by its path ("nets.q_network.hidden.weight").
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
    /// burn's id of the parameter, which the optimiser's state refers to.
    pub param_id: u64,
}

/// Everything an [`Agent`] needs to continue learning as if it had never stopped.
#[derive(Clone, Debug)]
pub struct AgentSnapshot {
    /// The parameters of the online Q-learner (`nets.`), its target (`target.`) and the
    /// method's own networks (`method.`).
    pub tensors: Vec<NamedTensor>,
    /// burn's serialised state of the optimiser: one Adam for every network.
    pub optimizers: Vec<Vec<u8>>,
    /// The replay memory, the generator and the counters (postcard).
    pub state: Vec<u8>,
}

/// Why a snapshot cannot be restored into an agent.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct SnapshotError(pub String);

#[derive(Serialize, Deserialize)]
struct Counters {
    method: Method,
    rng: EpisodeRng,
    actions: Vec<usize>,
    env_steps: usize,
    updates: usize,
    total_steps: usize,
}

impl Agent {
    /// The agent's whole state, taken between steps.
    pub fn snapshot(&self) -> AgentSnapshot {
        let mut tensors = Vec::new();
        self.online.save("nets", &mut tensors);
        Trained::new(self.target.clone()).save("target", &mut tensors);
        if let Some(own) = self.goal_method.own_networks_ref() {
            own.save("method", &mut tensors);
        }
        let optimizer = self.optimizer.into_bytes().expect("an optimiser state serialises").to_vec();
        let counters = Counters {
            method: self.method,
            rng: self.rng.clone(),
            actions: self.actions.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            total_steps: self.total_steps,
        };
        let state = postcard::to_stdvec(&(&counters, &self.replay)).expect("the agent state serialises");
        AgentSnapshot { tensors, optimizers: vec![optimizer], state }
    }

    /// Overwrites this freshly built agent with `snapshot`, taken of an agent of the same
    /// method, configuration and environment. After an error the agent is not to be used.
    pub fn restore(&mut self, snapshot: AgentSnapshot) -> Result<(), SnapshotError> {
        let (counters, replay): (Counters, TrajectoryReplay) = postcard::from_bytes(&snapshot.state)
            .map_err(|e| SnapshotError(format!("the agent state does not decode: {e}")))?;
        if counters.method != self.method {
            return Err(SnapshotError(format!(
                "the snapshot is of a {} agent, not {}",
                counters.method, self.method
            )));
        }
        let [optimizer] = <[Vec<u8>; 1]>::try_from(snapshot.optimizers).map_err(|all| {
            SnapshotError(format!("the snapshot has {} optimiser states, not 1", all.len()))
        })?;
        if counters.actions.len() != self.num_envs {
            return Err(SnapshotError("the snapshot is of an agent of another configuration".into()));
        }
        let mut tensors: HashMap<String, NamedTensor> =
            snapshot.tensors.into_iter().map(|t| (t.name.clone(), t)).collect();
        self.online.load("nets", &mut tensors)?;
        let mut target = Trained::new(self.target.clone());
        target.load("target", &mut tensors)?;
        self.target = target.get().clone();
        if let Some(own) = self.goal_method.own_networks() {
            own.load("method", &mut tensors)?;
        }
        if let Some(name) = tensors.keys().next() {
            return Err(SnapshotError(format!("the snapshot has a parameter '{name}' this agent lacks")));
        }
        let fresh = std::mem::replace(&mut self.optimizer, crate::agent::adam(&self.config));
        self.optimizer = fresh
            .from_bytes(Bytes::from_bytes_vec(optimizer))
            .map_err(|e| SnapshotError(format!("the optimiser state does not decode: {e}")))?;
        self.replay = replay;
        self.rng = counters.rng;
        self.actions = counters.actions;
        self.env_steps = counters.env_steps;
        self.updates = counters.updates;
        self.total_steps = counters.total_steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::methods::Method;
    use crate::methods::tests::{filled_agent, parameter};

    /// For every method: an agent restored from a snapshot continues exactly as the one it was
    /// taken of — its own networks (ψ, critics, decoder, CURL's key encoder) and Adam's state
    /// included.
    #[test]
    fn a_restored_agent_continues_as_the_original_for_every_method() {
        for &method in Method::ALL {
            let mut original = filled_agent(method, 0.01);
            original.update();
            let snapshot = original.snapshot();
            let mut restored = filled_agent(method, 0.01);
            restored.restore(snapshot).unwrap();
            let (a, b) = (original.update(), restored.update());
            assert_eq!(a, b, "{method}");
            for tensor in original.snapshot().tensors {
                assert_eq!(tensor.values, parameter(&restored, &tensor.name), "{method}: {}", tensor.name);
            }
        }
    }
}
