//! A saved model: a pigoal checkpoint file (safetensors with checksums, written atomically)
//! whose configuration is the model's description, so that loading rebuilds the same agent
//! (method, seed, spec, hyper-parameters) and restores every parameter, Adam moment, replay
//! memory and generator into it: learning goes on as if it had not stopped.

use pigoal_agents::{AgentConfig, Method};
use pigoal_envs::EnvSpec;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

/// The format of a saved model's description. Version 2 holds the observation's form beside
/// the goal's (vector observations) and the version 6 agent checkpoint's replay memory.
pub const FORMAT: &str = "pigoal-python-model/2";

/// What a saved model is of, beside the agent's own state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Description {
    pub format: String,
    pub method: String,
    pub seed: u64,
    pub total_steps: usize,
    pub spec: EnvSpec,
    pub agent: AgentConfig,
    /// The Python side's own record of the environment's contract (JSON), returned as saved.
    pub python: String,
}

impl Description {
    pub fn to_text(&self) -> String {
        serde_json::to_string_pretty(self).expect("descriptions are JSON")
    }

    /// The description of the saved model at `path`, or a `ValueError` saying why the file is
    /// not one.
    pub fn from_text(text: &str, path: &str) -> PyResult<(Self, Method)> {
        let refuse = |why: String| PyValueError::new_err(format!("{path}: {why}"));
        let description: Description = serde_json::from_str(text)
            .map_err(|_| refuse(format!("not a pigoal model (accepted: models of format {FORMAT})")))?;
        if description.format != FORMAT {
            return Err(refuse(format!("a model of format {} (accepted: {FORMAT})", description.format)));
        }
        let method = Method::parse(&description.method).map_err(|e| refuse(e.to_string()))?;
        Ok((description, method))
    }
}
