//! [`Learner`]: one agent of one method, driven step by step from Python. Python calls
//! [`Learner::begin`] with the first observations, then per step [`Learner::act`], steps its
//! environment, and [`Learner::observe`] with what the step gave; `observe` records the step
//! and runs the rounds of updates that are due, as `pigoal train`'s loop does
//! (crates/experiment/src/train.rs). The GIL is released while the agent computes.

use std::path::Path;

use burn::tensor::Device;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pigoal_agents::{Agent, AgentConfig, Method, UpdateStats};
use pigoal_envs::{EnvSpec, ImageShape, InputForm, ObservationBatch};
use pigoal_experiment::Checkpoint;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::StepArrays;
use crate::saved::{Description, FORMAT};
use crate::settings::agent_config;

/// One agent of one of pigoal's methods, for environments of one spec.
#[pyclass(module = "pigoal._native")]
pub struct Learner {
    agent: Agent,
    spec: EnvSpec,
    seed: u64,
    /// The Python side's record of the environment's contract, saved with the model.
    python: String,
}

#[pymethods]
impl Learner {
    /// A fresh agent of `method` for `num_envs` environments whose observations are
    /// `observation` and whose goals are `goal` (each `("image", h, w, channels)` or
    /// `("vector", dim, 0, 0)`),
    /// with `num_actions` discrete actions; `settings` are hyper-parameters
    /// by the command line's names, `caller` names the model in errors.
    #[new]
    #[pyo3(signature = (method, observation, goal, num_actions, num_envs, seed, total_steps, settings=None, caller="pigoal", python=String::new()))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        method: &str,
        observation: Form,
        goal: Form,
        num_actions: usize,
        num_envs: usize,
        seed: u64,
        total_steps: usize,
        settings: Option<&Bound<'_, PyDict>>,
        caller: &str,
        python: String,
    ) -> PyResult<Self> {
        let method = Method::parse(method).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut config = agent_config(settings, caller)?;
        config.num_envs = num_envs;
        let spec = spec_of(&observation, &goal, num_actions)?;
        Self::build(method, config, spec, seed, total_steps, python)
    }

    /// The method's name.
    #[getter]
    fn method(&self) -> &'static str {
        self.agent.method().name()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// Environment steps recorded so far (each step of each environment counts).
    #[getter]
    fn env_steps(&self) -> usize {
        self.agent.env_steps()
    }

    /// Rounds of updates run so far.
    #[getter]
    fn updates(&self) -> usize {
        self.agent.updates()
    }

    /// ε of the ε-greedy policy now.
    #[getter]
    fn exploration_rate(&self) -> f64 {
        self.agent.exploration_rate()
    }

    /// The Python side's record saved with the model.
    #[getter]
    fn python(&self) -> &str {
        &self.python
    }

    /// The step count the exploration schedule runs to.
    fn set_total_steps(&mut self, total_steps: usize) {
        self.agent.set_total_steps(total_steps);
    }

    /// Starts every environment's episode: its first observation and its goal.
    fn begin(&mut self, observations: Bound<'_, PyAny>, goals: Bound<'_, PyAny>) -> PyResult<()> {
        let batch = StepArrays::inputs(observations, goals).batch(&self.spec)?;
        self.agent.begin(&[&batch]).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The ε-greedy actions for the observations and goals now (one per environment).
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        observations: Bound<'py, PyAny>,
        goals: Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let batch = StepArrays::inputs(observations, goals).batch(&self.spec)?;
        self.check_envs(&batch)?;
        let agent = &mut self.agent;
        let actions = py.detach(|| {
            agent.act(&[&batch]);
            agent.actions(0).iter().map(|&a| a as i64).collect::<Vec<_>>()
        });
        Ok(actions.into_pyarray(py))
    }

    /// Records the step just taken with the last [`Self::act`] actions and runs the updates
    /// that are due. `observations` are those the environments act on next (after a reset
    /// where an episode ended), `final_observations` the last of each episode that ended
    /// (read only where `reached` or `truncated`), `goals` those of the episodes now running.
    /// Returns the last round's losses (and `q_mean`) where an update ran, else `None`.
    #[pyo3(signature = (observations, final_observations, goals, reached, truncated))]
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
        observations: Bound<'py, PyAny>,
        final_observations: Bound<'py, PyAny>,
        goals: Bound<'py, PyAny>,
        reached: PyReadonlyArray1<'py, bool>,
        truncated: PyReadonlyArray1<'py, bool>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let arrays = StepArrays {
            observations,
            final_observations: Some(final_observations),
            goals,
            reached: Some(reached),
            truncated: Some(truncated),
        };
        let batch = arrays.batch(&self.spec)?;
        self.check_envs(&batch)?;
        let agent = &mut self.agent;
        let stats = py.detach(|| agent.observe(&[&batch]));
        stats.map(|stats| losses(py, &stats[0])).transpose()
    }

    /// The greedy actions for any number of observations and goals (no exploration, nothing
    /// recorded): `predict(deterministic=True)` and evaluation.
    fn greedy<'py>(
        &self,
        py: Python<'py>,
        observations: Bound<'py, PyAny>,
        goals: Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let batch = StepArrays::inputs(observations, goals).batch(&self.spec)?;
        let agent = &self.agent;
        let actions = py.detach(|| agent.greedy(&[&batch]).remove(0));
        Ok(actions.into_iter().map(|a| a as i64).collect::<Vec<_>>().into_pyarray(py))
    }

    /// Saves everything learning changed at `path`, atomically.
    fn save(&self, py: Python<'_>, path: &str) -> PyResult<()> {
        let description = Description {
            format: FORMAT.to_string(),
            method: self.agent.method().name().to_string(),
            seed: self.seed,
            total_steps: self.agent.total_steps(),
            spec: self.spec,
            agent: self.agent.config().clone(),
            python: self.python.clone(),
        };
        let checkpoint = Checkpoint {
            env_steps: self.agent.env_steps(),
            config_toml: description.to_text(),
            agent: self.agent.snapshot(0),
            training: Vec::new(),
        };
        py.detach(|| checkpoint.write_to(Path::new(path)))
            .map_err(|e| PyOSError::new_err(format!("cannot write {path}: {e}")))
    }

    /// The model saved at `path`, as it was.
    #[staticmethod]
    fn load(py: Python<'_>, path: &str) -> PyResult<Self> {
        let checkpoint = py.detach(|| Checkpoint::read(Path::new(path))).map_err(|error| {
            let message = pigoal_envs::with_causes(&error);
            match error.cause {
                Some(_) if !Path::new(path).is_file() => PyOSError::new_err(message),
                _ => PyValueError::new_err(message),
            }
        })?;
        let (description, method) = Description::from_text(&checkpoint.config_toml, path)?;
        let mut learner = Self::build(
            method,
            description.agent,
            description.spec,
            description.seed,
            description.total_steps,
            description.python,
        )?;
        learner
            .agent
            .restore(vec![checkpoint.agent])
            .map_err(|e| PyValueError::new_err(format!("{path}: {}", pigoal_envs::with_causes(&e))))?;
        Ok(learner)
    }
}

