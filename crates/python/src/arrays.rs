//! NumPy arrays in, one [`ObservationBatch`] out: each array's dtype and shape are checked
//! against the learner's spec, and a mismatch is a `ValueError` naming the array, what it is
//! and what the spec accepts. The Python side has already put images in `N × H × W` grey
//! pixels and vectors in `N × D` float32 rows.

use numpy::{PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pigoal_envs::{BatchParts, EnvSpec, GoalForm, GoalRows, ObservationBatch};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One step's arrays of `rows` environments, as Python hands them over.
pub struct StepArrays<'py> {
    pub observations: PyReadonlyArrayDyn<'py, u8>,
    pub final_observations: Option<PyReadonlyArrayDyn<'py, u8>>,
    pub goals: Bound<'py, PyAny>,
    pub reached: Option<PyReadonlyArray1<'py, bool>>,
    pub truncated: Option<PyReadonlyArray1<'py, bool>>,
}

impl<'py> StepArrays<'py> {
    /// Observations and goals alone (acting, not a step's end).
    pub fn inputs(observations: PyReadonlyArrayDyn<'py, u8>, goals: Bound<'py, PyAny>) -> Self {
        Self { observations, final_observations: None, goals, reached: None, truncated: None }
    }

    /// The batch of these arrays; flags not given are false, and the final observations not
    /// given are the observations.
    pub fn batch(&self, spec: &EnvSpec) -> PyResult<ObservationBatch> {
        let (height, width) = (spec.observation.height, spec.observation.width);
        let observations = pixels("observations", &self.observations, height, width)?;
        let rows = observations.len() / spec.observation.len();
        let final_observations = match &self.final_observations {
            Some(array) => pixels("final_observations", array, height, width)?,
            None => observations.clone(),
        };
        let flags = |name: &str, array: &Option<PyReadonlyArray1<'_, bool>>| -> PyResult<Vec<bool>> {
            match array {
                Some(array) => Ok(contiguous(name, array.as_slice())?.to_vec()),
                None => Ok(vec![false; rows]),
            }
        };
        let parts = BatchParts {
            observations,
            final_observations,
            goal_inputs: goal_rows(&self.goals, spec.goal)?,
            reached: flags("reached", &self.reached)?,
            truncated: flags("truncated", &self.truncated)?,
        };
        ObservationBatch::from_parts(*spec, parts).map_err(|error| PyValueError::new_err(error.to_string()))
    }
}

/// `N × height × width` grey pixels.
fn pixels(name: &str, array: &PyReadonlyArrayDyn<'_, u8>, height: usize, width: usize) -> PyResult<Vec<u8>> {
    let shape = array.shape();
    if shape.len() != 3 || shape[1] != height || shape[2] != width {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {shape:?}; accepted: (N, {height}, {width}) uint8 images"
        )));
    }
    Ok(contiguous(name, array.as_slice())?.to_vec())
}

/// The goal inputs in the spec's form: `N × H × W` uint8 images or `N × D` float32 vectors.
fn goal_rows(goals: &Bound<'_, PyAny>, form: GoalForm) -> PyResult<GoalRows> {
    match form {
        GoalForm::Image(shape) => {
            let array: PyReadonlyArrayDyn<'_, u8> = goals.extract().map_err(|_| {
                PyValueError::new_err(format!(
                    "goals are not uint8 arrays; accepted: (N, {shape}) uint8 images"
                ))
            })?;
            Ok(GoalRows::Images(pixels("goals", &array, shape.height, shape.width)?))
        }
        GoalForm::Vector { dim } => {
            let array: PyReadonlyArrayDyn<'_, f32> = goals.extract().map_err(|_| {
                PyValueError::new_err(format!(
                    "goals are not float32 arrays; accepted: (N, {dim}) float32 vectors"
                ))
            })?;
            let shape = array.shape();
            if shape.len() != 2 || shape[1] != dim {
                return Err(PyValueError::new_err(format!(
                    "goals have shape {shape:?}; accepted: (N, {dim}) float32 vectors"
                )));
            }
            let values = contiguous("goals", array.as_slice())?;
            if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!("goals hold {bad}; accepted: finite values")));
            }
            Ok(GoalRows::Vectors(values.to_vec()))
        }
    }
}

fn contiguous<'a, T>(name: &str, slice: Result<&'a [T], numpy::AsSliceError>) -> PyResult<&'a [T]> {
    slice.map_err(|_| {
        PyValueError::new_err(format!(
            "{name} is not a C-contiguous array; pass numpy.ascontiguousarray({name})"
        ))
    })
}
