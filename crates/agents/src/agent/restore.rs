//! Taking an agent's snapshot ([`crate::snapshot`]) between steps and restoring one: every
//! network's parameters and each Adam's moments by path, and the replay memory, generator,
//! Adam step counts and counters as one postcard record, checked against a fresh agent's.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use pigoal_envs::EpisodeRng;

use super::Agent;
use crate::methods::registry::Method;
use crate::parameters::{OwnNetworks, Trained};
use crate::replay::TrajectoryReplay;
use crate::snapshot::{AgentSnapshot, NamedTensor, SnapshotError};

#[derive(Serialize, Deserialize)]
struct Counters {
    method: Method,
    rng: EpisodeRng,
    /// Each Adam's steps of each trained parameter tensor; `None` before its first step.
    adam_steps: Vec<Option<Vec<usize>>>,
    actions: Vec<usize>,
    env_steps: usize,
    updates: usize,
    total_steps: usize,
}

impl Agent {
    /// The whole state of seed `seed`, taken between steps: the snapshot of a group of one,
    /// whichever group the seed trains in.
    pub fn snapshot(&self, seed: usize) -> AgentSnapshot {
        let mut tensors = Vec::new();
        self.online.save("nets", &mut tensors);
        if let Some(own) = self.goal_method.own_networks_ref() {
            own.save("method", &mut tensors);
        }
        Trained::new(self.target.nets().clone()).save("target", &mut tensors);
        let trained = self.trained_parameters();
        for (index, adam) in self.optimizers.iter().enumerate() {
            if let Some(adam) = adam.state() {
                let moments = |name: &str, values: &[f32]| {
                    split_like(&trained, &format!("{}{name}.", moments_prefix(index)), values)
                };
                tensors.extend(moments("moment_1", &adam.moment_1));
                tensors.extend(moments("moment_2", &adam.moment_2));
            }
        }
        let seeds = self.seeds.len();
        let tensors = tensors.into_iter().map(|t| seed_slice(t, seed, seeds)).collect();
        let own = &self.seeds[seed];
        let counters = Counters {
            method: self.method,
            rng: own.rng.clone(),
            adam_steps: self
                .optimizers
                .iter()
                .map(|adam| adam.state().map(|a| a.steps.iter().skip(seed).step_by(seeds).copied().collect()))
                .collect(),
            actions: own.actions.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            total_steps: self.total_steps,
        };
        let state = postcard::to_stdvec(&(&counters, &own.replay)).expect("the agent state serialises");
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

    /// Overwrites this freshly built group with `snapshots`, one per seed in order, each taken
    /// of a seed of the same method, configuration and environment at the same step (in this
    /// group or any other). After an error the agent is not to be used.
    pub fn restore(&mut self, snapshots: Vec<AgentSnapshot>) -> Result<(), SnapshotError> {
        if snapshots.len() != self.seeds.len() {
            return Err(SnapshotError::Mismatch(format!(
                "{} snapshots for a group of {} seeds",
                snapshots.len(),
                self.seeds.len()
            )));
        }
        let mut counters = Vec::new();
        let mut per_seed = Vec::new();
        for (seed, snapshot) in self.seeds.iter_mut().zip(snapshots) {
            let (saved, replay): (Counters, TrajectoryReplay) =
                postcard::from_bytes(&snapshot.state).map_err(SnapshotError::Decode)?;
            if saved.method != self.method {
                return Err(SnapshotError::Mismatch(format!(
                    "the snapshot is of a {} agent, not {}",
                    saved.method, self.method
                )));
            }
            if saved.actions.len() != self.num_envs {
                return Err(SnapshotError::Mismatch(
                    "the snapshot is of an agent of another configuration".into(),
                ));
            }
            replay.check_against(&seed.replay)?;
            seed.replay = replay;
            seed.rng = saved.rng.clone();
            seed.actions = saved.actions.clone();
            counters.push(saved);
            per_seed.push(snapshot.tensors);
        }
        let first = &counters[0];
        if let Some(other) =
            counters.iter().find(|c| (c.env_steps, c.updates) != (first.env_steps, first.updates))
        {
            return Err(SnapshotError::Mismatch(format!(
                "the seeds' snapshots are of different steps ({} and {})",
                first.env_steps, other.env_steps
            )));
        }
        let mut tensors = stack_seeds(per_seed)?;
        self.online.load("nets", &mut tensors)?;
        let mut target = Trained::new(self.target.nets().clone());
        target.load("target", &mut tensors)?;
        self.target.replace(target.get().clone());
        if let Some(own) = self.goal_method.own_networks() {
            own.load("method", &mut tensors)?;
        }
        if let Some(other) = counters.iter().find(|c| c.adam_steps.len() != self.optimizers.len()) {
            return Err(SnapshotError::Mismatch(format!(
                "the snapshot has {} optimisers, this agent {} (another `step_optimizers`)",
                other.adam_steps.len(),
                self.optimizers.len()
            )));
        }
        for index in 0..self.optimizers.len() {
            let steps: Option<Vec<Vec<usize>>> =
                counters.iter().map(|c| c.adam_steps[index].clone()).collect();
            self.restore_adam(index, steps, &mut tensors)?;
        }
        if let Some(name) = tensors.keys().next() {
            return Err(SnapshotError::Mismatch(format!(
                "the snapshot has a parameter '{name}' this agent lacks"
            )));
        }
        self.env_steps = first.env_steps;
        self.updates = first.updates;
        self.total_steps = first.total_steps;
        Ok(())
    }

    /// Loads Adam `index`'s moments (removed from `tensors`) and each seed's step counts, for
    /// the trained parameters as restored.
    fn restore_adam(
        &mut self,
        index: usize,
        steps: Option<Vec<Vec<usize>>>,
        tensors: &mut HashMap<String, NamedTensor>,
    ) -> Result<(), SnapshotError> {
        let parameters = self.trained_parameters();
        let lengths = parameters.iter().map(|t| t.values.len()).collect();
        let moments = match steps {
            None => None,
            Some(per_seed) => {
                let mut joined = |moment: &str| -> Result<Vec<f32>, SnapshotError> {
                    let mut values = Vec::new();
                    for parameter in &parameters {
                        let name = format!("{}{moment}.{}", moments_prefix(index), parameter.name);
                        let saved = tensors
                            .remove(&name)
                            .filter(|saved| saved.shape == parameter.shape)
                            .ok_or_else(|| {
                                SnapshotError::Mismatch(format!(
                                    "the snapshot lacks '{name}' of shape {:?}",
                                    parameter.shape
                                ))
                            })?;
                        values.extend(saved.values);
                    }
                    Ok(values)
                };
                // Segment (tensor, seed) in Adam's order: tensor by tensor, seed by seed.
                let tensors = per_seed[0].len();
                let steps = (0..tensors).flat_map(|t| per_seed.iter().map(move |seed| seed[t])).collect();
                Some((joined("moment_1")?, joined("moment_2")?, steps))
            }
        };
        self.optimizers[index].load_state(moments, lengths).map_err(SnapshotError::from)
    }
}

/// The prefix of Adam `index`'s moments in a snapshot: `adam.` for the first, `adam{k}.` for
/// the others.
fn moments_prefix(index: usize) -> String {
    if index == 0 { "adam.".to_string() } else { format!("adam{index}.") }
}

/// Seed `seed`'s slice of a group's tensor [S, …]: the tensor of a group of one, without the
/// seed axis.
fn seed_slice(tensor: NamedTensor, seed: usize, seeds: usize) -> NamedTensor {
    let per_seed = tensor.values.len() / seeds;
    NamedTensor {
        name: tensor.name,
        shape: tensor.shape[1..].to_vec(),
        values: tensor.values[seed * per_seed..][..per_seed].to_vec(),
    }
}

/// The seeds' tensors stacked by name along a new leading seed axis.
fn stack_seeds(per_seed: Vec<Vec<NamedTensor>>) -> Result<HashMap<String, NamedTensor>, SnapshotError> {
    let seeds = per_seed.len();
    let mut stacked: HashMap<String, NamedTensor> = HashMap::new();
    for tensors in per_seed {
        for tensor in tensors {
            match stacked.get_mut(&tensor.name) {
                Some(group) if group.shape[1..] == tensor.shape[..] => {
                    group.shape[0] += 1;
                    group.values.extend(tensor.values);
                }
                Some(group) => {
                    return Err(SnapshotError::Mismatch(format!(
                        "parameter '{}' has shapes {:?} and {:?} in the seeds' snapshots",
                        tensor.name,
                        &group.shape[1..],
                        tensor.shape
                    )));
                }
                None => {
                    let shape = std::iter::once(1).chain(tensor.shape.iter().copied()).collect();
                    stacked.insert(tensor.name.clone(), NamedTensor { shape, ..tensor });
                }
            }
        }
    }
    match stacked.values().find(|t| t.shape[0] != seeds) {
        Some(t) => Err(SnapshotError::Mismatch(format!(
            "parameter '{}' is missing from some seeds' snapshots",
            t.name
        ))),
        None => Ok(stacked),
    }
}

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
    use crate::methods::registry::Method;
    use crate::methods::tests::{filled_agent, parameter};

    /// For every method: an agent restored from a snapshot continues exactly as the one it was
    /// taken of — its own networks (ψ, critics, decoder, CURL's key encoder) and Adam's state
    /// included.
    #[test]
    fn a_restored_agent_continues_as_the_original_for_every_method() {
        for &method in Method::ALL {
            let mut original = filled_agent(method, 0.01);
            original.update();
            let snapshot = original.snapshot(0);
            let mut restored = filled_agent(method, 0.01);
            restored.restore(vec![snapshot]).unwrap();
            let (a, b) = (original.update(), restored.update());
            assert_eq!(a, b, "{method}");
            for tensor in original.snapshot(0).tensors {
                assert_eq!(tensor.values, parameter(&restored, &tensor.name), "{method}: {}", tensor.name);
            }
        }
    }
}