impl Learner {
    fn build(
        method: Method,
        config: AgentConfig,
        spec: EnvSpec,
        seed: u64,
        total_steps: usize,
        python: String,
    ) -> PyResult<Self> {
        let agent = Agent::new(method, config, spec, Device::flex(), &[seed], total_steps)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { agent, spec, seed, python })
    }

    fn check_envs(&self, batch: &ObservationBatch) -> PyResult<()> {
        let expected = self.agent.config().num_envs;
        if batch.num_envs() == expected {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "a batch of {} environments; the model steps {expected} (its num_envs)",
                batch.num_envs()
            )))
        }
    }
}

/// The environment spec of the constructor's arguments.
/// An input's form as Python names it: `("image", height, width, channels)` or
/// `("vector", dim, 0, 0)`.
type Form = (String, usize, usize, usize);

fn spec_of(observation: &Form, goal: &Form, num_actions: usize) -> PyResult<EnvSpec> {
    if num_actions == 0 {
        return Err(PyValueError::new_err("num_actions = 0 (accepted: at least 1)"));
    }
    Ok(EnvSpec {
        observation: form_of("observation", observation)?,
        goal: form_of("goal", goal)?,
        num_actions,
        max_steps: 0,
    })
}

/// The input form a [`Form`] names.
fn form_of(name: &str, (kind, a, b, c): &Form) -> PyResult<InputForm> {
    match kind.as_str() {
        "image" if *c == 0 => {
            Err(PyValueError::new_err(format!("{name} images of 0 channels (accepted: 1 or more)")))
        }
        "image" => Ok(InputForm::Image(ImageShape::with_channels(*a, *b, *c))),
        "vector" => Ok(InputForm::Vector { dim: *a }),
        other => Err(PyValueError::new_err(format!("{name} form '{other}' (accepted: 'image', 'vector')"))),
    }
}

/// A round's losses by name, with the mean Q value.
fn losses<'py>(py: Python<'py>, stats: &UpdateStats) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, value) in &stats.losses {
        dict.set_item(*name, *value)?;
    }
    dict.set_item("q_mean", stats.q_mean)?;
    Ok(dict)
}
