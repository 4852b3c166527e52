//! An agent's whole state, so that a run can stop and continue exactly where it was: the
//! parameters of every network (with the ids that Adam's state is keyed by), each Adam's
//! state, the replay memory, the generator and the counters.
//!
//! A snapshot is plain data (named `f32` tensors and byte strings); the experiment crate
//! writes it into a checkpoint file. Restoring builds the agent afresh for the same method,
//! configuration and environment, then overwrites everything that learning changed.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::{Bytes, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use pigoal_envs::EpisodeRng;

use crate::agent::Agent;
use crate::config::Method;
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
    /// The parameters of the online networks (`nets.`), the target networks (`target.`) and
    /// CURL's key encoder (`curl_key.`).
    pub tensors: Vec<NamedTensor>,
    /// burn's serialised state of each optimiser, in the order of the update steps.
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
        self.nets().visit(&mut Collect::new("nets", &mut tensors));
        self.target.visit(&mut Collect::new("target", &mut tensors));
        if let Some(key) = &self.curl_key_encoder {
            key.visit(&mut Collect::new("curl_key", &mut tensors));
        }
        let optimizers = self
            .optimizers
            .iter()
            .map(|(_, optimizer)| optimizer.into_bytes().expect("an optimiser state serialises").to_vec())
            .collect();
        let counters = Counters {
            method: self.method,
            rng: self.rng.clone(),
            actions: self.actions.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            total_steps: self.total_steps,
        };
        let state = postcard::to_stdvec(&(&counters, &self.replay)).expect("the agent state serialises");
        AgentSnapshot { tensors, optimizers, state }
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
        if counters.actions.len() != self.num_envs || snapshot.optimizers.len() != self.optimizers.len() {
            return Err(SnapshotError("the snapshot is of an agent of another configuration".into()));
        }
        let mut tensors: std::collections::HashMap<String, NamedTensor> =
            snapshot.tensors.into_iter().map(|t| (t.name.clone(), t)).collect();
        let nets = self.nets.take().expect("the networks are back after each update");
        self.nets = Some(load(nets, "nets", &mut tensors)?);
        self.target = load(self.target.clone(), "target", &mut tensors)?;
        if let Some(key) = self.curl_key_encoder.take() {
            self.curl_key_encoder = Some(load(key, "curl_key", &mut tensors)?);
        }
        if let Some(name) = tensors.keys().next() {
            return Err(SnapshotError(format!("the snapshot has a parameter '{name}' this agent lacks")));
        }
        self.optimizers = std::mem::take(&mut self.optimizers)
            .into_iter()
            .zip(snapshot.optimizers)
            .map(|((step, optimizer), bytes)| {
                let restored = optimizer.from_bytes(Bytes::from_bytes_vec(bytes));
                restored
                    .map(|optimizer| (step, optimizer))
                    .map_err(|e| SnapshotError(format!("an optimiser state does not decode: {e}")))
            })
            .collect::<Result<_, _>>()?;
        self.replay = replay;
        self.rng = counters.rng;
        self.actions = counters.actions;
        self.env_steps = counters.env_steps;
        self.updates = counters.updates;
        self.total_steps = counters.total_steps;
        Ok(())
    }
}

/// Replaces every parameter of `module` by the snapshot's tensor of the same path, with the
/// saved id, so that the optimiser state loaded next finds its parameters.
fn load<M: Module>(
    module: M,
    prefix: &str,
    tensors: &mut std::collections::HashMap<String, NamedTensor>,
) -> Result<M, SnapshotError> {
    let mut mapper = Load { path: vec![prefix.to_string()], tensors, error: None };
    let module = module.map(&mut mapper);
    match mapper.error {
        Some(error) => Err(SnapshotError(error)),
        None => Ok(module),
    }
}

struct Collect<'a> {
    path: Vec<String>,
    out: &'a mut Vec<NamedTensor>,
}

impl<'a> Collect<'a> {
    fn new(prefix: &str, out: &'a mut Vec<NamedTensor>) -> Self {
        Self { path: vec![prefix.to_string()], out }
    }
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        self.out.push(NamedTensor {
            name: self.path.join("."),
            shape: value.dims().to_vec(),
            values: value.into_data().try_to_vec::<f32>().expect("parameters are f32"),
            param_id: param.id.val(),
        });
    }
}

struct Load<'a> {
    path: Vec<String>,
    tensors: &'a mut std::collections::HashMap<String, NamedTensor>,
    error: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let name = self.path.join(".");
        let expected = param.lazy_shape().to_vec();
        match self.tensors.remove(&name) {
            Some(saved) if saved.shape == expected => {
                let device = param.lazy_device();
                let tensor = Tensor::from_data(TensorData::new(saved.values, saved.shape), &device);
                param.transform_for_load(tensor, ParamId::from(saved.param_id))
            }
            found => {
                if self.error.is_none() {
                    self.error = Some(match found {
                        Some(saved) => format!(
                            "parameter '{name}' has shape {:?} in the snapshot, {expected:?} in this agent",
                            saved.shape
                        ),
                        None => format!("the snapshot lacks parameter '{name}'"),
                    });
                }
                param
            }
        }
    }
}
