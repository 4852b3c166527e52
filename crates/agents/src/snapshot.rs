//! An agent's whole state, so that a run can stop and continue exactly where it was: the
//! parameters of every network, Adam's moments (by the path of their parameter) and step
//! counts, the replay memory, the generator and the counters.
//!
//! A snapshot is plain data (named `f32` tensors and byte strings); the experiment crate
//! writes it into a checkpoint file. Restoring builds the agent afresh for the same method,
//! configuration and environment, then overwrites everything that learning changed.

use std::collections::HashMap;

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
}

/// Everything an [`Agent`] needs to continue learning as if it had never stopped.
#[derive(Clone, Debug)]
pub struct AgentSnapshot {
    /// The parameters of the online Q-learner (`nets.`), its target (`target.`) and the
    /// method's own networks (`method.`), and Adam's first and second moments of every trained
    /// parameter (`adam.moment_1.nets.…`, `adam.moment_2.method.…`) once it has stepped.
    pub tensors: Vec<NamedTensor>,
    /// The replay memory, the generator, Adam's step counts and the counters (postcard).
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
    /// Adam's steps of each trained parameter tensor; `None` before its first step.
    adam_steps: Option<Vec<usize>>,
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
        if let Some(own) = self.goal_method.own_networks_ref() {
            own.save("method", &mut tensors);
        }
        Trained::new(self.target.clone()).save("target", &mut tensors);
        let adam = self.optimizer.state();
        if let Some(adam) = adam {
            let trained = self.trained_parameters();
            let moments = |name: &str, moment: &burn::tensor::Tensor<1>| {
                let values = moment.clone().into_data().try_to_vec::<f32>().expect("f32 moments");
                split_like(&trained, &format!("{MOMENTS}{name}."), &values)
            };
            tensors.extend(moments("moment_1", &adam.moment_1));
            tensors.extend(moments("moment_2", &adam.moment_2));
        }
        let counters = Counters {
            method: self.method,
            rng: self.rng.clone(),
            adam_steps: adam.map(|a| a.steps.clone()),
            actions: self.actions.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            total_steps: self.total_steps,
        };
        let state = postcard::to_stdvec(&(&counters, &self.replay)).expect("the agent state serialises");
        AgentSnapshot { tensors, state }
    }

    /// The parameters Adam steps, in its order: the online Q-learner's, then the method's own.
    fn trained_parameters(&self) -> Vec<NamedTensor> {
        let mut tensors = Vec::new();
        self.online.save_trained("nets", &mut tensors);
        if let Some(own) = self.goal_method.own_networks_ref() {
            own.save_trained("method", &mut tensors);
        }
        tensors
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
        self.restore_adam(counters.adam_steps, &mut tensors)?;
        if let Some(name) = tensors.keys().next() {
            return Err(SnapshotError(format!("the snapshot has a parameter '{name}' this agent lacks")));
        }
        self.replay = replay;
        self.rng = counters.rng;
        self.actions = counters.actions;
        self.env_steps = counters.env_steps;
        self.updates = counters.updates;
        self.total_steps = counters.total_steps;
        Ok(())
    }
}

impl Agent {
    /// Loads Adam's moments (removed from `tensors`) and step counts, for the trained
    /// parameters as restored.
    fn restore_adam(
        &mut self,
        steps: Option<Vec<usize>>,
        tensors: &mut HashMap<String, NamedTensor>,
    ) -> Result<(), SnapshotError> {
        let parameters = self.trained_parameters();
        let lengths = parameters.iter().map(|t| t.values.len()).collect();
        let moments = match steps {
            None => None,
            Some(steps) => {
                let mut joined = |moment: &str| -> Result<Vec<f32>, SnapshotError> {
                    let mut values = Vec::new();
                    for parameter in &parameters {
                        let name = format!("{MOMENTS}{moment}.{}", parameter.name);
                        let saved = tensors
                            .remove(&name)
                            .filter(|saved| saved.shape == parameter.shape)
                            .ok_or_else(|| {
                                SnapshotError(format!(
                                    "the snapshot lacks '{name}' of shape {:?}",
                                    parameter.shape
                                ))
                            })?;
                        values.extend(saved.values);
                    }
                    Ok(values)
                };
                Some((joined("moment_1")?, joined("moment_2")?, steps))
            }
        };
        self.optimizer.load_state(moments, lengths, &self.base_device.clone()).map_err(|e| SnapshotError(e.0))
    }
}

/// The prefix of Adam's moments in a snapshot.
const MOMENTS: &str = "adam.";

/// `values`, flat in the order of `like`, as one tensor per parameter named `prefix` + its name.
fn split_like(like: &[NamedTensor], prefix: &str, values: &[f32]) -> Vec<NamedTensor> {
    let mut offset = 0;
    like.iter()
        .map(|parameter| {
            let length = parameter.values.len();
            offset += length;
            NamedTensor {
                name: format!("{prefix}{}", parameter.name),
                shape: parameter.shape.clone(),
                values: values[offset - length..offset].to_vec(),
            }
        })
        .collect()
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
